"""Capacity breakdown (issue #20, items 4-6): per-family limits, no fake binding, singularity.

Independent evidence: each family's limit is checked against an ordinary MLCC search (early-exit
runs, the compiled or block checker) on a tracker whose limits keep only that family, and by
running the ordinary tracker just below and above the limit; a singularity-bound capacity is
recognised by its insensitivity to the rate limit that nominally binds it.
"""

import dataclasses
import math

import numpy as np
import pytest

from ffsm_analysis.capacity.breakdown import (
    binding_family,
    evaluate_capacity,
    family_capacities,
    singular_values,
)
from ffsm_analysis.capacity.mlcc import SearchSettings, evaluate_mlcc
from ffsm_analysis.model.free_floating import LWA
from ffsm_analysis.motion.constraints import ConstraintKind
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario

N = 7
OFF = dict(q_min=np.full(N, -np.inf), q_max=np.full(N, np.inf), qdot_max=np.full(N, np.inf),
           tau_min=np.full(N, -np.inf), tau_max=np.full(N, np.inf),
           base_attitude_max=np.full(3, 1e3))


@pytest.fixture(scope='module')
def variant():
    return load_scenario('variant_base_inertia')


@pytest.fixture(scope='module')
def paper():
    return load_scenario('paper')


def tracker(sc, conf, limits=None):
    return TrajectoryTracker(sc.system, sc.task(sc.configuration(conf)), limits or sc.limits)


def only(limits, family):
    """The limits with every family but ``family`` switched off (infinite)."""
    keep = {'joint_rate': ('qdot_max',), 'joint_angle': ('q_min', 'q_max'),
            'base_attitude': ('base_attitude_max',), 'joint_torque': ('tau_min', 'tau_max')}
    return dataclasses.replace(limits, **{k: v for k, v in OFF.items()
                                          if k not in keep[family]})


@pytest.mark.parametrize('conf', ['A', 'B'])
def test_family_limits_equal_one_search_per_family(variant, conf):
    """Each limit: feasible just below, infeasible one finest step above, and the ordinary MLCC
    of a tracker with only that family lies within one Eq. 21 stop of it (it stops earlier)."""
    caps = {c.name: c for c in family_capacities(tracker(variant, conf), variant.payload,
                                                 variant.search)}
    assert set(caps) == {'joint_rate', 'joint_angle', 'base_attitude', 'joint_torque',
                         'singularity'}
    step = variant.search.initial_step * 2.0 ** -variant.search.max_refinements
    for name in ('joint_rate', 'base_attitude', 'joint_torque'):
        cap = caps[name]
        assert cap.binds, name
        tr = tracker(variant, conf, only(variant.limits, name))
        assert tr.simulate(variant.payload, cap.lambda_limit, early_exit=True).feasible
        above = tr.simulate(variant.payload, cap.lambda_limit + step, early_exit=True)
        assert not above.feasible and above.violation.kind == cap.kind, name
        assert above.violation.index == cap.index
        alone = evaluate_mlcc(tr, variant.payload, variant.search)
        assert alone.binding.kind == cap.kind
        assert alone.lambda_max <= cap.lambda_limit < alone.lambda_max + 0.02, name
    assert not caps['joint_angle'].binds and caps['joint_angle'].lambda_limit == 1.0
    assert math.isnan(caps['joint_angle'].time) and caps['joint_angle'].index == -1


def test_variant_b_is_attitude_bound(variant):
    """Torque alone allows 0.5748, the base attitude only 0.5728 (issue #20, item (c))."""
    r = evaluate_capacity(tracker(variant, 'B'), variant.payload, variant.search)
    caps = {c.name: c.lambda_limit for c in r.family_limits}
    assert caps['base_attitude'] == pytest.approx(0.5728, abs=2e-4)
    assert caps['joint_torque'] == pytest.approx(0.5748, abs=2e-4)
    assert r.binding.kind == ConstraintKind.BASE_ATTITUDE
    assert binding_family(r.family_limits).name == 'base_attitude'
    assert r.lambda_max <= min(caps.values())
    # The first violation in time at the next infeasible lambda is the torque: that was the
    # reported binding before (evaluate_mlcc keeps the paper's rule).
    assert evaluate_mlcc(tracker(variant, 'B'), variant.payload,
                         variant.search).binding.kind == ConstraintKind.JOINT_TORQUE
    assert 'base_attitude' in r.summary() and 'next: joint_torque' in r.summary()


def test_nothing_binds_is_reported_as_none(variant):
    """Unlimited but for a far attitude limit: feasible at lambda_upper, binding NONE."""
    lim = dataclasses.replace(variant.limits, **OFF)
    r = evaluate_capacity(tracker(variant, 'B', lim), variant.payload, variant.search)
    assert r.lambda_max == 1.0 and r.evaluations == 1
    assert r.binding.kind == ConstraintKind.NONE and r.binding.index == -1
    assert all(not c.binds for c in r.family_limits)
    assert 'no constraint binds up to lambda_upper 1' in r.summary()
    plain = evaluate_mlcc(tracker(variant, 'B', lim), variant.payload, variant.search)
    assert plain.binding.kind == ConstraintKind.NONE      # no made-up joint at t = 0


def test_capacity_beyond_nominal(variant):
    """lambda_upper > 1: variant B with only a 2000 N m torque limit carries > nominal.

    Its peak torque is 919 N m at lambda 1 and 2185 N m at lambda 2 (the run itself), so the
    capacity lies in (1, 2).
    """
    lim = only(variant.limits, 'joint_torque')
    lim = dataclasses.replace(lim, tau_min=np.full(N, -2e3), tau_max=np.full(N, 2e3))
    st = SearchSettings(initial_step=0.1, max_refinements=10, lambda_upper=5.0)
    variant.payload.check_up_to(5.0)
    r = evaluate_capacity(tracker(variant, 'B', lim), variant.payload, st)
    assert 1.0 < r.lambda_max < 2.0 and r.binding.kind == ConstraintKind.JOINT_TORQUE
    tr = tracker(variant, 'B', lim)
    assert tr.simulate(variant.payload, r.lambda_max, early_exit=False).feasible
    assert not tr.simulate(variant.payload, r.lambda_max + 0.1, early_exit=False).feasible
    assert r.payload_mass == pytest.approx(r.lambda_max * variant.payload.mass)


def test_payload_must_stay_physical_up_to_lambda_upper(variant):
    from ffsm_analysis.model.payload import Payload, PayloadError

    p = Payload(100.0, [10.0, 10.0, 10.0], [0.0, 0.0, 0.5],
                coefficients=([0.0, 1.0], [0.0, 1.0], [0.0, 2.0, -1.0]))   # c_z < 0 beyond 2
    p.check_up_to(2.0)
    with pytest.raises(PayloadError, match='lambda'):
        p.check_up_to(3.0)


def test_singular_values_match_numpy_on_the_generalized_jacobian(variant):
    tr = tracker(variant, 'A')
    res = tr.simulate(variant.payload, 0.2, early_exit=False)
    sv = singular_values(tr, res, variant.payload, 0.2)
    s = variant.system
    s.set_payload(variant.payload, 0.2)
    for i in (0, 400, 800):
        g = s.generalized_jacobian(np.r_[res.base[i], res.q[i]])     # second formulation
        assert sv[i] == pytest.approx(np.linalg.svd(g.j_star, compute_uv=False)[-1], rel=1e-9)
    assert LWA is not None


def test_singularity_bound_capacity(paper):
    """Paper arm, loose limits: the capacity ends where the arm runs into a singularity.

    sigma_min(J*) of the run just above lambda_max falls below 1e-2; the limit first reached is
    the joint rate, but a 5 x higher rate limit moves lambda_max by < 1 % (a genuine rate bound
    would scale): the result is reported as bound by the singularity, and the rows agree (the
    joint-rate row is marked singular, the singularity row binds at its limit; issue #35 F3).
    """
    out = {}
    for rate in (0.2, 1.0):
        lim = dataclasses.replace(paper.limits, base_attitude_max=np.full(3, 3.0),
                                  qdot_max=np.full(N, rate), tau_min=np.full(N, -1e6),
                                  tau_max=np.full(N, 1e6), q_min=np.full(N, -10.0),
                                  q_max=np.full(N, 10.0))
        out[rate] = evaluate_capacity(tracker(paper, 'A', lim), paper.payload, paper.search)
    lo, hi = out[0.2], out[1.0]
    assert hi.lambda_max == pytest.approx(lo.lambda_max, rel=1e-2)
    for r in (lo, hi):
        assert r.binding.kind == ConstraintKind.SINGULARITY and r.singularity.near_singular
        assert r.binding.value < r.binding.limit == 1e-2
        rows = {c.name: c for c in r.family_limits}
        assert rows['joint_rate'].singular and rows['joint_rate'].min_singular_value < 1e-2
        assert rows['singularity'].binds and rows['singularity'].singular
        assert rows['singularity'].lambda_limit == rows['joint_rate'].lambda_limit
        assert 'joint_rate' in rows['singularity'].label
        assert binding_family(r.family_limits).kind == ConstraintKind.SINGULARITY
        assert 'bound by singularity' in r.summary() and 'next: joint_rate' not in r.summary()
    # A well-conditioned result is not flagged (variant: sigma_min ~ 0.66).
    v = load_scenario('variant_base_inertia')
    r = evaluate_capacity(tracker(v, 'A'), v.payload, v.search)
    assert not r.singularity.near_singular and r.singularity.min_singular_value > 0.5
    assert r.binding.kind == ConstraintKind.JOINT_RATE
