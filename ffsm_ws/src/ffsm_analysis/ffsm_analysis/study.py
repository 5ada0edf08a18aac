"""Load-carrying capacity analysis of a task (paper Section 5.3, Figures 4-5 and 10-13).

* :func:`constraint_curves`: for each payload coefficient lambda one full tracking run
  (Section 3.1, no early exit): peak base attitude phi_b_max, peak torque tau_max, peak joint rate,
  joint-angle margin, feasibility (Eqs. 17-19), the first violated constraint and the feasible
  lambda intervals (Figures 10-11);
* :func:`configuration_sweep`: N random IK seeds q_r -> q_ini (Eqs. 22-23) -> MLCC (Fig. 2) and
  constraint curves per configuration; the attainable lambda_max ranges (a union of intervals)
  and the allowable payload range of the task (union of the feasible sets), in parallel through
  an :class:`~ffsm_analysis.parallel.Executor`;
* :func:`inertia_sensitivity`: payload mass fixed at lambda m_load, inertia scaled by k
  (Figures 12-13);
* figures (headless matplotlib), JSON/CSV writers and the ``ffsm_study`` command line.

Runs whose peaks are not physical answers are labelled instead of reported: every point has a
``status`` in :data:`STATUSES`.  ``'singular'`` means a SINGULARITY violation (J* or H_b lost
rank), non-finite values, joint rates above ``rate_factor`` times their limit or torques above
``torque_factor`` times their limit (the generalized Jacobian is near-singular and the motion is
numerically meaningless); such points carry NaN values (the measured ones stay in ``raw``).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping, Sequence
import csv
import dataclasses
from dataclasses import dataclass, field
import enum
import json
import math
import os
from pathlib import Path
import sys
import textwrap
import time
from typing import Any

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.transforms import blended_transform_factory  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402

from .constraints import ConstraintKind, ConstraintLimits  # noqa: E402
from .intervals import (  # noqa: E402
    Interval,
    add_feasible_point,
    allowable_range,
    cluster_values,
    feasible_intervals,
    format_intervals,
)
from .mlcc import evaluate_mlcc  # noqa: E402
from .parallel import (  # noqa: E402,E501
    EvaluationCanceled,
    Executor,
    SerialExecutor,
    cached_scenario,
    make_executor,
    scenario_key,
)
from .poses import vector_from_pose  # noqa: E402
from .problem import Problem  # noqa: E402
from .tracking import TrackingResult, TrajectoryTracker  # noqa: E402

STATUSES = ('ok', 'infeasible', 'singular')
RATE_FACTOR = 100.0          # |qdot| above 100 x its limit: near-singular J*
TORQUE_FACTOR = 1.0e4        # |tau| above 1e4 x its limit: numerically meaningless
DEFAULT_COEFFICIENTS = tuple(float(k) for k in np.round(np.linspace(0.05, 1.0, 20), 4))
CURVE_VALUES = ('phi_b_max', 'tau_max', 'qdot_max', 'joint_angle_margin')

# progress(done items, total items, elapsed s)
Progress = Callable[[int, int, float], Any]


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


def _factor(value: float, name: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 1.0):
        raise ValueError(f'{name}: must be finite and > 1, got {value!r}')
    return v


def _scenario(scenario: Any) -> Any:
    """A Scenario object, or this thread's cached copy of a scenario name/path."""
    if isinstance(scenario, (str, os.PathLike)) or hasattr(scenario, 'load'):
        return cached_scenario(scenario_key(scenario))
    if not hasattr(scenario, 'system') or not hasattr(scenario, 'task'):
        raise ValueError(f'scenario: expected a Scenario or a scenario name, got {scenario!r}')
    return scenario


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


def make_tracker(sc: Any, q_ini: np.ndarray,
                 task_overrides: Mapping[str, Any] | None = None) -> TrajectoryTracker:
    """Tracker of the scenario's task from ``q_ini`` (``ValueError`` on bad overrides)."""
    problem = Problem.from_overrides(sc, task_overrides)
    try:
        return problem.tracker(q_ini)
    except TypeError as exc:
        raise ValueError(f'task_overrides: {exc}') from exc


def _limit_values(limits: ConstraintLimits) -> dict[str, float]:
    """Most restrictive limit of each curve quantity (drawn as the limit line)."""
    return {'phi_b_max': float(np.min(limits.base_attitude_max)),
            'tau_max': float(np.min(np.minimum(-limits.tau_min, limits.tau_max))),
            'qdot_max': float(np.min(limits.qdot_max))}


def classify_run(res: TrackingResult, limits: ConstraintLimits,
                 rate_factor: float = RATE_FACTOR, torque_factor: float = TORQUE_FACTOR) -> str:
    """``'ok'`` (feasible), ``'infeasible'`` or ``'singular'`` (see the module docstring)."""
    v = res.violation
    if v is not None and v.kind == ConstraintKind.SINGULARITY:
        return 'singular'
    arrays = (res.q, res.qdot, res.tau, res.base_euler)
    if not all(np.all(np.isfinite(a)) for a in arrays):
        return 'singular'
    if res.qdot.size and np.any(np.abs(res.qdot).max(0) > rate_factor * limits.qdot_max):
        return 'singular'
    tau_lim = np.maximum(-limits.tau_min, limits.tau_max)
    if res.tau.size and np.any(np.abs(res.tau).max(0) > torque_factor * tau_lim):
        return 'singular'
    return 'ok' if res.feasible else 'infeasible'


def run_point(tracker: TrajectoryTracker, payload: Any, lam: float,
              rate_factor: float = RATE_FACTOR,
              torque_factor: float = TORQUE_FACTOR) -> dict[str, Any]:
    """One full run (``early_exit=False``) at coefficient ``lam``, reduced to curve values."""
    res = tracker.simulate(payload, float(lam), early_exit=False)
    status = classify_run(res, tracker.limits, rate_factor, torque_factor)
    with np.errstate(invalid='ignore'):
        raw = {'phi_b_max': res.phi_b_max, 'tau_max': res.tau_max,
               'qdot_max': float(np.max(np.abs(res.qdot))) if res.qdot.size else 0.0,
               'joint_angle_margin': float(np.min(res.margins()['joint_angle']))}
    v = res.violation
    return {'lambda': float(lam), 'status': status, 'feasible': bool(res.feasible),
            'violation': '' if v is None else v.kind.name.lower(),
            'violation_time': math.nan if v is None else float(v.time),
            'raw': raw,
            'values': {k: (math.nan if status == 'singular' else x) for k, x in raw.items()}}


def _collect(points: list[dict[str, Any]], lambdas: np.ndarray,
             limits: ConstraintLimits) -> dict[str, Any]:
    feasible = np.array([p['feasible'] for p in points], dtype=bool)
    out: dict[str, Any] = {'lambda': lambdas.copy()}
    for k in CURVE_VALUES:
        out[k] = np.array([p['values'][k] for p in points], dtype=float)
    out.update(
        feasible=feasible, status=[p['status'] for p in points],
        violation=[p['violation'] for p in points],
        violation_time=np.array([p['violation_time'] for p in points], dtype=float),
        raw={k: np.array([p['raw'][k] for p in points], dtype=float) for k in CURVE_VALUES},
        limits=_limit_values(limits))
    return out


def curves_of_tracker(tracker: TrajectoryTracker, payload: Any, lambdas: Sequence[float],
                      rate_factor: float = RATE_FACTOR,
                      torque_factor: float = TORQUE_FACTOR) -> dict[str, Any]:
    """:func:`constraint_curves` for an existing tracker."""
    lam = check_lambdas(lambdas)
    rf, tf = _factor(rate_factor, 'rate_factor'), _factor(torque_factor, 'torque_factor')
    pts = [run_point(tracker, payload, x, rf, tf) for x in lam]
    out = _collect(pts, lam, tracker.limits)
    out['intervals'] = feasible_intervals(lam, out['feasible'])
    out['q_ini'] = np.asarray(tracker.task.q_ini, dtype=float).copy()
    return out


def constraint_curves(scenario: Any, q_ini: Any, lambdas: Sequence[float], *,
                      task_overrides: Mapping[str, Any] | None = None,
                      rate_factor: float = RATE_FACTOR,
                      torque_factor: float = TORQUE_FACTOR) -> dict[str, Any]:
    """Constraint curves of the task from ``q_ini`` over ``lambdas`` (Figures 10-11).

    ``scenario``: a Scenario or its name; ``q_ini``: joint angles (rad) or a named configuration.
    Returns arrays (one entry per lambda) ``lambda``, ``phi_b_max`` (rad), ``tau_max`` (N m),
    ``qdot_max`` (rad/s), ``joint_angle_margin`` (rad, min over joints of limit - peak),
    ``feasible``, ``status``, ``violation`` (first violated kind, '' if none),
    ``violation_time``, the unmasked ``raw`` values, ``limits`` and the feasible ``intervals``.
    """
    sc = _scenario(scenario)
    tracker = make_tracker(sc, _q_ini(sc, q_ini), task_overrides)
    return curves_of_tracker(tracker, sc.payload, lambdas, rate_factor, torque_factor)


# --- configuration sweep ---------------------------------------------------------------------
def evaluate_configuration(problem: Problem | Any, index: int, q_r: np.ndarray,
                           lambdas: Sequence[float],
                           task_overrides: Mapping[str, Any] | None = None,
                           rate_factor: float = RATE_FACTOR,
                           torque_factor: float = TORQUE_FACTOR) -> dict[str, Any]:
    """IK from seed q_r, MLCC and constraint curves on this worker's copy of the system.

    Top-level and picklable (process pools, dask workers); ``problem`` is a
    :class:`~ffsm_analysis.problem.Problem` or a scenario name/source with ``task_overrides``.
    """
    if not isinstance(problem, Problem):
        problem = Problem.from_overrides(problem, task_overrides)
    ik, tracker = problem.solve_seed(q_r)
    out: dict[str, Any] = {'index': int(index), 'q_r': np.asarray(q_r, dtype=float).copy(),
                           'ik_ok': tracker is not None, 'ik_message': ik.message}
    if tracker is None:
        return out
    payload, _, search = problem.resolved()
    m = evaluate_mlcc(tracker, payload, search)
    kind = m.binding[0]
    out.update(
        q_ini=ik.q.copy(), competent=bool(m.competent), lambda_max=float(m.lambda_max),
        binding=getattr(kind, 'name', str(kind)).lower(), binding_index=int(m.binding[1]),
        binding_time=float(m.binding[2]), mlcc_tau_max=float(m.tau_max),
        mlcc_phi_b_max=float(m.phi_b_max), mlcc_evaluations=int(m.evaluations),
        curves=curves_of_tracker(tracker, payload, lambdas, rate_factor, torque_factor))
    return out


@dataclass
class ConfigurationJob:
    """Picklable ``(index, q_r) -> evaluate_configuration(...)`` bound to the sweep settings."""

    problem: Problem
    lambdas: tuple[float, ...]
    rate_factor: float = RATE_FACTOR
    torque_factor: float = TORQUE_FACTOR

    def __call__(self, item: tuple[int, np.ndarray]) -> dict[str, Any]:
        index, q_r = item
        return evaluate_configuration(self.problem, index, q_r, self.lambdas,
                                      rate_factor=self.rate_factor,
                                      torque_factor=self.torque_factor)


@dataclass
class SweepResult:
    """Outcome of :func:`configuration_sweep` (configurations in seed order)."""

    scenario: str
    seed: int
    n_requested: int
    lambdas: np.ndarray
    configurations: list[dict[str, Any]]      # IK successes, each with its curves
    ik_failures: int
    failed_indices: list[int]
    attainable: list[Interval]                # clusters of competent lambda_max values
    allowable: list[Interval]                 # union of the configurations' feasible sets
    cluster_gap: float
    done: int                                 # seeds processed (< n_requested if canceled)
    canceled: bool
    wall_time: float
    workers: int = 1
    incompetent: int = 0
    task_overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def lambda_max(self) -> np.ndarray:
        """lambda_max of every solved configuration (incompetent ones as 0)."""
        return np.array([c['lambda_max'] for c in self.configurations], dtype=float)

    def to_dict(self, include_curves: bool = True) -> dict[str, Any]:
        """JSON-ready summary (NaN as null, angles in rad)."""
        confs = []
        for c in self.configurations:
            d = {k: v for k, v in c.items() if k != 'curves'}
            if include_curves:
                d['curves'] = c['curves']
            confs.append(d)
        return jsonable({
            'scenario': self.scenario, 'seed': self.seed, 'n_requested': self.n_requested,
            'done': self.done, 'canceled': self.canceled, 'ik_failures': self.ik_failures,
            'failed_indices': self.failed_indices, 'incompetent': self.incompetent,
            'workers': self.workers, 'wall_time_s': self.wall_time,
            'task_overrides': self.task_overrides, 'lambdas': self.lambdas,
            'cluster_gap': self.cluster_gap, 'attainable': self.attainable,
            'allowable': self.allowable, 'configurations': confs})


def random_seeds(n: int, seed: int, q_min: np.ndarray, q_max: np.ndarray) -> np.ndarray:
    """(n, dof) seeds q_r uniform in [q_min, q_max] from ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    return rng.uniform(q_min, q_max, size=(n, np.asarray(q_min).size))


def _positive_int(value: Any, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f'{name}: must be an integer >= {minimum}, got {value!r}')
    return int(value)


def configuration_sweep(scenario_name: str | os.PathLike, n_configurations: int, seed: int,
                        lambdas: Sequence[float], executor: Executor | None = None,
                        progress: Progress | None = None,
                        cancel: Callable[[], bool] | None = None, *,
                        task_overrides: Mapping[str, Any] | None = None,
                        chunk_size: int | None = None, cluster_gap: float = 0.02,
                        rate_factor: float = RATE_FACTOR,
                        torque_factor: float = TORQUE_FACTOR) -> SweepResult:
    """Load-carrying capacity over random initial configurations (Section 5.3).

    Seeds q_r are drawn uniformly in the joint limits (all up front, so results depend only on
    ``seed``); each one is solved by the IK to x_e_ini (failures counted and skipped), then its
    MLCC and constraint curves are computed by ``executor`` (default serial) in chunks of
    ``chunk_size`` items (default: 1 serial, else 2 per worker).  ``progress(done, total,
    elapsed)`` runs after each chunk; ``cancel()`` returning True stops within one configuration.
    ``attainable``: competent lambda_max values clustered with ``cluster_gap``.  Each solved
    configuration gets a ``feasible_set``: its grid intervals refined with its (feasible)
    lambda_max; ``allowable`` is the union of the grid points feasible for at least one
    configuration and of these feasible sets.
    """
    t0 = time.perf_counter()
    key = scenario_key(scenario_name)
    n = _positive_int(n_configurations, 'n_configurations')
    seed = _positive_int(seed, 'seed', 0)
    lam = check_lambdas(lambdas)
    rf, tf = _factor(rate_factor, 'rate_factor'), _factor(torque_factor, 'torque_factor')
    if not (math.isfinite(float(cluster_gap)) and cluster_gap >= 0.0):
        raise ValueError(f'cluster_gap: must be finite and >= 0, got {cluster_gap!r}')
    ex = executor or SerialExecutor()
    workers = max(int(getattr(ex, 'workers', 1) or 1), 1)
    chunk = (1 if workers == 1 else 2 * workers) if chunk_size is None else \
        _positive_int(chunk_size, 'chunk_size')
    sc = cached_scenario(key)
    overrides = dict(task_overrides or {})
    problem = Problem.from_overrides(key, overrides).validate()   # reject bad ones here
    seeds = random_seeds(n, seed, sc.system.q_min, sc.system.q_max)
    job = ConfigurationJob(problem, tuple(float(x) for x in lam), rf, tf)
    items = [(i, seeds[i]) for i in range(n)]
    results: list[dict[str, Any]] = []
    canceled = False
    for start in range(0, n, chunk):
        try:
            results.extend(ex.map(job, items[start:start + chunk], cancel))
        except EvaluationCanceled:      # within one configuration; the chunk is discarded
            canceled = True
            break
        if progress is not None:
            progress(len(results), n, time.perf_counter() - t0)
        if len(results) < n and cancel is not None and cancel():
            canceled = True
            break
    solved = [r for r in results if r['ik_ok']]
    failed = [r['index'] for r in results if not r['ik_ok']]
    competent = [r['lambda_max'] for r in solved if r['competent']]
    for r in solved:
        ivs = r['curves']['intervals']
        r['feasible_set'] = (add_feasible_point(lam, ivs, r['lambda_max']) if r['competent']
                             else list(ivs))
    masks = np.array([r['curves']['feasible'] for r in solved], dtype=bool).reshape(-1, lam.size)
    allowable = allowable_range([feasible_intervals(lam, masks.any(axis=0))]
                                + [r['feasible_set'] for r in solved]) if solved else []
    return SweepResult(
        scenario=str(key), seed=seed, n_requested=n, lambdas=lam, configurations=solved,
        ik_failures=len(failed), failed_indices=failed,
        attainable=cluster_values(competent, cluster_gap), allowable=allowable,
        cluster_gap=float(cluster_gap), done=len(results), canceled=canceled,
        wall_time=time.perf_counter() - t0, workers=workers,
        incompetent=len(solved) - len(competent), task_overrides=overrides)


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


def inertia_sensitivity(scenario: Any, q_ini: Any, lam: float | None = None,
                        coefficients: Sequence[float] = DEFAULT_COEFFICIENTS, *,
                        task_overrides: Mapping[str, Any] | None = None,
                        rate_factor: float = RATE_FACTOR,
                        torque_factor: float = TORQUE_FACTOR) -> dict[str, Any]:
    """phi_b_max and tau_max versus the inertia scale k at fixed mass (Figures 12-13).

    The payload mass is ``lam m_load`` (default ``lam``: the MLCC of the configuration) and its
    inertia ``k diag(c(lam)) I_load`` for each ``k`` in ``coefficients``.
    """
    sc = _scenario(scenario)
    tracker = make_tracker(sc, _q_ini(sc, q_ini), task_overrides)
    rf, tf = _factor(rate_factor, 'rate_factor'), _factor(torque_factor, 'torque_factor')
    source = 'given'
    if lam is None:
        lam, source = evaluate_mlcc(tracker, sc.payload, sc.search).lambda_max, 'mlcc'
    lam = float(lam)
    if not (math.isfinite(lam) and 0.0 <= lam <= 1.0):
        raise ValueError(f'lam: payload coefficient must be in [0, 1], got {lam}')
    try:
        ks = np.asarray(coefficients, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError('coefficients: expected a sequence of numbers') from exc
    if ks.ndim != 1 or ks.size == 0 or not np.all(np.isfinite(ks)) or np.any(ks < 0.0):
        raise ValueError('coefficients: expected a non-empty list of finite numbers >= 0')
    pts = [run_point(tracker, InertiaScaledPayload(sc.payload, k), lam, rf, tf) for k in ks]
    out = _collect(pts, np.full(ks.size, lam), tracker.limits)
    out.update(coefficient=ks, lambda_value=lam, lambda_source=source,
               mass=float(sc.payload.mass_of(lam)), q_ini=np.asarray(tracker.task.q_ini).copy())
    return out


# --- output ----------------------------------------------------------------------------------
def jsonable(obj: Any) -> Any:
    """Plain JSON types: numpy -> lists/floats, NaN/inf -> None, tuples -> lists."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, os.PathLike):
        return str(obj)
    if isinstance(obj, pin.SE3):
        return jsonable(vector_from_pose(obj))
    if isinstance(obj, enum.Enum):
        return obj.name.lower()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    return obj


def write_json(obj: Any, path: str | Path) -> Path:
    """Write ``jsonable(obj)`` (strict JSON) to ``path``."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(jsonable(obj), indent=1, allow_nan=False), encoding='utf-8')
    return p


def write_curves_csv(curves: Mapping[str, Mapping[str, Any]], path: str | Path) -> Path:
    """One row per (configuration, lambda); angles in degrees."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with open(p, 'w', newline='', encoding='utf-8') as f:
        w = csv.writer(f)
        w.writerow(['configuration', 'lambda', 'phi_b_max_deg', 'tau_max_Nm',
                    'qdot_max_deg_s', 'joint_angle_margin_deg', 'feasible', 'status',
                    'violation'])
        for label, c in curves.items():
            for i, lam in enumerate(c['lambda']):
                w.writerow([label, f'{lam:.6g}', f'{math.degrees(c["phi_b_max"][i]):.6g}',
                            f'{c["tau_max"][i]:.6g}', f'{math.degrees(c["qdot_max"][i]):.6g}',
                            f'{math.degrees(c["joint_angle_margin"][i]):.6g}',
                            int(bool(c['feasible'][i])), c['status'][i], c['violation'][i]])
    return p


# --- figures ---------------------------------------------------------------------------------
_QUANTITIES = {'phi_b_max': ('Peak base attitude disturbance', 'phi_b,max [deg]', np.degrees),
               'tau_max': ('Peak joint torque', 'tau_max [N m]', lambda x: x)}


def _log_if_wide(ax: Any, y: np.ndarray, ratio: float = 1e3) -> None:
    pos = y[np.isfinite(y) & (y > 0)]
    if pos.size and pos.max() / max(pos.min(), 1e-300) > ratio:
        ax.set_yscale('log')


def _mark_singular(ax: Any, x: np.ndarray, status: Sequence[str], color: str,
                   label: str | None) -> None:
    xs = [xi for xi, s in zip(x, status, strict=True) if s == 'singular']
    if xs:
        tr = blended_transform_factory(ax.transData, ax.transAxes)
        ax.plot(xs, [0.03] * len(xs), 'x', color=color, transform=tr, ms=6, mew=1.5,
                label=label)


def _legend(ax: Any, **kw: Any) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_constraint_curves(curves: Mapping[str, Mapping[str, Any]], out_dir: str | Path,
                           prefix: str = 'curves', shade: str = 'each',
                           allowable: Sequence[Interval] | None = None) -> list[Path]:
    """Figures 10 (phi_b_max) and 11 (tau_max) versus lambda, one line per configuration.

    ``shade='each'`` shades each configuration's feasible intervals in its colour,
    ``'union'`` shades ``allowable`` (default: the union of all feasible intervals) only.
    Singular points are marked with crosses at the bottom, not plotted as values.
    """
    if shade not in ('each', 'union', 'none'):
        raise ValueError(f"shade: one of 'each', 'union', 'none', got {shade!r}")
    if not curves:
        raise ValueError('curves: nothing to plot')
    out = Path(out_dir)
    many = len(curves) > 10
    written = []
    for fig_no, (key, (title, ylabel, conv)) in zip((10, 11), _QUANTITIES.items(), strict=True):
        fig, ax = plt.subplots(figsize=(7.0, 4.5))
        all_y = []
        for n, (label, c) in enumerate(curves.items()):
            x, y = np.asarray(c['lambda']), conv(np.asarray(c[key], dtype=float))
            all_y.append(y)
            line, = ax.plot(x, y, lw=0.8 if many else 1.5, alpha=0.6 if many else 1.0,
                            label=None if many else label)
            col = line.get_color()
            if shade == 'each':
                for lo, hi in c['intervals']:
                    if hi > lo:
                        ax.axvspan(lo, hi, color=col, alpha=0.12, lw=0)
                    else:
                        ax.axvline(lo, color=col, alpha=0.3, lw=2)
            _mark_singular(ax, x, c['status'], 'r',
                           'singular' if n == 0 and 'singular' in c['status'] else None)
        if shade == 'union':
            first = next(iter(curves.values()))
            spans = allowable if allowable is not None else feasible_intervals(
                first['lambda'], np.any([c['feasible'] for c in curves.values()], axis=0))
            for k, (lo, hi) in enumerate(spans):
                ax.axvspan(lo, max(hi, lo + 1e-3), color='g', alpha=0.15, lw=0,
                           label='allowable' if k == 0 else None)
        limit = next(iter(curves.values()))['limits'][key]
        ax.axhline(conv(limit), color='k', ls='--', lw=1.0, label='limit')
        _log_if_wide(ax, np.concatenate(all_y))
        ax.set_xlabel('payload coefficient lambda')
        ax.set_ylabel(ylabel)
        ax.set_title(f'Fig. {fig_no}: {title} vs lambda')
        ax.grid(True, alpha=0.3)
        _legend(ax, fontsize=7, ncol=2)
        written.append(_save(fig, out / f'{prefix}_fig{fig_no}_{key}.png'))
    return written


def plot_inertia_sensitivity(results: Mapping[str, Mapping[str, Any]], out_dir: str | Path,
                             prefix: str = 'inertia') -> list[Path]:
    """Figures 12 (phi_b_max) and 13 (tau_max) versus the inertia scale k (log y if wide)."""
    if not results:
        raise ValueError('results: nothing to plot')
    out = Path(out_dir)
    written = []
    for fig_no, (key, (title, ylabel, conv)) in zip((12, 13), _QUANTITIES.items(), strict=True):
        fig, ax = plt.subplots(figsize=(7.0, 4.5))
        all_y = []
        for n, (label, r) in enumerate(results.items()):
            x, y = np.asarray(r['coefficient']), conv(np.asarray(r[key], dtype=float))
            all_y.append(y)
            ok = np.array([s != 'singular' for s in r['status']])
            ax.plot(x[ok], y[ok], 'o-', ms=3,
                    label=f'{label} (lambda = {r["lambda_value"]:.4f})')
            _mark_singular(ax, x, r['status'], 'r',
                           'singular' if n == 0 and not ok.all() else None)
        limit = next(iter(results.values()))['limits'][key]
        ax.axhline(conv(limit), color='k', ls='--', lw=1.0, label='limit')
        _log_if_wide(ax, np.concatenate(all_y), ratio=30.0)
        ax.set_xlabel('inertia scale k (I = k c(lambda) I_load, mass fixed)')
        ax.set_ylabel(ylabel)
        ax.set_title(f'Fig. {fig_no}: {title} vs payload inertia')
        ax.grid(True, alpha=0.3)
        _legend(ax, fontsize=7)
        written.append(_save(fig, out / f'{prefix}_fig{fig_no}_{key}.png'))
    return written


def plot_pso_history(histories: Mapping[str, Sequence[float]], path: str | Path) -> Path:
    """Figures 4-5: best lambda_max per generation (NaN: no valid particle yet)."""
    if not histories:
        raise ValueError('histories: nothing to plot')
    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    for label, h in histories.items():
        y = np.asarray(h, dtype=float)
        if y.ndim != 1 or y.size == 0:
            raise ValueError(f'histories[{label!r}]: expected a non-empty list of values')
        ax.plot(np.arange(1, y.size + 1), y, drawstyle='steps-post', label=label)
    ax.set_xlabel('generation')
    ax.set_ylabel('best lambda_max')
    ax.set_title('Figs. 4-5: PSO convergence')
    ax.grid(True, alpha=0.3)
    _legend(ax, fontsize=8)
    return _save(fig, Path(path))


def plot_attainable(lambda_max: Sequence[float], attainable: Sequence[Interval],
                    allowable: Sequence[Interval], path: str | Path,
                    bins: int = 50) -> Path:
    """Strip and histogram of attained lambda_max with the attainable/allowable unions."""
    v = np.asarray(lambda_max, dtype=float)
    v = v[np.isfinite(v)]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.0, 5.0), sharex=True,
                                   gridspec_kw={'height_ratios': (1, 2)})
    jitter = np.random.default_rng(0).uniform(-0.3, 0.3, v.size)
    ax1.plot(v, jitter, '|', ms=10, color='C0')
    for k, (lo, hi) in enumerate(attainable):
        ax1.axvspan(lo, max(hi, lo + 2e-3), color='C1', alpha=0.3, lw=0,
                    label='attainable lambda_max' if k == 0 else None)
    ax1.set_yticks([])
    ax1.set_ylim(-0.5, 0.5)
    ax1.set_title(textwrap.fill(f'Attainable lambda_max: {format_intervals(attainable)}', 110),
                  fontsize=7 if len(attainable) > 3 else 9)
    _legend(ax1, fontsize=7, loc='upper right')
    ax2.hist(v, bins=bins, range=(0.0, 1.0), color='C0', alpha=0.8)
    for k, (lo, hi) in enumerate(allowable):
        ax2.axvspan(lo, max(hi, lo + 2e-3), color='g', alpha=0.15, lw=0,
                    label='allowable payload range' if k == 0 else None)
    ax2.set_xlim(0.0, 1.0)
    ax2.set_xlabel('lambda')
    ax2.set_ylabel('configurations')
    ax2.set_title(textwrap.fill(f'Allowable: {format_intervals(allowable)}', 110),
                  fontsize=7 if len(allowable) > 3 else 9)
    _legend(ax2, fontsize=7)
    return _save(fig, Path(path))


# --- command line ----------------------------------------------------------------------------
class TextProgress:
    """``[#####.....]  12/40  3.2 s`` on stderr, redrawn in place."""

    def __init__(self, stream: Any = None, width: int = 30) -> None:
        self.stream = stream or sys.stderr
        self.width = width

    def __call__(self, done: int, total: int, elapsed: float) -> None:
        fill = int(round(self.width * done / max(total, 1)))
        eta = elapsed / done * (total - done) if done else math.nan
        self.stream.write(f'\r[{"#" * fill}{"." * (self.width - fill)}] {done:>5}/{total} '
                          f'{elapsed:7.1f} s  eta {eta:6.1f} s')
        if done >= total:
            self.stream.write('\n')
        self.stream.flush()


def _int_arg(minimum: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f'expected an integer, got {text!r}') from exc
        if v < minimum:
            raise argparse.ArgumentTypeError(f'must be >= {minimum}, got {v}')
        return v
    return parse


def _float_arg(lo: float, hi: float, open_lo: bool = False) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f'expected a number, got {text!r}') from exc
        if not (math.isfinite(v) and (v > lo if open_lo else v >= lo) and v <= hi):
            raise argparse.ArgumentTypeError(f'must be in {"(" if open_lo else "["}{lo}, {hi}]'
                                             f', got {text}')
        return v
    return parse


def build_parser() -> argparse.ArgumentParser:
    """Argument parser of ``ffsm_study``."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--scenario', default='variant_base_inertia',
                        help='scenario name or YAML path (default: %(default)s)')
    common.add_argument('--lambda-points', type=_int_arg(2), default=51,
                        help='lambda grid points on [0, 1] (default: %(default)s)')
    common.add_argument('--output', default='ffsm_study_output',
                        help='folder for PNG/JSON/CSV (default: %(default)s)')
    common.add_argument('--dt', type=_float_arg(0.0, 10.0, open_lo=True), default=None,
                        help='control period override [s] (default: the scenario)')
    common.add_argument('--quiet', action='store_true', help='no progress bar')
    ap = argparse.ArgumentParser(prog='ffsm_study', description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest='command', required=True)
    c = sub.add_parser('curves', parents=[common], help='constraint curves (Figs. 10-11)')
    c.add_argument('--configuration', nargs='+', default=['A', 'B'],
                   help='named configurations (default: A B)')
    s = sub.add_parser('sweep', parents=[common], help='random initial configurations')
    s.add_argument('--configurations', type=_int_arg(1), default=400)
    s.add_argument('--seed', type=_int_arg(0), default=1)
    s.add_argument('--workers', type=_int_arg(0), default=0, help='0: all cores, 1: serial')
    s.add_argument('--scheduler', default='', help='dask scheduler address (tcp://host:8786)')
    s.add_argument('--cluster-gap', type=_float_arg(0.0, 1.0), default=0.02,
                   help='largest gap inside one attainable lambda_max range')
    i = sub.add_parser('inertia', parents=[common], help='inertia sensitivity (Figs. 12-13)')
    i.add_argument('--configuration', nargs='+', default=['A', 'B'])
    i.add_argument('--lambda', dest='lam', type=_float_arg(0.0, 1.0), default=None,
                   help='payload coefficient (default: the MLCC of each configuration)')
    i.add_argument('--coefficients', type=_float_arg(0.0, 100.0), nargs='+',
                   default=list(DEFAULT_COEFFICIENTS), help='inertia scales k')
    return ap


def _named(sc: Any, names: Sequence[str], ap: argparse.ArgumentParser) -> None:
    unknown = [n for n in names if n not in sc.named_configurations]
    if unknown:
        ap.error(f'--configuration: unknown {unknown[0]!r}; known: '
                 f'{sorted(sc.named_configurations)}')


def _cmd_curves(a: argparse.Namespace, sc: Any, ov: dict, out: Path,
                ap: argparse.ArgumentParser) -> None:
    _named(sc, a.configuration, ap)
    lam = lambda_grid(a.lambda_points)
    curves, summary = {}, {}
    for name in a.configuration:
        tracker = make_tracker(sc, sc.configuration(name), ov)
        m = evaluate_mlcc(tracker, sc.payload, sc.search)
        c = curves_of_tracker(tracker, sc.payload, lam)
        curves[name] = c
        summary[name] = {'lambda_max': m.lambda_max, 'competent': m.competent,
                         'binding': m.binding[0].name.lower(), 'intervals': c['intervals'],
                         'singular_points': c['status'].count('singular')}
        print(f'{name}: lambda_max {m.lambda_max:.4f} ({m.binding[0].name.lower()}), '
              f'feasible {format_intervals(c["intervals"])}, '
              f'{c["status"].count("singular")} singular of {lam.size} points')
    files = plot_constraint_curves(curves, out, 'curves')
    write_curves_csv(curves, out / 'curves.csv')
    write_json({'scenario': sc.name, 'task_overrides': ov, 'summary': summary,
                'curves': curves}, out / 'curves.json')
    print('wrote', ', '.join(str(f) for f in files), out / 'curves.csv', out / 'curves.json')


def _cmd_sweep(a: argparse.Namespace, ov: dict, out: Path) -> None:
    lam = lambda_grid(a.lambda_points)
    key = scenario_key(a.scenario)
    with make_executor(a.workers, a.scheduler, scenario=key) as ex:
        print(f'{type(ex).__name__} with {ex.workers} worker(s); {a.configurations} '
              f'configurations, seed {a.seed}, {lam.size} lambda points', file=sys.stderr)
        r = configuration_sweep(key, a.configurations, a.seed, lam, ex,
                                None if a.quiet else TextProgress(), task_overrides=ov,
                                cluster_gap=a.cluster_gap)
    lm = r.lambda_max
    print(f'configurations: {len(r.configurations)} solved, {r.ik_failures} IK failures, '
          f'{r.incompetent} incompetent; wall time {r.wall_time:.1f} s')
    if lm.size:
        print(f'lambda_max: min {lm.min():.4f}  median {np.median(lm):.4f}  max {lm.max():.4f}')
    print(f'attainable lambda_max: {format_intervals(r.attainable)}')
    print(f'allowable payload range: {format_intervals(r.allowable)}')
    write_sweep_outputs(r, out)
    print(f'wrote {out}/sweep.json, sweep_curves.csv and figures')


def write_sweep_outputs(r: SweepResult, out: str | Path) -> list[Path]:
    """JSON, CSV curves and figures (Figs. 10-11 and the attainable lambda_max) of a sweep."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [write_json(r.to_dict(), out / 'sweep.json')]
    if r.configurations:
        curves = {f'#{c["index"]}': c['curves'] for c in r.configurations}
        files.append(write_curves_csv(curves, out / 'sweep_curves.csv'))
        plot_constraint_curves(curves, out, 'sweep', shade='union', allowable=r.allowable)
        comp = [c['lambda_max'] for c in r.configurations if c['competent']]
        files.append(plot_attainable(comp, r.attainable, r.allowable,
                                     out / 'sweep_attainable.png'))
    return files


def _cmd_inertia(a: argparse.Namespace, sc: Any, ov: dict, out: Path,
                 ap: argparse.ArgumentParser) -> None:
    _named(sc, a.configuration, ap)
    res = {}
    for name in a.configuration:
        r = inertia_sensitivity(sc, name, a.lam, a.coefficients, task_overrides=ov)
        res[name] = r
        print(f'{name}: lambda {r["lambda_value"]:.4f} ({r["lambda_source"]}), mass '
              f'{r["mass"]:.5g} kg; tau_max {np.nanmin(r["tau_max"]):.4g}..'
              f'{np.nanmax(r["tau_max"]):.4g} N m; phi_b_max '
              f'{np.degrees(np.nanmin(r["phi_b_max"])):.4g}..'
              f'{np.degrees(np.nanmax(r["phi_b_max"])):.4g} deg; '
              f'{r["status"].count("singular")} singular')
    files = plot_inertia_sensitivity(res, out, 'inertia')
    write_json({'scenario': sc.name, 'task_overrides': ov, 'results': res},
               out / 'inertia.json')
    print('wrote', ', '.join(str(f) for f in files), out / 'inertia.json')


def main(argv: list[str] | None = None) -> int:
    """``ffsm_study {curves,sweep,inertia}``; exit status 0 on success, 2 on bad input."""
    ap = build_parser()
    a = ap.parse_args(argv)
    out = Path(a.output)
    ov = {'dt': a.dt} if a.dt else {}
    try:
        sc = cached_scenario(scenario_key(a.scenario))
    except (FileNotFoundError, ValueError, KeyError, OSError) as exc:
        ap.error(f'--scenario: {exc}')
    try:
        out.mkdir(parents=True, exist_ok=True)
        if a.command == 'curves':
            _cmd_curves(a, sc, ov, out, ap)
        elif a.command == 'sweep':
            _cmd_sweep(a, ov, out)
        else:
            _cmd_inertia(a, sc, ov, out, ap)
    except KeyboardInterrupt:
        print('ffsm_study: interrupted', file=sys.stderr)
        return 130
    except (ValueError, KeyError, OSError, ImportError, RuntimeError) as exc:
        print(f'ffsm_study: error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
