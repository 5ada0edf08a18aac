"""One system, many threads (issue #31): no analysis writes the shared model or shares a pin.Data.

The node's service group and its goal screening use one ``compute_scenario.system``; the
capacity breakdown used to fuse its payload into that system's ``model`` and compute J* in its
one ``pin.Data``, so a second request could see the first one's payload or scratch values.
Here two breakdowns with different payloads run at once, with the interpreter switching
threads every 10 us, and must equal the same calls made one after the other, bit for bit.
"""

import dataclasses
import sys
import threading

import numpy as np
import pytest

from ffsm_analysis.capacity.breakdown import evaluate_capacity, singular_values
from ffsm_analysis.capacity.reference import reference_run
from ffsm_analysis.motion.estimates import base_rotation_estimate
from ffsm_analysis.scenario.problem import Problem

SCEN = 'paper'


@pytest.fixture(scope='module')
def problem():
    return Problem.from_overrides(SCEN, {'dt': 0.5})


@pytest.fixture(scope='module')
def setup(problem):
    sc = problem.scenario()
    q = sc.configuration('A')
    trackers = (problem.tracker(q), problem.tracker(q))   # one per request, one system
    assert trackers[0].system is trackers[1].system is sc.system
    payload, _, search = problem.resolved()
    light = dataclasses.replace(payload, mass=payload.mass * 0.25)
    return sc.system, trackers, payload, light, search


def _inertias(system):
    return [system.model.inertias[j].toDynamicParameters().copy()
            for j in range(system.model.njoints)]


def _fingerprint(m):
    """Everything of a breakdown result that depends on the payload, as exact floats."""
    fam = [(f.name, f.lambda_limit, f.binds, f.index, f.time) for f in m.family_limits]
    s = m.singularity
    return (m.lambda_max, m.competent, m.binding.kind_name, tuple(fam),
            s.min_singular_value, s.time, s.upper_min_singular_value, s.upper_time)


@pytest.fixture
def fast_switching():
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)
    yield
    sys.setswitchinterval(old)


def _in_threads(jobs):
    out, errors = [None] * len(jobs), []

    def run(i):
        try:
            out[i] = jobs[i]()
        except Exception as exc:          # noqa: BLE001 - reported by the assertion below
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(jobs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(600)
    assert not errors, errors
    return out


def test_breakdowns_with_different_payloads_in_threads_equal_the_sequential_ones(
        setup, fast_switching):
    system, trackers, heavy, light, search = setup
    before = _inertias(system)
    seq = [_fingerprint(evaluate_capacity(t, p, search))
           for t, p in zip(trackers, (heavy, light), strict=True)]
    assert seq[0] != seq[1]                  # the payloads give different answers
    assert all(np.array_equal(a, b) for a, b in zip(_inertias(system), before, strict=True))
    jobs = [lambda t=t, p=p: [_fingerprint(evaluate_capacity(t, p, search)) for _ in range(1)]
            for t, p in zip(trackers, (heavy, light), strict=True)]
    got = _in_threads(jobs)
    assert got == [[seq[0]], [seq[1]]]
    assert all(np.array_equal(a, b) for a, b in zip(_inertias(system), before, strict=True))


def test_singular_values_in_threads_do_not_share_scratch_or_payload(setup, fast_switching):
    system, trackers, heavy, light, _ = setup
    run = trackers[0].simulate(heavy, 0.5, early_exit=False)
    seq = [singular_values(trackers[0], run, p, 0.5) for p in (heavy, light)]
    assert not np.array_equal(seq[0], seq[1])
    got = _in_threads([lambda t=t, p=p: [singular_values(t, run, p, 0.5) for _ in range(4)]
                       for t, p in zip(trackers, (heavy, light), strict=True)])
    for k in range(2):
        assert all(np.array_equal(g, seq[k]) for g in got[k])


def test_no_payload_analysis_writes_the_shared_model(setup):
    system, (tracker, _), heavy, _, _ = setup
    before = _inertias(system)
    base_rotation_estimate(tracker, heavy, 0.7)
    reference_run(tracker, heavy, 0.7)
    fused = system.with_payload(heavy, 0.7)
    assert fused.model is not system.model and fused.data is not system.data
    assert not np.array_equal(_inertias(fused)[system.last_joint], before[system.last_joint])
    assert all(np.array_equal(a, b) for a, b in zip(_inertias(system), before, strict=True))


def test_each_thread_has_its_own_pin_data(setup):
    system = setup[0]
    mine = system.data
    assert system.data is mine                       # one per thread, kept
    other = _in_threads([lambda: system.data])[0]
    assert other is not mine
    import pickle

    copy = pickle.loads(pickle.dumps(system))        # picklable; the copy builds its own
    q = system.configuration(np.zeros(system.n))
    assert np.array_equal(copy.mass_matrix(q), system.mass_matrix(q))
