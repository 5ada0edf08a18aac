"""Compiled tracking kernel of :meth:`TrajectoryTracker.simulate` (issue #13), and when it is used.

The C++ extension ``ffsm_kernel._ffsm_kernel`` (package ``ffsm_ws/src/ffsm_kernel``, built by
``make build``) runs a whole tracking run: per sample the same call sequence as the Python loop
(crba, frame Jacobian, Cholesky solves of H_b and J* J*^T, nonLinearEffects, integrate), the
joint torques and base Euler angles of the Python block checker, and the constraint families of
:mod:`ffsm_analysis.constraints` in the paper's order, against the same libpinocchio and the live
``pin.Model`` (payload fused).  :func:`track` turns its output into the ``TrackingResult``.

:func:`fallback_reason` is the one place that decides which runs the kernel takes: open-loop pose
tracking (mode 1, feedback gain 0, zero momentum, minimum-norm redundancy resolution, no
end-effector error constraint, free-floating base; straight line or waypoints), the hot path of
MLCC and PSO.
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

from .constraints import ConstraintKind, MagnitudeConstraint, Violation, kernel_quantity_codes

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
# Counters of the kernel path (benchmarks read them): samples computed, kernel calls.
STATS = {'samples': 0, 'kernel_calls': 0}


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


# The quantities the kernel computes and checks (ffsm_kernel's Quantity codes), from the
# registry (Quantity.kernel_code); test_vocabulary checks them against the C++ enum.
QUANTITIES = kernel_quantity_codes()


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
    return _per_tracker(tracker)[1]


# Per tracker, built on first use: (its families, the tracker's fallback reason, the extension's
# Checks or None).  Kept beside the tracker, not on it, so that trackers stay picklable.
_TRACKERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _per_tracker(tracker: Any) -> tuple:
    got = _TRACKERS.get(tracker)
    if got is None or got[0] is not tracker.families:
        reason = _tracker_reason(tracker)
        got = (tracker.families, reason, None if reason is not None else _checks(tracker))
        _TRACKERS[tracker] = got
    return got


def _tracker_reason(tracker: Any) -> str | None:
    """The part of :func:`fallback_reason` that depends on the tracker only (kept per tracker)."""
    return task_reason(int(tracker.mode), tracker.task.feedback_gain, tracker.rows.closed_loop,
                       getattr(tracker, '_momentum', None), tracker.redundancy.name,
                       tracker.limits, _control_name(tracker))


def _control_name(tracker: Any) -> str:
    ctrl = getattr(tracker, 'base_control', None)
    return str(getattr(ctrl, 'mode', ctrl or 'free_floating'))


def task_reason(mode_number: int, feedback_gain: float, closed_loop: bool, momentum: Any,
                redundancy: str, limits: Any,
                base_control: str = 'free_floating') -> str | None:
    """The tracker-level decision from a task's fields (also before any tracker exists)."""
    if base_control not in ('', 'free_floating'):
        return f'base_control {base_control!r} (wheels: Python loop only, issue #22)'
    if mode_number != 1:
        return f'tracking mode {mode_number} (closed-loop rows)'
    if feedback_gain != 0.0 or closed_loop:
        return 'feedback_gain > 0 (closed-loop correction)'
    if momentum is not None and np.any(momentum):
        return 'non-zero initial momentum (drift twist)'
    if redundancy != 'min_norm':
        return f'redundancy resolution {redundancy!r} (null-space term)'
    if limits.needs_ee_error:
        return 'end-effector tracking-error constraint (EE poses filled by the Python loop)'
    other = [f.name for f in limits.families() if f.quantity not in QUANTITIES]
    if other:
        return f'constraint families {other} (checked by the Python loop only)'
    return None


def cost_path(mode_number: int, feedback_gain: float, momentum: Any, redundancy: str,
              limits: Any, base_control: str = 'free_floating') -> str:
    """Which per-sample cost of ``bounds.SAMPLE_COST_S`` a task's runs have.

    ``kernel`` where the compiled kernel takes them, else ``nullspace`` for a null-space
    redundancy scheme and ``python`` for the plain Python loop.
    """
    m = mode()
    if (m != 'python' and _EXT is not None and task_reason(
            mode_number, feedback_gain, feedback_gain > 0.0, momentum, redundancy,
            limits, base_control) is None):
        return 'kernel'
    return 'python' if redundancy == 'min_norm' else 'nullspace'


def tracker_cost_path(tracker: Any) -> str:
    """:func:`cost_path` of an existing tracker."""
    return cost_path(int(tracker.mode), tracker.task.feedback_gain,
                     getattr(tracker, '_momentum', None), tracker.redundancy.name,
                     tracker.limits, _control_name(tracker))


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


def _checks(tracker: Any) -> Any:
    """The extension's constraint families of ``tracker`` (its limits, initial base attitude)."""
    specs = []
    for f in tracker.families:
        magnitude = isinstance(f, MagnitudeConstraint)
        lo, hi = ((-np.asarray(f.limit, dtype=float), np.asarray(f.limit, dtype=float))
                  if magnitude else (np.asarray(f.lo, dtype=float), np.asarray(f.hi, dtype=float)))
        specs.append((QUANTITIES[f.quantity], magnitude, bool(f.after_step), lo, hi))
    q0 = tracker.q0
    return _EXT.Checks(specs, np.array([-q0[3], -q0[4], -q0[5], q0[6]]))


def track(tracker: Any, early_exit: bool) -> Any | None:
    """One run of :meth:`TrajectoryTracker.simulate` by the compiled kernel, motion and checks.

    Returns the :class:`~ffsm_analysis.tracking.TrackingResult`, or None when this run takes
    the Python loop (:func:`fallback_reason`).  The payload is already set on the system.

    The kernel checks every sample as it is computed, in the order of the Python block checker
    (qdot_j, q_{j+1}, Phi_b(t_{j+1}), tau_j, |w_b|_j; within a family the largest excess), and
    with ``early_exit`` stops at the sample of the first violation, as the Python loop does:
    violation, stop sample and arrays are the Python loop's.  No mass matrices or bias forces
    are kept (the Python loop keeps those of one block for its block checks).
    """
    global _WARNED
    reason = fallback_reason(tracker)
    if reason is not None:
        if _EXT is None and not _WARNED and mode() == 'auto':
            _WARNED = True
            _LOG.warning('%s: tracking runs on the Python loop', reason)
        return None
    mot = _motion(tracker.system)
    checks = _per_tracker(tracker)[2]
    path = tracker.path
    vel = path.velocity
    if not (vel.flags.c_contiguous and vel.dtype == np.float64):
        vel = path.velocity = np.ascontiguousarray(vel, dtype=np.float64)
    dt = float(tracker.task.dt)
    k_tot, n = path.samples, tracker.system.n
    q = np.array(tracker.q0, dtype=np.float64)
    # Zeros (calloc): rows the kernel leaves unwritten (a singular first sample) read as 0.
    qfull = np.zeros((k_tot, q.size))
    v_arr = np.zeros((k_tot, n + 6))
    qdd, tau = np.zeros((k_tot, n)), np.zeros((k_tot, n))
    euler = np.zeros((k_tot, 3))
    done, singular, sample, fam_i, index, value = mot.track(
        vel, dt, bool(early_exit), checks, q, qfull, v_arr, qdd, tau, euler)
    STATS['kernel_calls'] += 1
    STATS['samples'] += done + (singular >= 0)
    violation = None
    if singular >= 0:
        violation = Violation(ConstraintKind.SINGULARITY, -1, path.times[singular], math.nan,
                              math.nan)
    elif sample >= 0:
        fam = tracker.families[fam_i]
        row = np.zeros(fam.tol.size)
        row[index] = value
        t = float(path.times[sample]) + (dt if fam.after_step else 0.0)
        violation = fam.violation(row, int(index), t)
    return tracker.result(violation, done, early_exit, qfull, v_arr, qdd, tau, euler)
