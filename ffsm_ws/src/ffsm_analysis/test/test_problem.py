"""The problem object: frozen and typed, one split of a flat mapping, picklable for workers."""

import dataclasses
import pickle

import numpy as np
import pytest

from ffsm_analysis.model.payload import Payload
from ffsm_analysis.model.poses import pose_from_vector
from ffsm_analysis.motion.ik import IkSettings
from ffsm_analysis.motion.tracking import TrackingMode, TrackingTask
from ffsm_analysis.optimization.initial_configuration import evaluate_seed
from ffsm_analysis.scenario.config import ScenarioSource, load_scenario
from ffsm_analysis.scenario.problem import Problem, TaskSpec

SCEN = 'variant_base_inertia'
X_INI = [-4.55, -6.7, 7.85, 1.5, 0.0, -3.0]
Q_SEED = np.radians([-43.6, -30.5, -8.8, -80.6, 95.1, -155.9, 53.0])


def test_from_overrides_splits_once():
    pl = Payload(1e4, [3e5, 2e4, 3e5], [0.0, 1.725, 0.0])
    p = Problem.from_overrides(SCEN, {'ee_pose_ini': X_INI, 'dt': 1.0, 'payload': pl,
                                      'ee_pose_des': [-2.0, -7.5, 4.0, 1.6, -0.5, -3.0]})
    assert p.task.kwargs().keys() == {'dt', 'ee_pose_des'} and p.payload is pl
    assert np.allclose(p.ik_target.homogeneous, pose_from_vector(X_INI).homogeneous)
    sc = load_scenario(SCEN)
    payload, limits, search = p.resolved()
    assert payload is pl and np.allclose(limits.qdot_max, sc.limits.qdot_max)
    assert search.initial_step == sc.search.initial_step
    assert p.overrides().keys() == {'dt', 'ee_pose_des', 'ee_pose_ini', 'payload'}
    with pytest.raises(ValueError, match='task.bogus'):
        Problem.from_overrides(SCEN, {'bogus': 1})


def test_task_spec_covers_the_tracking_task_fields():
    """Every TrackingTask field but q_ini can be set, and nothing else."""
    fields = {f.name for f in dataclasses.fields(TrackingTask)} - {'q_ini'}
    assert set(TaskSpec.names()) == fields


def test_frozen():
    p = Problem(SCEN, TaskSpec(dt=1.0))
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.payload = None
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.task.dt = 0.5
    q = p.with_task(dt=0.5)                       # a changed copy instead
    assert q.task.dt == 0.5 and p.task.dt == 1.0


@pytest.mark.parametrize('build, field', [
    (lambda: TaskSpec(dt='fast'), 'task.dt'),
    (lambda: TaskSpec(mode=7), 'task.mode'),
    (lambda: TaskSpec(momentum=[0.0] * 5), 'task.momentum'),
    (lambda: TaskSpec(base_attitude_final=np.eye(2)), 'task.base_attitude_final'),
    (lambda: TaskSpec(ee_pose_des=[1.0, 2.0]), 'task.ee_pose_des'),
    (lambda: TaskSpec(redundancy=3), 'task.redundancy'),
    (lambda: Problem(SCEN, ik_target='here'), 'ee_pose_ini'),
    (lambda: Problem(SCEN, payload={'mass': 1.0}), 'payload'),
    (lambda: Problem(SCEN, limits=1.0), 'limits'),
    (lambda: Problem(SCEN, search=0.02), 'search'),
    (lambda: IkSettings(tolerance=0.0), 'ik.tolerance'),
    (lambda: IkSettings(max_iterations=0), 'ik.max_iterations'),
])
def test_validation_errors_name_the_field(build, field):
    with pytest.raises(ValueError, match=field.replace('.', r'\.')) as exc:
        build()
    assert not isinstance(exc.value, TypeError)


def test_physical_checks_run_once_in_validate():
    p = Problem(SCEN, TaskSpec(total_time=-1.0))         # a well-typed but unphysical task
    with pytest.raises(ValueError, match='task.total_time'):
        p.validate()


def test_types_normalized_at_construction():
    t = TaskSpec(mode=2, dt=1, ee_pose_des=X_INI)
    assert t.mode is TrackingMode.POSITION_FIXED_BASE_ATTITUDE and isinstance(t.dt, float)
    assert np.allclose(t.ee_pose_des.homogeneous, pose_from_vector(X_INI).homogeneous)


def test_straight_line_replaces_a_default_trajectory():
    """``ee_trajectory: None`` in a mapping means the straight line (the atlas uses it)."""
    p = Problem.from_overrides('variant_waypoints', {'ee_trajectory': None})
    assert p.task.straight_line and p.trajectory() is None
    assert Problem('variant_waypoints').trajectory() is not None
    assert p.overrides() == {'ee_trajectory': None}


def test_ik_defaults_in_one_place():
    sc = load_scenario(SCEN)
    assert sc.ik == IkSettings.from_dict({'tolerance': 1e-3, 'max_iterations': 100})
    assert IkSettings.from_dict(None) == IkSettings()
    assert IkSettings().over(1e-4, 0) == IkSettings(1e-4, 100)
    weak = Problem(SCEN, ik=IkSettings(max_iterations=1))
    assert not weak.solve_seed(Q_SEED)[0].success and Problem(SCEN).solve_seed(Q_SEED)[0].success


def test_picklable_and_same_answer_as_in_process():
    p = Problem.from_overrides(ScenarioSource(SCEN), {'dt': 1.0})
    assert p.source == SCEN                      # no model override: the plain cache key
    ik, tracker = p.solve_seed(Q_SEED)
    back = pickle.loads(pickle.dumps(p))
    assert back.overrides() == p.overrides() and back.source == p.source
    ik2, tracker2 = back.solve_seed(Q_SEED)
    assert ik.success and np.array_equal(ik.q, ik2.q)
    local = Problem.from_overrides(load_scenario(SCEN), {'dt': 1.0})   # a Scenario object
    assert np.array_equal(local.solve_seed(Q_SEED)[0].q, ik.q)
    assert evaluate_seed(p, False, Q_SEED) == evaluate_seed(back, False, Q_SEED)
