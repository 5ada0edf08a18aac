"""Constraint families as objects and the extra kinds (the golden results: ``test_golden.py``)."""

import math

import numpy as np
import pinocchio as pin
import pytest

from ffsm_analysis.capacity.mlcc import check_feasibility, evaluate_mlcc
from ffsm_analysis.motion.constraints import (
    ConstraintKind,
    ConstraintLimits,
    LimitsError,
    index_name,
)
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario, parse_limits

pytestmark = pytest.mark.usefixtures('python_loop')   # see conftest.python_loop


@pytest.fixture(scope='module')
def scenarios():
    return {n: load_scenario(n) for n in ('paper', 'variant_base_inertia', 'smallsat_6dof')}


def test_families_follow_the_paper_order_and_extras_are_off_by_default(scenarios):
    lim = scenarios['paper'].limits
    assert [f.kind for f in lim.families()] == [
        ConstraintKind.JOINT_RATE, ConstraintKind.JOINT_ANGLE, ConstraintKind.BASE_ATTITUDE,
        ConstraintKind.JOINT_TORQUE]
    on = ConstraintLimits(**{**lim.__dict__, 'base_rate_max': 0.01,
                             'ee_position_error_max': 0.02}).validated(7)
    assert [f.name for f in on.families()][4:] == ['base_rate', 'ee_tracking_error']
    assert on.tol_base_rate == pytest.approx(1e-4)        # 1 % of the limit by default
    with pytest.raises(LimitsError, match='limits.base_rate_max'):
        ConstraintLimits(**{**lim.__dict__, 'base_rate_max': -1.0}).validated(7)
    assert index_name(ConstraintKind.BASE_ATTITUDE, 1, []) == 'beta_b (y)'
    assert index_name(ConstraintKind.EE_TRACKING_ERROR, 1, []) == 'orientation'
    assert index_name(ConstraintKind.SINGULARITY, -1, ['j']) == ''


def test_yaml_keys_of_the_new_kinds_in_degrees_and_si():
    lim = parse_limits({'base_rate_max_deg_s': 0.5, 'ee_position_error_max': 0.01,
                        'ee_orientation_error_max_deg': 1.0}, 7)
    assert lim.base_rate_max == pytest.approx(math.radians(0.5))
    assert lim.ee_position_error_max == 0.01
    assert lim.ee_orientation_error_max == pytest.approx(math.radians(1.0))


def _with(lim, **kw):
    return ConstraintLimits(**{**lim.__dict__, **kw})


def test_tight_base_rate_binds_and_reports_the_inertial_base_rate(scenarios):
    sc = scenarios['variant_base_inertia']
    q = sc.configuration('B')
    free = TrajectoryTracker(sc.system, sc.task(q), sc.limits).simulate(sc.payload, 0.3,
                                                                       early_exit=False)
    # Independent evidence: the inertial base angular velocity of Eq. 12 (rotated local twist).
    w_peak = float(np.linalg.norm(free.base_velocity()[:, 3:], axis=1).max())
    limit = 0.5 * w_peak
    tr = TrajectoryTracker(sc.system, sc.task(q), _with(sc.limits, base_rate_max=limit))
    res = check_feasibility(tr, sc.payload, 0.3)
    v = res.violation
    assert v.kind == ConstraintKind.BASE_RATE and v.limit == limit
    k = int(round(v.time / sc.task(q).dt))
    w = np.linalg.norm(free.base_velocity()[:, 3:], axis=1)
    assert v.value == pytest.approx(w[k], rel=1e-9)
    assert np.all(w[:k] <= limit) and w[k] > limit            # the first sample over the limit
    r = evaluate_mlcc(tr, sc.payload, sc.search)
    assert r.binding.kind == ConstraintKind.BASE_RATE
    assert r.lambda_max < evaluate_mlcc(TrajectoryTracker(sc.system, sc.task(q), sc.limits),
                                        sc.payload, sc.search).lambda_max
    assert np.linalg.norm(r.motion.base_velocity()[:, 3:], axis=1).max() <= limit


def test_ee_tracking_error_constraint_matches_forward_kinematics(scenarios):
    """Open-loop Eq. 10 drifts; the in-loop error equals FK of the recorded motion."""
    sc = scenarios['paper']
    q = sc.configuration('B')
    free = TrajectoryTracker(sc.system, sc.task(q), sc.limits)
    ref = free.tracking_error(free.simulate(None, 0.0, early_exit=False))  # FK afterwards
    limit = 0.5 * float(ref[:, 0].max())
    tr = TrajectoryTracker(sc.system, sc.task(q), _with(sc.limits, ee_position_error_max=limit))
    res = tr.simulate(None, 0.0, early_exit=False)
    np.testing.assert_allclose(res.ee_error, ref, rtol=1e-7, atol=1e-12)
    v = res.violation
    assert v.kind == ConstraintKind.EE_TRACKING_ERROR and v.index == 0
    k = int(round(v.time / sc.task(q).dt))
    assert np.all(ref[:k, 0] <= limit) and ref[k, 0] > limit
    assert v.value == pytest.approx(ref[k, 0], rel=1e-7)
    # Closed loop (K > 0) keeps the error far below the open-loop one: feasible.
    closed = TrajectoryTracker(sc.system, sc.task(q, feedback_gain=1.0),
                               _with(sc.limits, ee_position_error_max=limit))
    res_c = closed.simulate(None, 0.0, early_exit=False)
    assert res_c.violation is None or res_c.violation.kind != ConstraintKind.EE_TRACKING_ERROR


def test_block_checker_matches_a_per_sample_loop_with_all_kinds(scenarios):
    """The vectorized first violation equals a plain per-sample check in the stated order."""
    sc = scenarios['variant_base_inertia']
    q = sc.configuration('A')
    base = TrajectoryTracker(sc.system, sc.task(q), sc.limits).simulate(sc.payload, 0.5,
                                                                       early_exit=False)
    w = np.linalg.norm(base.base_velocity()[:, 3:], axis=1)
    for kw in ({}, {'base_rate_max': 0.7 * w.max()}, {'base_rate_max': 0.99 * w.max()},
               {'ee_orientation_error_max': 0.5 * base.ee_error[:, 1].max()}):
        lim = _with(sc.limits, **kw).validated(7)
        tr = TrajectoryTracker(sc.system, sc.task(q), lim)
        res = tr.simulate(sc.payload, 0.5, early_exit=True)
        full = tr.simulate(sc.payload, 0.5, early_exit=False)
        expect = None
        for j in range(full.times.size):
            checks = [(ConstraintKind.JOINT_RATE, np.abs(full.qdot[j]) - lim.qdot_max)]
            if j + 1 < full.times.size:
                qn = full.q[j + 1]
                checks += [(ConstraintKind.JOINT_ANGLE,
                            np.maximum(qn - lim.q_max, lim.q_min - qn)),
                           (ConstraintKind.BASE_ATTITUDE,
                            np.abs(full.base_euler[j + 1]) - lim.base_attitude_max)]
            t = full.tau[j]
            checks.append((ConstraintKind.JOINT_TORQUE,
                           np.maximum(t - lim.tau_max, lim.tau_min - t)))
            if lim.base_rate_max:
                checks.append((ConstraintKind.BASE_RATE, np.array([w[j] - lim.base_rate_max])))
            if lim.ee_orientation_error_max:
                e = full.ee_error[j]
                checks.append((ConstraintKind.EE_TRACKING_ERROR,
                               np.array([-1.0, e[1] - lim.ee_orientation_error_max])))
            hit = [(k, int(np.argmax(x))) for k, x in checks if np.any(x > 0.0)]
            if hit:
                expect = hit[0]
                break
        got = None if res.violation is None else (res.violation.kind, res.violation.index)
        assert got == expect, kw
        assert full.violation == res.violation


def test_pose_of_a_rotation_angle_is_log3_norm():
    from ffsm_analysis.motion.tracking import rotation_angle

    rng = np.random.default_rng(3)
    ra = np.array([pin.exp3(rng.normal(size=3)) for _ in range(20)])
    rb = np.array([r @ pin.exp3(s * rng.normal(size=3)) for r, s in
                   zip(ra, np.r_[np.zeros(2), np.logspace(-9, 0.49, 18)], strict=True)])
    ref = [np.linalg.norm(pin.log3(a @ b.T)) for a, b in zip(ra, rb, strict=True)]
    np.testing.assert_allclose(rotation_angle(ra, rb), ref, rtol=1e-9, atol=1e-15)
