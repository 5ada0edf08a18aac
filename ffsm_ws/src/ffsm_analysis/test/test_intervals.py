"""Union-of-intervals logic of the load-carrying capacity analysis (Section 5.3)."""

import numpy as np
import pytest

from ffsm_analysis.study.intervals import (
    add_feasible_point,
    allowable_range,
    check_interval,
    cluster_values,
    contains,
    feasible_intervals,
    format_intervals,
    merge_intervals,
    total_length,
    union,
)

PAPER_ATTAINABLE = [(0.0753, 0.1098), (0.3882, 0.4543), (0.5895, 0.6103)]
PAPER_ALLOWABLE = [(0.0, 0.1098), (0.3882, 0.6103)]


def members(intervals, x):
    return np.array([any(lo <= xi <= hi for lo, hi in intervals) for xi in x])


def test_feasible_intervals_runs_of_samples():
    lam = np.linspace(0.0, 0.7, 8)
    ok = [False, True, True, False, True, False, True, True]
    assert feasible_intervals(lam, ok) == [(lam[1], lam[2]), (lam[4], lam[4]),
                                           (lam[6], lam[7])]
    assert feasible_intervals(lam, [False] * 8) == []
    assert feasible_intervals(lam, [True] * 8) == [(0.0, 0.7)]
    assert feasible_intervals(lam, np.array([1, 0, 0, 0, 0, 0, 0, 1])) == [(0.0, 0.0),
                                                                         (0.7, 0.7)]
    assert feasible_intervals([], []) == []


def test_feasible_intervals_against_membership():
    rng = np.random.default_rng(3)
    lam = np.sort(rng.uniform(0, 1, 200))
    ok = rng.uniform(size=200) < 0.6
    ivs = feasible_intervals(lam, ok)
    # every feasible sample is inside, every infeasible sample outside, and ends are samples
    assert np.array_equal(members(ivs, lam), ok)
    ends = {x for iv in ivs for x in iv}
    assert ends <= set(lam.tolist())


@pytest.mark.parametrize('lam, ok, name', [
    ([0.0, 0.1], [True], 'feasible'),
    ([0.0, 0.2, 0.1], [True, True, True], 'lambdas'),
    ([0.0, 0.0], [True, True], 'lambdas'),
    ([0.0, np.nan], [True, True], 'lambdas'),
    ([[0.0, 0.1]], [[True, True]], 'lambdas'),
    ([0.0, 0.1], [0.5, 1.0], 'feasible'),
    ('ab', [True, True], 'lambdas'),
])
def test_feasible_intervals_validation(lam, ok, name):
    with pytest.raises(ValueError, match=name):
        feasible_intervals(lam, ok)


def test_merge_and_union():
    assert merge_intervals([(0.5, 0.6), (0.0, 0.2), (0.1, 0.3)]) == [(0.0, 0.3), (0.5, 0.6)]
    assert merge_intervals([(0.0, 0.2), (0.2, 0.4)]) == [(0.0, 0.4)]        # touching
    assert merge_intervals([(0.0, 0.2), (0.25, 0.4)]) == [(0.0, 0.2), (0.25, 0.4)]
    assert merge_intervals([(0.0, 0.2), (0.25, 0.4)], gap=0.05) == [(0.0, 0.4)]
    assert merge_intervals([(0.1, 0.9), (0.2, 0.3)]) == [(0.1, 0.9)]        # nested
    assert merge_intervals([]) == []
    assert union([(0.0, 0.1)], [(0.3, 0.4)], [(0.05, 0.35)]) == [(0.0, 0.4)]


def test_union_against_membership():
    rng = np.random.default_rng(7)
    x = np.linspace(0.0, 1.0, 2001)
    for _ in range(20):
        a = np.sort(rng.uniform(0, 1, (6, 2)), axis=1)
        b = np.sort(rng.uniform(0, 1, (4, 2)), axis=1)
        u = union([tuple(r) for r in a], [tuple(r) for r in b])
        assert np.array_equal(members(u, x), members(a, x) | members(b, x))
        assert all(u[k][1] < u[k + 1][0] for k in range(len(u) - 1))       # disjoint, sorted


@pytest.mark.parametrize('args, name', [
    (([(0.0, 0.1), (0.3, 0.2)],), r'intervals\[1\]'),
    (([(0.0, np.inf)],), r'intervals\[0\]'),
    (([(0.0,)],), r'intervals\[0\]'),
    (([(0.0, 0.1)], -0.1), 'gap'),
    (([(0.0, 0.1)], 'x'), 'gap'),
])
def test_merge_validation(args, name):
    with pytest.raises(ValueError, match=name):
        merge_intervals(*args)


def test_cluster_values_reproduces_the_papers_three_intervals():
    rng = np.random.default_rng(0)
    values = np.concatenate([np.r_[lo, hi, rng.uniform(lo, hi, 40)]
                             for lo, hi in PAPER_ATTAINABLE])
    rng.shuffle(values)
    # the largest gap inside a cluster of 42 values is far below 0.02, the gaps between the
    # paper's intervals are 0.2784 and 0.1352
    assert cluster_values(values, gap=0.02) == PAPER_ATTAINABLE
    assert cluster_values(values, gap=0.2) == [(0.0753, 0.1098), (0.3882, 0.6103)]
    assert cluster_values(values, gap=0.3) == [(0.0753, 0.6103)]
    assert len(cluster_values(values, gap=0.0)) == np.unique(values).size
    assert cluster_values([0.3, 0.1, 0.3], gap=0.0) == [(0.1, 0.1), (0.3, 0.3)]
    assert cluster_values([], 0.1) == []
    assert cluster_values([0.5], 0.1) == [(0.5, 0.5)]
    assert format_intervals(PAPER_ATTAINABLE) == ('[0.0753, 0.1098] U [0.3882, 0.4543] U '
                                                  '[0.5895, 0.6103]')
    assert format_intervals([]) == 'empty'


def test_cluster_values_validation():
    with pytest.raises(ValueError, match='values'):
        cluster_values([0.1, np.nan], 0.1)
    with pytest.raises(ValueError, match='gap'):
        cluster_values([0.1], -1.0)


def test_allowable_range_reproduces_the_papers_range():
    # feasible sets of five configurations whose union is the paper's allowable range
    sets = [[(0.0, 0.0753)], [(0.0, 0.1098)], [(0.3882, 0.4543)], [(0.40, 0.6103)],
            [(0.5895, 0.6103)]]
    assert allowable_range(sets) == PAPER_ALLOWABLE
    assert contains(PAPER_ALLOWABLE, 0.2) is False
    assert contains(PAPER_ALLOWABLE, 0.5) and contains(PAPER_ALLOWABLE, 0.0)
    assert contains(PAPER_ALLOWABLE, 0.111, tolerance=0.002)
    assert total_length(PAPER_ALLOWABLE) == pytest.approx(0.1098 + 0.2221)
    assert allowable_range([]) == []
    with pytest.raises(ValueError, match='feasible_sets'):
        allowable_range([[(0.2, 0.1)]])
    with pytest.raises(ValueError, match='feasible_sets'):
        allowable_range('abc')
    with pytest.raises(ValueError, match=r'feasible_sets\[0\]'):
        allowable_range([3.0])


def test_grid_union_equals_or_of_masks():
    """Union of per-configuration grid intervals with a one-step gap = OR of the masks."""
    rng = np.random.default_rng(11)
    lam = np.linspace(0.0, 1.0, 51)
    step = lam[1] - lam[0]
    for _ in range(20):
        masks = rng.uniform(size=(5, lam.size)) < 0.3
        per_conf = [feasible_intervals(lam, m) for m in masks]
        assert allowable_range(per_conf, gap=step * (1 + 1e-9)) == feasible_intervals(
            lam, masks.any(axis=0))


def test_check_interval():
    assert check_interval([0, 1]) == (0.0, 1.0)
    with pytest.raises(ValueError, match='interval'):
        check_interval(None)


def test_add_feasible_point_refines_grid_ends():
    lam = np.linspace(0.0, 1.0, 11)
    ivs = [(0.0, 0.2), (0.5, 0.7)]
    assert add_feasible_point(lam, ivs, 0.1) == ivs                        # inside
    assert add_feasible_point(lam, ivs, 0.27) == [(0.0, 0.27), (0.5, 0.7)]  # cell above 0.2
    assert add_feasible_point(lam, ivs, 0.45) == [(0.0, 0.2), (0.45, 0.7)]  # cell below 0.5
    assert add_feasible_point(lam, ivs, 0.35) == [(0.0, 0.2), (0.35, 0.35), (0.5, 0.7)]
    assert add_feasible_point(lam, [], 0.57) == [(0.57, 0.57)]
    with pytest.raises(ValueError, match='value'):
        add_feasible_point(lam, ivs, np.nan)
    with pytest.raises(ValueError, match=r'intervals\[0\]'):
        add_feasible_point(lam, [(0.3, 0.1)], 0.2)
