"""Where result files may go: a request names a folder *inside* the operator's output root.

``output_root`` is set by the operator (a node parameter); a request's ``output_dir`` is a
relative name inside it.  Absolute paths, ``..`` components, symlinks that lead out of the root,
and names that are not plain path segments are refused before any work starts; the folder is
created and checked for writability up front, so a sweep never runs only to lose its result.
"""

from __future__ import annotations

from datetime import UTC, datetime
import os
from pathlib import Path, PurePosixPath
import re
import tempfile

_SEGMENT = re.compile(r'^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$')
MAX_DEPTH = 4


class OutputPathError(ValueError):
    """An output folder is refused; the message names the field and the reason."""


def default_output_root() -> Path:
    """The default output root: ``ffsm_output`` under the node's working directory."""
    return Path.cwd() / 'ffsm_output'


def resolve_output_dir(root: str | os.PathLike, name: str, field: str = 'output_dir',
                       create: bool = True) -> Path:
    """Absolute folder for request name ``name`` inside ``root`` (created and writable).

    Empty ``name``: a fresh timestamped folder ``sweep-YYYYmmdd-HHMMSS-ffffff``.  Each path
    segment must match ``[A-Za-z0-9][A-Za-z0-9._-]*`` (no ``..``, no hidden names), at most
    ``MAX_DEPTH`` segments.  The resolved folder (symlinks followed) must lie inside the
    resolved root.
    """
    root_p = Path(root).expanduser()
    if not root_p.is_absolute():
        root_p = Path.cwd() / root_p
    if not isinstance(name, str):
        raise OutputPathError(f'{field}: expected a string')
    if not name:
        stamp = datetime.now(UTC).strftime('%Y%m%d-%H%M%S-%f')
        name = f'sweep-{stamp}'
    if '\x00' in name or '\\' in name:
        raise OutputPathError(f'{field}: invalid characters in {name!r}')
    rel = PurePosixPath(name)
    if rel.is_absolute() or name.startswith('~'):
        raise OutputPathError(f'{field}: must be a relative name inside the output root, got '
                              f'{name!r}')
    parts = [p for p in rel.parts if p != '.']
    if not parts or len(parts) > MAX_DEPTH:
        raise OutputPathError(f'{field}: expected 1 to {MAX_DEPTH} path segments, got {name!r}')
    for p in parts:
        if p == '..' or not _SEGMENT.match(p):
            raise OutputPathError(f'{field}: segment {p!r} is not allowed (letters, digits, '
                                  "'.', '_', '-'; no '..' or hidden names)")
    try:
        root_p.mkdir(parents=True, exist_ok=True)
        real_root = root_p.resolve(strict=True)
    except OSError as exc:
        raise OutputPathError(f'{field}: output root {str(root_p)!r} is not usable: '
                              f'{exc.strerror or exc}') from exc
    target = real_root.joinpath(*parts)
    # Resolve what exists (symlinks included) and require it to stay inside the root.
    real = target.resolve(strict=False)
    if real != real_root and real_root not in real.parents:
        raise OutputPathError(f'{field}: {name!r} leads outside the output root')
    if real.exists() and not real.is_dir():
        raise OutputPathError(f'{field}: {name!r} exists and is not a folder')
    if not create:
        return real
    try:
        real.mkdir(parents=True, exist_ok=True)
        # Re-check after creation (a symlink could have appeared in between).
        if real_root not in real.resolve(strict=True).parents:
            raise OutputPathError(f'{field}: {name!r} leads outside the output root')
        with tempfile.TemporaryFile(dir=real):
            pass
    except OSError as exc:
        raise OutputPathError(f'{field}: cannot write to {name!r} in the output root: '
                              f'{exc.strerror or exc}') from exc
    return real
