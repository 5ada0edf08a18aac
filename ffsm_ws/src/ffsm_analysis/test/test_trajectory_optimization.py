"""Maximum-payload trajectory between two poses (issue #21, item 3).

Independent evidence: finite differences of the parametric path (the knot velocities), the
straight line of :class:`~ffsm_analysis.motion.trajectory.CartesianPath` (a second formulation of
``x = 0``), the ordinary MLCC search of a fresh tracker (the result reproduces its lambda_max),
and momentum conservation's prediction that a path sweeping less area about the system CoM
disturbs the base less (the attitude ceiling moves).
"""

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.constraints import ConstraintKind
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.motion.trajectory import CartesianPath, TaskError, TrapezoidalProfile
import ffsm_analysis.optimization.trajectory_optimization as topt
from ffsm_analysis.scenario.config import load_scenario
from ffsm_analysis.scenario.parallel import EvaluationCanceled, SerialExecutor


@pytest.fixture(scope='module')
def variant():
    return load_scenario('variant_base_inertia')


@pytest.fixture(scope='module')
def case_b(variant):
    q = variant.configuration('B')
    task = variant.task(q)
    space = topt.space_for_task(variant.system, task, 120.0, harmonics=2, max_deviation=2.5)
    return variant, q, task, space


def test_every_candidate_starts_and_ends_at_the_task_poses_at_rest(case_b):
    _, _, task, space = case_b
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = rng.uniform(-1.0, 1.0, space.dimension)
        traj = space.trajectory(x)
        assert np.allclose(traj.positions[0], space.start.translation, atol=1e-12)
        assert np.allclose(traj.rotations[0], space.start.rotation, atol=1e-12)
        assert np.allclose(traj.positions[-1], task.ee_pose_des.translation, atol=1e-12)
        assert np.allclose(traj.rotations[-1], task.ee_pose_des.rotation, atol=1e-9)
        assert np.abs(traj.velocities[[0, -1]]).max() == 0.0
        assert task.total_time <= traj.duration <= 120.0
        assert round(traj.duration / task.dt) * task.dt == pytest.approx(traj.duration)


def test_knot_velocities_are_the_derivative_of_the_path(variant):
    """Central differences of the sampled poses (rotation coefficients on) match ``[v; w]``."""
    task = variant.task(variant.configuration('A'))
    space = topt.space_for_task(variant.system, task, 100.0, harmonics=3, max_deviation=1.0,
                                max_rotation_deviation=0.3)
    x = np.random.default_rng(7).uniform(-1.0, 1.0, space.dimension)
    t = np.linspace(3.0, space.duration_of(x) - 3.0, 9)
    h = 1e-4
    p_a, r_a, _ = space.sample(x, t - h)
    p_b, r_b, _ = space.sample(x, t + h)
    _, r, vel = space.sample(x, t)
    np.testing.assert_allclose((p_b - p_a) / (2 * h), vel[:, :3], rtol=0, atol=1e-7)
    w_fd = np.array([rk @ pin.log3(ra.T @ rb) / (2 * h)
                     for rk, ra, rb in zip(r, r_a, r_b, strict=True)])
    np.testing.assert_allclose(w_fd, vel[:, 3:], rtol=0, atol=1e-7)


def test_zero_is_the_straight_line_and_carries_what_it_carries(case_b):
    """x = 0 at the task's duration: the knots lie on CartesianPath.straight_line, and the
    waypoint task's MLCC equals the straight-line task's (same lambda_max and binding)."""
    sc, q, task, space = case_b
    x = np.zeros(space.dimension)
    x[-1] = -1.0
    traj = space.trajectory(x)
    line = CartesianPath.straight_line(space.start, task.ee_pose_des,
                                       TrapezoidalProfile(task.total_time, task.accel_time,
                                                          task.decel_time), task.dt)
    idx = np.rint(traj.times / task.dt).astype(int)
    np.testing.assert_allclose(traj.positions, line.position[idx], rtol=0, atol=1e-9)
    np.testing.assert_allclose(traj.velocities, line.velocity[idx], rtol=0, atol=1e-9)
    np.testing.assert_allclose(traj.rotations, line.rotation[idx], rtol=0, atol=1e-9)
    fit = topt.CandidateFitness((sc.system, task, sc.limits), q, space, sc.payload, sc.search)
    wp = evaluate_mlcc(fit.tracker(traj), sc.payload, sc.search)
    ref = evaluate_mlcc(TrajectoryTracker(sc.system, task, sc.limits), sc.payload, sc.search)
    assert wp.lambda_max == ref.lambda_max
    assert wp.binding.kind == ref.binding.kind


@pytest.mark.parametrize('field, value, words', [
    ('duration_min', 0.0, 'duration_min: must be finite and > 0'),
    ('duration_max', 10.0, 'duration_max: 10.0 s is below duration_min'),
    ('harmonics', 0, 'harmonics: must be an integer in [1, 8]'),
    ('max_deviation', math.nan, 'max_deviation: must be finite'),
    ('max_rotation_deviation', 4.0, 'max_rotation_deviation: must be in [0, pi]'),
    ('knots', 2, 'knots: must be an integer in [3, 201]'),
    ('accel_fraction', 0.7, 'accel_fraction: must be in (0, 0.5]'),
])
def test_bad_path_spaces_are_refused_naming_the_field(case_b, field, value, words):
    space = case_b[3]
    with pytest.raises(TaskError, match=words.replace('[', r'\[').replace(']', r'\]')
                       .replace('(', r'\(').replace(')', r'\)')):
        dataclasses.replace(space, **{field: value}).validated()


@pytest.mark.parametrize('kwargs, words', [
    ({'method': 'nelder'}, 'method: one of'),
    ({'budget': 0}, 'budget: must be an integer >= 1'),
    ({'budget': 2.5}, 'budget: must be an integer >= 1'),
    ({'seed': -1}, 'seed: must be an integer'),
    ({'sigma0': 0.0}, 'sigma0: must be in'),
    ({'population': -3}, 'population: must be an integer'),
])
def test_bad_search_settings_are_refused_naming_the_field(kwargs, words):
    with pytest.raises(ValueError, match=words):
        topt.TrajectorySearch(**kwargs).validated()
    with pytest.raises(ValueError, match='budget: 500 evaluations exceed the limit 100'):
        topt.TrajectorySearch(budget=500).validated(max_budget=100)


def test_a_waypoint_task_has_no_free_path(variant):
    sc = load_scenario('variant_waypoints')
    task = sc.task(sc.configuration('A'))
    with pytest.raises(TaskError, match='task.ee_trajectory: a point-to-point task'):
        topt.space_for_task(sc.system, task)


def test_incompetent_candidates_rank_by_how_far_they_get():
    class R:
        competent = False
        lambda_max = 0.0

        def __init__(self, t):
            self.binding = type('B', (), {'time': t})()
    assert topt.fitness_of(R(10.0), 100.0) > topt.fitness_of(R(90.0), 100.0) > 1.0
    assert topt.fitness_of(R(math.nan), 100.0) == 2.0


def test_optimized_path_beats_the_straight_line_and_reproduces_its_lambda(case_b):
    """Variant B is attitude-bound on the straight line at every duration (0.5725); a small
    CMA-ES budget finds a path that carries more.  Fed back through a fresh tracker the
    returned waypoint trajectory has exactly the reported lambda_max; at the straight line's
    lambda_max it disturbs the base less (the attitude ceiling moved, not only the timing)."""
    sc, q, task, space = case_b
    seen = []
    res = topt.optimize_trajectory((sc.system, task, sc.limits), q, space, sc.payload,
                                   sc.search,
                                   topt.TrajectorySearch(budget=40, seed=2, sigma0=0.15),
                                   callback=lambda e, lam, t: seen.append((e, lam)))
    assert res.evaluations == 40
    assert [e for e, _ in seen] == sorted(e for e, _ in seen)
    assert all(b >= a for (_, a), (_, b) in zip(seen, seen[1:], strict=False))
    assert res.straight.lambda_max == pytest.approx(0.57, abs=0.005)
    assert res.mlcc.lambda_max > res.straight_same_duration.lambda_max
    assert res.mlcc.lambda_max > res.straight.lambda_max
    assert res.gain > 1.0
    again = evaluate_mlcc(TrajectoryTracker(sc.system, dataclasses.replace(
        task, ee_trajectory=res.trajectory), sc.limits), sc.payload, sc.search)
    assert again.lambda_max == res.mlcc.lambda_max
    lam = res.straight_same_duration.lambda_max
    opt_run = TrajectoryTracker(sc.system, dataclasses.replace(
        task, ee_trajectory=res.trajectory), sc.limits).simulate(sc.payload, lam,
                                                                early_exit=False)
    line_run = topt._straight_tracker(topt.CandidateFitness(
        (sc.system, task, sc.limits), q, space, sc.payload, sc.search), space,
        res.duration).simulate(sc.payload, lam, early_exit=False)
    assert opt_run.phi_b_max < line_run.phi_b_max
    assert res.straight_same_duration.binding.kind == ConstraintKind.BASE_ATTITUDE


def test_same_seed_same_result_and_pso_too(case_b):
    sc, q, task, space = case_b
    small = dataclasses.replace(space, harmonics=1)
    runs = [topt.optimize_trajectory((sc.system, task, sc.limits), q, small, sc.payload,
                                     sc.search, topt.TrajectorySearch(method=m, budget=13,
                                                                      seed=5, population=6))
            for m in ('cma', 'cma', 'pso')]
    np.testing.assert_array_equal(runs[0].x_best, runs[1].x_best)
    assert runs[0].mlcc.lambda_max == runs[1].mlcc.lambda_max
    assert runs[2].evaluations == 13 and runs[2].mlcc.competent


def test_cancel_stops_within_one_evaluation(case_b):
    sc, q, task, space = case_b
    calls = []

    def cancel():
        calls.append(1)
        return len(calls) > 3
    res = topt.optimize_trajectory((sc.system, task, sc.limits), q, space, sc.payload,
                                   sc.search, topt.TrajectorySearch(budget=50), cancel=cancel)
    assert res.canceled and res.evaluations <= 3
    # the best so far gets its MLCC again within the final evaluations' grace (issue #31, R4:
    # optimization/stopping.py); on a loaded machine it may come back without it
    if res.mlcc is not None:
        assert res.mlcc.lambda_max == pytest.approx(0.57, abs=0.005)   # the straight line
    assert res.trajectory is not None and res.x_best.shape == (space.dimension,)
    with pytest.raises(EvaluationCanceled):
        SerialExecutor().map(abs, [1], lambda: True)


def test_process_pool_gives_the_serial_result(case_b):
    """Workers rebuild the system from the problem's source: the same optimum as serial, on a
    process pool and on a Dask cluster of worker processes (issue #21, item 5)."""
    from ffsm_analysis.scenario.parallel import DaskExecutor, ProcessExecutor
    from ffsm_analysis.scenario.problem import Problem

    sc, q, task, space = case_b
    small = dataclasses.replace(space, harmonics=1)
    fields = {f.name: getattr(task, f.name) for f in dataclasses.fields(task) if f.name != 'q_ini'}
    problem = Problem.of('variant_base_inertia', task=fields)
    st = topt.TrajectorySearch(budget=9, seed=4, population=4)
    serial = topt.optimize_trajectory(problem, q, small, sc.payload, sc.search, st)
    with ProcessExecutor(2, scenario='variant_base_inertia') as ex:
        pool = topt.optimize_trajectory(problem, q, small, sc.payload, sc.search, st, ex)
    np.testing.assert_array_equal(pool.x_best, serial.x_best)
    assert pool.mlcc.lambda_max == serial.mlcc.lambda_max
    assert pool.history == serial.history
    distributed = pytest.importorskip('distributed', reason='dask.distributed is not installed')
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        with DaskExecutor(cluster.scheduler_address) as ex:
            dask = topt.optimize_trajectory(problem, q, small, sc.payload, sc.search, st, ex)
    np.testing.assert_array_equal(dask.x_best, serial.x_best)
    assert dask.history == serial.history
