"""Particle swarm optimizer (Eq. 25) and the order-preserving executors."""

import numpy as np
import pytest

from ffsm_analysis.optimization.pso import PsoSettings, particle_swarm
from ffsm_analysis.scenario.parallel import ProcessExecutor, SerialExecutor, make_executor


def sphere(x):
    return float(np.sum((x - 0.3) ** 2))


def rastrigin(x):
    return float(10.0 * x.size + np.sum(x ** 2 - 10.0 * np.cos(2.0 * np.pi * x)))


def rosenbrock(x):
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_sphere_5d(seed):
    r = particle_swarm(sphere, [-5] * 5, [5] * 5, PsoSettings(particles=30, generations=60,
                                                               seed=seed))
    assert np.linalg.norm(r.x_best - 0.3) < 0.05
    assert r.f_best == pytest.approx(sphere(r.x_best))


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_rastrigin_2d_global_minimum(seed):
    r = particle_swarm(rastrigin, [-5.12] * 2, [5.12] * 2,
                       PsoSettings(particles=30, generations=50, seed=seed))
    assert np.linalg.norm(r.x_best) < 0.02


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_rosenbrock_2d(seed):
    r = particle_swarm(rosenbrock, [-2, -2], [2, 2],
                       PsoSettings(particles=40, generations=80, seed=seed))
    assert np.linalg.norm(r.x_best - 1.0) < 0.05


def test_history_and_counts():
    st = PsoSettings(particles=7, generations=9, seed=3)
    r = particle_swarm(sphere, [-1, -1, -1], [1, 1, 1], st)
    assert len(r.history) == 9 == r.generations_done
    assert r.evaluations == 63
    assert all(b <= a for a, b in zip(r.history, r.history[1:], strict=False))
    assert r.history[-1] == r.f_best
    assert not r.canceled and r.wall_time > 0


def test_seeded_determinism():
    st = PsoSettings(particles=10, generations=15, seed=5)
    a = particle_swarm(rastrigin, [-5] * 3, [5] * 3, st)
    b = particle_swarm(rastrigin, [-5] * 3, [5] * 3, st)
    assert a.history == b.history and np.array_equal(a.x_best, b.x_best)
    c = particle_swarm(rastrigin, [-5] * 3, [5] * 3, PsoSettings(particles=10, generations=15,
                                                                 seed=6))
    assert c.history != a.history


def test_evaluation_order_does_not_matter():
    def reversed_map(fn, xs):
        out = [fn(x) for x in reversed(xs)]
        return out[::-1]

    st = PsoSettings(particles=8, generations=10, seed=2)
    a = particle_swarm(rastrigin, [-5] * 2, [5] * 2, st)
    b = particle_swarm(rastrigin, [-5] * 2, [5] * 2, st, map_fn=reversed_map)
    assert a.history == b.history and np.array_equal(a.x_best, b.x_best)


def test_paper_update_form_differs_but_works():
    std = particle_swarm(sphere, [-5] * 2, [5] * 2, PsoSettings(particles=20, generations=40))
    pap = particle_swarm(sphere, [-5] * 2, [5] * 2,
                         PsoSettings(particles=20, generations=40, update='paper'))
    assert pap.history != std.history
    assert np.linalg.norm(pap.x_best - 0.3) < 0.5


@pytest.mark.parametrize('boundary', ['clip', 'reflect'])
def test_optimum_on_the_boundary(boundary):
    lo, hi = np.array([1.0, -2.0, 0.5]), np.array([2.0, 3.0, 4.0])
    seen = []

    def f(x):
        seen.append(x.copy())
        return float(np.sum(x))

    r = particle_swarm(f, lo, hi, PsoSettings(particles=10, generations=30, boundary=boundary))
    xs = np.array(seen)
    assert np.all(xs >= lo) and np.all(xs <= hi)
    assert np.linalg.norm(r.x_best - lo) < (1e-9 if boundary == 'clip' else 0.1)


def test_constant_inertia_weight_and_nan_fitness():
    st = PsoSettings(particles=10, generations=20, inertia_weight=0.729)
    r = particle_swarm(lambda x: np.nan if x[0] > 0 else sphere(x), [-1, -1], [1, 1], st)
    assert r.x_best[0] <= 0 and np.isfinite(r.f_best)


def test_callback_cancels_after_current_generation():
    calls = []

    def cb(gen, best, evals, elapsed):
        calls.append((gen, best, evals, elapsed))
        return gen == 3

    r = particle_swarm(sphere, [-1, -1], [1, 1], PsoSettings(particles=5, generations=50),
                       callback=cb)
    assert r.canceled and r.generations_done == 3 and r.evaluations == 15
    assert [c[0] for c in calls] == [1, 2, 3] and [c[2] for c in calls] == [5, 10, 15]
    assert calls[-1][1] == r.f_best == r.history[-1]
    full = particle_swarm(sphere, [-1, -1], [1, 1], PsoSettings(particles=5, generations=3),
                          callback=lambda *a: True if a[0] == 3 else None)
    assert not full.canceled and full.generations_done == 3


@pytest.mark.parametrize('kwargs, field', [
    (dict(particles=0), 'particles'), (dict(generations=0), 'generations'),
    (dict(particles=2.5), 'particles'), (dict(c1=-1.0), 'c1'), (dict(c2=np.inf), 'c2'),
    (dict(inertia_weight=-0.1), 'inertia_weight'), (dict(inertia_weight=(0.9, 0.4, 0.1)),
                                                    'inertia_weight'),
    (dict(velocity_clamp=0.0), 'velocity_clamp'), (dict(update='printed'), 'update'),
    (dict(boundary='wrap'), 'boundary'), (dict(seed=-1), 'seed')])
def test_bad_settings_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f'pso.{field}'):
        particle_swarm(sphere, [0, 0], [1, 1], PsoSettings(**kwargs))


@pytest.mark.parametrize('lo, hi', [([0, 0], [1]), ([0, 1], [1, 1]), ([0, np.nan], [1, 1]),
                                    ([0, -np.inf], [1, 1]), ([], [])])
def test_bad_bounds(lo, hi):
    with pytest.raises(ValueError, match='bounds'):
        particle_swarm(sphere, lo, hi, PsoSettings(particles=2, generations=1))


def test_settings_from_dict():
    st = PsoSettings.from_dict({'particles': 5, 'inertia_weight': [0.8, 0.5]})
    assert st.particles == 5 and st.inertia_weight == (0.8, 0.5)
    assert st.weight(1) == pytest.approx(0.8) and st.weight(st.generations - 1) == 0.5
    with pytest.raises(ValueError, match='pso.swarm_size'):
        PsoSettings.from_dict({'swarm_size': 5})


def test_executors_and_factory():
    with SerialExecutor() as ex:
        assert ex.map(abs, [-1, 2, -3]) == [1, 2, 3]
    assert isinstance(make_executor(1), SerialExecutor)
    with pytest.raises(ValueError, match='workers'):
        make_executor(-1)
    with pytest.raises(ValueError, match='start_method'):
        ProcessExecutor(2, start_method='thread')


@pytest.mark.parametrize('start_method', ['spawn', 'fork'])
def test_process_executor_identical_to_serial(start_method):
    # np.linalg.norm: a picklable top-level function; minimum 0 at the origin inside the box.
    st = PsoSettings(particles=6, generations=8, seed=4)
    lo, hi = [-3, -1, -2], [5, 4, 1]
    serial = particle_swarm(np.linalg.norm, lo, hi, st)
    with ProcessExecutor(2, start_method=start_method) as ex:
        assert ex.map(abs, [-3, 1, -2, 5, -7]) == [3, 1, 2, 5, 7]
        par = particle_swarm(np.linalg.norm, lo, hi, st, map_fn=ex.map)
    assert par.history == serial.history and np.array_equal(par.x_best, serial.x_best)


def _blas_threads(_x=None):
    from threadpoolctl import threadpool_info

    return sorted({i['num_threads'] for i in threadpool_info() if i['user_api'] == 'blas'})


def test_evaluations_run_with_one_blas_thread():
    """Serial maps and pool workers evaluate with one BLAS thread; the caller's setting returns.

    Idle OpenBLAS threads spin after each call and take the cores from the other workers.
    """
    pytest.importorskip('threadpoolctl')
    import numpy.linalg  # noqa: F401  (BLAS loaded)

    before = _blas_threads()
    if before == [1]:
        pytest.skip('BLAS already runs one thread here: nothing to observe')
    with SerialExecutor() as ex:
        assert ex.map(_blas_threads, [0, 1]) == [[1], [1]]
    assert _blas_threads() == before
    with ProcessExecutor(2) as ex:
        assert ex.map(_blas_threads, [0, 1, 2]) == [[1], [1], [1]]
