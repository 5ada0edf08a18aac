"""Time-optimal timing of a path at a payload (issue #21, item 2; ``time_optimal.py``).

Independent evidence: the free-floating inverse dynamics against finite differences of the
base twist (zero momentum kept), Pinocchio's forward dynamics (ABA) and the ordinary tracker's
torques; the timed motion against the ordinary tracker (every constraint, every control
period) and against the bisection over uniform time scalings (``duration.minimum_duration``);
optimality by the limits it saturates and by a slightly faster copy that fails.
"""

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from ffsm_analysis.capacity.duration import minimum_duration, time_scaled
from ffsm_analysis.capacity.mlcc import check_feasibility
from ffsm_analysis.capacity.time_optimal import (
    FreeFloatingDynamics,
    TimeOptimalSettings,
    time_optimal_timing,
)
from ffsm_analysis.motion.constraints import ConstraintKind
from ffsm_analysis.motion.tracking import TrackingMode, TrajectoryTracker
from ffsm_analysis.motion.trajectory import EeTrajectory, TaskError
from ffsm_analysis.scenario.config import load_scenario


@pytest.fixture(scope='module')
def variant():
    return load_scenario('variant_base_inertia')


@pytest.fixture(scope='module')
def dyn(variant):
    variant.system.set_payload(variant.payload, 0.4)
    return FreeFloatingDynamics(variant.system)


@pytest.fixture(scope='module')
def optimal_a(variant):
    """Variant A at lambda 0.2: bound by the 1 deg/s rate at the nominal 80 s trapezoid."""
    task = variant.task(variant.configuration('A'))
    return task, time_optimal_timing(variant.system, task, variant.limits, variant.payload, 0.2)


def _state(rng, n):
    return rng.uniform(-1.0, 1.0, n), rng.normal(0.0, 0.02, n), rng.normal(0.0, 0.005, n)


def test_inverse_dynamics_has_the_second_order_form_toppra_assumes(variant, dyn):
    """tau(q, qd, qdd) = A(q) qdd + qd^T B(q) qd: affine in qdd, quadratic-homogeneous in qd,
    zero at rest (no gravity, zero momentum).  Tolerance: rounding of M and h (1e-12 of scale)."""
    rng = np.random.default_rng(3)
    n = dyn.n
    for _ in range(4):
        q, qd, qdd = _state(rng, n)
        full = dyn.torque(q, qd, qdd)
        scale = np.abs(full).max()
        zero = np.zeros(n)
        np.testing.assert_allclose(dyn.torque(q, zero, zero), 0.0, atol=1e-14)
        np.testing.assert_allclose(full, dyn.torque(q, zero, qdd) + dyn.torque(q, qd, zero),
                                   atol=1e-12 * scale)
        np.testing.assert_allclose(dyn.torque(q, zero, 3.0 * qdd), 3.0 * dyn.torque(q, zero, qdd),
                                   atol=1e-12 * scale)
        for c in (-2.0, 0.5, 7.0):
            np.testing.assert_allclose(dyn.torque(q, c * qd, zero),
                                       c * c * dyn.torque(q, qd, zero), atol=1e-12 * scale * c * c)
            np.testing.assert_allclose(dyn.base_rate_squared(q, c * qd),
                                       c * c * dyn.base_rate_squared(q, qd), rtol=1e-12)


def test_base_motion_keeps_zero_momentum_finite_differences_and_aba(variant, dyn):
    """Along q(t) = q + qd t + qdd t^2 / 2: the base twist from Eq. 2 differentiated by central
    differences is the base acceleration the inverse dynamics solved for (O(h^2) = 1e-8 relative
    with h = 1e-3 s); the momentum stays zero; ABA with the torques returns qdd."""
    sysm = variant.system
    rng = np.random.default_rng(5)
    q, qd, qdd = _state(rng, dyn.n)

    def twist(t):
        return dyn.base_twist_local(q + qd * t + 0.5 * qdd * t * t, qd + qdd * t)

    h = 1e-3
    a_fd = (twist(h) - twist(-h)) / (2.0 * h)
    full = sysm.configuration(q)
    v = np.r_[twist(0.0), qd]
    tau, a_b = sysm.inverse_dynamics(full, v, qdd)
    np.testing.assert_allclose(a_b, a_fd, atol=1e-6 * np.abs(a_fd).max())
    np.testing.assert_allclose(dyn.torque(q, qd, qdd), tau, rtol=1e-12)
    assert np.abs(sysm.centroidal_momentum(full, v)).max() < 1e-9
    acc = pin.aba(sysm.model, sysm.data, full, v, np.r_[np.zeros(6), tau])
    np.testing.assert_allclose(acc[6:], qdd, atol=1e-9 * np.abs(qdd).max())


def test_inverse_dynamics_matches_the_trackers_torques(variant):
    """The tracker's torque at each sample, at its own (q, qdot, qddot) and base pose: the same
    values from FreeFloatingDynamics (base at the identity: no gravity, no base-pose term)."""
    lam = 0.3
    task = variant.task(variant.configuration('B'))
    run = TrajectoryTracker(variant.system, task, variant.limits).simulate(
        variant.payload, lam, early_exit=False)
    variant.system.set_payload(variant.payload, lam)
    d = FreeFloatingDynamics(variant.system)
    scale = np.abs(run.tau).max()
    for i in range(1, run.times.size, 97):
        np.testing.assert_allclose(d.torque(run.q[i], run.qdot[i], run.qddot[i]), run.tau[i],
                                   atol=1e-9 * scale)
        w = np.linalg.norm(run.base_twist_local[i, 3:])
        assert math.sqrt(d.base_rate_squared(run.q[i], run.qdot[i])[0]) == pytest.approx(
            w, rel=1e-9, abs=1e-15)


def test_optimal_timing_passes_the_ordinary_tracker_and_beats_uniform_scaling(variant,
                                                                              optimal_a):
    task, r = optimal_a
    assert r.feasible and r.violation is None and r.trajectory is not None
    assert r.duration == pytest.approx(round(r.duration / task.dt) * task.dt, abs=1e-9)
    assert r.topp_duration <= r.duration < r.topp_duration + task.dt
    # An independent check: a new tracker on the returned timing, every family, full run.
    timed = r.task(task)
    run = check_feasibility(TrajectoryTracker(variant.system, timed, variant.limits),
                            variant.payload, 0.2)
    assert run.feasible and run.complete
    # The same geometric path: the timed run's end effector ends at the task's goal.
    end = variant.system.ee_pose(np.r_[run.base[-1], run.q[-1]])
    assert np.linalg.norm(end.translation - task.ee_pose_des.translation) < 1e-2
    uniform = minimum_duration(variant.system, task, variant.limits, variant.payload, 0.2, 10.0,
                               200.0)
    # Measured 51.2 s against 76.7 s: the trapezoid wastes its cruise below the rate limit.
    assert uniform.duration is not None and r.duration <= uniform.duration
    assert r.duration < 0.8 * uniform.duration


def test_optimal_timing_saturates_a_limit_everywhere(variant, optimal_a):
    """Bang-bang evidence: along the optimal timing some rate or torque is within 3 % of its
    (tightened) limit at almost every grid point and tracker sample, and 3 % faster fails."""
    task, r = optimal_a
    assert np.mean(r.grid['utilization'] >= r.safety - 0.03) > 0.95
    lim = variant.limits
    ck = r.check
    u = np.maximum(np.max(np.abs(ck.qdot) / lim.qdot_max, axis=1),
                   np.max(np.where(ck.tau >= 0.0, ck.tau / lim.tau_max, ck.tau / lim.tau_min),
                          axis=1))
    assert np.mean(u >= r.safety - 0.03) > 0.95 and u.max() <= 1.0
    faster = time_scaled(r.task(task), round(0.97 * r.duration / task.dt) * task.dt)
    v = TrajectoryTracker(variant.system, faster, variant.limits).simulate(
        variant.payload, 0.2, early_exit=False).violation
    assert v is not None and v.kind in (ConstraintKind.JOINT_RATE, ConstraintKind.JOINT_TORQUE)


def test_waypoint_path_and_base_rate_limit():
    """variant_waypoints B (torque-bound) with a base-rate limit that binds: the timing holds
    every family in the ordinary tracker and is no longer than the best uniform scaling."""
    sc = load_scenario('variant_waypoints')
    task = sc.task(sc.configuration('B'))
    free = time_optimal_timing(sc.system, task, sc.limits, sc.payload, 0.3)
    assert free.feasible
    w_peak = float(free.check.base_rate.max())
    limits = dataclasses.replace(sc.limits, base_rate_max=0.7 * w_peak).validated(sc.system.n)
    r = time_optimal_timing(sc.system, task, limits, sc.payload, 0.3)
    assert r.feasible and r.check.base_rate.max() <= limits.base_rate_max
    assert r.duration > free.duration                     # the new limit costs time
    uniform = minimum_duration(sc.system, task, limits, sc.payload, 0.3, 10.0, 400.0)
    assert uniform.duration is not None and r.duration <= uniform.duration


def test_path_invariant_violation_is_reported_not_timed(variant):
    """Above the attitude ceiling (0.5725 on B) no timing helps: no trajectory, the attitude."""
    task = variant.task(variant.configuration('B'))
    r = time_optimal_timing(variant.system, task, variant.limits, variant.payload, 0.6)
    assert not r.feasible and r.trajectory is None and r.duration is None
    assert r.violation.kind == ConstraintKind.BASE_ATTITUDE and 'no timing helps' in r.reason


@pytest.mark.parametrize('lam', [-0.1, math.nan, math.inf])
def test_bad_lambda_is_refused(variant, lam):
    task = variant.task(variant.configuration('A'))
    with pytest.raises(TaskError, match='payload_lambda'):
        time_optimal_timing(variant.system, task, variant.limits, variant.payload, lam)


def test_bad_inputs_are_refused_naming_the_field(variant):
    sysm, lim, pl = variant.system, variant.limits, variant.payload
    task = variant.task(variant.configuration('A'))
    start = sysm.ee_pose(sysm.configuration(task.q_ini, task.base_pose_ini))
    with pytest.raises(TaskError, match='task.ee_pose_des: the path is empty'):
        time_optimal_timing(sysm, dataclasses.replace(task, ee_pose_des=start), lim, pl, 0.1)
    still = EeTrajectory.from_poses([0.0, 40.0, 80.0], [start, start, start])
    with pytest.raises(TaskError, match='task.ee_trajectory: the path is empty'):
        time_optimal_timing(sysm, dataclasses.replace(task, ee_trajectory=still), lim, pl, 0.1)
    with pytest.raises(TaskError, match='task.ee_trajectory: needs at least 2 points'):
        EeTrajectory.from_poses([0.0], [start])
    for settings, field in ((TimeOptimalSettings(grid_points=3), 'grid_points'),
                            (TimeOptimalSettings(safety=1.5), 'safety')):
        with pytest.raises(TaskError, match=field):
            time_optimal_timing(sysm, task, lim, pl, 0.1, settings)
    with pytest.raises(TaskError, match='task.feedback_gain'):
        time_optimal_timing(sysm, dataclasses.replace(task, feedback_gain=0.5), lim, pl, 0.1)
    with pytest.raises(TaskError, match="task.base_control: .* got 'attitude_hold'"):
        time_optimal_timing(sysm, dataclasses.replace(task, base_control='attitude_hold'), lim,
                            pl, 0.1)
    with pytest.raises(TaskError, match='task.mode'):
        time_optimal_timing(sysm, dataclasses.replace(
            task, mode=TrackingMode.POSITION_BASE_ATTITUDE_PROFILE), lim, pl, 0.1)
    with pytest.raises(TaskError, match='task.momentum'):
        time_optimal_timing(sysm, dataclasses.replace(task, momentum=np.ones(6)), lim, pl, 0.1)
    loose = dataclasses.replace(lim, tau_max=np.full(sysm.n, np.inf))
    with pytest.raises(TaskError, match='limits.tau_min/tau_max'):
        time_optimal_timing(sysm, task, loose, pl, 0.1)
