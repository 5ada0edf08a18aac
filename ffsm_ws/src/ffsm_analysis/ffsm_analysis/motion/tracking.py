"""Continuous Cartesian tracking by velocity-level inverse kinematics (Section 3.1, Eqs. 10-13).

At each sample i (t_i = i dt) with state (q_i, base pose_i):

1. ``J*`` and ``J_bm`` from the mass matrix and EE Jacobian (Eqs. 3-4);
2. ``qdot_i`` solving ``A qdot = b`` (Eq. 10): the rows come from the tracking mode
   (:mod:`ffsm_analysis.motion.tracking_modes`), the solution from the redundancy resolution
   (:mod:`ffsm_analysis.motion.redundancy`; the paper's minimum-norm ``A^+ b`` by default);
3. ``q_{i+1} = q_i + qdot_i dt`` (Eq. 11); the base twist ``J_bm qdot_i`` (Eq. 12) is integrated
   on SE(3) (Eq. 13, exponential map instead of adding Euler angles);
4. base attitude ``Phi_b`` = ZYX Euler angles of ``R_b0^T R_b``;
5. joint torques by free-floating inverse dynamics with ``qddot_i = (qdot_i - qdot_{i-1}) / dt``.

The path is the paper's straight line or a waypoint trajectory
(:mod:`ffsm_analysis.motion.trajectory`).
With wheels holding or controlling the base attitude (``TrackingTask.base_control``, issue #22,
:mod:`ffsm_analysis.motion.attitude_control`) step 1 uses the held base's map (w_b = 0) or the
stored
momentum h_w as a drift twist, and step 5 includes the wheels' torque on the base.
Constraints (:mod:`ffsm_analysis.motion.constraints`) are checked in the paper's order
J* -> qdot -> q -> Phi_b -> tau (Section 3.3 (4)), then the optional base rate and end-effector
error, and the simulation stops at the first violation when ``early_exit`` is set.
"""

from __future__ import annotations

from collections.abc import Callable
import dataclasses
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from ffsm_analysis.model.errors import Canceled
from ffsm_analysis.model.free_floating import LWA, FreeFloatingManipulator
from ffsm_analysis.model.payload import Payload
from ffsm_analysis.motion import kernel
from ffsm_analysis.motion.attitude_control import (
    FREE_FLOATING,
    BaseControl,
    hold_base_map,
    hold_drift,
    hold_wheel_momentum,
    rotation_vector,
    wheel_reaction_rows,
)
from ffsm_analysis.motion.backend import Backend, RunData, RunRecord, RunSpec
from ffsm_analysis.motion.constraints import (
    AXIS_NAMES,
    QUANTITY_REGISTRY,
    Binding,
    Constraint,
    ConstraintKind,
    ConstraintLimits,
    Violation,
    family_of,
)
from ffsm_analysis.motion.redundancy import redundancy_resolution
from ffsm_analysis.motion.tracking_modes import ModeRows, TrackingMode, as_mode, mode_rows
from ffsm_analysis.motion.trajectory import (
    CartesianPath,
    EeTrajectory,
    SmoothStepProfile,
    TaskError,
    TrapezoidalProfile,
)

__all__ = ['AXIS_NAMES', 'RunCanceled', 'TrackingMode', 'TrackingResult', 'TrackingTask',
           'TrajectoryTracker', 'Violation']


class RunCanceled(Canceled):
    """A run stopped because its ``cancel()`` callback returned True (deadline, cancel, stop)."""


@dataclass
class TrackingTask:
    """A trajectory tracking task: initial state, path and timing (SI units, radians).

    The path is the straight line to ``ee_pose_des`` with the trapezoidal timing, or, when
    ``ee_trajectory`` is given, that waypoint trajectory (``ee_pose_des`` and the trapezoid are
    then unused).  ``redundancy`` names the resolution of Eq. 10
    (:mod:`ffsm_analysis.motion.redundancy`)
    and ``redundancy_gain`` its null-space gain.
    """

    q_ini: np.ndarray
    ee_pose_des: pin.SE3
    base_pose_ini: pin.SE3 = field(default_factory=pin.SE3.Identity)
    total_time: float = 80.0
    accel_time: float = 20.0
    decel_time: float = 20.0
    dt: float = 0.1
    mode: TrackingMode = TrackingMode.POSE
    base_attitude_final: np.ndarray | None = None   # 3x3, mode 3 only
    feedback_gain: float = 0.0                       # 1/s, closed-loop correction K
    tracked: str = 'position'                        # modes 2/3: 'position' or 'orientation'
    momentum: np.ndarray | None = None               # [P; L_G] (N s, N m s), None: zero (Eq. 2)
    ee_trajectory: EeTrajectory | None = None        # waypoints instead of the straight line
    redundancy: str = 'min_norm'
    redundancy_gain: float = 1.0
    # Issue #22: base attitude control by wheels (attitude_control.py); a BaseControl or a mode
    # name ('free_floating', the paper, by default).
    base_control: BaseControl | str = field(default_factory=lambda: FREE_FLOATING)

    def profile(self) -> TrapezoidalProfile | SmoothStepProfile:
        """Time scaling: the trapezoid, or a smooth step over a waypoint trajectory."""
        if self.ee_trajectory is not None:
            return SmoothStepProfile(self.ee_trajectory.duration)
        return TrapezoidalProfile(self.total_time, self.accel_time, self.decel_time)

    @property
    def duration(self) -> float:
        """t_f - t_0 (s)."""
        return (self.ee_trajectory.duration if self.ee_trajectory is not None
                else float(self.total_time))


@dataclass
class TrackingResult:
    """Motion and constraint record of one simulation.

    With early exit an infeasible run's arrays end at the sample j of its first violation
    (``violation.time`` is t_j, or t_{j+1} for the quantities sampled after the step: q, Phi_b).
    """

    feasible: bool
    violation: Violation | None
    times: np.ndarray
    q: np.ndarray               # (k, n) rad
    qdot: np.ndarray            # (k, n) rad/s
    qddot: np.ndarray           # (k, n) rad/s^2
    tau: np.ndarray             # (k, n) N m
    base: np.ndarray            # (k, 7) XYZQUAT of the base in the inertial frame
    base_euler: np.ndarray      # (k, 3) rad, Phi_b = [alpha_b, beta_b, gamma_b]
    limits: ConstraintLimits
    complete: bool              # True when every sample was simulated
    base_twist_local: np.ndarray | None = None   # (k, 6) Pinocchio local base twist [v; w]
    tracker: Any = field(default=None, repr=False)
    _ee_error: np.ndarray | None = field(default=None, repr=False)
    # Issue #22: wheel momentum h_w and its rate dh_w/dt (k, 3; base frame, N m s and N m);
    # None for a free-floating base (zero).
    wheel_momentum: np.ndarray | None = None
    wheel_torque: np.ndarray | None = None
    # Issue #30: the collision scene of the run (with the payload's shape) and its distances.
    scene: Any = field(default=None, repr=False)
    _clearance: np.ndarray | None = field(default=None, repr=False)

    def clearance(self) -> np.ndarray:
        """(k, P) signed distance of every active collision pair per sample (m; on q_j).

        Computed on first use from the run's configurations (base pose included) with the
        run's collision scene; (k, 0) without a scene.
        """
        if self._clearance is None:
            scene = self.scene
            if scene is None and self.tracker is not None:
                scene = self.tracker.system.geometry
            if scene is None:
                self._clearance = np.zeros((self.times.size, 0))
            else:
                qfull = np.hstack((self.base, self.q))
                model = self.tracker.run_data.model if self.tracker is not None else None
                if model is None:
                    raise ValueError('clearance: a result without its tracker')
                data = model.createData()
                self._clearance = scene.series(model, data, scene.create_data(), qfull)
        return self._clearance

    @property
    def min_clearance(self) -> tuple[float, int, float]:
        """``(distance, pair, time)`` of the closest approach along the run (inf, -1, nan)."""
        d = self.clearance()
        if d.size == 0:
            return math.inf, -1, math.nan
        k, p = np.unravel_index(int(np.argmin(d)), d.shape)
        return float(d[k, p]), int(p), float(self.times[k])

    @property
    def wheel_momentum_peak(self) -> np.ndarray:
        """(3,) max |h_w,i| over the run per base axis (N m s; zeros without wheels)."""
        h = self.wheel_momentum
        return np.abs(h).max(0) if h is not None and h.size else np.zeros(3)

    @property
    def ee_error(self) -> np.ndarray:
        """(k, 2) end-effector error [position m, orientation rad] (computed on first use)."""
        if self._ee_error is None:
            self._ee_error = (self.tracker.tracking_error(self) if self.tracker is not None
                              else np.full((self.times.size, 2), np.nan))
        return self._ee_error

    @property
    def base_rate(self) -> np.ndarray:
        """(k,) magnitude of the base angular velocity |w_b| (rad/s)."""
        return self.series('base_rate')[:, 0]

    def series(self, quantity: str) -> np.ndarray:
        """The (k, m) series a constraint family reads (``Constraint.quantity``)."""
        return QUANTITY_REGISTRY[quantity].of_run(self)

    def families(self) -> list[Constraint]:
        """The active constraint families of this run's limits."""
        return self.limits.families()

    def base_velocity(self) -> np.ndarray:
        """(k, 6) inertial base twist ``[v_b; w_b]`` (Eq. 12), from the local twist."""
        out = np.zeros((self.times.size, 6))
        if self.base_twist_local is None:
            return out
        for i, xyzquat in enumerate(self.base):
            r = pin.Quaternion(xyzquat[6], xyzquat[3], xyzquat[4], xyzquat[5]).toRotationMatrix()
            out[i, :3] = r @ self.base_twist_local[i, :3]
            out[i, 3:] = r @ self.base_twist_local[i, 3:]
        return out

    @property
    def tau_max(self) -> float:
        """max_k max(|tau_k^min|, |tau_k^max|) over the simulated samples (N m)."""
        return float(np.max(np.abs(self.tau))) if self.tau.size else 0.0

    @property
    def phi_b_max(self) -> float:
        """Max over axes of max |Phi_b| (rad)."""
        return float(np.max(np.abs(self.base_euler))) if self.base_euler.size else 0.0

    def margins(self) -> dict[str, np.ndarray]:
        """Per family (message name): per joint/axis ``limit - peak`` (SI; negative = violated)."""
        return {f.name: f.margin(self.series(f.quantity)) for f in self.families()}

    def family_margins(self) -> dict[str, float]:
        """Smallest margin per active constraint family over its *bounded* constraints.

        Only joints/axes with a finite limit count; a family without any (every joint
        continuous, no rate or torque limit) has margin ``math.inf``, never 0.  NaN only if
        the run's values are not finite (a singular run).
        """
        out = {}
        for f in self.families():
            m = f.margin(self.series(f.quantity))
            bounded = m[~np.isposinf(m)]
            with np.errstate(invalid='ignore'):
                out[f.name] = float(np.min(bounded)) if bounded.size else math.inf
        return out

    def near_boundary(self, kind: ConstraintKind | None = None, index: int = -1) -> bool:
        """Eq. 21 (set S_2): a constraint is within its tolerance of its boundary.

        With ``kind`` (and ``index`` >= 0) only that constraint is tested; otherwise any.
        """
        fams = self.families()
        f = family_of(fams, kind) if kind is not None else None
        if f is None:
            return bool(any(self._near(g, -1) for g in fams))
        return self._near(f, index)

    def _near(self, f: Constraint, index: int) -> bool:
        """Eq. 21 for family ``f`` (constraint ``index``, or any when -1).

        A feasible run's clearance (all pairs >= the limit) is near its boundary when some pair
        comes within the tolerance: one skipping scan of the scene (no full distance series).
        """
        if f.posthoc and self.feasible and self._clearance is None:
            scene = self.scene if self.scene is not None else self.tracker.system.geometry
            data = self.tracker.run_data
            qfull = np.hstack((self.base, self.q))
            limit = float(f.limit) + float(np.max(f.tol))
            if index < 0:
                return scene.first_below(data.model, data.data, data.scene_data(scene), qfull,
                                         limit, len(qfull)) is not None
            d = scene.pair_series(data.model, data.data, data.scene_data(scene), qfull, index)
            return bool(abs(d.min() - f.limit) <= float(np.max(f.tol)))
        t = f.near_boundary(self.series(f.quantity))
        return bool(t[index] if index >= 0 else np.any(t))

    def peak(self, kind: int, index: int) -> Binding:
        """One constraint's worst sample in this run (nan time/value/limit: family off)."""
        f = family_of(self.families(), kind)
        if f is None:
            return Binding.of((kind, index, math.nan, math.nan, math.nan))
        b = Binding.of((f.kind, index, *f.peak(self.series(f.quantity), self.times, index)))
        return dataclasses.replace(b, label=self.index_label(kind, index))

    def index_label(self, kind: int, index: int) -> str:
        """The run's own name of constraint ``index`` of ``kind`` (a clearance pair; else '')."""
        if int(kind) != int(ConstraintKind.CLEARANCE) or index < 0:
            return ''
        scene = self.scene if self.scene is not None else (
            self.tracker.system.geometry if self.tracker is not None else None)
        return scene.pair_names[index] if scene is not None and index < scene.size else ''

    def binding(self) -> Binding:
        """Constraint closest to its boundary, scored by margin / tolerance.

        For a violated run, the violation.
        """
        if self.violation is not None:
            return Binding.of(self.violation)
        scored = [(f.margin(self.series(f.quantity)) / f.tol, f) for f in self.families()]
        ratios, fam = min(scored, key=lambda item: item[0].min())
        return self.peak(fam.kind, int(np.argmin(ratios)))


class TrajectoryTracker:
    """Simulates one task for varying payload coefficients on one manipulator."""

    def __init__(self, system: FreeFloatingManipulator, task: TrackingTask,
                 limits: ConstraintLimits) -> None:
        self.system = system
        self.task = task
        n = system.n
        q_ini = np.asarray(task.q_ini, dtype=float)
        if q_ini.shape != (n,) or not np.all(np.isfinite(q_ini)):
            raise TaskError(f'task.q_ini: expected {n} finite joint angles, got {q_ini.shape}')
        if not np.isfinite(task.feedback_gain) or task.feedback_gain < 0.0:
            raise TaskError('task.feedback_gain: must be finite and >= 0')
        mode = as_mode(task.mode)
        self.mode = mode
        if task.tracked not in ('position', 'orientation'):
            raise TaskError(f"task.tracked_quantity: 'position' or 'orientation', got "
                            f'{task.tracked!r}')
        # The initial momentum [P; L_G] (N s, N m s; inertial, about the CoM), None when zero.
        self.momentum = _initial_momentum(task.momentum)
        self.limits = limits.validated(n)
        self.families = tuple(self.limits.families())
        # What the backends check per sample, and what is measured after the motion (issue #30:
        # clearance, from the collision scene).
        self.run_families = tuple(f for f in self.families if not f.posthoc)
        self.posthoc = tuple(f for f in self.families if f.posthoc)
        if self.posthoc:
            _ = system.geometry            # a scene that could not be built: refused here
        ctrl = task.base_control
        ctrl = BaseControl(str(ctrl)) if isinstance(ctrl, str) else ctrl
        self.base_control = ctrl.validated()
        if self.base_control.active and mode != TrackingMode.POSE:
            raise TaskError(f'task.base_control: {self.base_control.mode!r} needs tracking mode '
                            f'1 (pose tracking); modes 2 and 3 prescribe the base attitude')
        self.redundancy = redundancy_resolution(task.redundancy, float(task.redundancy_gain),
                                                self.limits.qdot_max)
        self.q0 = system.configuration(q_ini, task.base_pose_ini)
        self.start = system.ee_pose(self.q0)
        if task.ee_trajectory is not None:
            traj = task.ee_trajectory.validated()
            traj.check_start(self.start, 'the end-effector pose of task.q_ini')
            self.path = CartesianPath.from_waypoints(traj, self.start, task.dt)
        else:
            self.path = CartesianPath.straight_line(self.start, task.ee_pose_des,
                                                    task.profile(), task.dt)
        self.rows: ModeRows = mode_rows(mode, system, self.path, task)
        k = self.path.samples          # the base attitude the mode prescribes (held: the initial)
        self.base_rot = getattr(self.rows, 'base_rot',
                                np.broadcast_to(task.base_pose_ini.rotation, (k, 3, 3)))
        self.base_w = getattr(self.rows, 'base_w', np.zeros((k, 3)))
        self._run_data: RunData | None = None
        self.python_loop = PythonLoop(self)
        frame = system.model.frames[system.ee_id]
        self._ee_rot = frame.placement.rotation.copy()
        self._ee_pos = frame.placement.translation.copy()

    @property
    def run_data(self) -> RunData:
        """The runs' mutable state (:class:`~ffsm_analysis.backend.RunData`; built on first use).

        A private model copy with the run's fused payload, its pin.Data and the compiled
        kernel's workspace: the shared ``system.model`` is never written by a run.
        """
        if self._run_data is None:
            self._run_data = RunData(self.system)
        return self._run_data

    def run_spec(self, payload: Payload | None = None, lam: float = 0.0,
                 early_exit: bool = True,
                 cancel: Callable[[], bool] | None = None) -> RunSpec:
        """The :class:`~.backend.RunSpec` of one run with ``payload`` at ``lam``.

        The payload enters only as the fused last link (Eq. 5); nothing is written into the
        system's model.
        """
        return RunSpec(
            system=self.system, path=self.path, q0=self.q0, dt=float(self.task.dt),
            families=self.run_families, needs_ee_error=self.limits.needs_ee_error,
            mode=int(self.mode), closed_loop=bool(self.task.feedback_gain != 0.0
                                                  or self.rows.closed_loop),
            momentum=self.momentum, redundancy=self.redundancy.name,
            base_control=str(self.base_control.mode),
            last_link=self.system.fused_last_link(payload, lam), lam=float(lam),
            early_exit=bool(early_exit), cancel=cancel)

    def backend(self, spec: RunSpec) -> tuple[Backend, str | None]:
        """The backend of a run (:func:`~.kernel.select`) and why it is the loop."""
        return kernel.select(spec, self.python_loop)

    def simulate(self, payload: Payload | None = None, lam: float = 0.0,
                 early_exit: bool = True,
                 cancel: Callable[[], bool] | None = None) -> TrackingResult:
        """Track the path with ``payload`` at coefficient ``lam`` (Sections 3.1 and 3.3 (4)).

        The run goes to a backend (:mod:`ffsm_analysis.motion.backend`): the compiled kernel where
        :func:`ffsm_analysis.motion.kernel.select` says so (open-loop pose tracking), else the
        Python
        loop (:class:`PythonLoop`), the reference.  Both give the violation a per-sample check
        in the paper's order J* -> qdot -> q -> Phi_b -> tau (then base rate, end-effector
        error) would find.  ``cancel()`` is polled every ``CHECK_BLOCK`` samples of the Python
        loop and before a compiled run (at most ~0.1 s): True raises :class:`RunCanceled`.
        The system's model is not changed (the payload is an input of the run).
        """
        if cancel is not None and cancel():
            raise RunCanceled('canceled')
        spec = self.run_spec(payload, lam, early_exit, cancel)
        backend, _ = self.backend(spec)
        rec = backend.run(spec, self.run_data)
        scene = self.system.collision_scene(payload) if self.posthoc else None
        if scene is not None:
            rec = self.check_posthoc(spec, rec, scene)
        res = self.record_result(spec, rec)
        res.scene = scene
        return res

    def initial_clearance(self, payload: Payload | None = None) -> tuple[float, str]:
        """The closest collision pair at the initial configuration: (signed distance m, name)."""
        scene = self.system.collision_scene(payload)
        data = self.run_data
        return scene.closest(data.model, data.data, data.scene_data(scene), self.q0)

    def collision_warning(self, payload: Payload | None = None) -> str | None:
        """A warning when the initial configuration is in collision (None when it is not).

        None too when the system has no usable collision scene (its warning says why).
        """
        if self.system.geometry_error:
            return None
        d, pair = self.initial_clearance(payload)
        if d >= 0.0:
            return None
        on = ('; the clearance constraint makes every payload infeasible' if self.posthoc
              else '; the clearance constraint is off (limits clearance_min)')
        return (f'collision geometry: the initial configuration is in collision ({pair} '
                f'overlap by {-d:.3g} m){on}')

    def check_posthoc(self, spec: RunSpec, rec: RunRecord, scene: Any) -> RunRecord:
        """The clearance check (issue #30) on the run's configurations q_0 .. q_{done-1}.

        A sample's clearance is checked after the per-sample families (the paper's order, then
        the extras): a pair closer than ``clearance_min`` at a sample before the backend's first
        violation (or in a run without one) becomes the run's violation; with early exit the
        run then ends at that sample.  The motion does not depend on the checks, so this is
        what a per-sample check would find.
        """
        (fam,) = self.posthoc
        v_sample = (self._violation_sample(rec.violation) if rec.violation is not None
                    else rec.done)
        stop = min(rec.done, v_sample)
        data = self.run_data
        found = scene.first_below(data.model, data.data, data.scene_data(scene), rec.qfull,
                                  fam.limit, stop)
        if found is None:
            return rec
        j, pair, d = found
        rec.violation = Violation(fam.kind, pair, float(self.path.times[j]), d, fam.limit,
                                  scene.pair_names[pair])
        if spec.early_exit:
            rec.done = j + 1
        return rec

    def _violation_sample(self, v: Violation) -> int:
        """The sample j of a backend's violation (its time is t_{j+1} for after-step kinds)."""
        fam = family_of(list(self.run_families), v.kind)
        t = v.time - (self.task.dt if fam is not None and fam.after_step else 0.0)
        return int(np.argmin(np.abs(self.path.times - t)))

    def record_result(self, spec: RunSpec, rec: RunRecord) -> TrackingResult:
        """The :class:`TrackingResult` of a backend's :class:`~.backend.RunRecord`."""
        res = self.result(rec.violation, rec.done, spec.early_exit, rec.qfull, rec.v, rec.qdd,
                          rec.tau, rec.euler, rec.ee_error)
        if rec.wheel_momentum is not None:
            k = res.times.size
            res.wheel_momentum = rec.wheel_momentum[:k].copy()
            res.wheel_torque = rec.wheel_torque[:k].copy()
        return res

    def result(self, violation: Violation | None, done: int, early_exit: bool,
               qfull: np.ndarray, v_arr: np.ndarray, qdd: np.ndarray, tau: np.ndarray,
               euler: np.ndarray, ee_error: np.ndarray | None = None) -> TrackingResult:
        """The :class:`TrackingResult` of the first ``done`` samples of a run's arrays."""
        k = max(done, 1)
        k_tot = self.path.samples
        complete = done == k_tot and (violation is None or not early_exit)
        feasible = violation is None and done == k_tot
        return TrackingResult(
            feasible=feasible, violation=violation, times=self.path.times[:k].copy(),
            q=qfull[:k, 7:].copy(), qdot=v_arr[:k, 6:].copy(), qddot=qdd[:k], tau=tau[:k],
            base=qfull[:k, :7].copy(), base_euler=euler[:k],
            limits=self.limits, complete=complete, base_twist_local=v_arr[:k, :6].copy(),
            tracker=self, _ee_error=ee_error[:k] if ee_error is not None else None)

    def _drift_twist(self, q: np.ndarray, c_b: np.ndarray, com: np.ndarray,
                     m: np.ndarray | None = None, ctrl: BaseControl | None = None,
                     h_w: np.ndarray | None = None) -> np.ndarray:
        """Local base twist carrying the momentum [P; L_G] at zero joint rates (Eqs. 1-2).

        With wheels (issue #22) the bodies carry ``h0_local - [0; h_w]``; under attitude hold
        only the linear part moves the base.
        """
        h_local = self._local_momentum(q, com)
        if ctrl is not None and ctrl.holds:
            return hold_drift(m, h_local)
        if ctrl is not None:
            h_local[3:] -= h_w
        return lapack.dpotrs(c_b, h_local, lower=1)[0]

    def _local_momentum(self, q: np.ndarray, com: np.ndarray) -> np.ndarray:
        """The initial momentum about the base origin in base axes (zeros when there is none)."""
        if self.momentum is None:
            return np.zeros(6)
        r_b = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        p, l_g = self.momentum[:3], self.momentum[3:]
        l_o = l_g + np.cross(com - q[:3], p)          # angular momentum about the base origin
        return np.r_[r_b.T @ p, r_b.T @ l_o]

    def _local_angular_momentum(self, q: np.ndarray, model: pin.Model,
                                data: pin.Data) -> np.ndarray | None:
        if self.momentum is None:
            return None
        return self._local_momentum(q, pin.centerOfMass(model, data, q))[3:]

    def _rest_wheel_momentum(self, q: np.ndarray, model: pin.Model,
                             data: pin.Data) -> np.ndarray:
        """Attitude hold's h_w of the system at rest (qdot = 0) at ``q``: h_w before t_0.

        ``model``/``data``: the run's workspace (its last link holds the run's payload).
        """
        if self.momentum is None:
            return np.zeros(3)
        m = pin.crba(model, data, q)
        v = np.zeros(model.nv)
        v[:6] = hold_drift(m, self._local_momentum(q, pin.centerOfMass(model, data, q)))
        return hold_wheel_momentum(m, v, self._local_angular_momentum(q, model, data))

    def _attitude_error(self, q: np.ndarray) -> np.ndarray:
        """PD error ``log3(R_b0^T R_b)`` (rad, base frame) from the quaternion of ``q``."""
        q0 = self.q0
        a = pin.Quaternion(q0[6], q0[3], q0[4], q0[5])
        b = pin.Quaternion(q[6], q[3], q[4], q[5])
        rel = a.conjugate() * b
        return rotation_vector(np.array([rel.x, rel.y, rel.z, rel.w]))

    def tracking_error(self, res: TrackingResult) -> np.ndarray:
        """End-effector ``[position (m), orientation (rad)]`` error of a run against the path."""
        out = np.zeros((res.times.size, 2))
        for i in range(res.times.size):
            m = self.system.ee_pose(np.r_[res.base[i], res.q[i]])
            out[i, 0] = np.linalg.norm(self.path.position[i] - m.translation)
            out[i, 1] = np.linalg.norm(pin.log3(self.path.rotation[i] @ m.rotation.T))
        return out


def _initial_momentum(momentum: np.ndarray | None) -> np.ndarray | None:
    """``TrackingTask.momentum`` validated, None when it is zero."""
    if momentum is None:
        return None
    h0 = np.asarray(momentum, dtype=float)
    if h0.shape != (6,) or not np.all(np.isfinite(h0)):
        raise TaskError('task.initial_momentum: expected 6 finite numbers [P; L]')
    return h0 if np.any(h0) else None


class PythonLoop:
    """The reference backend: the Python loop of Eqs. 10-13 with the vectorized block checker.

    It runs every spec (all modes, redundancy schemes, base controls and families) of its
    tracker, whose mode rows, redundancy resolution and base control it uses.
    """

    name = 'python'

    def __init__(self, tracker: TrajectoryTracker) -> None:
        self.tracker = tracker

    def run(self, spec: RunSpec, data: RunData) -> RunRecord:
        """One run of ``spec`` on the workspace ``data`` (its model holds the fused payload)."""
        data.fuse(spec.last_link)
        return _LoopRun(self.tracker, spec, data).run()


class _LoopRun:
    """The state of one Python-loop run (arrays of the whole run, the current block's M and h).

    The motion does not depend on the checks, so they run vectorized on blocks of
    ``CHECK_BLOCK`` samples; the first violation reported is exactly the one a per-sample check
    in the paper's order would find.  Joint torques are computed per block from the stored mass
    matrices and bias forces.
    """

    def __init__(self, tracker: TrajectoryTracker, spec: RunSpec, data: RunData) -> None:
        self.tracker, self.spec = tracker, spec
        self.model, self.data = data.model, data.data
        sysm = spec.system
        n = sysm.n
        self.k_tot = k_tot = spec.samples
        nv = n + 6
        self.qfull = np.zeros((k_tot, 7 + n))
        self.v_arr = np.zeros((k_tot, nv))
        # Mass matrices and bias forces of the current block only (the checker's torques).
        self.m_blk = np.zeros((CHECK_BLOCK, nv, nv))
        self.h_blk = np.zeros((CHECK_BLOCK, nv))
        self.g_map = np.zeros((nv, n))                        # [J_bm; E_n]: qdot -> v
        self.g_map[6:] = np.eye(n)
        self.checker = _BlockChecker(tracker, k_tot)
        self.ee_pose = self.checker.ee_pose                   # filled when the EE error is checked
        self.rows = tracker.rows
        self.closed_loop = tracker.rows.closed_loop
        self.vel_d, self.ee_id = spec.path.velocity, spec.system.ee_id
        self.potrf, self.potrs = lapack.dpotrf, lapack.dpotrs
        self.resolve = None if spec.redundancy == 'min_norm' else tracker.redundancy.resolve
        self.drift = spec.momentum is not None
        # --- issue #22: wheels (attitude_control.py); None for the paper's free-floating base.
        ctrl = tracker.base_control
        self.ctrl = ctrl if ctrl.active else None
        self.h_w = np.zeros((k_tot, 3)) if self.ctrl is not None else None
        if self.ctrl is not None:
            self.drift = self.drift or not ctrl.holds   # the controller's h_w: a drift twist
            before = (tracker._rest_wheel_momentum(spec.q0, self.model, self.data) if ctrl.holds
                      else np.zeros(3))
            self.checker.wheels(self.h_w, before)
        self.h_next = np.zeros(3)

    def run(self) -> RunRecord:
        """Samples 0 .. k-1 (Eqs. 10-13), checked per block; stops at the first violation."""
        spec, checker = self.spec, self.checker
        early_exit, cancel, dt = spec.early_exit, spec.cancel, spec.dt
        model, k_tot = self.model, self.k_tot
        q = np.array(spec.q0, dtype=float)
        violation = None
        done = block_start = 0
        qfull, sample = self.qfull, self.sample
        for i in range(k_tot):
            qfull[i] = q
            v = sample(i, q)
            if v is None:
                violation = Violation(ConstraintKind.SINGULARITY, -1, spec.path.times[i],
                                      math.nan, math.nan)
                break
            done = i + 1
            # (3) joint path and base pose at t_{i+1} (Eqs. 11-13), integrated on SE(3).
            if i + 1 < k_tot:
                q = pin.integrate(model, q, v * dt)
            if done - block_start >= CHECK_BLOCK or done == k_tot:
                if cancel is not None and cancel():
                    raise RunCanceled('canceled')
                # Without early exit every block is filled and its first violation remembered.
                found = self.check(block_start, done, q)
                block_start = done
                if early_exit and found is not None:
                    violation = found
                    done = checker.sample + 1          # the run ends at the violating sample
                    break
        if block_start < done:
            # A singular sample ended the run inside a block: check the samples before it (with
            # early exit an earlier violation is the run's end, as in a per-sample check).
            found = self.check(block_start, done, q)
            if early_exit and found is not None:
                violation, done = found, checker.sample + 1
        return RunRecord(violation or checker.first, done, self.qfull, self.v_arr, checker.qdd,
                         checker.tau, checker.euler, checker.ee_error, self.h_w,
                         checker.h_dot if self.h_w is not None else None)

    def check(self, i0: int, i1: int, q_next: np.ndarray) -> Violation | None:
        """The block checker on samples [i0, i1) (``q_next``: the state after sample i1 - 1)."""
        return self.checker.check(i0, i1, self.qfull, q_next, self.v_arr, self.m_blk,
                                  self.h_blk, all_samples=not self.spec.early_exit)

    def sample(self, i: int, q: np.ndarray) -> np.ndarray | None:
        """Velocity ``v_i = [v_b; qdot_i]`` of sample i (Eqs. 3-4 and 10), None when singular.

        Stores v_i, M_i and h_i (block rows) and the wheel momentum and EE pose where needed.
        """
        model, data, g_map = self.model, self.data, self.g_map
        potrf, potrs = self.potrf, self.potrs
        m = pin.crba(model, data, q)
        jac = pin.computeFrameJacobian(model, data, q, self.ee_id, LWA)
        # (1) J* and J_bm (Eqs. 3-4) through the Cholesky factor of H_b.
        c_b, info = potrf(m[:6, :6], lower=1)
        if info != 0:
            return None
        h_inv_hbm, _ = potrs(c_b, m[:6, 6:], lower=1)
        np.negative(h_inv_hbm, out=g_map[:6])          # J_bm (local) = -H_b^-1 H_bm
        ctrl = self.ctrl
        if ctrl is not None and ctrl.holds:
            hold_base_map(m, g_map[:6])                   # w_b = 0: linear rows only
        j_star = jac @ g_map                              # J* = J_m + J_b J_bm
        rows = self.rows
        if self.closed_loop:
            a, b = rows.rows(i, q, j_star, g_map[:6], data)
        else:
            a, b = j_star, self.vel_d[i]
        if self.drift:
            # Non-zero momentum: v_b = J_bm qdot + v_drift with H_b v_drift = h (base frame).
            v_drift = self.tracker._drift_twist(q, c_b, pin.centerOfMass(model, data, q), m,
                                                ctrl, self.h_next)
            b = b - rows.drift_rows(q, jac[:, :6] @ v_drift, v_drift)
        # (2) Eq. 10: minimum-norm solution via the 6x6 normal matrix, then the redundancy
        # resolution's self-motion (none for the paper's min_norm).
        c_a, info = potrf(a @ a.T, lower=1)
        if info != 0:
            return None
        y, _ = potrs(c_a, b, lower=1)
        if self.resolve is None:
            v = g_map @ (a.T @ y)                         # [J_bm qdot; qdot]
        else:
            v = g_map @ self.resolve(a.T @ y, a, m, g_map[:6])
        if self.drift:
            v[:6] += v_drift
        self.v_arr[i] = v
        if ctrl is not None:
            self.wheels(i, q, m, v)
        row = i % CHECK_BLOCK
        self.m_blk[row] = m
        if self.ee_pose is not None:
            self.keep_ee_pose(i)
        self.h_blk[row] = pin.nonLinearEffects(model, data, q, v)
        return v

    def wheels(self, i: int, q: np.ndarray, m: np.ndarray, v: np.ndarray) -> None:
        """The wheels' momentum h_w at sample i (issue #22): attitude hold or the PD law."""
        ctrl = self.ctrl
        if ctrl.holds:
            self.h_w[i] = hold_wheel_momentum(
                m, v, self.tracker._local_angular_momentum(q, self.model, self.data))
        else:                                         # PD law: h_w(t_{i+1}) from the state at t_i
            self.h_w[i] = self.h_next
            self.h_next = ctrl.step(self.h_next, self.tracker._attitude_error(q), v[3:6],
                                    self.spec.dt)

    def keep_ee_pose(self, i: int) -> None:
        """The end-effector pose at sample i (from the last crba's kinematics)."""
        omi = self.data.oMi[self.spec.system.last_joint]
        self.ee_pose[0][i] = omi.translation + omi.rotation @ self.tracker._ee_pos
        self.ee_pose[1][i] = omi.rotation @ self.tracker._ee_rot

CHECK_BLOCK = 32


def _euler_zyx_from_quat(qx: np.ndarray, qy: np.ndarray, qz: np.ndarray,
                         qw: np.ndarray) -> np.ndarray:
    """Vectorized ZYX Euler angles [phi_1 (z), phi_2 (y), phi_3 (x)] of unit quaternions."""
    yaw = np.arctan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    pitch = np.arcsin(np.clip(2.0 * (qw * qy - qz * qx), -1.0, 1.0))
    roll = np.arctan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    return np.stack((yaw, pitch, roll), axis=-1)


def rotation_angle(r_des: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(k,) angle of ``R_des R^T`` (= |log3|), accurate near 0 and pi (atan2 form)."""
    d = np.einsum('kij,klj->kil', r_des, r)
    skew = np.stack((d[:, 2, 1] - d[:, 1, 2], d[:, 0, 2] - d[:, 2, 0],
                     d[:, 1, 0] - d[:, 0, 1]), axis=1)
    return np.arctan2(0.5 * np.linalg.norm(skew, axis=1),
                      0.5 * (np.trace(d, axis1=1, axis2=2) - 1.0))


@dataclass
class SampleBlock:
    """The samples [i0, i1) of the block checker: what a :class:`Quantity` reads (``of_block``).

    ``q``, ``euler``: at t_{j+1}; ``base_twist``: the local base twist [v; w] (Pinocchio);
    ``ee_error``: filled only when the end-effector error constraint is on.
    """

    rows: int
    qdot: np.ndarray
    q: np.ndarray
    euler: np.ndarray
    tau: np.ndarray
    wheel_momentum: np.ndarray
    wheel_torque: np.ndarray
    base_twist: np.ndarray
    ee_error: np.ndarray | None = None
    _cache: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def series(self, quantity: str) -> np.ndarray:
        """The (rows, m) series ``quantity`` of the block (computed once)."""
        if quantity not in self._cache:
            self._cache[quantity] = QUANTITY_REGISTRY[quantity].of_block(self)
        return self._cache[quantity]


class _BlockChecker:
    """Vectorized constraint checks of a block of samples in the paper's order."""

    def __init__(self, tracker: TrajectoryTracker, k_tot: int) -> None:
        self.families = tracker.run_families
        self.dt = tracker.task.dt
        self.times = tracker.path.times
        self.path = tracker.path
        n = tracker.system.n
        self.qdd = np.zeros((k_tot, n))
        self.tau = np.zeros((k_tot, n))
        self.euler = np.zeros((k_tot, 3))
        self.ee_pose = None
        self.ee_error = None
        if tracker.limits.needs_ee_error:
            self.ee_pose = (np.zeros((k_tot, 3)), np.zeros((k_tot, 3, 3)))
            self.ee_error = np.zeros((k_tot, 2))
        q0 = pin.Quaternion(tracker.q0[6], tracker.q0[3], tracker.q0[4], tracker.q0[5])
        self.q0_conj = np.array([-q0.x, -q0.y, -q0.z, q0.w])
        self.first: Violation | None = None
        self.sample = -1                 # sample j of the violation check() returned last
        self.h_w: np.ndarray | None = None            # issue #22: wheel momentum per sample
        self.h_w_before = np.zeros(3)
        self.h_dot = np.zeros((k_tot, 3))
        self._zeros3 = np.zeros((CHECK_BLOCK, 3))

    def wheels(self, h_w: np.ndarray, before: np.ndarray) -> None:
        """The run's wheel momentum array (filled by the loop) and h_w before t_0."""
        self.h_w, self.h_w_before = h_w, before

    def _relative_euler(self, quat: np.ndarray) -> np.ndarray:
        cx, cy, cz, cw = self.q0_conj
        x, y, z, w = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
        # q_rel = q0^-1 * q (Hamilton product), i.e. R_rel = R_b0^T R_b.
        rw = cw * w - cx * x - cy * y - cz * z
        rx = cw * x + cx * w + cy * z - cz * y
        ry = cw * y - cx * z + cy * w + cz * x
        rz = cw * z + cx * y - cy * x + cz * w
        return _euler_zyx_from_quat(rx, ry, rz, rw)

    def check(self, i0: int, i1: int, qfull: np.ndarray, q_next: np.ndarray,
              v: np.ndarray, m_blk: np.ndarray, h_blk: np.ndarray,
              all_samples: bool = False) -> Violation | None:
        """Fill torques/attitudes of samples [i0, i1) and return the first violation.

        ``m_blk``/``h_blk`` hold the mass matrices and bias forces of the block (row 0: sample
        i0).  For sample j the order is qdot_j, q_{j+1}, Phi_b(t_{j+1}), tau_j, |w_b|_j, e_j.
        With ``all_samples`` the first violation of the run is also remembered (``first``).
        """
        m, h = m_blk[:i1 - i0], h_blk[:i1 - i0]
        dt = self.dt
        qd = v[:, 6:]
        qd_prev = qd[i0 - 1] if i0 > 0 else np.zeros(qd.shape[1])
        qdd = np.diff(np.vstack((qd_prev, qd[i0:i1])), axis=0) / dt
        self.qdd[i0:i1] = qdd
        mb, mbm = m[:, :6, :6], m[:, :6, 6:]
        rhs = np.einsum('kij,kj->ki', mbm, qdd) + h[:, :6]
        hw = hdot = self._zeros3[:i1 - i0]
        if self.h_w is not None:
            # Issue #22: the wheels' torque on the base, -(dh_w/dt + w x h_w), is the base
            # wrench of the free-floating ID (dh_w/dt by the backward difference, as qddot).
            hw = self.h_w[i0:i1]
            hw_prev = self.h_w[i0 - 1] if i0 > 0 else self.h_w_before
            hdot = np.diff(np.vstack((hw_prev, hw)), axis=0) / dt
            self.h_dot[i0:i1] = hdot
            rhs[:, 3:] += wheel_reaction_rows(hw, hdot, v[i0:i1, 3:6])
        a_b = -np.linalg.solve(mb, rhs[:, :, None])[:, :, 0]
        tau = (h[:, 6:] + np.einsum('kij,kj->ki', m[:, 6:, 6:], qdd)
               + np.einsum('kij,kj->ki', m[:, 6:, :6], a_b))
        self.tau[i0:i1] = tau
        # States at t_{j+1} for j in [i0, i1): rows i0+1 .. i1 of qfull, the last is q_next.
        k_tot = qfull.shape[0]
        nxt = np.vstack((qfull[i0 + 1:i1], q_next[None])) if i1 <= k_tot else qfull[i0 + 1:i1]
        has_next = np.arange(i0, i1) + 1 < k_tot
        eul = self._relative_euler(nxt[:, 3:7])
        self.euler[i0 + 1:min(i1 + 1, k_tot)] = eul[has_next]
        block = SampleBlock(i1 - i0, qdot=qd[i0:i1], q=nxt[:, 7:], euler=eul, tau=tau,
                            wheel_momentum=hw, wheel_torque=hdot, base_twist=v[i0:i1, :6])
        if self.ee_error is not None:
            pos, rot = self.ee_pose
            err = self.ee_error[i0:i1]
            err[:, 0] = np.linalg.norm(self.path.position[i0:i1] - pos[i0:i1], axis=1)
            err[:, 1] = rotation_angle(self.path.rotation[i0:i1], rot[i0:i1])
            block.ee_error = err
        bad = []
        for f in self.families:
            ex = f.excess(block.series(f.quantity))
            bad.append(np.where(has_next[:, None], ex, -1.0) if f.after_step else ex)
        any_bad = np.stack([np.any(b > 0.0, axis=1) for b in bad])     # (families, block)
        rows = np.nonzero(np.any(any_bad, axis=0))[0]
        if rows.size == 0:
            return None
        r = int(rows[0])
        order = int(np.argmax(any_bad[:, r]))
        fam = self.families[order]
        j = int(np.argmax(bad[order][r]))
        t = float(self.times[i0 + r]) + (dt if fam.after_step else 0.0)
        found = fam.violation(block.series(fam.quantity)[r], j, t)
        self.sample = i0 + r
        if all_samples:
            self.first = self.first or found
        return found
