"""The backend boundary (issue #23): one contract over backend x constraint family x mode.

As crocoddyl's ``unittest/bindings/test_actions.py`` runs one generic case over a C++ model and
its Python twin, every (family, mode) case here runs the same :class:`RunSpec` through each
backend:

* ``python``, the reference loop: checked against physics it does not use itself (the momentum
  of Eq. 2 from Pinocchio's centroidal map, the commanded rows of Eq. 10 from the frame
  Jacobian; ``golden.check_invariants``), with and without early exit;
* ``compiled``: where :func:`kernel.select` gives it the spec, the same violation, stop sample,
  binding, margins and series as the Python loop (to the rounding tolerances of
  ``test_kernel.py``), and the physics; where it does not, the decision names why, the tracker
  runs the Python loop, and which combinations those are is asserted (the support table).

Plus the model/data split: a run leaves the system's shared ``pin.Model`` bit-identical, and two
trackers with different lambda on one system in one thread do not interfere.
"""

from __future__ import annotations

import dataclasses
import pickle

import golden
import numpy as np
import pytest

from ffsm_analysis.motion import kernel
from ffsm_analysis.motion.backend import RunData, RunSpec
from ffsm_analysis.motion.tracking import PythonLoop, TrackingMode, TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario

LAM = 0.35          # a payload that changes the motion (the variant's lambda_max is ~0.24-0.57)
CONF = 'A'
FAMILY_SETS = ('rate', 'torque', 'angle', 'base_rate', 'attitude', 'ee_error')
MODES = {
    'pose': {},
    'pose_feedback': {'feedback_gain': 0.5},
    'position_base_attitude': {'mode': TrackingMode.POSITION_FIXED_BASE_ATTITUDE},
    'null_space': {'redundancy': 'kinetic_energy', 'redundancy_gain': 0.5},
    'momentum': {'momentum': np.array([3.0, -2.0, 1.0, 400.0, -300.0, 250.0])},
}
# Why the kernel leaves a combination to the Python loop (kernel.fallback_reason's words).
EXPECTED_REASON = {'pose_feedback': 'feedback', 'position_base_attitude': 'mode 2',
                   'null_space': 'redundancy', 'momentum': 'momentum'}


@pytest.fixture(autouse=True)
def kernel_auto(monkeypatch):
    """The decision point is under test: a caller's FFSM_KERNEL must not leak in."""
    monkeypatch.setenv('FFSM_KERNEL', 'auto')


@pytest.fixture(scope='module')
def sc():
    return load_scenario('variant_base_inertia')


def limits(sc, which):
    """Limits under which ``which`` is tight (binds, or nearly, along the default task)."""
    lim, q0 = sc.limits, sc.configuration(CONF)
    n = q0.size
    return {
        'rate': dataclasses.replace(lim, qdot_max=np.full(n, 2e-3)),
        'torque': dataclasses.replace(lim, tau_min=np.full(n, -40.0), tau_max=np.full(n, 15.0)),
        'angle': dataclasses.replace(lim, q_min=q0 - 0.02, q_max=q0 + np.linspace(0.01, 0.2, n)),
        'base_rate': dataclasses.replace(lim, base_rate_max=2e-4),
        'attitude': dataclasses.replace(lim, base_attitude_max=np.array([0.004, 0.02, 0.002])),
        'ee_error': dataclasses.replace(lim, ee_position_error_max=1e-4,
                                        ee_orientation_error_max=1e-4),
    }[which]


def tracker(sc, family, mode):
    return TrajectoryTracker(sc.system, sc.task(sc.configuration(CONF), **MODES[mode]),
                             limits(sc, family))


def assert_same_run(a, b):
    """Same violation, stop sample, binding, margins and series (test_kernel's tolerances)."""
    assert a.times.size == b.times.size
    assert (a.feasible, a.complete) == (b.feasible, b.complete)
    assert (a.violation is None) == (b.violation is None)
    if a.violation is not None:
        va, vb = a.violation, b.violation
        assert (va.kind, va.index, va.time, va.limit) == (vb.kind, vb.index, vb.time, vb.limit)
        assert va.value == pytest.approx(vb.value, rel=1e-9, abs=1e-12)
    ba, bb = a.binding(), b.binding()
    assert (ba.kind, ba.index, ba.time) == (bb.kind, bb.index, bb.time)
    assert ba.value == pytest.approx(bb.value, rel=1e-9, abs=1e-12)
    ma, mb = a.family_margins(), b.family_margins()
    assert ma.keys() == mb.keys()
    for name in ma:
        assert ma[name] == pytest.approx(mb[name], rel=1e-9, abs=1e-9), name
    for f in a.families():
        x, y = a.series(f.quantity), b.series(f.quantity)
        scale = max(float(np.abs(y).max()), 1.0)
        assert np.allclose(x, y, rtol=0.0, atol=1e-9 * scale), f.quantity


# The fast lane keeps pose tracking (the kernel's mode) for every family; the other modes, where
# the contract is the named fallback plus the reference physics, run in `make test` (slow tier).
@pytest.mark.parametrize('mode', [m if m == 'pose' else pytest.param(m, marks=pytest.mark.slow)
                                  for m in MODES])
@pytest.mark.parametrize('family', FAMILY_SETS)
@pytest.mark.parametrize('backend', ('python', 'compiled'))
def test_backend_contract(sc, backend, family, mode):
    tr = tracker(sc, family, mode)
    velocity = tr.path.velocity
    for early_exit in (True, False):
        spec = tr.run_spec(sc.payload, LAM, early_exit)
        ref = tr.record_result(spec, tr.python_loop.run(spec, tr.run_data))
        if backend == 'python':
            golden.check_invariants(tr, ref, sc.payload, LAM, f'{family}/{mode}')
            continue
        chosen, reason = tr.backend(spec)
        supported = mode == 'pose' and family != 'ee_error'
        if not kernel.available():
            assert chosen is tr.python_loop and 'not built' in reason
            continue
        if not supported:
            # The decision point names why, and the run is the Python loop's.
            want = 'tracking-error' if family == 'ee_error' and mode == 'pose' else \
                EXPECTED_REASON[mode]
            assert chosen is tr.python_loop and want in reason, reason
            assert_same_run(tr.simulate(sc.payload, LAM, early_exit), ref)
            continue
        assert reason is None and chosen is kernel.COMPILED
        got = tr.record_result(spec, kernel.COMPILED.run(spec, tr.run_data))
        assert_same_run(got, ref)
        golden.check_invariants(tr, got, sc.payload, LAM, f'{family}/{mode}/compiled')
        assert_same_run(tr.simulate(sc.payload, LAM, early_exit), ref)
    assert tr.path.velocity is velocity            # no backend rewrites the tracker's path


def test_the_contract_fires(sc):
    """The tight sets do bind (a contract over runs that never violate would prove little)."""
    kinds = {tracker(sc, f, 'pose').simulate(sc.payload, LAM).violation.kind
             for f in ('rate', 'torque', 'angle', 'base_rate', 'attitude')}
    assert len(kinds) == 5


def inertias(model):
    return np.array([model.inertias[j].toDynamicParameters() for j in range(model.njoints)])


@pytest.mark.parametrize('which', ('auto', 'python'))
def test_a_run_leaves_the_shared_model_bit_identical(sc, monkeypatch, which):
    """The payload is an input of the run: the system's pin.Model is never written."""
    monkeypatch.setenv('FFSM_KERNEL', which)
    sysm = sc.system
    sysm.set_payload(None)
    before, lam_before = inertias(sysm.model), sysm.payload_lambda
    for mode in ('pose', 'pose_feedback'):
        tr = tracker(sc, 'torque', mode)
        res = tr.simulate(sc.payload, 0.8, early_exit=False)
        assert res.times.size == tr.path.samples
    after = inertias(sysm.model)
    assert np.array_equal(before, after) and sysm.payload_lambda == lam_before
    # The run did use the payload: its private model's last link is the fused body (Eq. 5).
    fused = tr.run_data.model.inertias[sysm.last_joint]
    assert fused.mass == pytest.approx(sysm.link_inertia.mass + 0.8 * sc.payload.mass)


@pytest.mark.parametrize('mode', ('pose', 'pose_feedback'))
def test_two_trackers_with_different_lambda_do_not_interfere(sc, mode):
    """Interleaved runs of two trackers on one system equal each tracker's runs alone."""
    a, b = tracker(sc, 'torque', mode), tracker(sc, 'torque', mode)
    alone_a = tracker(sc, 'torque', mode).simulate(sc.payload, 0.1, early_exit=False)
    alone_b = tracker(sc, 'torque', mode).simulate(sc.payload, 0.9, early_exit=False)
    got = []
    for _ in range(2):
        got.append((a.simulate(sc.payload, 0.1, early_exit=False),
                    b.simulate(sc.payload, 0.9, early_exit=False)))
    # Same inputs, same code, same process: equal to rounding (1e-12 of the scale).
    for ra, rb in got:
        assert_same_run(ra, alone_a)
        assert_same_run(rb, alone_b)
        assert np.allclose(ra.tau, alone_a.tau, rtol=1e-12, atol=0.0)
        assert np.allclose(rb.tau, alone_b.tau, rtol=1e-12, atol=0.0)
    # ... and the two lambdas do give different motions (the test could fail).
    assert np.abs(alone_a.tau - alone_b.tau).max() > 1.0


def test_spec_is_frozen_and_a_tracker_pickles(sc):
    tr = tracker(sc, 'torque', 'pose')
    spec = tr.run_spec(sc.payload, LAM)
    assert isinstance(spec, RunSpec) and spec.lam == LAM
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.lam = 1.0
    first = tr.simulate(sc.payload, LAM, early_exit=False)
    copy = pickle.loads(pickle.dumps(tr))
    assert isinstance(copy.run_data, RunData) and isinstance(copy.python_loop, PythonLoop)
    assert copy.run_data.model is not copy.system.model
    assert_same_run(copy.simulate(sc.payload, LAM, early_exit=False), first)
