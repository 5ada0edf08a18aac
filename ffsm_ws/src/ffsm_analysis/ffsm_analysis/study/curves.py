"""Constraint curves over the payload coefficient and the inertia sensitivity (Section 5.3).

* :func:`constraint_curves`: for each payload coefficient lambda one full tracking run
  (Section 3.1, no early exit): peak base attitude phi_b_max, peak torque tau_max, peak joint rate,
  joint-angle margin, feasibility (Eqs. 17-19), the first violated constraint and the feasible
  lambda intervals (Figures 10-11);
* :func:`inertia_sensitivity`: payload mass fixed at lambda m_load, inertia scaled by k
  (Figures 12-13).

Runs whose peaks are not physical answers are labelled instead of reported: every point has a
``status`` in :data:`STATUSES`.  ``'singular'`` means a SINGULARITY violation (J* or H_b lost
rank), non-finite values, joint rates above ``rate_factor`` times their limit or torques above
``torque_factor`` times their limit (:class:`SingularBounds`; the generalized Jacobian is
near-singular and the motion is numerically meaningless); such points carry NaN values (the
measured ones stay in ``raw``).  Both functions take a
:class:`~ffsm_analysis.scenario.problem.Problem`
(or a scenario: its default problem).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
import math
from typing import Any, TypeVar

import numpy as np
import pinocchio as pin

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.constraints import ConstraintKind, ConstraintLimits, kind_name
from ffsm_analysis.motion.tracking import TrackingResult, TrajectoryTracker
from ffsm_analysis.scenario.problem import Problem, as_problem
from ffsm_analysis.study.intervals import (
    Interval,
    feasible_intervals,
)

STATUSES = ('ok', 'infeasible', 'singular')
RATE_FACTOR = 100.0          # |qdot| above 100 x its limit: near-singular J*
TORQUE_FACTOR = 1.0e4        # |tau| above 1e4 x its limit: numerically meaningless
DEFAULT_COEFFICIENTS = tuple(float(k) for k in np.round(np.linspace(0.05, 1.0, 20), 4))
CURVE_VALUES = ('phi_b_max', 'tau_max', 'qdot_max', 'joint_angle_margin')



def _factor(value: float, name: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 1.0):
        raise ValueError(f'{name}: must be finite and > 1, got {value!r}')
    return v


@dataclass(frozen=True)
class SingularBounds:
    """Peaks beyond these multiples of their limits mark a run ``'singular'`` (module doc)."""

    rate_factor: float = RATE_FACTOR       # |qdot| above rate_factor x qdot_max
    torque_factor: float = TORQUE_FACTOR   # |tau| above torque_factor x the torque limit

    def __post_init__(self) -> None:
        object.__setattr__(self, 'rate_factor', _factor(self.rate_factor, 'rate_factor'))
        object.__setattr__(self, 'torque_factor', _factor(self.torque_factor, 'torque_factor'))


SINGULAR = SingularBounds()

# progress(done items, total items, elapsed s)
Progress = Callable[[int, int, float], Any]


# --- results ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class PeakValues:
    """Curve quantities of one full run (Section 5.3): peaks over the path, SI units."""

    phi_b_max: float            # peak base attitude disturbance [rad] (Eq. 17)
    tau_max: float              # peak |tau| over joints [N m] (Eq. 18)
    qdot_max: float             # peak |qdot| over joints [rad/s] (Eq. 19)
    joint_angle_margin: float   # min over bounded joints of limit - peak [rad]; inf: none


@dataclass(frozen=True, eq=False)     # arrays: no element-wise ==
class PeakCurves:
    """:class:`PeakValues` as curves over the payload coefficient (one entry per point)."""

    phi_b_max: np.ndarray
    tau_max: np.ndarray
    qdot_max: np.ndarray
    joint_angle_margin: np.ndarray


@dataclass(frozen=True)
class LimitLines:
    """Most restrictive limit of each curve quantity, drawn as the limit line (Figs. 10-11)."""

    phi_b_max: float            # [rad]
    tau_max: float              # [N m]
    qdot_max: float             # [rad/s]

    @classmethod
    def of(cls, limits: ConstraintLimits) -> LimitLines:
        """The limit lines of ``limits`` (Eqs. 17-19)."""
        return cls(phi_b_max=float(np.min(limits.base_attitude_max)),
                   tau_max=float(np.min(np.minimum(-limits.tau_min, limits.tau_max))),
                   qdot_max=float(np.min(limits.qdot_max)))


@dataclass(frozen=True)
class CurvePoint:
    """One point of the constraint curves: a full tracking run at coefficient ``lam``.

    ``status`` is one of :data:`STATUSES`; ``violation`` the first violated constraint kind
    (``''`` if none) at ``violation_time`` [s] (NaN if none); ``raw`` the measured peaks.
    """

    lam: float
    status: str
    feasible: bool
    violation: str
    violation_time: float
    raw: PeakValues

    @property
    def values(self) -> PeakValues:
        """The reported peaks: ``raw``, or NaN for a singular point (not a physical answer)."""
        if self.status != 'singular':
            return self.raw
        return PeakValues(*(math.nan for _ in CURVE_VALUES))


@dataclass(frozen=True, eq=False)     # arrays: no element-wise ==
class PeakSeries:
    """Curve quantities over a series of full runs (one entry per run), SI units.

    ``phi_b_max``, ``tau_max``, ``qdot_max``, ``joint_angle_margin``: see :class:`PeakValues`
    (NaN at singular points, whose measured values stay in ``raw``); ``lambdas``: the payload
    coefficient of each run (JSON key ``lambda``).
    """

    # JSON key 'lambda' (a keyword in Python): see results_io.jsonable
    lambdas: np.ndarray = field(metadata={'json_key': 'lambda'})
    phi_b_max: np.ndarray
    tau_max: np.ndarray
    qdot_max: np.ndarray
    joint_angle_margin: np.ndarray
    feasible: np.ndarray               # bool, Eqs. 17-19 over the whole path
    status: list[str]
    violation: list[str]
    violation_time: np.ndarray         # [s], NaN where feasible
    raw: PeakCurves
    limits: LimitLines


@dataclass(frozen=True, eq=False)     # arrays: no element-wise ==
class ConstraintCurves(PeakSeries):
    """Constraint curves of one initial configuration over lambda (Section 5.3, Figs. 10-11).

    ``intervals``: the feasible lambda intervals on the grid; ``q_ini``: the initial
    configuration [rad].
    """

    intervals: list[Interval]
    q_ini: np.ndarray


@dataclass(frozen=True, eq=False)     # arrays: no element-wise ==
class SensitivityResult(PeakSeries):
    """Inertia sensitivity at fixed payload mass (Section 5.3, Figs. 12-13).

    Run ``i`` has inertia ``coefficient[i] c(lambda_value) I_load`` and mass ``mass`` [kg];
    ``lambda_source``: ``'mlcc'`` (the configuration's lambda_max) or ``'given'``.
    """

    coefficient: np.ndarray
    lambda_value: float
    lambda_source: str
    mass: float
    q_ini: np.ndarray


_S = TypeVar('_S', bound=PeakSeries)


# --- helpers ---------------------------------------------------------------------------------
def lambda_grid(points: int = 51, upper: float = 1.0) -> np.ndarray:
    """``points`` equally spaced coefficients on [0, upper]."""
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 2:
        raise ValueError(f'lambda_points: must be an integer >= 2, got {points!r}')
    if not (math.isfinite(upper) and 0.0 < upper <= 1.0):
        raise ValueError(f'lambda_upper: must be in (0, 1], got {upper!r}')
    return np.linspace(0.0, float(upper), int(points))


def check_lambdas(lambdas: object) -> np.ndarray:
    """Strictly increasing finite coefficients in [0, 1] (``ValueError`` naming ``lambdas``)."""
    try:
        lam = np.asarray(lambdas, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError('lambdas: expected a sequence of numbers') from exc
    if lam.ndim != 1 or lam.size == 0:
        raise ValueError(f'lambdas: expected a non-empty 1-D sequence, got shape {lam.shape}')
    if not np.all(np.isfinite(lam)) or lam.min() < 0.0 or lam.max() > 1.0:
        raise ValueError('lambdas: payload coefficients must be finite and in [0, 1]')
    if np.any(np.diff(lam) <= 0.0):
        raise ValueError('lambdas: must be strictly increasing')
    return lam


def _q_ini(sc: Any, q_ini: Any) -> np.ndarray:
    if isinstance(q_ini, str):
        try:
            return sc.configuration(q_ini)
        except KeyError as exc:
            raise ValueError(f'q_ini: unknown named configuration {q_ini!r}; known: '
                             f'{sorted(sc.named_configurations)}') from exc
    q = np.asarray(q_ini, dtype=float)
    if q.shape != (sc.system.n,) or not np.all(np.isfinite(q)):
        raise ValueError(f'q_ini: expected {sc.system.n} finite joint angles (rad)')
    return q


def classify_run(res: TrackingResult, limits: ConstraintLimits,
                 singular: SingularBounds = SINGULAR) -> str:
    """``'ok'`` (feasible), ``'infeasible'`` or ``'singular'`` (see the module docstring)."""
    v = res.violation
    if v is not None and v.kind == ConstraintKind.SINGULARITY:
        return 'singular'
    arrays = (res.q, res.qdot, res.tau, res.base_euler)
    if not all(np.all(np.isfinite(a)) for a in arrays):
        return 'singular'
    if res.qdot.size and np.any(np.abs(res.qdot).max(0) > singular.rate_factor * limits.qdot_max):
        return 'singular'
    tau_lim = np.maximum(-limits.tau_min, limits.tau_max)
    if res.tau.size and np.any(np.abs(res.tau).max(0) > singular.torque_factor * tau_lim):
        return 'singular'
    return 'ok' if res.feasible else 'infeasible'


def run_point(tracker: TrajectoryTracker, payload: Any, lam: float,
              singular: SingularBounds = SINGULAR) -> CurvePoint:
    """One full run (``early_exit=False``) at coefficient ``lam``, reduced to curve values."""
    res = tracker.simulate(payload, float(lam), early_exit=False)
    status = classify_run(res, tracker.limits, singular)
    raw = PeakValues(phi_b_max=res.phi_b_max, tau_max=res.tau_max,
                     qdot_max=float(np.max(np.abs(res.qdot))) if res.qdot.size else 0.0,
                     joint_angle_margin=res.family_margins()['joint_angle'])
    v = res.violation
    return CurvePoint(lam=float(lam), status=status, feasible=bool(res.feasible),
                      violation='' if v is None else kind_name(v.kind),
                      violation_time=math.nan if v is None else float(v.time), raw=raw)


def _series(cls: type[_S], points: Sequence[CurvePoint], lambdas: np.ndarray,
            limits: ConstraintLimits, **extra: Any) -> _S:
    """A :class:`PeakSeries` subclass ``cls`` of ``points``, with its own fields ``extra``."""
    def column(name: str, masked: bool) -> np.ndarray:
        return np.array([getattr(p.values if masked else p.raw, name) for p in points],
                        dtype=float)

    return cls(
        lambdas=lambdas.copy(), **{k: column(k, True) for k in CURVE_VALUES},
        feasible=np.array([p.feasible for p in points], dtype=bool),
        status=[p.status for p in points], violation=[p.violation for p in points],
        violation_time=np.array([p.violation_time for p in points], dtype=float),
        raw=PeakCurves(**{k: column(k, False) for k in CURVE_VALUES}),
        limits=LimitLines.of(limits), **extra)


def curves_of_tracker(tracker: TrajectoryTracker, payload: Any, lambdas: Sequence[float],
                      singular: SingularBounds = SINGULAR) -> ConstraintCurves:
    """:func:`constraint_curves` for an existing tracker."""
    lam = check_lambdas(lambdas)
    pts = [run_point(tracker, payload, x, singular) for x in lam]
    return _series(ConstraintCurves, pts, lam, tracker.limits,
                   intervals=feasible_intervals(lam, [p.feasible for p in pts]),
                   q_ini=np.asarray(tracker.task.q_ini, dtype=float).copy())


def problem_tracker(problem: Problem | Any, q_ini: Any) -> tuple[Problem, TrajectoryTracker]:
    """The problem (a scenario: its default one) and its tracker from ``q_ini``.

    ``q_ini``: joint angles (rad) or a named configuration of the scenario.
    """
    p = as_problem(problem)
    sc = p.scenario()
    return p, p.tracker(_q_ini(sc, q_ini))


def constraint_curves(problem: Problem | Any, q_ini: Any, lambdas: Sequence[float], *,
                      singular: SingularBounds = SINGULAR) -> ConstraintCurves:
    """Constraint curves of the task from ``q_ini`` over ``lambdas`` (Figures 10-11).

    ``problem``: a :class:`~ffsm_analysis.scenario.problem.Problem`, or a Scenario or its name (its
    default problem); ``q_ini``: joint angles (rad) or a named configuration.  See
    :class:`ConstraintCurves` for the arrays (one entry per lambda).
    """
    p, tracker = problem_tracker(problem, q_ini)
    return curves_of_tracker(tracker, p.resolved()[0], lambdas, singular)



# --- inertia sensitivity (Figures 12-13) -----------------------------------------------------
class InertiaScaledPayload:
    """A payload with the same mass and CoM as ``payload`` and inertia ``k c(lambda) I_load``.

    Compatible with :meth:`FreeFloatingManipulator.set_payload` and :func:`evaluate_mlcc`
    (``mass_of``, ``inertia_matrix_of``, ``inertia_of``, ``c_of``, ``com``, ``mass``).
    """

    def __init__(self, payload: Any, k: float) -> None:
        k = float(k)
        if not (math.isfinite(k) and k >= 0.0):
            raise ValueError(f'coefficients: inertia scale k must be finite and >= 0, got {k}')
        self.base = payload
        self.k = k
        self.mass = float(payload.mass)
        self.com = np.asarray(payload.com, dtype=float)
        self.rotation = np.asarray(getattr(payload, 'rotation', np.eye(3)), dtype=float)
        self.principal_inertia = k * np.asarray(payload.principal_inertia, dtype=float)

    def c_of(self, lam: float) -> np.ndarray:
        """Scaled coefficient vector ``k c(lambda)``."""
        return self.k * np.asarray(self.base.c_of(lam), dtype=float)

    def mass_of(self, lam: float) -> float:
        """Payload mass lambda m_load (unchanged)."""
        return self.base.mass_of(lam)

    def inertia_matrix_of(self, lam: float) -> np.ndarray:
        """``k`` times the payload's inertia about its CoM in Sigma_n."""
        return self.k * np.asarray(self.base.inertia_matrix_of(lam), dtype=float)

    def inertia_of(self, lam: float) -> pin.Inertia | None:
        """Spatial inertia at coefficient lambda (None if massless)."""
        m = self.mass_of(lam)
        if m <= 0.0:
            return None
        return pin.Inertia(m, self.com, self.inertia_matrix_of(lam))


def inertia_sensitivity(problem: Problem | Any, q_ini: Any, lam: float | None = None,
                        coefficients: Sequence[float] = DEFAULT_COEFFICIENTS, *,
                        singular: SingularBounds = SINGULAR) -> SensitivityResult:
    """phi_b_max and tau_max versus the inertia scale k at fixed mass (Figures 12-13).

    The payload mass is ``lam m_load`` (default ``lam``: the MLCC of the configuration) and its
    inertia ``k diag(c(lam)) I_load`` for each ``k`` in ``coefficients``.  ``problem`` as for
    :func:`constraint_curves`.
    """
    p, tracker = problem_tracker(problem, q_ini)
    payload, _, search = p.resolved()
    source = 'given'
    if lam is None:
        lam, source = evaluate_mlcc(tracker, payload, search).lambda_max, 'mlcc'
    lam = float(lam)
    if not (math.isfinite(lam) and 0.0 <= lam <= 1.0):
        raise ValueError(f'lam: payload coefficient must be in [0, 1], got {lam}')
    try:
        ks = np.asarray(coefficients, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError('coefficients: expected a sequence of numbers') from exc
    if ks.ndim != 1 or ks.size == 0 or not np.all(np.isfinite(ks)) or np.any(ks < 0.0):
        raise ValueError('coefficients: expected a non-empty list of finite numbers >= 0')
    pts = [run_point(tracker, InertiaScaledPayload(payload, k), lam, singular) for k in ks]
    return _series(SensitivityResult, pts, np.full(ks.size, lam), tracker.limits,
                   coefficient=ks, lambda_value=lam, lambda_source=source,
                   mass=float(payload.mass_of(lam)),
                   q_ini=np.asarray(tracker.task.q_ini, dtype=float).copy())
