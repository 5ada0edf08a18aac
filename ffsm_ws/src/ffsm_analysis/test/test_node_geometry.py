"""Through ROS: the collision scene and the clearance family (issue #30).

Independent evidence: the core called directly on a separately loaded scenario (the same
binding, pair and distances), and the scene's own geometry for the markers.
"""

from builtin_interfaces.msg import Duration
import numpy as np
import pytest
from ros_graph import call, ros_graph

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario
from ffsm_msgs.msg import BindingConstraint, ConstraintLimits, FamilyLimit, PayloadSpec
from ffsm_msgs.srv import DescribeRobot, EvaluateMlcc, PlanMotion

NS = 'ffsm_geometry'


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    # variant_base_inertia with the body given as node parameters: variant_clearance's cube
    with ros_graph('variant_base_inertia', tmp_path_factory.mktemp('geometry'), namespace=NS,
                   shared={'spacecraft_body_shape': 'box',
                           'spacecraft_body_size': [4.0, 4.0, 4.0]}) as graph:
        yield graph


@pytest.fixture(scope='module')
def core():
    return load_scenario('variant_clearance')


def _mlcc(ros, limits=None, payload=None):
    req = EvaluateMlcc.Request()
    req.task.named_configuration = 'B'
    if limits is not None:
        req.limits = [limits]
    if payload is not None:
        req.payload = [payload]
    return call(ros, EvaluateMlcc, f'/{NS}/evaluate_mlcc', req, timeout=300).result


def test_clearance_through_family_limits_binds_with_its_pair(ros, core):
    res = _mlcc(ros, ConstraintLimits(family_limits=[FamilyLimit(name='clearance_min',
                                                                 values=[0.05])]))
    assert res.error_code == 0, res.error_msg
    assert res.binding.kind == BindingConstraint.KIND_CLEARANCE == 10
    assert res.binding.kind_name == 'clearance' and res.binding.name == 'link3 | spacecraft'
    want = evaluate_mlcc(TrajectoryTracker(core.system, core.task(core.configuration('B')),
                                           core.limits), core.payload, core.search)
    assert res.lambda_max == pytest.approx(want.lambda_max)
    rows = {c.kind_name: c for c in res.family_limits}
    assert rows['clearance'].binds and rows['clearance'].name == 'link3 | spacecraft'
    assert 'clearance link3 | spacecraft' in res.summary
    off = _mlcc(ros)                                  # the node's limits: clearance off
    assert off.lambda_max == pytest.approx(0.57, abs=0.005)
    assert 'clearance' not in {c.kind_name for c in off.family_limits}


@pytest.mark.parametrize('values, field', [([0.1, 0.2], 'family_limits[0].values'),
                                           ([float('nan')], 'family_limits[0].values')])
def test_bad_clearance_limits_name_the_field(ros, values, field):
    res = _mlcc(ros, ConstraintLimits(family_limits=[FamilyLimit(name='clearance_min',
                                                                 values=values)]))
    assert res.error_code == res.INVALID_REQUEST and field in res.error_msg, res.error_msg


def test_describe_robot_shows_the_scene_and_the_closest_pairs(ros, core):
    res = call(ros, DescribeRobot, f'/{NS}/describe_robot', DescribeRobot.Request())
    assert res.error_code == 0, res.error_msg
    scene = core.system.geometry
    assert list(res.collision_objects) == scene.describe()
    assert [p.split(' (')[0] for p in res.collision_pairs] == scene.pair_names
    assert 'link3 | spacecraft (arm-spacecraft)' in res.collision_pairs
    assert list(res.named_configurations) == ['A', 'B']
    for name, d, pair in zip(res.named_configurations, res.named_min_clearance,
                             res.named_min_clearance_pair, strict=True):
        q = core.system.configuration(core.configuration(name), core.base_pose_ini)
        want = scene.closest(core.system.model, core.system.model.createData(),
                             scene.create_data(), q)
        assert d == pytest.approx(want[0]) and pair == want[1]


def test_payload_shape_in_a_request_and_bad_shapes(ros):
    """A 0.5 m ball at the payload CoM adds payload pairs; a request naming a bad shape is
    refused naming the field."""
    ok = _mlcc(ros, ConstraintLimits(family_limits=[FamilyLimit(name='clearance_min',
                                                                values=[-10.0])]),
               PayloadSpec(shape_type='sphere', shape_size=[0.5]))
    assert ok.error_code == 0, ok.error_msg
    for spec, field in ((PayloadSpec(shape_type='cube', shape_size=[1.0]), 'shape_type'),
                        (PayloadSpec(shape_type='box', shape_size=[1.0, 2.0]), 'shape_size'),
                        (PayloadSpec(shape_type='sphere', shape_size=[1e6]), 'shape_size')):
        bad = _mlcc(ros, payload=spec)
        assert bad.error_code == bad.INVALID_REQUEST and field in bad.error_msg, bad.error_msg


def test_markers_draw_the_scene_and_the_binding_pair_in_red(ros, core):
    req = PlanMotion.Request(payload_lambda=0.05, publish=False)
    req.task.named_configuration = 'B'
    req.task.control_period = Duration(sec=1)
    res = call(ros, PlanMotion, f'/{NS}/plan_motion', req, timeout=120)
    assert res.error_code == 0, res.error_msg
    binding = BindingConstraint(kind=BindingConstraint.KIND_CLEARANCE, name='link3 | spacecraft')
    out = ros['planner'].markers(res.motion, 0.05, 1500.0, binding)
    geo = [m for m in out.markers if m.ns.startswith('collision_')]
    names = {m.text for m in geo}
    assert names == {o.name for o in core.system.geometry.objects}
    red = {m.text for m in geo if (m.color.r, m.color.g) == pytest.approx((1.0, 0.1))}
    assert red == {'link3', 'spacecraft'}
    cube = [m for m in geo if m.text == 'spacecraft']
    assert len(cube) == 1 and cube[0].type == cube[0].CUBE
    assert [cube[0].scale.x, cube[0].scale.y, cube[0].scale.z] == [4.0, 4.0, 4.0]
    # the cube moves with the base: its pose is the base pose at the end of the motion
    tf = res.motion.base_trajectory.points[-1].transforms[0]
    assert np.allclose([cube[0].pose.position.x, cube[0].pose.position.y,
                        cube[0].pose.position.z],
                       [tf.translation.x, tf.translation.y, tf.translation.z], atol=1e-9)
