"""Other robots through every service and action: the shipped second robot and a third-party URDF.

The third-party URDF is written the way public floating-base models often are: continuous
joints, placeholder limits of 1e9, joints named ``Joint_i``, an end-effector link that is not
``ee_link`` next to a second leaf link (a camera), and a 1.6 t chaser base.  It is given as the
``robot_description`` parameter with ``end_effector_frame``; payload and limits come in the
request.
"""

import math
from pathlib import Path

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Vector3
import numpy as np
import pytest
from ros_graph import call, ros_graph, run_action

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.model.payload import Payload
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario
from ffsm_msgs.action import AnalyzeCapacity
from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction
from ffsm_msgs.msg import ConstraintLimits, MlccResult, PayloadSpec, PsoSettings
from ffsm_msgs.srv import (
    CheckPayloadFeasibility,
    EvaluateMlcc,
    OptimizeInitialConfiguration,
    PlanMotion,
    SolveInitialConfiguration,
)

SCENARIO = 'smallsat_6dof'
URDF = Path(__file__).resolve().parents[1] / 'models' / 'smallsat_6dof.urdf'
DT = Duration(sec=1)


def third_party_urdf() -> str:
    """The shipped example ``models/chaser_6dof_thirdparty.urdf`` (the arm of smallsat_6dof)."""
    text = (URDF.parent / 'chaser_6dof_thirdparty.urdf').read_text()
    assert text.count('velocity="1e9" effort="1e9"') == 6 and 'EE_Link' in text
    return text


def _task(req, configuration='A'):
    req.task.named_configuration = configuration
    req.task.control_period = DT
    return req


def _limits():
    return [ConstraintLimits(qdot_max=[0.1] * 6, tau_min=[-60.0] * 6, tau_max=[60.0] * 6)]


def _payload():
    return [PayloadSpec(nominal_mass=100.0, principal_inertia=Vector3(x=10.0, y=10.0, z=8.0),
                        com=Point(z=0.25))]


@pytest.fixture(scope='module')
def second(tmp_path_factory):
    with ros_graph(SCENARIO, tmp_path_factory.mktemp('second'), namespace='ffsm_second') as g:
        yield g


def test_second_robot_every_service(second):
    ns = second['ns']
    res = call(second, EvaluateMlcc, ns + '/evaluate_mlcc', _task(EvaluateMlcc.Request())).result
    sc = load_scenario(SCENARIO)
    core = evaluate_mlcc(TrajectoryTracker(sc.system, sc.task(sc.configuration('A'), dt=1.0),
                                           sc.limits), sc.payload, sc.search)
    assert res.error_code == 0 and res.competent and res.lambda_max == core.lambda_max > 0.0
    assert len(res.q_ini) == 6
    feas = call(second, CheckPayloadFeasibility, ns + '/check_payload_feasibility',
                _task(CheckPayloadFeasibility.Request(payload_lambda=res.lambda_max))).result
    assert feas.error_code == 0 and feas.feasible
    # joints 1, 4, 6 are continuous: the joint-angle margin is that of joints 2, 3, 5, taken
    # independently from the core's joint path and the URDF limits
    run = TrajectoryTracker(sc.system, sc.task(sc.configuration('A'), dt=1.0),
                            sc.limits).simulate(sc.payload, res.lambda_max, early_exit=False)
    lim = sc.limits
    angle = min(min(run.q[:, j].min() - lim.q_min[j], lim.q_max[j] - run.q[:, j].max())
                for j in (1, 2, 4))
    assert 0.0 < angle < math.pi
    assert feas.margins.joint_angle == pytest.approx(angle, rel=1e-9)
    assert res.margins.joint_angle == pytest.approx(angle, rel=1e-9)
    ik = call(second, SolveInitialConfiguration, ns + '/solve_initial_configuration',
              SolveInitialConfiguration.Request(q_seed=[0.2, -0.6, 1.1, -0.4, 1.0, 0.3]))
    assert ik.error_code == 0 and ik.success and ik.residual_position < 1e-3
    plan = call(second, PlanMotion, ns + '/plan_motion',
                _task(PlanMotion.Request(payload_lambda=0.1)))
    assert plan.error_code == 0 and plan.motion.complete
    assert list(plan.motion.joint_trajectory.joint_names) == sc.system.joint_names
    req = OptimizeInitialConfiguration.Request()
    req.task.control_period = DT
    req.pso = [PsoSettings(particles=3, generations=2, workers=1, seed=2)]
    opt = call(second, OptimizeInitialConfiguration, ns + '/optimize_initial_configuration',
               req, timeout=120).result
    assert opt.error_code == 0, opt.error_msg
    assert len(opt.q_ini) == 6 and opt.mlcc.competent
    goal = OptimizeAction.Goal(task=req.task, pso=req.pso)
    act = run_action(second, OptimizeAction, ns + '/optimize_initial_configuration', goal)
    assert act.result.result.error_code == 0 and act.result.result.generations_done == 2
    sweep = AnalyzeCapacity.Goal(configurations=2, seed=1, lambda_grid_points=3,
                                 output_dir='second')
    sweep.task.control_period = DT
    out = run_action(second, AnalyzeCapacity, ns + '/analyze_capacity', sweep, timeout=180).result
    assert out.error_code == 0, out.error_msg
    assert out.configurations_done == 2 and Path(out.output_dir, 'sweep.json').is_file()


@pytest.fixture(scope='module')
def third(tmp_path_factory):
    shared = {'robot_description': third_party_urdf(), 'end_effector_frame': 'EE_Link'}
    with ros_graph(SCENARIO, tmp_path_factory.mktemp('third'), namespace='ffsm_third',
                   shared=shared) as g:
        yield g


def test_third_party_urdf_needs_limits_in_the_request(third):
    res = call(third, EvaluateMlcc, third['ns'] + '/evaluate_mlcc',
               _task(EvaluateMlcc.Request())).result
    assert res.error_code == MlccResult.INVALID_REQUEST
    assert 'limits.qdot_max' in res.error_msg and 'Joint_1' in res.error_msg


def test_third_party_urdf_every_service_with_request_payload_and_limits(third):
    ns = third['ns']
    req = _task(EvaluateMlcc.Request(payload=_payload(), limits=_limits()))
    res = call(third, EvaluateMlcc, ns + '/evaluate_mlcc', req).result
    assert res.error_code == 0 and res.competent, res.error_msg
    # Independent check: the same arm from the shipped URDF with the same payload and limits,
    # only the base differs (1.6 t vs 480 kg): more base inertia, less attitude disturbance.
    sc = load_scenario(SCENARIO, third_party_urdf(), 'EE_Link')
    lim = sc.limits
    lim.qdot_max[:], lim.tau_min[:], lim.tau_max[:] = 0.1, -60.0, 60.0
    pl = Payload(100.0, [10.0, 10.0, 8.0], [0.0, 0.0, 0.25])
    core = evaluate_mlcc(TrajectoryTracker(sc.system, sc.task(sc.configuration('A'), dt=1.0),
                                           lim), pl, sc.search)
    assert res.lambda_max == core.lambda_max
    assert math.isclose(sc.system.model.inertias[1].mass, 1600.0)
    assert np.all(np.isinf(lim.q_min))             # every joint unbounded (placeholders)
    ik = call(third, SolveInitialConfiguration, ns + '/solve_initial_configuration',
              SolveInitialConfiguration.Request(q_seed=[0.2, -0.6, 1.1, -0.4, 1.0, 0.3]))
    assert ik.error_code == 0 and ik.success
    opt = OptimizeAction.Goal(payload=_payload(), limits=_limits())
    opt.task.control_period = DT
    opt.pso = [PsoSettings(particles=3, generations=2, workers=2, seed=2)]
    act = run_action(third, OptimizeAction, ns + '/optimize_initial_configuration', opt,
                     timeout=180).result.result
    assert act.error_code == 0, act.error_msg
    assert act.mlcc.competent and len(act.q_ini) == 6
    sweep = AnalyzeCapacity.Goal(configurations=2, seed=1, lambda_grid_points=3,
                                 payload=_payload(), limits=_limits())
    sweep.task.control_period = DT
    out = run_action(third, AnalyzeCapacity, ns + '/analyze_capacity', sweep, timeout=180).result
    assert out.error_code == 0, out.error_msg
    assert out.configurations_done == 2


def _base_mass(source) -> float:
    from ffsm_analysis.scenario.parallel import cached_scenario

    return float(cached_scenario(source).system.model.inertias[1].mass)


def test_worker_processes_build_the_overridden_model():
    from ffsm_analysis.scenario.config import ScenarioSource
    from ffsm_analysis.scenario.parallel import ProcessExecutor, scenario_key

    source = scenario_key(ScenarioSource(SCENARIO, third_party_urdf(), 'EE_Link'))
    assert isinstance(source, ScenarioSource)
    assert scenario_key(ScenarioSource(SCENARIO)) == SCENARIO       # no override: the name
    with ProcessExecutor(2, scenario=source) as ex:
        assert ex.map(_base_mass, [source] * 4) == [1600.0] * 4
    assert _base_mass(SCENARIO) == 480.0
