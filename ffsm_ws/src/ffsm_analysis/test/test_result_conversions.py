"""Core results -> messages: constraint-family margins and the AnalyzeCapacity result.

Margins: the shipped ``smallsat_6dof`` arm has continuous joints 1, 4 and 6 (no angle limit):
a family margin is the minimum over the constraints that have a finite limit, and a family
without any is reported as float64 max in ``ffsm_msgs/ConstraintMargins``, never 0 ("at the
boundary").
"""

import dataclasses
import math
import sys

import numpy as np
import pytest

from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.nodes.constraint_msgs import UNBOUNDED_MARGIN, margins_to_msg
from ffsm_analysis.nodes.conversions import sweep_to_result
from ffsm_analysis.scenario.config import load_scenario
from ffsm_analysis.scenario.problem import Problem
from ffsm_analysis.study.curves import run_point
from ffsm_analysis.study.intervals import contains
from ffsm_analysis.study.sweeps import configuration_sweep
from ffsm_msgs.action import AnalyzeCapacity

LAM = 0.1
BOUNDED = [1, 2, 4]                  # smallsat_6dof joints 2, 3, 5 have angle limits


@pytest.fixture(scope='module')
def sc():
    return load_scenario('smallsat_6dof')


def _run(sc, limits=None):
    tr = TrajectoryTracker(sc.system, sc.task(sc.configuration('A'), dt=0.5),
                           limits or sc.limits)
    return tr, tr.simulate(sc.payload, LAM, early_exit=False)


def _all_fields(msg):
    return [msg.joint_angle, msg.joint_rate, msg.joint_torque, msg.base_attitude,
            *msg.per_joint_torque_peak, *msg.per_joint_rate_peak]


def test_joint_angle_margin_is_over_the_bounded_joints_only(sc):
    tr, res = _run(sc)
    lim = sc.limits
    assert np.all(np.isinf(lim.q_min[[0, 3, 5]])) and np.all(np.isfinite(lim.q_min[BOUNDED]))
    # independent evidence: the URDF limits of joints 2, 3, 5 against the joint path
    expected = min(min(res.q[:, j].min() - lim.q_min[j], lim.q_max[j] - res.q[:, j].max())
                   for j in BOUNDED)
    assert 0.0 < expected < 3.0
    fam = res.family_margins()
    assert fam['joint_angle'] == pytest.approx(expected, rel=1e-12)
    assert fam['joint_rate'] == pytest.approx(np.min(lim.qdot_max - np.abs(res.qdot).max(0)))
    msg = margins_to_msg(res)
    assert msg.joint_angle == pytest.approx(expected, rel=1e-12)
    assert msg.joint_rate == pytest.approx(fam['joint_rate'], rel=1e-12)
    assert msg.joint_torque == pytest.approx(fam['joint_torque'], rel=1e-12)
    assert msg.base_attitude == pytest.approx(fam['base_attitude'], rel=1e-12)
    assert all(math.isfinite(x) for x in _all_fields(msg))
    # the constraint curves report the same joint-angle margin
    assert run_point(tr, sc.payload, LAM).raw.joint_angle_margin == pytest.approx(expected)


def test_family_without_a_finite_limit_is_not_at_the_boundary(sc):
    """All joints continuous, no rate or torque limit: float64 max, not 0, in the message."""
    n = sc.system.n
    free = dataclasses.replace(sc.limits, q_min=np.full(n, -np.inf), q_max=np.full(n, np.inf),
                               qdot_max=np.full(n, np.inf), tau_min=np.full(n, -np.inf),
                               tau_max=np.full(n, np.inf))
    _, res = _run(sc, free)
    assert res.complete and np.all(np.isfinite(res.q)) and np.ptp(res.q[:, 0]) > 1e-3
    fam = res.family_margins()
    assert fam['joint_angle'] == fam['joint_rate'] == fam['joint_torque'] == math.inf
    msg = margins_to_msg(res)
    assert UNBOUNDED_MARGIN == sys.float_info.max == np.finfo(np.float64).max
    assert msg.joint_angle == msg.joint_rate == msg.joint_torque == sys.float_info.max
    # the base attitude limit stays finite: its margin is the ordinary one
    expected = np.min(free.base_attitude_max - np.abs(res.base_euler).max(0))
    assert msg.base_attitude == pytest.approx(expected, rel=1e-12)
    assert abs(msg.base_attitude) < 1.0
    assert all(math.isfinite(x) for x in _all_fields(msg))
    # one joint with a single finite side is a bounded family again: its margin counts
    one = dataclasses.replace(free, q_max=np.r_[res.q[:, 0].max() + 0.25, np.full(n - 1, np.inf)])
    _, res1 = _run(sc, one)
    assert margins_to_msg(res1).joint_angle == pytest.approx(0.25, abs=1e-9)


def test_sweep_to_analyze_capacity_result():
    r = configuration_sweep(Problem.from_overrides('variant_base_inertia', {'dt': 0.5}), 12, 1,
                            [0.0, 0.5, 1.0])
    assert len(r.configurations) == 12 and r.attainable and 0 < r.incompetent < 12
    out = sweep_to_result(r, AnalyzeCapacity.Result())
    assert isinstance(out, AnalyzeCapacity.Result) and out.configurations_done == 12
    assert list(out.lambda_max) == [c.lambda_max for c in r.configurations]
    assert list(zip(out.interval_lower, out.interval_upper, strict=True)) == r.attainable
    for c, lam in zip(r.configurations, out.lambda_max, strict=True):
        assert (lam > 0.0) == c.competent and (not c.competent or contains(r.attainable, lam))
    far = {'ee_pose_ini': [100.0, 0.0, 0.0, 0.0, 0.0, 0.0], 'dt': 0.5}
    f = sweep_to_result(configuration_sweep(Problem.from_overrides('variant_base_inertia', far),
                                            2, 1, [0.0, 0.5]), AnalyzeCapacity.Result())
    assert f.configurations_done == 2 and list(f.lambda_max) == [] and list(f.interval_lower) == []


def test_non_finite_results_are_errors_not_zeros(sc):
    """N15: a NaN peak used to be sent as 0.0 (read as 'no torque at all'); now it is an error."""
    from ffsm_analysis.capacity.mlcc import evaluate_mlcc
    from ffsm_analysis.nodes.conversions import NonFiniteResult, mlcc_to_msg

    tr = TrajectoryTracker(sc.system, sc.task(sc.configuration('A')), sc.limits)
    res = evaluate_mlcc(tr, sc.payload, sc.search)
    msg = mlcc_to_msg(res, tr.task, sc.payload, sc.system.joint_names, include_motion=False)
    assert msg.tau_max == pytest.approx(res.tau_max) and math.isfinite(msg.tau_max)
    broken = dataclasses.replace(res, tau_max=math.nan)
    with pytest.raises(NonFiniteResult, match='tau_max'):
        mlcc_to_msg(broken, tr.task, sc.payload, sc.system.joint_names, include_motion=False)
