"""Repeated line search of Section 3.3 on synthetic constraint functions."""

import numpy as np
import pytest

from ffsm_analysis.capacity.mlcc import Evaluation, SearchSettings, repeated_line_search


def synthetic(intervals, slope_tol=1e-3):
    """Feasible exactly on a union of closed intervals; S_2 = within slope_tol of an end."""
    calls = []

    def evaluate(lam):
        calls.append(lam)
        feas = any(lo <= lam <= hi for lo, hi in intervals)
        near = feas and any(abs(lam - hi) <= slope_tol for _, hi in intervals)
        return Evaluation(lam, feas, near)

    return evaluate, calls


def test_discontinuous_feasible_set_finds_upper_interval():
    evaluate, calls = synthetic([(0.0, 0.11), (0.39, 0.61)])
    res = repeated_line_search(evaluate, SearchSettings(0.02, 20))
    assert res.competent and res.converged
    assert 0.61 - 1e-3 <= res.lambda_max <= 0.61
    # D = 1 visits 1.00, 0.98, ..., 0.60 (21 points), then bisects inside [0.60, 0.62].
    assert calls[:21] == pytest.approx(np.round(1.0 - 0.02 * np.arange(21), 12))
    assert all(0.60 <= c < 0.62 for c in calls[21:])
    assert res.evaluations == len(calls)


def test_lower_interval_when_upper_infeasible():
    evaluate, _ = synthetic([(0.0, 0.11), (0.39, 0.385)])      # empty upper interval
    res = repeated_line_search(evaluate, SearchSettings(0.02, 20))
    assert 0.11 - 1e-3 <= res.lambda_max <= 0.11


def test_incompetent_when_nothing_feasible():
    evaluate, calls = synthetic([])
    res = repeated_line_search(evaluate, SearchSettings(0.02, 20))
    assert not res.competent
    assert res.lambda_max == 0.0 and res.best is None
    assert calls[-1] == 0.0 and len(calls) == 51


def test_full_payload_feasible_stops_at_once():
    evaluate, calls = synthetic([(0.0, 1.0)])
    res = repeated_line_search(evaluate, SearchSettings(0.02, 20))
    assert res.lambda_max == 1.0 and calls == [1.0]


def test_only_zero_feasible():
    evaluate, _ = synthetic([(0.0, 0.0)])
    res = repeated_line_search(evaluate, SearchSettings(0.02, 20))
    assert res.competent and res.lambda_max == 0.0


def test_island_narrower_than_step_is_missed():
    # The paper's caveat on a too-large step: an island between two grid points is skipped.
    evaluate, _ = synthetic([(0.0, 0.1), (0.505, 0.515)])
    res = repeated_line_search(evaluate, SearchSettings(0.02, 20))
    assert res.lambda_max == pytest.approx(0.1, abs=1e-3)
    res_fine = repeated_line_search(synthetic([(0.0, 0.1), (0.505, 0.515)])[0],
                                    SearchSettings(0.005, 20))
    assert res_fine.lambda_max == pytest.approx(0.515, abs=1e-3)


def test_refinement_budget_bounds_bracket():
    # S_2 never satisfied (a jump discontinuity at the boundary): stop after max_refinements.
    def evaluate(lam):
        return Evaluation(lam, lam <= 0.3333, False)

    res = repeated_line_search(evaluate, SearchSettings(0.02, 10))
    assert not res.converged and res.refinements == 10
    assert 0.3333 - 0.02 * 2 ** -10 <= res.lambda_max <= 0.3333


@pytest.mark.parametrize('field,value', [('initial_step', 0.0), ('initial_step', 2.0),
                                         ('max_refinements', -1), ('lambda_upper', 0.0)])
def test_bad_settings(field, value):
    kw = {'initial_step': 0.02, 'max_refinements': 10, 'lambda_upper': 1.0, field: value}
    with pytest.raises(ValueError, match=field):
        repeated_line_search(lambda lam: Evaluation(lam, True, True), SearchSettings(**kw))
