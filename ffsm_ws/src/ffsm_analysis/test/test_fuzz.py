"""Fuzz test: random and boundary-value requests against a live node, every service and action.

A seeded generator mutates valid requests field by field (rosidl introspection) with boundary
values: 0, -1, huge, NaN, inf, the uint maxima, wrong-length arrays, hostile strings.  The node
runs with tight operator bounds so that every request it accepts is cheap; the test asserts a
well-formed answer in bounded time for each request, no file outside the output root, and a
correct answer to a good request afterwards.  Bounded: ``FUZZ_CASES`` requests per interface.
"""

import math
import os
from pathlib import Path
import random
import time

from builtin_interfaces.msg import Duration
import numpy as np
import pytest
from ros_graph import Rejected, call, ros_graph, run_action

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario
from ffsm_msgs.action import AnalyzeCapacity, ComputeAtlas
from ffsm_msgs.action import OptimizeInitialConfiguration as OptimizeAction
from ffsm_msgs.msg import PayloadSpec
from ffsm_msgs.srv import (
    CapacityVsDuration,
    CheckPayloadFeasibility,
    DescribeRobot,
    EvaluateMlcc,
    OptimizeInitialConfiguration,
    PlanMotion,
    SolveInitialConfiguration,
    TimeOptimalTiming,
)

SCENARIO = 'variant_base_inertia'
FUZZ_CASES = int(os.environ.get('FFSM_FUZZ_CASES', '12'))
ANSWER_S = 60.0           # per fuzzed request, on a loaded machine (they take < 1 s idle)
CODES = {0, 1, 2, 3, 4, 99}
TIGHT = dict(max_particles=3, max_generations=2, max_configurations=2,
             max_lambda_grid_points=4, max_ik_iterations=50, max_task_samples=120,
             max_search_evaluations=100, max_workers=1, max_atlas_cells=4)

FLOATS = [0.0, -1.0, 1.0, 1e-300, 1e300, -1e300, math.nan, math.inf, -math.inf, 0.5, 4.0]
UINTS = {'uint8': [0, 1, 2, 3, 7, 255], 'uint16': [0, 1, 65535],
         'uint32': [0, 1, 2, 5, 2**32 - 1], 'uint64': [0, 1, 2**63, 2**64 - 1]}
INTS = {'int32': [0, -1, 1, 2**31 - 1, -2**31], 'int64': [0, -1, 2**63 - 1]}
STRINGS = ['', 'A', 'B', 'Z', '../../etc', '/tmp/ffsm_fuzz_abs', 'a' * 300, 'x/../../y',
           'tcp://127.0.0.1:9', '\u00e9\u00e8', 'ok_name', '.hidden']


def _value(rng: random.Random, typ: str, current):
    if typ in ('double', 'float'):
        return rng.choice(FLOATS)
    if typ in UINTS:
        return rng.choice(UINTS[typ])
    if typ in INTS:
        return rng.choice(INTS[typ])
    if typ == 'boolean':
        return rng.random() < 0.5
    if typ == 'string':
        return rng.choice(STRINGS)
    if typ.startswith('sequence<double') or typ.startswith('double['):
        n = rng.choice([0, 1, 3, 7, 7, 7, 8, 50])
        if typ.startswith('double['):
            n = len(current)
        return [rng.choice(FLOATS) for _ in range(n)]
    if typ.startswith('sequence<string'):
        return [rng.choice(STRINGS) for _ in range(rng.choice([0, 1, 7]))]
    return None


def _fields(msg, prefix=''):
    """(path, parent, name, type) of every leaf field, recursing into nested messages."""
    out = []
    for name, typ in msg.get_fields_and_field_types().items():
        val = getattr(msg, name)
        if hasattr(val, 'get_fields_and_field_types'):
            out += _fields(val, f'{prefix}{name}.')
        elif typ.startswith('sequence<') and '/' in typ:
            # Optional [<=1] sub-message: fill it in sometimes, then fuzz inside.
            out.append((prefix + name, msg, name, 'optional'))
        else:
            out.append((prefix + name, msg, name, typ))
    return out


def mutate(rng: random.Random, msg, k: int):
    """Mutate ``k`` random leaf fields of ``msg`` in place (optional sub-messages included)."""
    for _ in range(k):
        leaves = _fields(msg)
        path, parent, name, typ = rng.choice(leaves)
        if typ == 'optional':
            seq = getattr(parent, name)
            slot = parent.get_fields_and_field_types()[name]
            inner = slot[len('sequence<'):].split(',')[0].rstrip('>')
            pkg, _, cls = inner.partition('/')
            mod = __import__(f'{pkg}.msg', fromlist=[cls])
            if seq and rng.random() < 0.3:
                setattr(parent, name, [])
            else:
                sub = getattr(mod, cls)()
                mutate(rng, sub, rng.randint(0, 2))
                setattr(parent, name, [sub])
            continue
        v = _value(rng, typ, getattr(parent, name))
        if v is None:
            continue
        try:
            setattr(parent, name, v)
        except (AssertionError, TypeError, ValueError):
            pass                          # rosidl refused the value client-side


def _check_numbers(obj, where=''):
    """No NaN or inf anywhere in a response (recursively)."""
    if isinstance(obj, float):
        assert math.isfinite(obj), f'non-finite value at {where}'
    elif isinstance(obj, (list, tuple)) or type(obj).__name__ == 'array':
        for i, x in enumerate(obj):
            _check_numbers(x, f'{where}[{i}]')
    elif isinstance(obj, np.ndarray):
        assert np.all(np.isfinite(obj)), f'non-finite value at {where}'
    elif hasattr(obj, 'get_fields_and_field_types'):
        for name in obj.get_fields_and_field_types():
            _check_numbers(getattr(obj, name), f'{where}.{name}')


def _base(kind):
    req = kind()
    if hasattr(req, 'task'):
        req.task.control_period = Duration(sec=1)
    if hasattr(req, 'durations'):
        req.durations = [40.0, 80.0]
    if hasattr(req, 'box_points'):                   # ComputeAtlas: a valid 2-cell atlas
        req.box_lower, req.box_upper, req.box_points = [0.0] * 3, [0.5, 0.0, 0.0], [2, 1, 1]
        req.configurations, req.output_name = ['A'], 'fuzz_atlas'
    return req


@pytest.fixture(scope='module')
def ros(tmp_path_factory):
    top = tmp_path_factory.mktemp('fuzz')
    with ros_graph(SCENARIO, top / 'root', namespace='ffsm_fuzz', **TIGHT) as graph:
        graph['top'] = top
        yield graph


SERVICES = [
    (EvaluateMlcc, 'evaluate_mlcc', lambda r: r.result.error_code),
    (CheckPayloadFeasibility, 'check_payload_feasibility', lambda r: r.result.error_code),
    (SolveInitialConfiguration, 'solve_initial_configuration', lambda r: r.error_code),
    (DescribeRobot, 'describe_robot', lambda r: r.error_code),
    (CapacityVsDuration, 'capacity_vs_duration', lambda r: r.error_code),
    (TimeOptimalTiming, 'time_optimal_timing', lambda r: r.error_code),
    (PlanMotion, 'plan_motion', lambda r: r.error_code),
    (OptimizeInitialConfiguration, 'optimize_initial_configuration',
     lambda r: r.result.error_code),
]


@pytest.mark.parametrize('srv,name,code', SERVICES, ids=[s[1] for s in SERVICES])
def test_fuzz_service(ros, srv, name, code):
    rng = random.Random(f'ffsm-fuzz-{name}')
    for case in range(FUZZ_CASES):
        req = _base(srv.Request)
        mutate(rng, req, rng.randint(1, 4))
        t0 = time.monotonic()
        res = call(ros, srv, f"{ros['ns']}/{name}", req, timeout=ANSWER_S)
        assert code(res) in CODES, f'case {case}: bad error code {code(res)}'
        _check_numbers(res, f'{name}[{case}]')
        assert time.monotonic() - t0 < ANSWER_S


ACTIONS = [(OptimizeAction, 'optimize_initial_configuration', lambda r: r.result.error_code),
           (AnalyzeCapacity, 'analyze_capacity', lambda r: r.error_code),
           (ComputeAtlas, 'compute_atlas', lambda r: r.error_code)]


@pytest.mark.parametrize('action,name,code', ACTIONS, ids=[a[1] for a in ACTIONS])
def test_fuzz_action(ros, action, name, code):
    rng = random.Random(f'ffsm-fuzz-{name}')
    for case in range(max(FUZZ_CASES // 2, 1)):
        goal = _base(action.Goal)
        mutate(rng, goal, rng.randint(1, 4))
        wrapped = run_action(ros, action, f"{ros['ns']}/{name}", goal, timeout=ANSWER_S)
        if isinstance(wrapped, Rejected):         # refused in the goal callback, with a reason
            assert len(wrapped.reason) <= 500, wrapped.reason
            continue
        assert code(wrapped.result) in CODES
        _check_numbers(wrapped.result, f'{name}[{case}]')


def test_nothing_written_outside_and_good_request_after(ros):
    top: Path = ros['top']
    root = (top / 'root').resolve()
    outside = [p for p in top.rglob('*') if p.is_file() and root not in p.resolve().parents]
    assert outside == []
    assert not Path('/tmp/ffsm_fuzz_abs').exists()
    req = _base(EvaluateMlcc.Request)
    req.task.named_configuration = 'B'
    res = call(ros, EvaluateMlcc, f"{ros['ns']}/evaluate_mlcc", req).result
    sc = load_scenario(SCENARIO)
    core = evaluate_mlcc(TrajectoryTracker(sc.system, sc.task(sc.configuration('B'), dt=1.0),
                                           sc.limits), sc.payload, sc.search)
    assert res.error_code == 0 and res.lambda_max == core.lambda_max > 0.0


def _pose_value(rng: random.Random):
    from geometry_msgs.msg import Pose

    p = Pose()
    for part, names in ((p.position, 'xyz'), (p.orientation, 'xyzw')):
        for k in names:
            if rng.random() < 0.5:
                setattr(part, k, rng.choice(FLOATS))
    return p


NEW_FIELDS = [                  # issue #20: (interface, field, how to set it, name in errors)
    (EvaluateMlcc, 'evaluate_mlcc', 'task.ee_displacement',
     lambda r, rng: setattr(r.task, 'ee_displacement', [_pose_value(rng)]),
     lambda r: r.result.error_code, lambda r: r.result.error_msg),
    (EvaluateMlcc, 'evaluate_mlcc', 'payload.frame',
     lambda r, rng: setattr(r, 'payload', [PayloadSpec(frame=rng.choice(
         STRINGS + ['link3', 'base_link', 'universe', 'ee']))]),
     lambda r: r.result.error_code, lambda r: r.result.error_msg),
    (DescribeRobot, 'describe_robot', 'q',
     lambda r, rng: setattr(r, 'q', _value(rng, 'sequence<double>', [])),
     lambda r: r.error_code, lambda r: r.error_msg),
    (DescribeRobot, 'describe_robot', 'named_configuration',
     lambda r, rng: setattr(r, 'named_configuration', rng.choice(STRINGS)),
     lambda r: r.error_code, lambda r: r.error_msg),
    (DescribeRobot, 'describe_robot', 'base_pose',
     lambda r, rng: setattr(r, 'base_pose', [_pose_value(rng)]),
     lambda r: r.error_code, lambda r: r.error_msg),
]


@pytest.mark.parametrize('srv,name,field,fill,code,msg', NEW_FIELDS,
                         ids=[f'{f[1]}:{f[2]}' for f in NEW_FIELDS])
def test_fuzz_new_fields(ros, srv, name, field, fill, code, msg):
    """Boundary values in the fields of issue #20: a refusal names the field, never a crash."""
    rng = random.Random(f'ffsm-fuzz-{name}-{field}')
    refused = 0
    for case in range(FUZZ_CASES):
        req = _base(srv.Request)
        fill(req, rng)
        res = call(ros, srv, f"{ros['ns']}/{name}", req, timeout=ANSWER_S)
        assert code(res) in CODES, f'case {case}: bad error code {code(res)}'
        _check_numbers(res, f'{name}[{case}]')
        if code(res) == 1:
            refused += 1
            assert msg(res).startswith(field), f'case {case}: {msg(res)!r} does not name {field}'
    assert refused > 0          # the generator does produce malformed values for each field
