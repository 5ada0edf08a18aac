"""Mounting through the nodes: the shipped Canadarm2-on-the-ISS scenario, the ``spacecraft_*`` /
``mount_*`` parameters, ``warnings`` in every result, and one-line configuration errors.

* ``canadarm2_iss``: the analysis node serves the mounted model with the URDF's limits (logged
  source ``model``), its MLCC equals the core's, no warnings; the planner publishes the mounted
  URDF (the ``spacecraft`` root link) as ``robot_description``;
* the same scenario with the parameters replacing its station by a 1 t spacecraft (lighter than
  the 1.5 t arm): the warning is in the MLCC, feasibility and optimization results (the nested
  MLCC too), error results included;
* bad parameters and a scenario for another joint count end the node's construction with a
  ``ConfigurationError`` naming the parameter or both counts (``spin`` prints it on one line).
"""

from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from ros_graph import call, ros_graph

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.nodes import ConfigurationError
from ffsm_analysis.nodes.analysis_node import AnalysisNode
from ffsm_analysis.scenario.config import load_scenario
from ffsm_msgs.msg import PsoSettings
from ffsm_msgs.srv import CheckPayloadFeasibility, EvaluateMlcc, OptimizeInitialConfiguration

SCENARIO = 'canadarm2_iss'
CANADARM2 = Path(__file__).resolve().parents[1] / 'models' / 'SSRMS_Canadarm2.urdf'
LIGHT = {'spacecraft_mass': 1000.0, 'spacecraft_inertia': [1.0e3, 1.2e3, 1.5e3],
         'mount_xyz': [0.0, 5.0, 4.0]}


def _mlcc_request(configuration='A'):
    req = EvaluateMlcc.Request()
    req.task.named_configuration = configuration
    return req


def test_canadarm2_iss_through_the_node(tmp_path):
    with ros_graph(SCENARIO, tmp_path, namespace='ffsm_iss') as g:
        sc = g['analysis'].compute_scenario
        assert set(sc.limit_sources.values()) == {'model'} and sc.warnings == []
        res = call(g, EvaluateMlcc, '/ffsm_iss/evaluate_mlcc', _mlcc_request()).result
        core = load_scenario(SCENARIO)
        expected = evaluate_mlcc(TrajectoryTracker(core.system, core.task(
            core.configuration('A')), core.limits), core.payload, core.search)
        assert res.error_code == 0, res.error_msg
        assert res.lambda_max == expected.lambda_max and list(res.warnings) == []
        assert res.binding.kind_name == 'joint_torque' and res.binding.name == 'Shoulder_Yaw'
        text = g['planner'].description.data
        assert '<link name="spacecraft">' in text and 'world_joint' not in text


def test_light_spacecraft_parameters_put_a_warning_in_every_result(tmp_path):
    with ros_graph(SCENARIO, tmp_path, namespace='ffsm_light', shared=LIGHT) as g:
        ns = g['ns']
        sysm = g['analysis'].compute_scenario.system
        assert sysm.model.inertias[1].mass == pytest.approx(1000.0 + 243.66)
        assert g['planner'].scenario.system.model.inertias[1].mass == pytest.approx(1243.66)
        res = call(g, EvaluateMlcc, ns + '/evaluate_mlcc', _mlcc_request()).result
        assert res.error_code == 0, res.error_msg
        assert len(res.warnings) == 1 and 'lighter than the arm' in res.warnings[0]
        bad = call(g, EvaluateMlcc, ns + '/evaluate_mlcc', _mlcc_request('nope')).result
        assert bad.error_code == bad.INVALID_REQUEST and list(bad.warnings) == list(res.warnings)
        feas = call(g, CheckPayloadFeasibility, ns + '/check_payload_feasibility',
                    CheckPayloadFeasibility.Request(payload_lambda=0.0)).result
        assert list(feas.warnings) == list(res.warnings)
        req = OptimizeInitialConfiguration.Request()
        req.pso = [PsoSettings(particles=2, generations=1, workers=1, seed=3)]
        opt = call(g, OptimizeInitialConfiguration, ns + '/optimize_initial_configuration',
                   req, timeout=180).result
        assert list(opt.warnings) == list(res.warnings), opt.error_msg
        if opt.error_code == opt.NONE:
            assert list(opt.mlcc.warnings) == list(res.warnings)


def test_robot_description_alone_keeps_its_limits_and_warns(tmp_path):
    """Only robot_description set (the default scenario 'paper'): the URDF's limits (before:
    'limits from: q_min scenario, ...', the paper arm's 1 deg/s), and the unmounted arm's
    warning (its root 'world' + Base_SSRMS, 244 kg, is lighter than the arm) in the results."""
    shared = {'robot_description': CANADARM2.read_text()}
    with ros_graph('paper', tmp_path, namespace='ffsm_rd', shared=shared) as g:
        sc = g['analysis'].compute_scenario
        assert set(sc.limit_sources.values()) == {'model'}
        np.testing.assert_array_equal(sc.limits.qdot_max, np.full(7, 0.0698132))
        res = call(g, EvaluateMlcc, '/ffsm_rd/evaluate_mlcc', _mlcc_request()).result
        # and (issue #35, F4) that the paper scenario's attitude limit and tolerances, written
        # for its own robot, still apply to this one
        assert len(res.warnings) == 2 and "root link 'world'" in res.warnings[0], (
            res.error_msg, list(res.warnings))
        assert 'shipped scenario' in res.warnings[1]


@pytest.mark.parametrize('params,message', [
    ({'spacecraft_mass': 1000.0, 'spacecraft_inertia': [1.0, 1.0, 5.0]},
     'spacecraft_inertia: .*triangle inequality'),
    ({'spacecraft_mass': float('nan'), 'spacecraft_inertia': [1.0, 1.0, 1.0]},
     'spacecraft_mass: must be finite'),
    ({'mount_rpy': [0.0, 0.5, 0.0]}, 'mount_rpy: set spacecraft_mass too'),
    ({'spacecraft_mass': 10.0, 'spacecraft_inertia': [1.0, 1.0, 1.0], 'mount_xyz': [1.0, 2.0]},
     'mount_xyz: expected 3 values, got 2'),
    ({'scenario': 'smallsat_6dof', 'robot_description': CANADARM2.read_text(),
      'end_effector_frame': 'EE_SSRMS'},
     "scenario 'smallsat_6dof' is written for 6 joints .* robot_description has 7 joints"),
], ids=['triangle', 'nan', 'mount-without-mass', 'short-mount', 'joint-count'])
def test_bad_configuration_is_one_error_naming_it(params, message):
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        over = [Parameter(k, value=v) for k, v in params.items()]
        if 'scenario' not in params:
            over.append(Parameter('scenario', value=SCENARIO))
        with pytest.raises(ConfigurationError, match=message) as err:
            AnalysisNode(context=ctx, namespace='ffsm_bad', parameter_overrides=over)
        assert '\n' not in str(err.value)
    finally:
        rclpy.shutdown(context=ctx)


def test_integer_parameters_are_accepted():
    """A launch file or YAML that writes 418190 (an integer) mounts the same station."""
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        node = AnalysisNode(context=ctx, namespace='ffsm_int', parameter_overrides=[
            Parameter('scenario', value=SCENARIO), Parameter('spacecraft_mass', value=418190),
            Parameter('spacecraft_inertia', value=[124000000, 130000000, 254000000]),
            Parameter('mount_xyz', value=[0, 5, 4])])
        ref = load_scenario(SCENARIO).system.model.inertias[1]
        assert node.compute_scenario.system.model.inertias[1].isApprox(ref, 1e-12)
        assert node.source.spacecraft.mass == 418190.0
        np.testing.assert_array_equal(node.source.spacecraft.mount_xyz, [0.0, 5.0, 4.0])
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
