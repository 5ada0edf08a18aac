"""Every label is the truth (issue #35, item 1).

The binding family, the summary's ``next:`` and every ``family_limits`` row are one computation
(``capacity.mlcc.ranked_limits``): checked on every shipped scenario, on a singular boundary
that is the *next* limit (F1: a singularity named as a joint rate), and unreachable goals are
``unreachable`` everywhere with the distance from joint 1 and the reach (F2).

Independent evidence: a limit reached through a singularity does not move when the limit that
is nominally violated is made 5 x looser (a genuine rate limit scales), and the distance of an
unreachable goal is recomputed from Pinocchio's forward kinematics (joint 1's placement).
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ffsm_analysis.capacity.breakdown import evaluate_capacity
from ffsm_analysis.capacity.mlcc import SearchSettings, evaluate_mlcc, ranked_limits
from ffsm_analysis.motion.constraints import ConstraintKind
from ffsm_analysis.motion.ik import solve_initial_configuration
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario
from ffsm_analysis.scenario.problem import Problem
from ffsm_analysis.study.atlas import AtlasSpec, GoalGrid, evaluate_cell, plan_atlas

CONFIG = Path(__file__).resolve().parents[1] / 'config'
SHIPPED = sorted(p.stem for p in CONFIG.glob('*.yaml'))
CHEAP = dict(initial_step=0.1, max_refinements=4)        # small search: the views, not the value


def assert_views_agree(r, joint_names):
    """binding == first ranked row, next == second, the singularity row stands for blow-ups."""
    text = r.summary(joint_names)
    ranked = ranked_limits(r.family_limits)
    rows = {c.name: c for c in r.family_limits}
    if r.unreachable:
        assert r.binding.kind == ConstraintKind.NONE and 'unreachable' in text
        return
    if not ranked:
        assert r.binding.kind == ConstraintKind.NONE and 'no constraint binds' in text
        return
    first = ranked[0]
    assert r.binding.kind == first.kind, text
    assert f'bound by {first.name}' in text
    if first.kind != ConstraintKind.SINGULARITY and first.index >= 0:
        assert r.binding.index == first.index
    nxt = [c for c in ranked if c.kind != first.kind]
    if nxt:
        assert f'next: {nxt[0].name} at lambda {nxt[0].lambda_limit:.4f}' in text
    else:
        assert 'next:' not in text
    singular = [c for c in r.family_limits if c.singular and c.kind != ConstraintKind.SINGULARITY]
    sing = rows['singularity']
    if singular:
        assert sing.binds and sing.lambda_limit <= min(c.lambda_limit for c in singular)
    if r.binding.kind == ConstraintKind.SINGULARITY:
        assert sing.binds                      # F3: never beside a row that says it does not
    # The MLCC checks every family at once: it never exceeds a binding row's own limit.
    tol = CHEAP['initial_step'] * 2.0 ** -CHEAP['max_refinements'] * 2
    assert all(r.lambda_max <= c.lambda_limit + tol for c in ranked)


@pytest.mark.parametrize('name', SHIPPED)
def test_three_views_agree_on_every_shipped_scenario(name):
    sc = load_scenario(name)
    st = SearchSettings(lambda_upper=sc.search.lambda_upper, **CHEAP)
    task = sc.task(sc.configuration(sc.default_configuration), dt=0.5)
    r = evaluate_capacity(TrajectoryTracker(sc.system, task, sc.limits), sc.payload, st)
    assert_views_agree(r, sc.system.joint_names)


@pytest.fixture(scope='module')
def paper():
    return load_scenario('paper')


def loose(sc, rate, attitude):
    n = sc.system.n
    return dataclasses.replace(sc.limits, base_attitude_max=np.full(3, attitude),
                               qdot_max=np.full(n, rate), tau_min=np.full(n, -1e6),
                               tau_max=np.full(n, 1e6), q_min=np.full(n, -10.0),
                               q_max=np.full(n, 10.0))


def test_a_singular_next_limit_is_named_a_singularity(paper):
    """F1: the attitude binds first; the joint-rate limit above it is a blow-up of J*.

    The attitude limit is set to the attitude the motion reaches at lambda 0.04 (below the
    singular boundary near 0.089), so the attitude binds and the blow-up is the next limit:
    it is reported as ``next: singularity``, not ``next: joint_rate``, at the joint-rate row's
    own limit; that limit does not move with a 5 x looser rate limit (1/sigma_min blows up).
    """
    st = SearchSettings(initial_step=0.02, max_refinements=8)
    free = TrajectoryTracker(paper.system, paper.task(paper.configuration('A')),
                             loose(paper, 0.2, 3.0))
    phi = free.simulate(paper.payload, 0.04, early_exit=False).phi_b_max
    out = {}
    for rate in (0.2, 1.0):
        lim = dataclasses.replace(loose(paper, rate, 3.0), base_attitude_max=np.full(3, phi))
        tr = TrajectoryTracker(paper.system, paper.task(paper.configuration('A')), lim)
        out[rate] = evaluate_capacity(tr, paper.payload, st)
    for r in out.values():
        assert_views_agree(r, paper.system.joint_names)
        rows = {c.name: c for c in r.family_limits}
        assert r.binding.kind == ConstraintKind.BASE_ATTITUDE
        assert rows['joint_rate'].singular and rows['singularity'].binds
        assert rows['singularity'].lambda_limit == rows['joint_rate'].lambda_limit
        assert 'next: singularity at lambda' in r.summary() and 'sigma_min(J*)' in r.summary()
    lo, hi = (out[k].family_limits[0].lambda_limit for k in (0.2, 1.0))
    assert hi == pytest.approx(lo, rel=1e-2)        # a genuine rate limit would move ~5 x


# --- unreachable goals (F2) --------------------------------------------------------------------
def shoulder_distance(sc, goal):
    """Distance from joint 1 by forward kinematics (second formulation of model.reach)."""
    data = sc.system.model.createData()
    q = sc.system.configuration(sc.configuration('A'), sc.base_pose_ini)
    pin.forwardKinematics(sc.system.model, data, q)
    return float(np.linalg.norm(goal - data.oMi[2].translation))


def test_an_unreachable_goal_is_unreachable_in_the_core_and_the_atlas(paper):
    start = paper.system.ee_pose(paper.system.configuration(paper.configuration('A'),
                                                            paper.base_pose_ini))
    goal = pin.SE3(start.rotation, start.translation + np.array([30.0, 0.0, 0.0]))
    tr = TrajectoryTracker(paper.system, paper.task(paper.configuration('A'), ee_pose_des=goal,
                                                    dt=0.5), paper.limits)
    r = evaluate_capacity(tr, paper.payload, paper.search)
    dist = shoulder_distance(paper, goal.translation)
    assert not r.competent and r.binding.kind == ConstraintKind.NONE and r.evaluations == 1
    assert f'{dist:.3f} m from joint 1' in r.unreachable and 'reaches at most' in r.summary()
    assert r.family_limits == []
    m = evaluate_mlcc(tr, paper.payload, paper.search, complete_motion=False)
    assert m.unreachable == r.unreachable
    # The atlas cell to the same goal, and IK (PSO seeds) to it.
    spec = AtlasSpec(Problem.from_overrides('paper', {'dt': 0.5}),
                     GoalGrid('box', (30.0, 0, 0), (30.0, 0, 0), (1, 1, 1)), configurations=('A',))
    spec, confs, cells, _ = plan_atlas(spec)
    row = evaluate_cell(spec, confs[0], cells[0])
    assert row['status'] == 'unreachable' and 'from joint 1' in row['message']
    assert not row['competent'] and row['binding'] == 'none'
    ik = solve_initial_configuration(paper.system, goal, paper.configuration('A'),
                                     base=paper.base_pose_ini, max_iterations=20)
    assert not ik.success and f'{dist:.3f} m from joint 1' in ik.message


def test_a_reachable_goal_is_not_labelled_unreachable(paper):
    tr = TrajectoryTracker(paper.system, paper.task(paper.configuration('A'), dt=0.5),
                           paper.limits)
    r = evaluate_mlcc(tr, paper.payload, paper.search)
    assert r.unreachable == '' and 'unreachable' not in r.summary()
    assert not math.isnan(r.lambda_max)
