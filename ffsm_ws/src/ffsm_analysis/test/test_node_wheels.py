"""Issue #22 through ROS: base_control, wheel limits, binding kinds, h_w in the motion."""

import time

from builtin_interfaces.msg import Duration
import numpy as np
import pytest
from ros_graph import call, ros_graph

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.constraints import ConstraintKind, ConstraintLimits
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario
from ffsm_msgs.msg import BindingConstraint, MlccResult
from ffsm_msgs.msg import ConstraintLimits as LimitsMsg
from ffsm_msgs.srv import EvaluateMlcc, PlanMotion

SCENARIO = 'variant_base_inertia'
DT = 1.0


@pytest.fixture(scope='module')
def sc():
    return load_scenario(SCENARIO)


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    with ros_graph(SCENARIO, tmp_path_factory.mktemp('wheels'), namespace='ffsm_wheels') as g:
        yield g


def _req(control='attitude_hold', **limits):
    req = EvaluateMlcc.Request(include_motion=True)
    req.task.named_configuration = 'B'
    req.task.control_period = Duration(sec=int(DT))
    req.task.base_control = control
    if limits:
        req.limits = [LimitsMsg(**limits)]
    return req


def _mlcc(ros, req):
    return call(ros, EvaluateMlcc, ros['ns'] + '/evaluate_mlcc', req).result


def test_held_base_with_a_wheel_limit_binds_on_the_wheels(ros, sc):
    q = sc.configuration('B')
    held = evaluate_mlcc(TrajectoryTracker(sc.system, sc.task(q, dt=DT,
                                                              base_control='attitude_hold'),
                                           sc.limits), sc.payload, sc.search)
    cap = [float(v) for v in 0.5 * held.wheel_momentum_peak]
    planner = ros['planner']
    published, rejected = planner.published, planner.rejected_results
    res = _mlcc(ros, _req(wheel_momentum_max=cap))
    assert res.error_code == 0, res.error_msg
    assert res.binding.kind == BindingConstraint.KIND_WHEEL_MOMENTUM == \
        ConstraintKind.WHEEL_MOMENTUM
    assert res.binding.kind_name == 'wheel_momentum' and res.binding.name in ('x_b', 'y_b', 'z_b')
    core = evaluate_mlcc(TrajectoryTracker(
        sc.system, sc.task(q, dt=DT, base_control='attitude_hold'),
        ConstraintLimits(**{**sc.limits.__dict__, 'wheel_momentum_max': cap})),
        sc.payload, sc.search)
    assert res.lambda_max == core.lambda_max
    np.testing.assert_allclose(res.wheel_momentum_peak, core.wheel_momentum_peak)
    assert np.all(np.asarray(res.wheel_momentum_peak) <= np.asarray(cap))
    assert 0.0 <= res.margins.wheel_momentum <= max(cap)
    assert res.margins.wheel_torque > 1e300                     # off: no limit
    h = np.asarray(res.motion.wheel_momentum).reshape(-1, 3)
    assert h.shape[0] == len(res.motion.joint_trajectory.points)
    np.testing.assert_allclose(np.abs(h).max(0), res.wheel_momentum_peak)
    np.testing.assert_allclose(res.motion.base_attitude_euler, 0.0, atol=1e-12)
    # The planner republishes it: bodies + wheels conserve momentum (plan_check with h_w).
    deadline = time.monotonic() + 30.0
    while planner.published == published and time.monotonic() < deadline:
        time.sleep(0.05)
    assert planner.published > published and planner.rejected_results == rejected


def test_free_floating_reports_no_wheels(ros):
    res = _mlcc(ros, _req(control=''))
    assert res.error_code == 0, res.error_msg
    assert list(res.wheel_momentum_peak) == [0.0, 0.0, 0.0]
    assert len(res.motion.wheel_momentum) == 0


def test_plan_motion_carries_the_wheel_momentum(ros):
    req = PlanMotion.Request(payload_lambda=0.3)
    req.task = _req(control='wheel_controller').task
    req.task.attitude_kp = 7.5e6 * 0.09
    req.task.attitude_kd = 2.0 * 0.3 * 7.5e6
    res = call(ros, PlanMotion, ros['ns'] + '/plan_motion', req)
    assert res.error_code == 0, res.error_msg
    h = np.asarray(res.motion.wheel_momentum).reshape(-1, 3)
    tw = np.asarray(res.motion.wheel_torque).reshape(-1, 3)
    assert h.shape == tw.shape and h.shape[0] == len(res.motion.joint_trajectory.points)
    assert np.max(np.abs(h)) > 100.0


@pytest.mark.parametrize('mutate, field', [
    (lambda r: setattr(r.task, 'base_control', 'magnetorquer'), 'task.base_control'),
    (lambda r: setattr(r.task, 'base_control', 'x' * 100000), 'task.base_control'),
    (lambda r: (setattr(r.task, 'base_control', 'wheel_controller'),
                setattr(r.task, 'attitude_kp', float('nan'))), 'task.attitude_kp'),
    (lambda r: (setattr(r.task, 'base_control', 'wheel_controller'),
                setattr(r.task, 'attitude_kd', -3.0)), 'task.attitude_kd'),
    (lambda r: setattr(r.task, 'wheel_torque_saturation', [1.0, float('inf'), -1.0]),
     'task.wheel_torque_saturation'),
    (lambda r: setattr(r.task, 'wheel_momentum_saturation', [1.0] * 1000),
     'task.wheel_momentum_saturation'),
    (lambda r: setattr(r.task, 'tracking_mode', 2), 'task.base_control'),
    (lambda r: setattr(r, 'limits', [LimitsMsg(wheel_momentum_max=[-1.0, 1.0, 1.0])]),
     'limits.wheel_momentum_max'),
    (lambda r: setattr(r, 'limits', [LimitsMsg(wheel_torque_max=[float('nan')] * 3)]),
     'limits.wheel_torque_max'),
    (lambda r: setattr(r, 'limits', [LimitsMsg(wheel_torque_max=[1.0] * 5000)]),
     'limits.wheel_torque_max'),
])
def test_bad_wheel_requests_are_refused_naming_the_field(ros, mutate, field):
    req = _req()
    mutate(req)
    res = _mlcc(ros, req)
    assert res.error_code == MlccResult.INVALID_REQUEST, res.error_msg
    assert field in res.error_msg and len(res.error_msg) < 400
    ok = _mlcc(ros, _req(control=''))                 # the node keeps serving
    assert ok.error_code == 0


def test_feasibility_reports_the_wheel_momentum(ros, sc):
    from ffsm_msgs.srv import CheckPayloadFeasibility

    req = CheckPayloadFeasibility.Request(payload_lambda=0.3)
    req.task = _req().task
    res = call(ros, CheckPayloadFeasibility, ros['ns'] + '/check_payload_feasibility', req).result
    assert res.error_code == 0, res.error_msg
    core = TrajectoryTracker(sc.system, sc.task(sc.configuration('B'), dt=DT,
                                                base_control='attitude_hold'),
                             sc.limits).simulate(sc.payload, 0.3, early_exit=False)
    np.testing.assert_allclose(res.wheel_momentum_peak, core.wheel_momentum_peak)
    assert min(res.wheel_momentum_peak) > 100.0 and res.phi_b_max < 1e-12
