"""Maximum-payload initial configuration by PSO (Section 4) on a shortened-cost task.

``dt = 1 s`` (instead of the 0.1 s control period) keeps the 80 s task and the constraint
behaviour but makes one MLCC ~0.05 s, so the swarm tests stay fast.
"""

import math

import numpy as np
import pytest

from ffsm_analysis.optimization.initial_configuration import (
    INCOMPETENT_MINIMIZE,
    SeedFitness,
    evaluate_seed,
    fitness_value,
    lambda_of_fitness,
    optimize_initial_configuration,
)
from ffsm_analysis.optimization.pso import PsoSettings
from ffsm_analysis.scenario.config import share_dir
from ffsm_analysis.scenario.parallel import ProcessExecutor, cached_scenario
from ffsm_analysis.scenario.problem import Problem

SCEN = 'variant_base_inertia'
FAST = {'dt': 1.0}
UNREACHABLE = {'ee_pose_ini': [100.0, 0.0, 0.0, 0.0, 0.0, 0.0], **FAST}
FAST_P = Problem.from_overrides(SCEN, FAST)
TINY = PsoSettings(particles=4, generations=2, seed=1, inertia_weight=0.729)


@pytest.fixture(scope='module')
def pool():
    with ProcessExecutor(2, scenario=SCEN) as ex:
        yield ex


@pytest.fixture(scope='module')
def serial_tiny():
    return optimize_initial_configuration(FAST_P, TINY)


@pytest.fixture
def weak_ik_scenario(tmp_path):
    """variant_base_inertia with 10 IK iterations: many seeds fail the IK."""
    p = tmp_path / 'weak_ik.yaml'
    base = share_dir() / 'config' / 'variant_base_inertia.yaml'
    p.write_text(f'inherit: {base}\nscenario: weak_ik\nik:\n  max_iterations: 10\n')
    return str(p)


def test_fitness_ranking():
    for minimize in (False, True):
        comp = fitness_value(True, True, 0.3, minimize)
        inc = fitness_value(True, False, 0.0, minimize)
        fail = fitness_value(False, False, 0.0, minimize)
        assert comp < inc < fail == math.inf
    assert fitness_value(True, True, 0.3, False) == -0.3                  # Eq. 24
    assert fitness_value(True, False, 0.0, True) == INCOMPETENT_MINIMIZE
    assert lambda_of_fitness(-0.0, False) == 0.0 and lambda_of_fitness(2.0, True) == 2.0
    assert math.isnan(lambda_of_fitness(INCOMPETENT_MINIMIZE, True))      # lambda_upper > 1 ok


def test_evaluate_seed_matches_eq24():
    q = cached_scenario(SCEN).configuration('A')
    e = evaluate_seed(FAST_P, False, q)
    assert e.ik_ok and e.mlcc_evaluations > 0 and 0 < e.lambda_max <= 1
    assert e.fitness == -e.lambda_max
    m = SeedFitness(FAST_P, True)(q)
    assert m.fitness == e.lambda_max == m.lambda_max


@pytest.mark.parametrize('minimize', [False, True])
def test_unreachable_target_gives_worst_fitness(minimize):
    q = cached_scenario(SCEN).configuration('A')
    far = Problem.from_overrides(SCEN, UNREACHABLE)
    e = evaluate_seed(far, minimize, q)
    assert not e.ik_ok and e.fitness == math.inf and e.mlcc_evaluations == 0
    r = optimize_initial_configuration(far, dict(particles=3, generations=2), minimize=minimize)
    assert r.ik_failures == 6 and r.q_ini_best is None and r.mlcc is None
    assert math.isnan(r.lambda_best) and all(math.isnan(h) for h in r.history)


def test_serial_run(serial_tiny):
    r = serial_tiny
    assert r.evaluations == 8 and r.generations_done == 2 and not r.canceled
    assert len(r.history) == 2 and r.history[1] >= r.history[0]
    assert r.mlcc is not None and r.mlcc.lambda_max == r.lambda_best == r.history[-1]
    assert r.fitness_best == -r.lambda_best and r.mlcc_evaluations > 0
    assert r.q_ini_best is not None and r.q_ini_best.shape == (7,)
    sc = cached_scenario(SCEN)
    assert np.all(r.q_r_best >= sc.system.q_min) and np.all(r.q_r_best <= sc.system.q_max)


def test_process_pool_identical_to_serial(serial_tiny, pool):
    r = optimize_initial_configuration(FAST_P, TINY, pool)
    assert r.history == serial_tiny.history
    assert np.array_equal(r.q_r_best, serial_tiny.q_r_best)
    assert np.array_equal(r.q_ini_best, serial_tiny.q_ini_best)
    assert r.mlcc_evaluations == serial_tiny.mlcc_evaluations


def test_dask_identical_to_serial(serial_tiny):
    distributed = pytest.importorskip('distributed', reason='dask.distributed is not installed')
    from ffsm_analysis.scenario.parallel import DaskExecutor

    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        with DaskExecutor(cluster.scheduler_address) as ex:
            assert ex.workers == 2
            xs = [(-1) ** i * i for i in range(23)]            # 8 chunks of 2-3, in order
            assert ex.map(abs, xs) == list(range(23))
            assert ex.map(abs, [-5]) == [5] and ex.map(abs, []) == []
            r = optimize_initial_configuration(FAST_P, TINY, ex)
    assert r.history == serial_tiny.history
    assert np.array_equal(r.q_r_best, serial_tiny.q_r_best)


def test_cancel_via_callback(pool):
    calls = []

    def cb(gen, lam, evals, elapsed):
        calls.append((gen, lam, evals))
        return True

    r = optimize_initial_configuration(FAST_P, dict(particles=4, generations=5), pool, cb)
    assert r.canceled and r.generations_done == 1 and r.evaluations == 4
    assert calls == [(1, r.history[0], 4)]
    assert r.lambda_best == r.history[0]


def test_contrast_run_never_returns_ik_failure(weak_ik_scenario, pool):
    st = dict(particles=6, generations=3, seed=2)
    weak = Problem.from_overrides(weak_ik_scenario, FAST)
    r = optimize_initial_configuration(weak, st, pool, minimize=True)
    assert r.minimize and r.ik_failures > 0
    assert r.q_ini_best is not None and r.mlcc is not None and r.mlcc.competent
    assert r.fitness_best == r.lambda_best < INCOMPETENT_MINIMIZE
    assert all(b <= a for a, b in zip(r.history[1:], r.history[2:], strict=False))
    mx = optimize_initial_configuration(weak, st, pool)
    assert mx.q_ini_best is not None and mx.lambda_best >= r.lambda_best


def test_cache_skips_identical_seeds():
    # One particle, no velocity (c = 0, chi = 0): every generation re-visits the same seed.
    st = PsoSettings(particles=1, generations=3, c1=0.0, c2=0.0, inertia_weight=0.0)
    r = optimize_initial_configuration(FAST_P, st)
    assert r.cache_hits == 2 and r.evaluations == 3
    assert len(set(r.history)) == 1


@pytest.mark.parametrize('kwargs, match', [
    (dict(settings={'particles': 0}), 'pso.particles'),
    (dict(bounds=([0.0] * 6, [1.0] * 6)), 'bounds'),
    (dict(bounds=([1.0] * 7, [0.0] * 7)), 'bounds'),
    (dict(overrides={'duration': 3.0}), 'task.duration'),
    (dict(overrides={'total_time': -1.0}), 'task.total_time')])
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        problem = Problem.from_overrides(SCEN, kwargs.pop('overrides', None))
        optimize_initial_configuration(problem, **kwargs)


def test_scenario_cache_is_per_thread():
    import threading

    main = cached_scenario(SCEN)
    assert cached_scenario(SCEN) is main
    other = []
    t = threading.Thread(target=lambda: other.append(cached_scenario(SCEN)))
    t.start()
    t.join()
    assert other[0] is not main and other[0].system is not main.system
