"""Time-optimal timing of a given path at a given payload (issue #21, item 2; TOPP-RA).

With zero momentum and open-loop tracking, ``qdot = f(q, v_E)`` is positively homogeneous of
degree 1 in the commanded end-effector twist (``A^+ b`` and every scheme of
:mod:`ffsm_analysis.motion.redundancy`, see :mod:`ffsm_analysis.capacity.duration`), so along a
geometric path
``x_E(s)`` the joint path ``q(s)`` and the base attitude are functions of ``s`` alone:
``dq/ds = f(q, dx_E/ds)`` whatever the timing ``s(t)``.  The timing is then a one-dimensional
problem: with ``q' = dq/ds``, ``q'' = d2q/ds2``,

* joint rates (Eq. 19): ``qdot = q' sd``;
* joint torques (Eq. 18): the free-floating inverse dynamics with zero base wrench (base twist
  from ``H_b v_b + H_bm qdot = 0``, Eq. 2; base acceleration from its time derivative, the base
  rows of ``M a + h = 0``), ``tau(q, qdot, qddot) = A(q) qddot + qdot^T B(q) qdot``: affine in
  ``qddot``, quadratic-homogeneous in ``qdot`` (no gravity, h0 = 0), so
  ``tau = A q' sdd + (A q'' + q'^T B q') sd^2``, the second-order form TOPP-RA
  (Pham and Pham 2018, the ``toppra`` package) expects;
* the base angular rate ``|w_b| = |J_bm,w q'| sd`` (optional family): ``|w_b|^2`` is the same
  second-order form with no ``sdd`` term.

Joint angles and the base attitude (Eqs. 17, 19) depend on the path only: they are checked on one
ordinary tracking run at ``lam`` before any timing is sought; if they fail, no timing helps (the
result says which).  The end-effector tracking error is not a TOPP constraint: the final check
(the ordinary tracker on the timed motion, every family) decides it.

Method: one ordinary tracking run of the path at ``lam`` with a reference timing (the straight
line at constant speed, a waypoint trajectory as given) gives ``q_k`` at path parameter
``s_k = t_k`` (reference seconds); a cubic spline through them is TOPP-RA's path.  TOPP-RA
enforces the constraints on its grid (subsampled reference samples) while the tracker checks
every control period with a backward-difference ``qddot``, so the rate, torque and base-rate
limits given to TOPP-RA are tightened by ``safety`` (default 0.98: 2 % toward the range's
middle); if the check still finds such a violation, the factor is tightened by the excess and
TOPP-RA rerun (``max_retries``).  The timed motion is an :class:`EeTrajectory` with one waypoint
per grid point (pose and velocity of the same path), its duration rounded up to the control grid
by a uniform slow-down (never worse: rates x 1/c, torques x 1/c^2).
"""

from __future__ import annotations

from collections.abc import Callable
import dataclasses
from dataclasses import dataclass
import logging
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ffsm_analysis.model.payload import PayloadError, check_coefficient
from ffsm_analysis.motion.constraints import ConstraintKind, Violation, kind_name
from ffsm_analysis.motion.tracking import (
    TrackingMode,
    TrackingResult,
    TrackingTask,
    TrajectoryTracker,
)
from ffsm_analysis.motion.trajectory import MAX_SAMPLES, EeTrajectory, TaskError

if TYPE_CHECKING:
    from ffsm_analysis.model.free_floating import FreeFloatingManipulator
    from ffsm_analysis.model.payload import Payload
    from ffsm_analysis.motion.constraints import ConstraintLimits

DEFAULT_GRID_POINTS = 1000     # capped at the reference run's samples (all of them by default)
MIN_GRID_POINTS = 10
MAX_GRID_POINTS = 5000       # core bound; a node bounds it further by its parameter
DEFAULT_SAFETY = 0.98
X_UNBOUNDED = 1e8          # (1/s)^2: sd^2 bound where a constraint does not bound it
MIN_PATH_LENGTH = 1e-9       # m + rad: a shorter path is empty
PATH_INVARIANT = (ConstraintKind.JOINT_ANGLE, ConstraintKind.BASE_ATTITUDE,
                  ConstraintKind.SINGULARITY)
TIMING_BOUND = (ConstraintKind.JOINT_RATE, ConstraintKind.JOINT_TORQUE, ConstraintKind.BASE_RATE)


class FreeFloatingDynamics:
    """Inverse dynamics of the arm joints in free flight, zero momentum (Eqs. 1-2, 5).

    ``system`` carries the payload fused at its coefficient (a private copy,
    :meth:`FreeFloatingManipulator.with_payload`).  The base pose does not enter (no gravity:
    the dynamics in base coordinates are invariant to it), so the base is kept at the identity.
    """

    def __init__(self, system: FreeFloatingManipulator) -> None:
        self.system = system
        self.n = system.n

    def _config(self, q_m: np.ndarray) -> np.ndarray:
        return self.system.configuration(np.asarray(q_m, dtype=float))

    def base_twist_local(self, q_m: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """Base twist ``v_b = J_bm qdot`` (Pinocchio local coordinates, Eq. 4)."""
        return self.system.base_velocity_local(self._config(q_m), np.asarray(qdot, dtype=float))

    def torque(self, q_m: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        """Joint torques: base twist from zero momentum, base acceleration from ``d/dt`` of it.

        :meth:`FreeFloatingManipulator.inverse_dynamics` solves the base rows
        ``M_b a_b + M_bm qddot + h_b = 0`` (zero base wrench, i.e. the momentum stays zero).
        """
        q = self._config(q_m)
        qd = np.asarray(qdot, dtype=float)
        v = np.r_[self.system.base_velocity_local(q, qd), qd]
        tau, _ = self.system.inverse_dynamics(q, v, np.asarray(qddot, dtype=float))
        return tau

    def base_rate_squared(self, q_m: np.ndarray, qdot: np.ndarray,
                          qddot: np.ndarray | None = None) -> np.ndarray:
        """``[|w_b|^2]`` (rad^2/s^2), quadratic-homogeneous in ``qdot`` (``qddot`` unused)."""
        w = self.base_twist_local(q_m, qdot)[3:]
        return np.array([float(w @ w)])


@dataclass(frozen=True)
class TimeOptimalSettings:
    """Grid points of TOPP-RA, the safety factor on its limits, retries of the final check.

    ``max_samples`` bounds the timed motion's control periods (a slow optimum of a long path).
    """

    grid_points: int = DEFAULT_GRID_POINTS
    safety: float = DEFAULT_SAFETY
    max_retries: int = 3
    max_samples: int = MAX_SAMPLES       # of the timed motion (a longer one is not checked)

    def validated(self, max_grid_points: int = MAX_GRID_POINTS) -> TimeOptimalSettings:
        """Check ranges; the error names the field."""
        g = self.grid_points
        if isinstance(g, bool) or int(g) != g or not MIN_GRID_POINTS <= g <= max_grid_points:
            raise TaskError(f'grid_points: must be an integer in [{MIN_GRID_POINTS}, '
                            f'{max_grid_points}], got {g}')
        if not (math.isfinite(self.safety) and 0.5 <= self.safety <= 1.0):
            raise TaskError(f'safety: must be in [0.5, 1], got {self.safety}')
        if not 0 <= int(self.max_retries) <= 10:
            raise TaskError(f'max_retries: must be in [0, 10], got {self.max_retries}')
        return self


@dataclass
class TimeOptimalResult:
    """The time-optimal timing of a path at ``lam``, and the ordinary tracker's check of it.

    ``feasible``: the timed motion passes every constraint (``check``, a complete tracking run).
    ``trajectory`` (None when no timing exists) is usable as ``TrackingTask.ee_trajectory``;
    ``duration`` its length (s, on the control grid), ``topp_duration`` TOPP-RA's own before
    rounding.  ``violation``: why there is no timing (a path-invariant family violated on the
    reference run, or TOPP-RA found the path uncontrollable) or the check's first violation.
    ``grid``: s (reference s), sd, sdd and per grid point the largest limit utilization over
    the timing-bound families (``utilization``, 1 = at the untightened limit).
    """

    lam: float
    feasible: bool
    trajectory: EeTrajectory | None
    duration: float | None
    topp_duration: float | None
    safety: float
    violation: Violation | None
    check: TrackingResult | None
    reference: TrackingResult
    attempts: int
    reason: str = ''
    grid: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)

    def task(self, task: TrackingTask) -> TrackingTask:
        """``task`` timed time-optimally (its path as a waypoint trajectory)."""
        if self.trajectory is None:
            raise TaskError(f'time-optimal timing: none exists ({self.reason})')
        return dataclasses.replace(task, ee_trajectory=self.trajectory)


def _check_inputs(task: TrackingTask, lam: float) -> None:
    try:
        check_coefficient(lam, 'payload_lambda')
    except PayloadError as exc:
        raise TaskError(str(exc)) from exc
    if task.mode != TrackingMode.POSE:
        raise TaskError('task.mode: time-optimal timing supports pose tracking (mode 1) only '
                        '(mode 3 prescribes the base attitude in time)')
    if task.feedback_gain != 0.0:
        raise TaskError('task.feedback_gain: must be 0 (the closed-loop term K e does not '
                        'scale with the timing, so the joint path would depend on it)')
    if task.momentum is not None and np.any(np.asarray(task.momentum) != 0.0):
        raise TaskError('task.momentum: must be zero (a drift makes the joint path depend on '
                        'the timing and adds a constant term to the dynamics)')
    ctrl = task.base_control
    mode = ctrl if isinstance(ctrl, str) else ctrl.mode
    if mode != 'free_floating':
        raise TaskError(f'task.base_control: time-optimal timing needs the free-floating base '
                        f'(its inverse dynamics has no wheel torque), got {mode!r}')


def _reference_task(task: TrackingTask) -> TrackingTask:
    """The path with a reference timing: the straight line at constant speed, waypoints as is."""
    if task.ee_trajectory is not None:
        return task
    return dataclasses.replace(task, accel_time=0.0, decel_time=0.0)


def _grid_indices(samples: int, points: int) -> np.ndarray:
    return np.unique(np.round(np.linspace(0, samples - 1, min(points, samples))).astype(int))


def _tightened(lo: np.ndarray, hi: np.ndarray, f: float) -> np.ndarray:
    """(n, 2) ``[lo, hi]`` moved toward the middle by ``(1 - f)`` of each limit's magnitude."""
    return np.c_[lo + (1.0 - f) * np.abs(lo), hi - (1.0 - f) * np.abs(hi)]


def _solve_topp(dyn: FreeFloatingDynamics, path: Any, grid: np.ndarray, limits: ConstraintLimits,
                f: float) -> tuple[np.ndarray, np.ndarray] | None:
    """``(sd, sdd)`` on ``grid`` from TOPP-RA (rest to rest), None if uncontrollable."""
    import toppra.algorithm as algo
    import toppra.constraint as tc

    # Its forward pass retries a step with x reduced by 0.1 % and logs a warning each time: a
    # normal event on long grids, not for the node's log (failures are returned, not logged).
    logging.getLogger('toppra').setLevel(logging.ERROR)

    n = dyn.n
    cons = []
    qd = np.asarray(limits.qdot_max, dtype=float)
    if np.any(np.isfinite(qd)):
        big = 1e6 * np.nanmax(qd[np.isfinite(qd)])       # unbounded joints: no rate limit
        vmax = f * np.where(np.isfinite(qd), qd, big)
        cons.append(tc.JointVelocityConstraint(np.c_[-vmax, vmax]))
    taulim = _tightened(np.asarray(limits.tau_min, float), np.asarray(limits.tau_max, float), f)
    cons.append(tc.SecondOrderConstraint.joint_torque_constraint(
        lambda q, v, a: dyn.torque(q, v, a), taulim, np.zeros(n),
        discretization_scheme=tc.DiscretizationType.Interpolation))
    if limits.base_rate_max > 0.0:
        cons.append(_base_rate_bound(dyn, f * limits.base_rate_max))
    instance = algo.TOPPRA(cons, path, gridpoints=grid, solver_wrapper='seidel',
                           parametrizer='ParametrizeConstAccel')
    sdd, sd, _ = instance.compute_parameterization(0.0, 0.0)
    if sd is None or not np.all(np.isfinite(sd)):
        return None
    return np.maximum(sd, 0.0), sdd


def _base_rate_bound(dyn: FreeFloatingDynamics, w_max: float) -> Any:
    """``|w_b| = |J_bm,w q'| sd <= w_max`` as a bound on ``x = sd^2`` per grid point."""
    from toppra.constraint import LinearConstraint

    class BaseRateBound(LinearConstraint):
        def __init__(self) -> None:
            super().__init__()
            self.dof = dyn.n
            self._format_string = f'    Base angular rate |w_b| <= {w_max} rad/s\n'

        def compute_constraint_params(self, path: Any, gridpoints: np.ndarray) -> tuple:
            q, dq = path(gridpoints), path(gridpoints, 1)
            w2 = np.array([dyn.base_rate_squared(a, b)[0] for a, b in zip(q, dq, strict=True)])
            x_hi = np.minimum(w_max ** 2 / np.maximum(w2, 1e-300), X_UNBOUNDED)
            return None, None, None, None, None, None, np.c_[np.zeros(w2.size), x_hi]

    return BaseRateBound()


def _utilization(dyn: FreeFloatingDynamics, path: Any, grid: np.ndarray, sd: np.ndarray,
                 sdd: np.ndarray, limits: ConstraintLimits) -> np.ndarray:
    """Per grid point: the largest |value| / limit over joint rates, torques and base rate."""
    q, dq, ddq = path(grid), path(grid, 1), path(grid, 2)
    acc = np.r_[sdd, sdd[-1:]]                      # segment i's sdd at its start point
    tau_lo, tau_hi = np.asarray(limits.tau_min, float), np.asarray(limits.tau_max, float)
    out = np.zeros(grid.size)
    for i in range(grid.size):
        v = dq[i] * sd[i]
        a = dq[i] * acc[i] + ddq[i] * sd[i] ** 2
        tau = dyn.torque(q[i], v, a)
        u_tau = np.where(tau >= 0.0, tau / tau_hi, tau / tau_lo)
        u = [np.max(np.abs(v) / limits.qdot_max), np.max(u_tau)]
        if limits.base_rate_max > 0.0:
            u.append(math.sqrt(dyn.base_rate_squared(q[i], v)[0]) / limits.base_rate_max)
        out[i] = max(u)
    return out


def _timed_trajectory(ref: TrajectoryTracker, idx: np.ndarray, sd: np.ndarray,
                      dt: float) -> tuple[EeTrajectory, float, float] | None:
    """Waypoints at the grid (poses of the reference path), times from sd; rounded to dt.

    None when the path velocity vanishes over a segment (no finite timing).
    """
    s = ref.path.times[idx]
    ds = np.diff(s)
    mean = 0.5 * (sd[:-1] + sd[1:])             # constant sdd per segment: dt = 2 ds / (sd0+sd1)
    if np.any(mean <= 1e-300):
        return None
    t = np.r_[0.0, np.cumsum(ds / mean)]
    topp = float(t[-1])
    total = max(1, math.ceil(topp / dt - 1e-9)) * dt
    c = total / topp                            # uniform slow-down to the control grid
    times = t * c
    times[-1] = total
    vel = ref.path.velocity[idx] * (sd / c)[:, None]   # dx/ds (reference s is time) x ds/dt
    traj = EeTrajectory(times, ref.path.position[idx].copy(), ref.path.rotation[idx].copy(),
                        vel).validated()
    return traj, total, topp


def time_optimal_timing(system: FreeFloatingManipulator, task: TrackingTask,
                        limits: ConstraintLimits, payload: Payload, lam: float,
                        settings: TimeOptimalSettings | None = None,
                        cancel: Callable[[], bool] | None = None) -> TimeOptimalResult:
    """Time-optimal timing of ``task``'s path at payload coefficient ``lam`` (rest to rest).

    ``limits``: validated, with finite torque limits (they bound the accelerations).  Raises
    :class:`TaskError` naming the field (``payload_lambda``, ``task.mode``, an empty path, ...).
    """
    st = (settings or TimeOptimalSettings()).validated()
    _check_inputs(task, lam)
    if not (np.all(np.isfinite(limits.tau_min)) and np.all(np.isfinite(limits.tau_max))):
        raise TaskError('limits.tau_min/tau_max: time-optimal timing needs finite torque limits '
                        '(they bound the accelerations)')
    from toppra import SplineInterpolator

    ref_task = _reference_task(task)
    ref = TrajectoryTracker(system, ref_task, limits)
    pos, rot = ref.path.position, ref.path.rotation
    length = float(np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1)) + sum(
        np.linalg.norm(_log3(rot[k].T @ rot[k + 1])) for k in range(len(rot) - 1)))
    if length < MIN_PATH_LENGTH:
        field = 'task.ee_trajectory' if task.ee_trajectory is not None else 'task.ee_pose_des'
        raise TaskError(f'{field}: the path is empty (the end effector does not move)')
    run = ref.simulate(payload, lam, early_exit=False, cancel=cancel)

    def fail(violation: Violation | None, reason: str, attempts: int = 0) -> TimeOptimalResult:
        return TimeOptimalResult(lam, False, None, None, None, st.safety, violation, None, run,
                                 attempts, reason)

    first = _first_of(run, PATH_INVARIANT)
    if first is not None:
        return fail(first, f'{kind_name(first.kind)} is violated along the path at this '
                           'payload: it does not depend on the timing, no timing helps')
    if not (run.complete and np.all(np.isfinite(run.q))):
        return fail(run.violation, 'the path could not be tracked at this payload')
    dyn = FreeFloatingDynamics(system.with_payload(payload, lam))    # the system is shared
    path = SplineInterpolator(ref.path.times, run.q)
    idx = _grid_indices(ref.path.samples, st.grid_points)
    grid = ref.path.times[idx]
    f = st.safety
    for attempt in range(1, st.max_retries + 2):
        if cancel is not None and cancel():
            from ffsm_analysis.motion.tracking import RunCanceled
            raise RunCanceled('canceled')
        sol = _solve_topp(dyn, path, grid, limits, f)
        if sol is None:
            return fail(None, 'TOPP-RA: the path is not controllable within the rate/torque '
                              'limits at this payload', attempt)
        sd, sdd = sol
        timing = _timed_trajectory(ref, idx, sd, task.dt)
        if timing is None:
            return fail(None, 'TOPP-RA: the path velocity vanishes inside the path (no finite '
                              'timing within the limits at this payload)', attempt)
        traj, total, topp = timing
        if round(total / task.dt) + 1 > st.max_samples:
            return fail(None, f'the time-optimal duration {total:.6g} s needs more than '
                              f'{st.max_samples} control periods (bound max_samples)', attempt)
        timed = dataclasses.replace(task, ee_trajectory=traj)
        check = TrajectoryTracker(system, timed, limits).simulate(payload, lam, early_exit=False,
                                                                  cancel=cancel)
        util = _utilization(dyn, path, grid, sd, sdd, limits)
        grid_data = {'s': grid, 'sd': sd, 'sdd': sdd, 'utilization': util}
        v = check.violation
        if v is None or v.kind not in TIMING_BOUND or attempt > st.max_retries:
            return TimeOptimalResult(lam, check.feasible, traj, total, topp, f, v, check, run,
                                     attempt, '' if check.feasible else 'the check failed',
                                     grid_data)
        ratio = abs(v.limit) / abs(v.value) if v.value else 0.99
        f *= min(0.995, ratio * 0.995)
    raise AssertionError('unreachable')


def _first_of(run: TrackingResult, kinds: tuple) -> Violation | None:
    """The earliest violation among ``kinds`` in a complete run (None: they all hold)."""
    if run.violation is not None and run.violation.kind == ConstraintKind.SINGULARITY:
        return run.violation
    best = None
    for fam in run.families():
        if fam.kind not in kinds:
            continue
        ex = fam.excess(run.series(fam.quantity))
        rows = np.nonzero(np.any(ex > 0.0, axis=1))[0]
        if rows.size:
            r = int(rows[0])
            t = float(run.times[r]) + (run.times[1] - run.times[0] if fam.after_step else 0.0)
            cand = fam.violation(run.series(fam.quantity)[r], int(np.argmax(ex[r])), t)
            if best is None or cand.time < best.time:
                best = cand
    return best


def _log3(r: np.ndarray) -> np.ndarray:
    import pinocchio as pin
    return pin.log3(r)
