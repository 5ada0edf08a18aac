"""Newton-Raphson position IK (Eqs. 22-23) from random seeds, failures and angle wrapping."""

import math

import numpy as np
import pinocchio as pin
import pytest

from ffsm_analysis.model.poses import pose_from_vector
from ffsm_analysis.motion.ik import solve_initial_configuration, wrap_to_limits
from ffsm_analysis.scenario.config import load_scenario


@pytest.fixture(scope='module')
def scenario():
    return load_scenario('paper')


def test_converges_from_random_seeds(scenario):
    sysm = scenario.system
    target = scenario.ee_pose_ini
    rng = np.random.default_rng(7)
    solved = []
    for _ in range(40):
        res = solve_initial_configuration(sysm, target, rng.uniform(-math.pi, math.pi, 7))
        if res.success:
            # Independent check: forward kinematics of the returned angles.
            err = pin.log6(sysm.ee_pose_fixed_base(res.q).inverse() * target).vector
            assert np.linalg.norm(err[:3]) < 1e-3 and np.linalg.norm(err[3:]) < 1e-3
            assert np.all(res.q >= sysm.q_min) and np.all(res.q <= sysm.q_max)
            assert res.iterations <= 100
            solved.append(res.q)
    assert len(solved) >= 30
    # Redundancy: different seeds give different initial configurations for the same pose.
    spread = np.ptp(np.array(solved), axis=0)
    assert spread.max() > 1.0


def test_moved_base_is_respected(scenario):
    sysm = scenario.system
    base = pose_from_vector([0.5, -0.3, 0.2, 0.1, -0.05, 0.2])
    res = solve_initial_configuration(sysm, scenario.ee_pose_ini, np.zeros(7), base=base)
    assert res.success
    reached = sysm.ee_pose_fixed_base(res.q, base)
    assert np.linalg.norm(reached.translation - scenario.ee_pose_ini.translation) < 1e-3


def test_unreachable_pose_reports_failure(scenario):
    res = solve_initial_configuration(scenario.system, pose_from_vector([40, 0, 0, 0, 0, 0]),
                                      np.zeros(7), max_iterations=100)
    assert not res.success and res.iterations == 100
    assert res.residual_position > 10.0 and 'no convergence' in res.message


def test_wrap_to_limits():
    lo, hi = np.full(3, -math.pi), np.full(3, math.pi)
    q = np.array([0.5 + 4 * math.pi, -2.0 - 2 * math.pi, 3.0])
    assert np.allclose(wrap_to_limits(q, lo, hi), [0.5, -2.0, 3.0])
    assert wrap_to_limits(np.array([1.0]), np.array([-0.5]), np.array([0.5])) is None


@pytest.mark.parametrize('kw,field', [({'q_seed': np.zeros(3)}, 'q_seed'),
                                      ({'q_seed': np.full(7, math.nan)}, 'q_seed'),
                                      ({'tolerance': 0.0}, 'tolerance'),
                                      ({'max_iterations': 0}, 'max_iterations')])
def test_bad_arguments(scenario, kw, field):
    args = {'q_seed': np.zeros(7), **kw}
    with pytest.raises(ValueError, match=field):
        solve_initial_configuration(scenario.system, scenario.ee_pose_ini, **args)
