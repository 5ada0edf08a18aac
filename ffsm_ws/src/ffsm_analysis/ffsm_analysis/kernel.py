"""Compiled motion kernel of :meth:`TrajectoryTracker.simulate` (issue #13), and when it is used.

The C++ extension ``ffsm_kernel._ffsm_kernel`` (package ``ffsm_ws/src/ffsm_kernel``, built by
``make build``) computes the MOTION of a run block by block: for samples ``i0 .. i1-1`` it fills
the arrays the Python constraint checker reads (full configuration ``q``, velocity ``v``, mass
matrix ``M``, bias ``h = nonLinearEffects``) with the same per-sample call sequence as the Python
loop (crba, frame Jacobian, Cholesky solves of H_b and J* J*^T, nonLinearEffects, integrate),
against the same libpinocchio and the live ``pin.Model`` (payload fused).  The constraint checks
stay in Python, block by block, so an early exit still stops the run at its block.

:func:`fallback_reason` is the one place that decides which runs the kernel takes: open-loop pose
tracking (mode 1, feedback gain 0, zero momentum, minimum-norm redundancy resolution, no
end-effector error constraint; straight line or waypoints), the hot path of MLCC and PSO.
Everything else runs on the Python loop, which stays the reference.

``FFSM_KERNEL`` selects: ``auto`` (default: compiled when built), ``python`` (always the Python
loop), ``compiled`` (raise :class:`KernelUnavailable` when the extension cannot be loaded).
"""

from __future__ import annotations

import logging
import math
import os
from typing import Any
import weakref

import numpy as np

from .constraints import ConstraintKind, Violation

_LOG = logging.getLogger('ffsm_analysis.kernel')
MODES = ('auto', 'python', 'compiled')


class KernelUnavailable(RuntimeError):
    """``FFSM_KERNEL=compiled`` but the extension cannot be loaded."""


def _load() -> tuple[Any, str]:
    import pinocchio  # noqa: F401  (registers pin.Model with boost.python before the kernel)

    try:
        from ffsm_kernel import _ffsm_kernel as ext
    except ImportError as exc:
        return None, (f'ffsm_kernel extension not built or not importable ({exc}); build it with '
                      f"'make build' (colcon package ffsm_ws/src/ffsm_kernel)")
    return ext, ''


_EXT, _REASON = _load()
_WARNED = False
# Counters of the kernel path (benchmarks read them): samples whose motion was computed, kernel
# calls, checker calls.
STATS = {'samples': 0, 'kernel_calls': 0, 'checks': 0}


def mode() -> str:
    """The ``FFSM_KERNEL`` setting (``auto`` when unset)."""
    value = os.environ.get('FFSM_KERNEL', 'auto').strip().lower() or 'auto'
    if value not in MODES:
        raise ValueError(f'FFSM_KERNEL: one of {MODES}, got {value!r}')
    return value


def available() -> bool:
    """The compiled extension is importable."""
    return _EXT is not None


def status() -> str:
    """One line: what tracking runs use and why."""
    m = mode()
    if m == 'python':
        return 'tracking motion: Python loop (FFSM_KERNEL=python)'
    if _EXT is None:
        return f'tracking motion: Python loop ({_REASON})'
    return (f'tracking motion: compiled kernel ffsm_kernel (pinocchio {_EXT.PINOCCHIO_VERSION}, '
            f'Eigen {_EXT.EIGEN_VERSION}) for open-loop pose tracking, Python loop otherwise')


def fallback_reason(tracker: Any) -> str | None:
    """Why ``tracker``'s runs take the Python loop, or None when the kernel computes the motion.

    The single decision point: modes, options and terms the kernel does not implement are listed
    here (a new term of the Python loop must be added here too).
    """
    m = mode()
    if m == 'python':
        return 'FFSM_KERNEL=python'
    if _EXT is None:
        if m == 'compiled':
            raise KernelUnavailable(_REASON)
        return _REASON
    from .tracking import TrackingMode

    if tracker.mode != TrackingMode.POSE:
        return f'tracking mode {int(tracker.mode)} (closed-loop rows)'
    if tracker.task.feedback_gain != 0.0 or tracker.rows.closed_loop:
        return 'feedback_gain > 0 (closed-loop correction)'
    if getattr(tracker, '_momentum', None) is not None:
        return 'non-zero initial momentum (drift twist)'
    if tracker.redundancy.name != 'min_norm':
        return f'redundancy resolution {tracker.redundancy.name!r} (null-space term)'
    if tracker.limits.needs_ee_error:
        return 'end-effector tracking-error constraint (EE poses filled by the Python loop)'
    return None


_MOTIONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _motion(system: Any) -> Any:
    """The extension's workspace for ``system`` (its model and a Data), built once.

    Kept beside the system, not on it, so that systems stay picklable and copyable.
    """
    mot = _MOTIONS.get(system)
    if mot is None or mot[0] is not system.model or mot[1] != system.ee_id:
        mot = (system.model, system.ee_id, _EXT.Motion(system.model, int(system.ee_id)))
        _MOTIONS[system] = mot
    return mot[2]


# Motion blocks of the kernel path, in units of the Python loop's CHECK_BLOCK: most runs of a line
# search end in their first two blocks (58 % and 18 % of the PSO's runs), feasible and late-failing
# runs go on in longer blocks, so that the checker is called 7 times instead of 26 on a complete
# 801-sample run.
GROWTH = (1, 1, 2, 4, 8)


def block_motion(tracker: Any, checker: Any, q: np.ndarray, early_exit: bool,
                 qfull: np.ndarray, v_arr: np.ndarray, m_arr: np.ndarray,
                 h_arr: np.ndarray) -> tuple[Any, int, int, np.ndarray] | None:
    """The sample loop of :meth:`TrajectoryTracker.simulate` with the compiled kernel.

    Returns ``(violation, done, block_start, q)`` exactly as the Python loop leaves them, or None
    when this run takes the Python loop (:func:`fallback_reason`).

    The Python loop checks blocks of ``CHECK_BLOCK`` samples and stops at the end of the block
    holding the first violation.  Here the motion and the checks run on longer blocks (multiples
    of ``CHECK_BLOCK``, aligned like the Python blocks, see ``GROWTH``); the checker's result on
    a range does not depend on how the range is cut (its first violation is the per-sample one),
    so a block with a violation is bisected with further checks down to the one Python block
    that holds it.  The violation, ``done`` (the array length), the singular sample and the
    arrays up to ``done`` are those of the Python loop.
    """
    global _WARNED
    reason = fallback_reason(tracker)
    if reason is not None:
        if _EXT is None and not _WARNED and mode() == 'auto':
            _WARNED = True
            _LOG.warning('%s: tracking runs on the Python loop', reason)
        return None
    from . import tracking

    mot = _motion(tracker.system)
    path = tracker.path
    vel = path.velocity
    if not (vel.flags.c_contiguous and vel.dtype == np.float64):
        vel = path.velocity = np.ascontiguousarray(vel, dtype=np.float64)
    dt = float(tracker.task.dt)
    k_tot = path.samples
    q = np.array(q, dtype=np.float64)
    blk = tracking.CHECK_BLOCK

    def check(i0: int, i1: int) -> Any:
        STATS['checks'] += 1
        q_next = qfull[i1] if i1 < done else q
        return checker.check(i0, i1, qfull, q_next, v_arr, m_arr, h_arr)

    def bisect(a: int, b: int) -> int:
        """End of the Python block holding the first violation, known to lie in [a, b)."""
        while b - a > blk:
            mid = a + max((b - a) // (2 * blk), 1) * blk
            if check(a, mid) is not None:
                b = mid
            else:
                a = mid
        return b

    violation, done, block_start, n_block = None, 0, 0, 0
    while done < k_tot:
        size = blk * GROWTH[min(n_block, len(GROWTH) - 1)] if early_exit else k_tot
        n_block += 1
        i1 = min(done + size, k_tot)
        singular = mot.run(vel, dt, done, i1, q, qfull, v_arr, m_arr, h_arr)
        STATS['kernel_calls'] += 1
        STATS['samples'] += (i1 if singular < 0 else int(singular) + 1) - done
        if singular >= 0:
            # The Python loop checks the complete blocks before the singular sample only.
            s = int(singular)
            aligned = block_start + ((s - block_start) // blk) * blk
            done = s
            if early_exit and aligned > block_start:
                violation = check(block_start, aligned)
                if violation is not None:
                    done = bisect(block_start, aligned)
                    # q: the state at the end of that block, as the Python loop leaves it.
                    return violation, done, done, qfull[done].copy() if done < s else q
                block_start = aligned
            violation = Violation(ConstraintKind.SINGULARITY, -1, path.times[s], math.nan,
                                  math.nan)
            break
        done = i1
        if early_exit:
            violation = check(block_start, done)
            if violation is not None:
                end = bisect(block_start, done)
                if end < done:
                    q = qfull[end].copy()
                return violation, end, end, q
            block_start = done
    return violation, done, block_start, q
