"""Trajectory tracking (Eqs. 10-13), constraints and MLCC against independent evidence."""

import math

import numpy as np
import pinocchio as pin
import pytest

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.capacity.reference import reference_mlcc, reference_run
from ffsm_analysis.motion.constraints import ConstraintKind
from ffsm_analysis.motion.estimates import base_rotation_estimate
from ffsm_analysis.motion.tracking import TrackingMode, TrajectoryTracker
from ffsm_analysis.motion.trajectory import CartesianPath, TaskError, TrapezoidalProfile
from ffsm_analysis.scenario.config import load_scenario

pytestmark = pytest.mark.golden          # cross-path comparisons (golden.py, issue #19)


@pytest.fixture(scope='module')
def variant():
    return load_scenario('variant_base_inertia')


@pytest.fixture(scope='module')
def paper():
    return load_scenario('paper')


def tracker(sc, conf='A', **kw):
    return TrajectoryTracker(sc.system, sc.task(sc.configuration(conf), **kw), sc.limits)


def test_trapezoid_profile_integrates_to_one():
    p = TrapezoidalProfile(80.0, 20.0, 20.0)
    t = np.linspace(0.0, 80.0, 80001)
    s, ds, dds = p.evaluate(t)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0)
    integral = np.sum(0.5 * (ds[1:] + ds[:-1]) * np.diff(t))   # trapezoid rule (numpy 1 and 2)
    assert integral == pytest.approx(1.0, abs=1e-9)
    assert np.allclose(np.gradient(s, t), ds, atol=1e-6)
    assert ds.max() == pytest.approx(1.0 / 60.0) and dds.max() == pytest.approx(1 / 1200.0)


def test_cartesian_path_velocity_is_derivative_of_pose():
    start = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 1.0), np.array([1.0, 2.0, 3.0]))
    goal = pin.SE3(pin.rpy.rpyToMatrix(-0.4, 0.5, 0.2), np.array([-1.0, 0.5, 4.0]))
    path = CartesianPath.straight_line(start, goal, TrapezoidalProfile(10.0, 3.0, 2.0), 0.001)
    i = 4000
    h = 0.001
    v_fd = (path.position[i + 1] - path.position[i - 1]) / (2 * h)
    w_fd = pin.log3(path.rotation[i + 1] @ path.rotation[i - 1].T) / (2 * h)
    assert np.allclose(v_fd, path.velocity[i, :3], atol=1e-8)
    assert np.allclose(w_fd, path.velocity[i, 3:], atol=1e-7)
    assert np.allclose(path.rotation[-1], goal.rotation) and path.samples == 10001


def test_open_loop_tracking_error_is_first_order_in_dt(variant):
    errs = {}
    for dt in (0.2, 0.1, 0.05):
        r = tracker(variant, dt=dt).simulate(variant.payload, 0.1, early_exit=False)
        assert r.feasible
        errs[dt] = r.ee_error[:, 0].max()
    # Forward-Euler integration of Eq. 11: the error halves with dt (first order).
    assert errs[0.1] / errs[0.2] == pytest.approx(0.5, abs=0.05)
    assert errs[0.05] / errs[0.1] == pytest.approx(0.5, abs=0.05)
    assert errs[0.1] < 1e-2          # 6.5 mm over a 4.7 m path at the paper's dt = 0.1 s


def test_closed_loop_correction_reduces_error(variant):
    r = tracker(variant, feedback_gain=1.0).simulate(variant.payload, 0.1, early_exit=False)
    assert r.ee_error[:, 0].max() < 5e-4 and r.ee_error[:, 1].max() < 5e-5


def _momentum_and_com_drift(sc, dt):
    sysm = sc.system
    r = tracker(sc, dt=dt).simulate(sc.payload, 0.3, early_exit=False)
    sysm.set_payload(sc.payload, 0.3)
    c0 = sysm.center_of_mass(np.r_[r.base[0], r.q[0]])
    p0 = sysm.ee_pose(np.r_[r.base[0], r.q[0]]).translation
    worst_h, worst_c, ee_motion = 0.0, 0.0, 0.0
    for i in range(0, r.times.size, 20):
        q = np.r_[r.base[i], r.q[i]]
        h = sysm.centroidal_momentum(q, np.r_[r.base_twist_local[i], r.qdot[i]])
        h_fixed = sysm.centroidal_momentum(q, np.r_[np.zeros(6), r.qdot[i]])
        if np.linalg.norm(h_fixed) > 0:
            worst_h = max(worst_h, np.linalg.norm(h) / np.linalg.norm(h_fixed))
        worst_c = max(worst_c, np.linalg.norm(sysm.center_of_mass(q) - c0))
        ee_motion = max(ee_motion, np.linalg.norm(sysm.ee_pose(q).translation - p0))
    sysm.set_payload(None)
    return worst_h, worst_c, ee_motion


def test_momentum_and_center_of_mass_conserved_along_path(variant):
    h1, c1, ee = _momentum_and_com_drift(variant, 0.1)
    h2, c2, _ = _momentum_and_com_drift(variant, 0.05)
    # Momentum (Pinocchio's centroidal momentum, a second formulation) is zero at every sample.
    assert h1 < 1e-9 and h2 < 1e-9
    # The CoM stays put up to the first-order drift of the Euler update (Eq. 11, 13).
    assert ee > 4.0 and c1 < 1e-3
    assert c2 / c1 == pytest.approx(0.5, abs=0.05)


def test_fast_loop_equals_reference_formulation(variant):
    tr = tracker(variant, 'B')
    r = tr.simulate(variant.payload, 0.3, early_exit=False)
    rec = reference_run(tr, variant.payload, 0.3)
    assert np.allclose(r.q, rec['q'], atol=1e-12)
    assert np.allclose(r.tau, rec['tau'], rtol=1e-9, atol=1e-8)
    assert np.allclose(r.base_euler, rec['euler'], atol=1e-12)


def test_mlcc_matches_reference_search(variant):
    tr = tracker(variant, 'B', dt=0.2)
    fast = evaluate_mlcc(tr, variant.payload, variant.search)
    assert fast.lambda_max == reference_mlcc(tr, variant.payload, variant.search)
    assert fast.competent and fast.converged
    # lambda_max is feasible and the next coarse step above is not.
    assert tr.simulate(variant.payload, fast.lambda_max, early_exit=False).feasible
    assert not tr.simulate(variant.payload, fast.lambda_max + 0.02, early_exit=False).feasible


def test_early_exit_reports_the_same_first_violation(variant):
    tr = tracker(variant)
    for lam in (0.3, 0.7, 1.0):
        a = tr.simulate(variant.payload, lam, early_exit=True).violation
        b = tr.simulate(variant.payload, lam, early_exit=False).violation
        assert (a.kind, a.index, a.time) == (b.kind, b.index, b.time)
        assert a.value == pytest.approx(b.value)


def test_base_attitude_agrees_with_momentum_estimate(variant, paper):
    # The path-only estimate (zero momentum with the rest's recoil, no IK) against the payload's
    # part of the simulated base rotation: rotation vector at lambda minus the one at lambda = 0.
    for sc, lams, tol in ((variant, (0.1, 0.6, 0.9), 0.02), (paper, (0.001, 0.005), 0.04)):
        for conf in ('A', 'B'):
            tr = tracker(sc, conf)
            arm_only = pin.log3(pin.XYZQUATToSE3(
                tr.simulate(None, 0.0, early_exit=False).base[-1]).rotation)
            for lam in lams:
                r = tr.simulate(sc.payload, lam, early_exit=False)
                assert r.complete
                part = np.linalg.norm(pin.log3(pin.XYZQUATToSE3(r.base[-1]).rotation) - arm_only)
                est = base_rotation_estimate(tr, sc.payload, lam)
                assert est == pytest.approx(part, rel=tol), (sc.name, conf, lam, part, est)
    # Without the recoil term (mu' = m_L) the estimate would read low by M_r / m = 0.81 at 0.6.
    tr = tracker(variant)
    assert math.degrees(base_rotation_estimate(tr, variant.payload, 0.6)) == pytest.approx(
        6.28, abs=0.01)
    assert math.degrees(base_rotation_estimate(tracker(paper), paper.payload, 0.6103)) == (
        pytest.approx(639.3, abs=0.5))


def test_printed_case_is_degenerate(paper):
    for conf in ('A', 'B'):
        res = evaluate_mlcc(tracker(paper, conf), paper.payload, paper.search)
        assert res.competent and res.lambda_max < 0.005
    # 5 deg of base attitude are exceeded already at lambda = 0.005 (150 kg).
    r = tracker(paper).simulate(paper.payload, 0.005, early_exit=False)
    assert math.degrees(r.phi_b_max) > 5.0


def test_position_tracking_modes(paper):
    sc = paper
    q = sc.configuration('A')
    start = sc.system.ee_pose_fixed_base(q)
    goal = pin.SE3(start.rotation, start.translation + np.array([0.2, -0.1, -0.3]))
    r2 = TrajectoryTracker(sc.system, sc.task(q, ee_pose_des=goal,
                                              mode=TrackingMode.POSITION_FIXED_BASE_ATTITUDE),
                           sc.limits).simulate(None, 0.0, early_exit=False)
    assert r2.feasible and np.abs(r2.base_euler).max() < 1e-12
    assert r2.ee_error[:, 0].max() < 1e-3
    # Mode 3: a base attitude profile the arm can produce (half the natural drift of mode 1).
    r1 = TrajectoryTracker(sc.system, sc.task(q, ee_pose_des=goal), sc.limits).simulate(
        None, 0.0, early_exit=False)
    target = pin.exp3(0.5 * pin.log3(pin.XYZQUATToSE3(r1.base[-1]).rotation))
    tr3 = TrajectoryTracker(sc.system, sc.task(
        q, ee_pose_des=goal, mode=TrackingMode.POSITION_BASE_ATTITUDE_PROFILE,
        base_attitude_final=target), sc.limits)
    r3 = tr3.simulate(None, 0.0, early_exit=False)
    assert r3.feasible and r3.ee_error[:, 0].max() < 1e-3
    for i in (200, 400, 800):
        rb = pin.XYZQUATToSE3(r3.base[i]).rotation
        assert np.linalg.norm(pin.log3(rb.T @ tr3.base_rot[i])) < 1e-5   # Euler drift


def test_incompetent_when_limits_too_tight(variant):
    lim = variant.limits.validated(7)
    lim.qdot_max = np.full(7, math.radians(0.1))
    tr = TrajectoryTracker(variant.system, variant.task(variant.configuration('A')), lim)
    res = evaluate_mlcc(tr, variant.payload, variant.search)
    assert not res.competent and res.lambda_max == 0.0
    assert res.binding.kind == ConstraintKind.JOINT_RATE


@pytest.mark.parametrize('kw,field', [
    ({'dt': 0.0}, 'control_period'), ({'dt': 0.3}, 'control_period'),
    ({'accel_time': 50.0, 'decel_time': 40.0}, 'accel_time'),
    ({'total_time': -1.0}, 'total_time'), ({'total_time': math.nan}, 'total_time'),
    ({'q_ini': np.zeros(3)}, 'q_ini'), ({'q_ini': np.full(7, math.nan)}, 'q_ini'),
    ({'mode': 9}, 'tracking_mode'), ({'feedback_gain': -1.0}, 'feedback_gain'),
])
def test_bad_tasks_name_the_field(variant, kw, field):
    with pytest.raises(TaskError, match=field):
        TrajectoryTracker(variant.system, variant.task(**kw), variant.limits)


def test_too_many_samples_is_rejected(variant):
    with pytest.raises(TaskError, match='control_period'):
        TrajectoryTracker(variant.system, variant.task(total_time=1e5, accel_time=10.0,
                                                       decel_time=10.0, dt=0.1), variant.limits)


def test_orientation_tracking_with_fixed_base_attitude(paper):
    sc = paper
    q = sc.configuration('A')
    start = sc.system.ee_pose_fixed_base(q)
    goal = pin.SE3(start.rotation @ pin.exp3(np.array([0.02, -0.01, 0.015])), start.translation)
    tr = TrajectoryTracker(sc.system, sc.task(q, ee_pose_des=goal, tracked='orientation',
                                              mode=TrackingMode.POSITION_FIXED_BASE_ATTITUDE),
                           sc.limits)
    r = tr.simulate(None, 0.0, early_exit=False)
    assert np.abs(r.base_euler).max() < 1e-12       # the base attitude is held
    assert r.ee_error[:, 1].max() < 1e-4            # orientation tracked (rad)
    assert r.ee_error[:, 0].max() > 1e-3            # position is free in this mode
    with pytest.raises(TaskError, match='tracked_quantity'):
        TrajectoryTracker(sc.system, sc.task(q, tracked='velocity'), sc.limits)


def test_nonzero_initial_momentum_is_conserved(variant):
    sysm = variant.system
    h0 = np.array([40.0, -20.0, 10.0, 3000.0, -1500.0, 800.0])     # [P (N s); L_G (N m s)]
    tr = tracker(variant, momentum=h0)
    r = tr.simulate(variant.payload, 0.1, early_exit=False)
    sysm.set_payload(variant.payload, 0.1)
    mass = sum(inertia.mass for inertia in sysm.model.inertias[1:])
    c0 = sysm.center_of_mass(np.r_[r.base[0], r.q[0]])
    for i in range(0, r.times.size, 100):
        q = np.r_[r.base[i], r.q[i]]
        h = sysm.centroidal_momentum(q, np.r_[r.base_twist_local[i], r.qdot[i]])
        assert np.allclose(h, h0, rtol=1e-9, atol=1e-9 * np.abs(h0).max())
    # The CoM drifts with P / m (first-order Euler error as in the zero-momentum case).
    c_end = sysm.center_of_mass(np.r_[r.base[-1], r.q[-1]])
    sysm.set_payload(None)
    assert np.linalg.norm(c_end - c0 - h0[:3] / mass * r.times[-1]) < 2e-3
    # The end effector still follows the commanded inertial path.
    assert r.ee_error[:, 0].max() < 2e-2
    plain = tracker(variant).simulate(variant.payload, 0.1, early_exit=False)
    assert not np.allclose(plain.q, r.q)            # the drift changes the joint path
    zero = tracker(variant, momentum=np.zeros(6)).simulate(variant.payload, 0.1,
                                                            early_exit=False)
    assert np.array_equal(zero.q, plain.q)
