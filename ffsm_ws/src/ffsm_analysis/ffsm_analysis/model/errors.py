"""The one exception base of ffsm (issue #33): every project exception derives from it.

:class:`FfsmError` carries the ``field`` an error is about (``'task.tracking_mode'``; '' when it
names none) and the ``reason`` (the rest of the message), and a ``category`` that the nodes map
to an error code in one place (``nodes.analysis_node.error_kind``):

* ``'invalid'``: bad input (a request, a scenario, a model): INVALID_REQUEST;
* ``'ik_failed'``: no initial configuration reaches the start pose: IK_FAILED;
* ``'canceled'``: stopped by a cancel request or a deadline (:class:`Canceled`): CANCELED;
* ``'internal'``: anything else: INTERNAL_ERROR (logged with its traceback).

The concrete classes keep their built-in bases as well (``ModelError(FfsmError, ValueError)``), so
``except ValueError`` callers keep working.  This module is in the lowest layer and imports
nothing of the package.
"""

from __future__ import annotations

import re
from typing import Any, ClassVar

__all__ = ['CATEGORIES', 'Canceled', 'FfsmError', 'InputError', 'category_of']

CATEGORIES = ('invalid', 'ik_failed', 'canceled', 'internal')

# A message 'limits.q_min[2]: must be finite' names the field before the first ': '.
_FIELD = re.compile(r'^([A-Za-z_][\w.\[\]-]*): (.*)$', re.DOTALL)


class FfsmError(Exception):
    """Base of every ffsm exception: ``field`` (the input named; '' none) and ``reason``.

    Both are given as keywords or read from a ``'field: reason'`` message.
    """

    category: ClassVar[str] = 'internal'

    def __init__(self, *args: Any, field: str | None = None, reason: str | None = None) -> None:
        if not args and (field is not None or reason is not None):
            args = (f'{field}: {reason}' if field else str(reason or ''),)
        super().__init__(*args)
        text = str(args[0]) if args else ''
        match = _FIELD.match(text)
        self.field: str = field if field is not None else (match.group(1) if match else '')
        self.reason: str = (reason if reason is not None
                            else match.group(2) if match and field is None else text)


class InputError(FfsmError, ValueError):
    """Invalid input of any kind (request, scenario, model): the message names the field."""

    category: ClassVar[str] = 'invalid'


class Canceled(FfsmError):
    """Work stopped by a cancel request or a deadline (not an error of the input)."""

    category: ClassVar[str] = 'canceled'


def category_of(exc: BaseException) -> str:
    """The error category of ``exc`` (one of :data:`CATEGORIES`).

    An :class:`FfsmError`'s own; ``'invalid'`` for another ``ValueError`` / ``KeyError`` (bad
    input met by a library call); else ``'internal'``.
    """
    if isinstance(exc, FfsmError):
        return exc.category
    if isinstance(exc, ValueError | KeyError):
        return 'invalid'
    return 'internal'
