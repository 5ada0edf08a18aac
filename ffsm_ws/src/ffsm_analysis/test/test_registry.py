"""A brand-new constraint family (and tracking mode) as ONE class + its registration (#23).

``BaseSpeed`` bounds the speed of the base origin, |v_b| (m/s): a quantity *derived* from the
run (the linear part of the base twist of Eq. 12), which no shipped family reads.  Declaring it
below is the whole change; the tests show it takes part in everything a family does: the block
checker (a run fails when it is exceeded), margins, Eq. 21 near-boundary, the binding and MLCC,
YAML parsing, the generic msg fields (``ConstraintLimits.family_limits``,
``ConstraintMargins.families``) and the kernel's fallback to the Python loop.

It uses the test-only kind code 200.  Shipping it would add one constant to
``ffsm_msgs/msg/BindingConstraint.msg``, ``uint8 KIND_BASE_SPEED=10  # |v_b| <= base_speed_max
(index 0) [m/s]``, and ``BASE_SPEED = 10`` to ``constraints.ConstraintKind`` (test_vocabulary
checks that every shipped family has its msg constant); nothing else.
"""

from dataclasses import replace
import math
from pathlib import Path

from builtin_interfaces.msg import Duration
import numpy as np
import pytest
import yaml

from ffsm_analysis.capacity.mlcc import check_feasibility, evaluate_mlcc
from ffsm_analysis.motion import kernel
from ffsm_analysis.motion.constraints import (
    Binding,
    ConstraintLimits,
    LimitField,
    LimitsError,
    MagnitudeConstraint,
    Quantity,
    register_family,
    registered_families,
    unregister_family,
)
from ffsm_analysis.motion.redundancy import (
    SCHEMES,
    BaseReaction,
    register_scheme,
    registered_schemes,
    unregister_scheme,
)
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.motion.tracking_modes import PoseTracking, register_mode, unregister_mode
from ffsm_analysis.motion.trajectory import TaskError
from ffsm_analysis.nodes import constraint_msgs as cm
from ffsm_analysis.nodes import requests as rq
from ffsm_analysis.nodes.conversions import RequestError
from ffsm_analysis.scenario.config import load_scenario, parse_limits
from ffsm_analysis.scenario.problem import Problem, ProblemError, TaskSpec
from ffsm_msgs.action import AnalyzeCapacity
from ffsm_msgs.msg import ConstraintLimits as LimitsMsg
from ffsm_msgs.msg import FamilyLimit

PKG_CONFIG = Path(__file__).resolve().parents[1] / 'config'

pytestmark = pytest.mark.usefixtures('python_loop')   # the family runs on the Python loop anyway

TEST_KIND = 200


def _speed(twist):
    """(k, 1) |v_b|: the local linear base velocity has the inertial one's norm (R orthogonal)."""
    return np.linalg.norm(twist[:, :3], axis=1)[:, None]


class BaseSpeed(MagnitudeConstraint):
    """|v_b| <= base_speed_max (m/s): speed of the base origin (linear part of Eq. 12)."""

    kind = TEST_KIND
    name = 'base_speed'
    quantity = 'base_speed'
    measured = Quantity('base_speed', 'm/s', lambda r: _speed(r.base_twist_local),
                        lambda b: _speed(b.base_twist))
    labels = ('|v_b|',)
    fields = (LimitField('base_speed_max', 'scalar', 'off', 'm/s'),
              LimitField('tol_base_speed', 'scalar', 'tolerance', 'm/s', of='base_speed_max'))


@pytest.fixture(scope='module', autouse=True)
def base_speed_family():
    register_family(BaseSpeed)
    yield BaseSpeed
    unregister_family('base_speed')


@pytest.fixture(scope='module')
def sc():
    return load_scenario('variant_base_inertia')


def _limits(sc, speed):
    return parse_limits({'base_speed_max': speed}, sc.system.n, sc.system)


def _tracker(sc, limits):
    return TrajectoryTracker(sc.system, sc.task(sc.configuration('B')), limits)


def _peak_speed(sc, lam):
    free = _tracker(sc, sc.limits).simulate(sc.payload, lam, early_exit=False)
    return float(np.linalg.norm(free.base_velocity()[:, :3], axis=1).max()), free


def test_registration_is_checked_and_yaml_parses_the_new_fields(sc):
    assert registered_families()[-1] is BaseSpeed
    with pytest.raises(ValueError, match='taken'):
        register_family(BaseSpeed)
    lim = _limits(sc, 0.01)
    assert lim.get('base_speed_max') == 0.01
    assert lim.get('tol_base_speed') == pytest.approx(1e-4)        # 1 % of the limit
    assert [f.name for f in lim.families()][-1] == 'base_speed'
    assert 'base_speed' not in [f.name for f in sc.limits.families()]   # off by default
    with pytest.raises(LimitsError, match='limits.base_speed_max'):
        parse_limits({'base_speed_max': -1.0}, sc.system.n)
    with pytest.raises(LimitsError, match='limits.nonsense'):
        ConstraintLimits(**{**sc.limits.__dict__, 'extra': {'nonsense': 1.0}}).validated(7)


def test_a_run_fails_at_the_first_sample_over_the_new_limit(sc):
    peak, free = _peak_speed(sc, 0.3)
    # Independent evidence of the measure: |dp_b/dt| by central differences of the base path.
    dt = free.times[1] - free.times[0]
    fd = np.linalg.norm(np.gradient(free.base[:, :3], dt, axis=0), axis=1)
    assert fd[1:-1].max() == pytest.approx(peak, rel=1e-2)        # O(dt^2) + the end samples
    limit = 0.5 * peak
    res = check_feasibility(_tracker(sc, _limits(sc, limit)), sc.payload, 0.3)
    v = res.violation
    assert v.kind == TEST_KIND and v.index == 0 and v.limit == limit
    speed = np.linalg.norm(free.base_velocity()[:, :3], axis=1)
    k = int(round(v.time / sc.task(sc.configuration('B')).dt))
    assert v.value == pytest.approx(speed[k], rel=1e-9)
    assert np.all(speed[:k] <= limit) and speed[k] > limit
    assert 'base_speed |v_b|' in v.describe(sc.system.joint_names)


def test_margins_and_near_boundary_of_the_new_family(sc):
    peak, _ = _peak_speed(sc, 0.3)
    run = _tracker(sc, _limits(sc, 2.0 * peak)).simulate(sc.payload, 0.3, early_exit=False)
    assert run.feasible
    assert run.family_margins()['base_speed'] == pytest.approx(peak, rel=1e-9)
    assert not run.near_boundary(TEST_KIND, 0)
    at = _tracker(sc, _limits(sc, peak * (1 + 1e-4))).simulate(sc.payload, 0.3,
                                                                early_exit=False)
    assert at.near_boundary(TEST_KIND, 0)                  # within 1 % of the limit (Eq. 21)


def test_the_new_family_binds_the_mlcc_where_momentum_conservation_says(sc):
    """The base recoils against the arm (zero total momentum, Eqs. 1-2): the heavier the payload
    the arm swings, the faster the base, so peak |v_b| grows with lambda; a limit equal to the
    peak at lambda* makes lambda_max = lambda* and the new family the binding."""
    base = evaluate_mlcc(_tracker(sc, sc.limits), sc.payload, sc.search)
    lam_star = 0.5 * base.lambda_max
    peaks = [_peak_speed(sc, x)[0] for x in (0.5 * lam_star, lam_star, 1.5 * lam_star)]
    assert peaks[0] < peaks[1] < peaks[2]                  # monotone, as the argument says
    r = evaluate_mlcc(_tracker(sc, _limits(sc, peaks[1])), sc.payload, sc.search)
    assert r.binding.kind == TEST_KIND and r.binding.kind_name == 'base_speed'
    assert r.lambda_max == pytest.approx(lam_star, abs=1e-3)    # the search's resolution
    assert r.lambda_max < base.lambda_max
    assert r.binding.value <= peaks[1] and r.binding.limit == peaks[1]


def test_the_kernel_falls_back_to_python_for_the_new_family(sc):
    assert 'base_speed' not in kernel.QUANTITIES
    reason = kernel.task_reason(1, 0.0, False, None, 'min_norm', _limits(sc, 0.01))
    assert reason is not None and 'base_speed' in reason
    assert kernel.task_reason(1, 0.0, False, None, 'min_norm', sc.limits) is None


def test_msg_round_trip_through_the_generic_fields(sc):
    msg = LimitsMsg(family_limits=[FamilyLimit(name='base_speed_max', values=[0.01])])
    lim = cm.limits_from_msgs([msg], sc)
    assert lim.get('base_speed_max') == 0.01 and lim.get('tol_base_speed') == 1e-4
    finite = ConstraintLimits(**{**lim.__dict__, 'q_min': np.full(7, -3.0),
                                 'q_max': np.full(7, 3.0)}).validated(7)
    back = cm.limits_from_msgs([cm.limits_to_msg(finite)], sc)
    for cls in registered_families():
        for f in cls.fields:
            assert np.allclose(back.get(f.name), finite.get(f.name)), f.name
    names = [e.name for e in cm.limits_to_msg(finite).family_limits]
    # only fields without a named one (clearance, issue #30, has none either)
    assert names == ['clearance_min', 'tol_clearance', 'base_speed_max', 'tol_base_speed']
    peak, _ = _peak_speed(sc, 0.3)
    run = _tracker(sc, _limits(sc, 2.0 * peak)).simulate(sc.payload, 0.3, early_exit=False)
    entry = cm.margins_to_msg(run).families[-1]
    assert (entry.name, entry.kind) == ('base_speed', TEST_KIND)
    assert entry.margin == pytest.approx(peak, rel=1e-9) and len(entry.margins) == 1
    b = cm.binding_to_msg(Binding(TEST_KIND, 0, 1.0, 0.2, 0.1), [])
    assert (b.kind, b.kind_name, b.name) == (TEST_KIND, 'base_speed', '|v_b|')


@pytest.mark.parametrize(('entries', 'match'), [
    ([FamilyLimit(name='base_sped_max', values=[0.1])],
     r"limits.family_limits\[0\].name: unknown limit field 'base_sped_max'"),
    ([FamilyLimit(name='base_speed_max', values=[0.1, 0.2])],
     r'limits.family_limits\[0\].values: expected 1 values, got 2'),
    ([FamilyLimit(name='base_speed_max', values=[math.nan])], 'must be finite'),
    ([FamilyLimit(name='base_speed_max', values=[0.1])] * 2, 'given twice'),
    ([FamilyLimit(name='x' * 10_000, values=[0.1])], r"unknown limit field 'x{64}'"),
    ([FamilyLimit(name='base_speed_max', values=[0.1])] * 1000, 'at most'),
    ([FamilyLimit(name='base_speed_max', values=[-0.1])], 'limits.base_speed_max: must be'),
])
def test_generic_limit_entries_are_validated_and_bounded(sc, entries, match):
    with pytest.raises(LimitsError, match=match):
        cm.limits_from_msgs([LimitsMsg(family_limits=entries)], sc)


def test_a_field_set_both_ways_is_refused(sc):
    msg = LimitsMsg(base_rate_max=0.01,
                    family_limits=[FamilyLimit(name='base_rate_max', values=[0.02])])
    with pytest.raises(LimitsError, match='base_rate_max.*also set by limits.base_rate_max'):
        cm.limits_from_msgs([msg], sc)
    only = LimitsMsg(family_limits=[FamilyLimit(name='base_rate_max', values=[0.02])])
    assert cm.limits_from_msgs([only], sc).base_rate_max == 0.02


class RecordedPose(PoseTracking):
    """A test-only mode: pose tracking (mode 1's rows) under its own number."""

    built = 0

    @classmethod
    def for_task(cls, mode, system, path, task):
        cls.built += 1
        return super().for_task(mode, system, path, task)


def test_a_new_tracking_mode_is_one_class_and_its_registration(sc):
    """As the redundancy schemes by name: number -> class; the tracker, YAML task and kernel
    decision follow.  Its rows are mode 1's, so its run is mode 1's sample for sample."""
    register_mode(201, RecordedPose)
    try:
        q = sc.configuration('B')
        task = sc.task(q)
        ref = TrajectoryTracker(sc.system, task, sc.limits).simulate(sc.payload, 0.3)
        tr = TrajectoryTracker(sc.system, replace(task, mode=201), sc.limits)
        assert isinstance(tr.rows, RecordedPose) and RecordedPose.built == 1
        res = tr.simulate(sc.payload, 0.3)
        assert np.array_equal(res.q, ref.q) and np.array_equal(res.tau, ref.tau)
        assert kernel.task_reason(201, 0.0, False, None, 'min_norm', sc.limits) is not None
        with pytest.raises(ValueError, match='taken'):
            register_mode(201, RecordedPose)
    finally:
        unregister_mode(201)
    with pytest.raises(TaskError, match=r'task.tracking_mode: unknown mode 201'):
        TrajectoryTracker(sc.system, replace(sc.task(sc.configuration('B')), mode=201),
                          sc.limits)


# --- issue #33: a registered mode and scheme pass every front door -----------------------------
class RecordedBaseReaction(BaseReaction):
    """A test-only scheme: ``base_reaction``'s null-space term under its own name."""

    name = 'test_base_reaction'


@pytest.fixture
def extras():
    """Mode 201 and scheme ``test_base_reaction``, registered for one test."""
    register_mode(201, RecordedPose)
    register_scheme(RecordedBaseReaction)
    try:
        yield
    finally:
        unregister_mode(201)
        unregister_scheme('test_base_reaction')


def _runs_like_mode_1_with_base_reaction(sc, task):
    tr = TrajectoryTracker(sc.system, task, sc.limits)
    assert isinstance(tr.rows, RecordedPose) and isinstance(tr.redundancy, RecordedBaseReaction)
    ref = TrajectoryTracker(sc.system, replace(task, mode=1, redundancy='base_reaction'),
                            sc.limits)
    a, b = tr.simulate(sc.payload, 0.1), ref.simulate(sc.payload, 0.1)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.tau, b.tau)


def _task_msg(mode, scheme):
    goal = AnalyzeCapacity.Goal()
    goal.task.tracking_mode, goal.task.redundancy_resolution = mode, scheme
    goal.task.named_configuration = 'B'
    goal.task.control_period = Duration(sec=2)
    return goal


def test_a_registered_mode_and_scheme_pass_the_request_layer(sc, extras):
    """TaskDefinition (uint8 tracking_mode, string scheme) -> task and Problem, as for mode 1."""
    goal = _task_msg(201, 'test_base_reaction')
    task, _, _ = rq.service_task(goal, sc)
    assert (int(task.mode), task.redundancy) == (201, 'test_base_reaction')
    _runs_like_mode_1_with_base_reaction(sc, task)
    goal.task.named_configuration = ''              # an optimization searches q_ini itself
    problem = rq.job_problem(goal, sc, sc)        # the object: no process-wide cache entry
    assert (int(problem.task.mode), problem.task.redundancy) == (201, 'test_base_reaction')
    assert isinstance(problem.tracker(sc.configuration('B')).rows, RecordedPose)


def test_a_registered_mode_and_scheme_pass_the_problem_and_the_yaml(sc, extras, tmp_path):
    # the Scenario itself as the source: a name would fill cached_scenario's cache with limits
    # of this module's extra family (base_speed), which later modules do not register
    problem = Problem(sc, TaskSpec(mode=201, redundancy='test_base_reaction', dt=2.0)).validate()
    assert int(problem.task.mode) == 201
    _runs_like_mode_1_with_base_reaction(sc, problem.task_of(sc.configuration('B')))
    path = tmp_path / 'extra.yaml'
    path.write_text(yaml.safe_dump({
        'inherit': str(PKG_CONFIG / 'variant_base_inertia.yaml'),
        'task': {'tracking_mode': 201, 'redundancy_resolution': 'test_base_reaction',
                 'control_period': 2.0}}))
    own = load_scenario(path)
    task = own.task(own.configuration('B'))
    assert (int(task.mode), task.redundancy) == (201, 'test_base_reaction')
    _runs_like_mode_1_with_base_reaction(own, task)


def test_unregistered_modes_and_schemes_are_refused_at_every_door(sc):
    with pytest.raises(ProblemError, match='task.mode: unknown tracking mode 201'):
        TaskSpec(mode=201)
    with pytest.raises(RequestError, match='task.tracking_mode: unknown mode 201'):
        rq.service_task(_task_msg(201, ''), sc)
    with pytest.raises(RequestError, match="unknown scheme 'test_base_reaction'"):
        rq.service_task(_task_msg(1, 'test_base_reaction'), sc)
    with pytest.raises(ValueError, match='taken'):
        register_scheme(BaseReaction)
    with pytest.raises(ValueError, match='not a registered extra scheme'):
        unregister_scheme('min_norm')
    assert registered_schemes() == SCHEMES
