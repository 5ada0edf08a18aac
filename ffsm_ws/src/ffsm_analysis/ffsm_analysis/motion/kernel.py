"""Compiled tracking kernel of :meth:`TrajectoryTracker.simulate` (issue #13), and when it is used.

The C++ extension ``ffsm_kernel._ffsm_kernel`` (package ``ffsm_ws/src/ffsm_kernel``, built by
``make build``) runs a whole tracking run: per sample the same call sequence as the Python loop
(crba, frame Jacobian, Cholesky solves of H_b and J* J*^T, nonLinearEffects, integrate), the
joint torques and base Euler angles of the Python block checker, and the constraint families of
:mod:`ffsm_analysis.motion.constraints` in the paper's order, against the same libpinocchio and the
live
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
from types import ModuleType

import numpy as np

from ffsm_analysis.model.errors import FfsmError
from ffsm_analysis.motion.backend import Backend, RunData, RunRecord, RunSource, RunSpec
from ffsm_analysis.motion.constraints import (
    Constraint,
    ConstraintKind,
    ConstraintLimits,
    MagnitudeConstraint,
    Violation,
    kernel_quantity_codes,
)

_LOG = logging.getLogger('ffsm_analysis.motion.kernel')
MODES = ('auto', 'python', 'compiled')


class KernelUnavailable(FfsmError, RuntimeError):
    """``FFSM_KERNEL=compiled`` but the extension cannot be loaded."""


def _load() -> tuple[ModuleType | None, str]:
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


def fallback_reason(run: RunSpec | RunSource) -> str | None:
    """Why ``run`` takes the Python loop, or None when the kernel computes the motion.

    ``run`` is a run spec or what builds one (a tracker: the decision does not depend on the
    payload).  Modes, options and terms the kernel does not implement are listed here and in
    :func:`task_reason` (a new term of the Python loop must be added there too).
    """
    m = mode()
    if m == 'python':
        return 'FFSM_KERNEL=python'
    if _EXT is None:
        if m == 'compiled':
            raise KernelUnavailable(_REASON)
        return _REASON
    spec = run if isinstance(run, RunSpec) else run.run_spec()
    return _spec_reason(spec)


def select(spec: RunSpec, reference: Backend) -> tuple[Backend, str | None]:
    """The backend of one run, and why it is ``reference`` (the Python loop) when it is.

    The single decision point of issue #13: :data:`COMPILED` when :func:`fallback_reason` finds
    nothing against it, else ``reference`` (with one warning per process when ``auto`` finds no
    extension).
    """
    global _WARNED
    reason = fallback_reason(spec)
    if reason is None:
        return COMPILED, None
    if _EXT is None and not _WARNED and mode() == 'auto':
        _WARNED = True
        _LOG.warning('%s: tracking runs on the Python loop', reason)
    return reference, reason


def _spec_reason(spec: RunSpec) -> str | None:
    return (_task_terms_reason(spec.mode, spec.closed_loop, spec.momentum, spec.redundancy,
                               spec.base_control)
            or _families_reason(spec.families, spec.needs_ee_error))


def _task_terms_reason(mode_number: int, closed_loop: bool, momentum: np.ndarray | None,
                       redundancy: str, base_control: str) -> str | None:
    if base_control not in ('', 'free_floating'):
        return f'base_control {base_control!r} (wheels: Python loop only, issue #22)'
    if mode_number != 1:
        return f'tracking mode {mode_number} (closed-loop rows)'
    if closed_loop:
        return 'feedback_gain > 0 (closed-loop correction)'
    if momentum is not None and np.any(momentum):
        return 'non-zero initial momentum (drift twist)'
    if redundancy != 'min_norm':
        return f'redundancy resolution {redundancy!r} (null-space term)'
    return None


def _families_reason(families: tuple[Constraint, ...] | list[Constraint],
                     needs_ee_error: bool) -> str | None:
    if needs_ee_error:
        return 'end-effector tracking-error constraint (EE poses filled by the Python loop)'
    other = [f.name for f in families if f.quantity not in QUANTITIES]
    if other:
        return f'constraint families {other} (checked by the Python loop only)'
    return None


def task_reason(mode_number: int, feedback_gain: float, closed_loop: bool,
                momentum: np.ndarray | None, redundancy: str, limits: ConstraintLimits,
                base_control: str = 'free_floating') -> str | None:
    """The tracker-level decision from a task's fields (also before any tracker exists)."""
    return (_task_terms_reason(mode_number, feedback_gain != 0.0 or closed_loop, momentum,
                               redundancy, base_control)
            or _families_reason(limits.families(), limits.needs_ee_error))


def cost_path(mode_number: int, feedback_gain: float, momentum: np.ndarray | None,
              redundancy: str, limits: ConstraintLimits,
              base_control: str = 'free_floating') -> str:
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


def tracker_cost_path(tracker: RunSource) -> str:
    """:func:`cost_path` of an existing tracker (from its run spec)."""
    spec = tracker.run_spec()
    m = mode()
    if m != 'python' and _EXT is not None and _spec_reason(spec) is None:
        return 'kernel'
    return 'python' if spec.redundancy == 'min_norm' else 'nullspace'


class _Workspace:
    """What the kernel keeps in a :class:`~ffsm_analysis.motion.backend.RunData` between runs."""

    def __init__(self, data: RunData, ee_id: int) -> None:
        self.model = data.model            # identity checked: the Motion borrows this model
        self.ee_id = ee_id
        self.motion = _EXT.Motion(data.model, int(ee_id))
        self.families: tuple[Constraint, ...] | None = None
        self.q0: np.ndarray | None = None
        self.checks: object = None            # the extension's Checks (opaque)

    def checks_for(self, spec: RunSpec) -> object:
        """The extension's constraint families of ``spec`` (its limits, initial base attitude)."""
        if self.families is not spec.families or self.q0 is not spec.q0:
            self.checks = _checks(spec.families, spec.q0)
            self.families, self.q0 = spec.families, spec.q0
        return self.checks


def _workspace(spec: RunSpec, data: RunData) -> _Workspace:
    ws = data.compiled
    if (not isinstance(ws, _Workspace) or ws.model is not data.model
            or ws.ee_id != spec.system.ee_id):
        ws = data.compiled = _Workspace(data, spec.system.ee_id)
    return ws


def _checks(families: tuple[Constraint, ...], q0: np.ndarray) -> object:
    specs = []
    for f in families:
        magnitude = isinstance(f, MagnitudeConstraint)
        lo, hi = ((-np.asarray(f.limit, dtype=float), np.asarray(f.limit, dtype=float))
                  if magnitude else (np.asarray(f.lo, dtype=float), np.asarray(f.hi, dtype=float)))
        specs.append((QUANTITIES[f.quantity], magnitude, bool(f.after_step), lo, hi))
    return _EXT.Checks(specs, np.array([-q0[3], -q0[4], -q0[5], q0[6]]))


_F8 = np.dtype(np.float64)


def _c_float64(a: np.ndarray) -> np.ndarray:
    """``a`` when the extension takes it as is, else a C-contiguous float64 copy.

    The extension compares dtype objects by identity: an array unpickled in another process
    carries an equal but distinct float64 dtype, so it is copied into a fresh array too.
    """
    if a.dtype is _F8 and a.flags.c_contiguous:
        return a
    out = np.empty(a.shape)
    out[...] = a
    return out


class CompiledKernel:
    """The compiled backend: one whole run of an open-loop pose-tracking spec in C++.

    The kernel checks every sample as it is computed, in the order of the Python block checker
    (qdot_j, q_{j+1}, Phi_b(t_{j+1}), tau_j, |w_b|_j; within a family the largest excess), and
    with early exit stops at the sample of the first violation, as the Python loop does:
    violation, stop sample and arrays are the Python loop's.  No mass matrices or bias forces
    are kept (the Python loop keeps those of one block for its block checks).
    """

    name = 'compiled'

    def run(self, spec: RunSpec, data: RunData) -> RunRecord:
        """One run of ``spec`` (see :func:`fallback_reason` for which specs it takes)."""
        if _EXT is None:
            raise KernelUnavailable(_REASON)
        ws = _workspace(spec, data)
        checks = ws.checks_for(spec)
        data.fuse(spec.last_link)
        path = spec.path
        vel = _c_float64(path.velocity)          # the path's own array, a copy only if needed
        dt, k_tot, n = float(spec.dt), path.samples, spec.system.n
        q = np.empty(spec.q0.shape)
        q[:] = spec.q0
        # Zeros (calloc): rows the kernel leaves unwritten (a singular first sample) read as 0.
        qfull = np.zeros((k_tot, q.size))
        v_arr = np.zeros((k_tot, n + 6))
        qdd, tau = np.zeros((k_tot, n)), np.zeros((k_tot, n))
        euler = np.zeros((k_tot, 3))
        done, singular, sample, fam_i, index, value = ws.motion.track(
            vel, dt, bool(spec.early_exit), checks, q, qfull, v_arr, qdd, tau, euler)
        STATS['kernel_calls'] += 1
        STATS['samples'] += done + (singular >= 0)
        violation = None
        if singular >= 0:
            violation = Violation(ConstraintKind.SINGULARITY, -1, path.times[singular],
                                  math.nan, math.nan)
        elif sample >= 0:
            fam = spec.families[fam_i]
            row = np.zeros(fam.tol.size)
            row[index] = value
            t = float(path.times[sample]) + (dt if fam.after_step else 0.0)
            violation = fam.violation(row, int(index), t)
        return RunRecord(violation, done, qfull, v_arr, qdd, tau, euler)


COMPILED = CompiledKernel()
