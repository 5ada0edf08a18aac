"""Round-trip tests of every ffsm_msgs interface through rclpy serialization."""

import importlib

import numpy as np
import pytest

rclpy_serialization = pytest.importorskip(
    'rclpy.serialization', reason='rclpy is not installed (no ROS 2 environment)')
from rosidl_parser import definition  # noqa: E402

import ffsm_msgs.action  # noqa: E402
import ffsm_msgs.msg  # noqa: E402
import ffsm_msgs.srv  # noqa: E402

serialize_message = rclpy_serialization.serialize_message
deserialize_message = rclpy_serialization.deserialize_message

MESSAGES = [
    'BindingConstraint', 'ConstraintLimits', 'ConstraintMargins', 'FeasibilityResult',
    'InitialConfigurationResult', 'JointDescription', 'MlccResult', 'MotionPlan', 'PayloadSpec',
    'PsoSettings', 'SearchSettings', 'TaskDefinition',
]
SERVICES = [
    'CheckPayloadFeasibility', 'DescribeRobot', 'EvaluateMlcc', 'OptimizeInitialConfiguration',
    'PlanMotion', 'SolveInitialConfiguration',
]
ACTIONS = ['AnalyzeCapacity', 'ComputeAtlas', 'OptimizeInitialConfiguration']


def _all_types():
    types = [getattr(ffsm_msgs.msg, name) for name in MESSAGES]
    for name in SERVICES:
        srv = getattr(ffsm_msgs.srv, name)
        types += [srv.Request, srv.Response]
    for name in ACTIONS:
        action = getattr(ffsm_msgs.action, name)
        types += [action.Goal, action.Result, action.Feedback]
    return types


def _basic_value(typename, seed):
    if typename == 'boolean':
        return True
    if typename in ('float', 'double', 'long double'):
        return 0.25 + seed
    if typename == 'octet':
        return bytes([seed % 256])
    if typename in ('char', 'wchar'):
        return 'a' if typename == 'wchar' else seed % 128
    return seed % 100 + 1  # every integer type, signed or not


def _value(slot_type, seed):
    """Return a non-default value for a field of the given rosidl type."""
    if isinstance(slot_type, definition.BasicType):
        return _basic_value(slot_type.typename, seed)
    if isinstance(slot_type, definition.AbstractGenericString):
        return f'value_{seed}'
    if isinstance(slot_type, definition.NamespacedType):
        module = importlib.import_module('.'.join(slot_type.namespaces))
        return _filled(getattr(module, slot_type.name), seed)
    if isinstance(slot_type, definition.Array):
        size = slot_type.size
    elif isinstance(slot_type, definition.BoundedSequence):
        size = slot_type.maximum_size
    elif isinstance(slot_type, definition.UnboundedSequence):
        size = 2
    else:  # pragma: no cover - new rosidl type
        raise TypeError(f'unsupported field type {slot_type!r}')
    return [_value(slot_type.value_type, seed + i) for i in range(size)]


def _filled(cls, seed=1):
    """Construct cls with every field (recursively) set to a non-default value."""
    msg = cls()
    for i, (name, slot_type) in enumerate(
            zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES, strict=True)):
        setattr(msg, name, _value(slot_type, seed + i))
    return msg


def _fields_equal(a, b):
    for name in type(a).get_fields_and_field_types():
        va, vb = getattr(a, name), getattr(b, name)
        if isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
            if not np.array_equal(np.asarray(va), np.asarray(vb)):
                return False
        elif va != vb:
            return False
    return True


@pytest.mark.parametrize('cls', _all_types(), ids=lambda c: f'{c.__module__}.{c.__name__}')
def test_round_trip(cls):
    msg = _filled(cls)
    assert msg != cls(), 'filling the fields changed nothing'
    data = serialize_message(msg)
    back = deserialize_message(data, cls)
    assert back == msg
    assert _fields_equal(back, msg)


def test_evaluate_mlcc_request_round_trip():
    from geometry_msgs.msg import Pose

    req = ffsm_msgs.srv.EvaluateMlcc.Request()
    req.task.named_configuration = 'A'
    req.task.tracking_mode = ffsm_msgs.msg.TaskDefinition.MODE_POSITION_FIXED_BASE_ATTITUDE
    req.task.total_time.sec = 10
    req.task.ee_pose_des = [Pose()]
    req.task.ee_pose_des[0].position.x = 1.5
    payload = ffsm_msgs.msg.PayloadSpec(nominal_mass=200.0, coeff_x=[1.0, 0.0, 0.5])
    payload.principal_inertia.x = 10.0
    req.payload = [payload]
    req.search = [ffsm_msgs.msg.SearchSettings(initial_step=0.1, max_refinements=6,
                                               lambda_upper=1.0)]
    req.include_motion = True
    back = deserialize_message(serialize_message(req), ffsm_msgs.srv.EvaluateMlcc.Request)
    assert back == req
    assert back.task.ee_pose_des[0].position.x == 1.5
    assert list(back.payload[0].coeff_x) == [1.0, 0.0, 0.5]
    assert back.limits == []


def test_optimize_goal_round_trip():
    goal = ffsm_msgs.action.OptimizeInitialConfiguration.Goal()
    goal.task.q_seed = [0.1] * 7
    goal.pso = [ffsm_msgs.msg.PsoSettings(particles=20, generations=30, c1=2.0, c2=2.0,
                                          inertia_weight=0.7, seed=42, minimize=False,
                                          scheduler_address='')]
    back = deserialize_message(serialize_message(goal),
                               ffsm_msgs.action.OptimizeInitialConfiguration.Goal)
    assert back == goal
    assert back.pso[0].seed == 42


def test_constants():
    msg = ffsm_msgs.msg
    assert msg.TaskDefinition.MODE_DEFAULT == 0
    assert msg.TaskDefinition.MODE_POSITION_BASE_ATTITUDE_PROFILE == 3
    assert msg.BindingConstraint.KIND_SINGULARITY == 5
    for cls in (msg.MlccResult, msg.FeasibilityResult, msg.InitialConfigurationResult,
                ffsm_msgs.srv.SolveInitialConfiguration.Response,
                ffsm_msgs.srv.DescribeRobot.Response,
                ffsm_msgs.srv.PlanMotion.Response, ffsm_msgs.action.AnalyzeCapacity.Result):
        assert (cls.NONE, cls.INVALID_REQUEST, cls.IK_FAILED, cls.BUSY, cls.CANCELED,
                cls.INTERNAL_ERROR) == (0, 1, 2, 3, 4, 99)


def test_bounded_field_rejects_two_elements():
    from geometry_msgs.msg import Pose

    # With field checks on (ROS_PYTHON_CHECK_FIELDS=1 or check_fields=True) the setter rejects.
    checked = ffsm_msgs.msg.TaskDefinition(check_fields=True)
    with pytest.raises(AssertionError):
        checked.base_pose_ini = [Pose(), Pose()]
    # Jazzy disables setter checks by default; serialization still refuses the bound.
    unchecked = ffsm_msgs.msg.TaskDefinition(check_fields=False)
    unchecked.base_pose_ini = [Pose(), Pose()]
    with pytest.raises(Exception, match='(?i)serialize'):
        serialize_message(unchecked)
