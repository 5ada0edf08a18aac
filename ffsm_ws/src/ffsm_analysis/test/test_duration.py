"""Payload vs duration (issue #21, item 1): time scaling, its invariants, minimum duration.

Independent evidence: the exact time-scaling laws of a free-floating system without gravity
(same joint path and base attitude; joint rates x 1/s; torques x 1/s^2, since every term of
``M qddot + C qdot`` is quadratic in time derivatives), checked sample by sample, and ordinary
tracking runs on both sides of a minimum duration.
"""

import dataclasses

import numpy as np
import pytest

from ffsm_analysis.capacity.duration import capacity_vs_duration, minimum_duration, time_scaled
from ffsm_analysis.motion.constraints import ConstraintKind
from ffsm_analysis.motion.redundancy import SCHEMES
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario


@pytest.fixture(scope='module')
def variant():
    return load_scenario('variant_base_inertia')


def _run(sc, task, lam=0.3):
    return TrajectoryTracker(sc.system, task, sc.limits).simulate(sc.payload, lam,
                                                                 early_exit=False)


@pytest.mark.parametrize('scheme', list(SCHEMES))
def test_time_scaling_keeps_the_joint_path_and_the_base_attitude(variant, scheme):
    """Twice the duration with twice the control period: the same samples q_k and Phi_b(t_k),
    rates halved, torques quartered -- for min_norm and every null-space scheme (each is
    homogeneous of degree 1 in the commanded twist)."""
    task = variant.task(variant.configuration('A'), redundancy=scheme, redundancy_gain=0.5)
    slow = dataclasses.replace(time_scaled(task, 2.0 * task.duration), dt=2.0 * task.dt)
    a, b = _run(variant, task), _run(variant, slow)
    assert a.times.size == b.times.size
    np.testing.assert_allclose(b.q, a.q, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(b.base_euler, a.base_euler, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(b.qdot, a.qdot / 2.0, rtol=0.0, atol=1e-12)
    scale = np.abs(a.tau).max()
    np.testing.assert_allclose(b.tau, a.tau / 4.0, rtol=0.0, atol=1e-9 * scale)


def test_closed_loop_rows_are_not_time_invariant(variant):
    """K e does not scale with the timing: the joint path changes (stated in duration.py)."""
    task = variant.task(variant.configuration('A'), feedback_gain=0.5)
    slow = dataclasses.replace(time_scaled(task, 2.0 * task.duration), dt=2.0 * task.dt)
    assert np.abs(_run(variant, slow).q - _run(variant, task).q).max() > 1e-6


def test_waypoint_timing_scales_too():
    sc = load_scenario('variant_waypoints')
    task = sc.task(sc.configuration('A'))
    slow = dataclasses.replace(time_scaled(task, 2.0 * task.duration), dt=2.0 * task.dt)
    assert slow.ee_trajectory.duration == pytest.approx(2.0 * task.ee_trajectory.duration)
    a, b = _run(sc, task, 0.2), _run(sc, slow, 0.2)
    np.testing.assert_allclose(b.q, a.q, rtol=0.0, atol=1e-10)


def test_capacity_grows_with_the_duration_until_the_attitude_binds(variant):
    """Variant B: rate-limited at short durations, then the path's attitude ceiling.

    Measured: 60 s 0.06 (rate), 70 s 0.40 (rate), 80 s 0.57, 120 s and 160 s 0.5725 (attitude).
    """
    task = variant.task(variant.configuration('B'))
    points = capacity_vs_duration(variant.system, task, variant.limits, variant.payload,
                                  [70.0, 80.0, 160.0], variant.search)
    lim = [{c.name: c.lambda_limit for c in p.result.family_limits} for p in points]
    assert [p.duration for p in points] == [70.0, 80.0, 160.0]
    for family in ('joint_rate', 'joint_torque'):      # the duration-dependent families
        assert lim[0][family] < lim[1][family] <= lim[2][family], family
    # The attitude family does not depend on the timing (up to the Euler step's O(dt / T)).
    att = [x['base_attitude'] for x in lim]
    assert max(att) - min(att) < 2e-3 and att[1] == pytest.approx(0.5728, abs=2e-4)
    assert points[0].result.binding.kind == ConstraintKind.JOINT_RATE
    assert points[2].result.binding.kind == ConstraintKind.BASE_ATTITUDE
    lams = [p.result.lambda_max for p in points]
    assert lams[0] < lams[1] <= lams[2] <= max(att) + 1e-12


def test_minimum_duration_is_feasible_and_one_period_less_is_not(variant):
    task = variant.task(variant.configuration('B'))
    r = minimum_duration(variant.system, task, variant.limits, variant.payload, 0.572, 30.0,
                         120.0)
    assert r.duration is not None and 70.0 < r.duration <= 80.0      # rate-bound at 70 s
    run = TrajectoryTracker(variant.system, time_scaled(task, r.duration), variant.limits)
    assert run.simulate(variant.payload, 0.572, early_exit=False).feasible
    shorter = TrajectoryTracker(variant.system, time_scaled(task, r.duration - task.dt),
                                variant.limits)
    v = shorter.simulate(variant.payload, 0.572, early_exit=False).violation
    assert v is not None and v.kind in (ConstraintKind.JOINT_RATE, ConstraintKind.JOINT_TORQUE)
    assert r.evaluations <= 12                                       # a bisection, not a scan
    # Above the attitude ceiling no duration helps: another path is needed.
    none = minimum_duration(variant.system, task, variant.limits, variant.payload, 0.58, 30.0,
                            400.0)
    assert none.duration is None and none.binding.kind == ConstraintKind.BASE_ATTITUDE


def test_a_few_sample_timing_is_refused_not_reported_feasible(variant):
    """A one-period trapezoid never moves (its only Euler step has zero rate: the end effector
    ends 4.7 m from the goal), so it is "feasible" for any payload; durations under MIN_STEPS
    control periods are refused."""
    from ffsm_analysis.capacity.duration import MIN_STEPS
    from ffsm_analysis.motion.trajectory import TaskError

    task = variant.task(variant.configuration('B'))
    short = TrajectoryTracker(variant.system, time_scaled(task, task.dt), variant.limits)
    run = short.simulate(variant.payload, 1.0, early_exit=False)
    assert run.feasible and run.ee_error[-1, 0] > 4.0                  # the artefact
    with pytest.raises(TaskError, match=f'at least {MIN_STEPS} are needed'):
        minimum_duration(variant.system, task, variant.limits, variant.payload, 0.3, task.dt,
                         120.0)
    with pytest.raises(TaskError, match='duration: 0.2 s is 2 control periods'):
        capacity_vs_duration(variant.system, task, variant.limits, variant.payload, [0.2])
