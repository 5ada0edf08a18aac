"""The cancel of an optimization's final evaluations in its master (issue #31, R4).

After the search the master evaluates the best candidate again (its MLCC with the capacity
breakdown, and for a trajectory the straight lines too).  Those runs take the job's ``cancel()``
(its cancel and deadline).  When the search itself was stopped, ``cancel()`` already says stop,
so the best so far gets :data:`GRACE_S` more seconds for its MLCC alone (no capacity breakdown):
a cheap best (a compiled-kernel task) is still returned with its MLCC, a dear one without it,
and the cancel is answered either way.
"""

from __future__ import annotations

from collections.abc import Callable
import time

GRACE_S = 1.0      # s the final evaluations of a stopped search may still take

Cancel = Callable[[], bool] | None


def final_cancel(cancel: Cancel, stopped: bool) -> Cancel:
    """The ``cancel()`` of the final evaluations: the job's, or a grace after a stop."""
    if not stopped:
        return cancel
    at = time.monotonic() + GRACE_S
    return lambda: time.monotonic() > at
