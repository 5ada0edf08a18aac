"""Threshold-aware PSO evaluation (issue #32, item 1): exact, bit-identical to exhaustive.

The swarm only asks whether a particle beats its personal best, so a particle's MLCC search may
stop once the answer is known (``capacity.mlcc.repeated_line_search`` ``floor``/``ceiling``).
Evidence: the same swarm evaluated exhaustively on this machine (``prune=False``).
"""

import math

import numpy as np
import pytest

from ffsm_analysis.capacity.mlcc import Evaluation, SearchSettings, repeated_line_search
from ffsm_analysis.optimization.initial_configuration import (
    SeedFitness,
    _SwarmMap,
    optimize_initial_configuration,
)
from ffsm_analysis.optimization.pso import PsoSettings, particle_swarm
from ffsm_analysis.scenario.parallel import SerialExecutor
from ffsm_analysis.scenario.problem import Problem

FAST = {'dt': 1.0}
ST = PsoSettings(particles=8, generations=5, seed=1)


def _feasible_sets(rng):
    """Random feasible sets in [0, 1]: unions of up to three intervals (not only [0, c])."""
    for _ in range(300):
        cuts = np.sort(rng.random(2 * rng.integers(1, 4)))
        if rng.random() < 0.5:
            cuts[0] = 0.0
        yield [(float(a), float(b)) for a, b in zip(cuts[::2], cuts[1::2], strict=True)]


def _search(intervals, tol, **bounds):
    def evaluate(lam):
        ok = any(a <= lam <= b for a, b in intervals)
        near = ok and any(b - lam <= tol for a, b in intervals if a <= lam <= b)
        return Evaluation(lam, ok, near)
    return repeated_line_search(evaluate, SearchSettings(0.05, 8), **bounds)


def test_line_search_bounds_are_exact():
    rng = np.random.default_rng(0)
    pruned = 0
    for intervals in _feasible_sets(rng):
        tol = float(rng.choice([0.0, 1e-3, 1e-2]))
        full = _search(intervals, tol)
        for t in [*rng.random(4), 0.0, 1.0, full.lambda_max]:
            for key in ('floor', 'ceiling'):
                r = _search(intervals, tol, **{key: float(t)})
                if not r.pruned:        # the full search, evaluation for evaluation
                    assert [e.lam for e in r.trace] == [e.lam for e in full.trace]
                    assert (r.competent, r.lambda_max) == (full.competent, full.lambda_max)
                    continue
                pruned += 1
                assert len(r.trace) <= len(full.trace)
                assert [e.lam for e in r.trace] == [e.lam for e in full.trace][:len(r.trace)]
                if key == 'floor':      # the value (if any) lies below the bound <= floor
                    assert r.lambda_max <= t
                    assert (not full.competent or full.lambda_max < r.lambda_max
                            or (not r.trace and full.lambda_max <= r.lambda_max))
                else:                   # the value is >= the bound >= ceiling
                    assert r.lambda_max >= t and r.competent == bool(r.trace)
                    assert not r.trace or full.competent          # a feasible one was met
                    assert not full.competent or full.lambda_max >= r.lambda_max
    assert pruned > 300


class _Recorder:
    """``map_fn`` recording each generation's positions, thresholds and values."""

    takes_thresholds = True

    def __init__(self, inner):
        self.inner, self.calls = inner, []

    def __call__(self, fn, xs, thresholds=None):
        if thresholds is not None and self.inner.takes_thresholds:
            f = self.inner(fn, xs, thresholds)
        else:
            f = self.inner(fn, xs)
        self.calls.append((np.array(xs), None if thresholds is None else list(thresholds), f))
        return f


def _swarm(problem, minimize, prune):
    sc = problem.scenario()
    rec = _Recorder(_SwarmMap(SerialExecutor(), None, True, prune))
    r = particle_swarm(SeedFitness(problem.validate(), minimize), sc.system.q_min,
                       sc.system.q_max, ST, map_fn=rec)
    return r, rec


@pytest.mark.parametrize('scenario, minimize', [('variant_base_inertia', False),
                                                ('paper', False),
                                                ('variant_base_inertia', True)])
def test_swarm_trajectory_bit_identical(scenario, minimize):
    problem = Problem.from_overrides(scenario, FAST)
    ex_r, ex = _swarm(problem, minimize, prune=False)
    pr_r, pr = _swarm(problem, minimize, prune=True)
    assert len(ex.calls) == len(pr.calls) == ST.generations
    for (xa, ta, fa), (xb, tb, fb) in zip(ex.calls, pr.calls, strict=True):
        assert np.array_equal(xa, xb)                 # every generation's positions
        assert ta == tb                               # every personal best value
        for f_full, f_pr, t in zip(fa, fb, ta or [math.inf] * len(fa), strict=True):
            if f_full < t:                            # improving: the exact value
                assert f_pr == f_full
            else:                                     # not improving: a bound, still >= t
                assert f_pr >= t
    assert ex_r.history == pr_r.history
    assert np.array_equal(ex_r.x_best, pr_r.x_best) and ex_r.f_best == pr_r.f_best
    st_ex, st_pr = ex.inner.stats, pr.inner.stats
    assert st_pr['pruned'] > 0 and st_ex['pruned'] == 0
    assert st_pr['mlcc'] < st_ex['mlcc'] and st_pr['samples'] < st_ex['samples']
    assert st_pr['ik_fail'] == st_ex['ik_fail']


def test_optimize_prune_default_identical_result():
    problem = Problem.from_overrides('variant_base_inertia', FAST)
    st = PsoSettings(particles=6, generations=4, seed=3)
    a = optimize_initial_configuration(problem, st, prune=False)
    b = optimize_initial_configuration(problem, st)          # pruning is the default
    assert a.history == b.history and a.fitness_history == b.fitness_history
    assert np.array_equal(a.q_r_best, b.q_r_best) and np.array_equal(a.q_ini_best, b.q_ini_best)
    assert a.lambda_best == b.lambda_best == b.mlcc.lambda_max and not b.mlcc.pruned
    assert a.ik_failures == b.ik_failures and a.evaluations == b.evaluations
    assert b.pruned > 0 and a.pruned == 0
    assert b.mlcc_evaluations < a.mlcc_evaluations and 0 < b.samples < a.samples
