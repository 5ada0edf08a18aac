"""The problem object: one split of the overrides, picklable for workers, scenario defaults."""

import pickle

import numpy as np
import pytest

from ffsm_analysis.model.payload import Payload
from ffsm_analysis.model.poses import pose_from_vector
from ffsm_analysis.optimization.initial_configuration import evaluate_seed
from ffsm_analysis.scenario.config import ScenarioSource, load_scenario
from ffsm_analysis.scenario.problem import Problem

SCEN = 'variant_base_inertia'
X_INI = [-4.55, -6.7, 7.85, 1.5, 0.0, -3.0]


def test_from_overrides_splits_once():
    pl = Payload(1e4, [3e5, 2e4, 3e5], [0.0, 1.725, 0.0])
    p = Problem.from_overrides(SCEN, {'ee_pose_ini': X_INI, 'dt': 1.0, 'payload': pl,
                                      'ee_pose_des': [-2.0, -7.5, 4.0, 1.6, -0.5, -3.0]})
    assert p.task.keys() == {'dt', 'ee_pose_des'} and p.payload is pl
    assert np.allclose(p.ik_target.homogeneous, pose_from_vector(X_INI).homogeneous)
    sc = load_scenario(SCEN)
    payload, limits, search = p.resolved()
    assert payload is pl and np.allclose(limits.qdot_max, sc.limits.qdot_max)
    assert search.initial_step == sc.search.initial_step
    with pytest.raises(ValueError, match='task_overrides'):
        Problem.from_overrides(SCEN, {'bogus': 1}).validate()


def test_picklable_and_same_answer_as_in_process():
    p = Problem.from_overrides(ScenarioSource(SCEN), {'dt': 1.0})
    assert p.source == SCEN                      # no model override: the plain cache key
    q = np.radians([-43.6, -30.5, -8.8, -80.6, 95.1, -155.9, 53.0])
    ik, tracker = p.solve_seed(q)
    ik2, tracker2 = pickle.loads(pickle.dumps(p)).solve_seed(q)
    assert ik.success and np.array_equal(ik.q, ik2.q)
    local = Problem.from_overrides(load_scenario(SCEN), {'dt': 1.0})   # a Scenario object
    assert np.array_equal(local.solve_seed(q)[0].q, ik.q)
    assert evaluate_seed(p, False, q) == evaluate_seed(SCEN, False, q, {'dt': 1.0})
