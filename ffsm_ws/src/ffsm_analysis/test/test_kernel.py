"""Compiled motion kernel (issue #13) against the Python loop, the reference formulation."""

import dataclasses
import os

import golden
import numpy as np
import pytest

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.capacity.reference import reference_run
from ffsm_analysis.motion import kernel
from ffsm_analysis.motion.constraints import ConstraintKind
from ffsm_analysis.motion.tracking import TrackingMode, TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario

needs_ext = pytest.mark.skipif(
    not kernel.available(),
    reason='ffsm_kernel extension not built (colcon package ffsm_kernel): nothing to compare')

SCENARIOS = ('paper', 'variant_base_inertia')

pytestmark = pytest.mark.golden


@pytest.fixture(autouse=True)
def kernel_auto(monkeypatch):
    """Both paths are chosen per call here: a caller's FFSM_KERNEL=python must not leak in."""
    monkeypatch.setenv('FFSM_KERNEL', 'auto')


@pytest.fixture(scope='module')
def scenarios():
    return {name: load_scenario(name) for name in SCENARIOS}


def tracker(sc, conf, **kw):
    return TrajectoryTracker(sc.system, sc.task(sc.configuration(conf), **kw), sc.limits)


def run(monkeypatch, which, fn, *args, **kw):
    monkeypatch.setenv('FFSM_KERNEL', which)
    try:
        return fn(*args, **kw)
    finally:
        monkeypatch.setenv('FFSM_KERNEL', 'auto')


FIELDS = ('q', 'qdot', 'qddot', 'base', 'base_euler', 'base_twist_local')


def assert_same_motion(a, b, samples=None, tau_rtol=1e-9):
    k = samples or a.times.size
    assert a.times.size == b.times.size
    for f in FIELDS:
        x, y = getattr(a, f)[:k], getattr(b, f)[:k]
        assert np.allclose(x, y, rtol=0.0, atol=1e-9), f
    scale = max(np.abs(a.tau[:k]).max(), 1.0)
    assert np.allclose(a.tau[:k], b.tau[:k], rtol=tau_rtol, atol=1e-9 * scale)


@needs_ext
@pytest.mark.parametrize('name', SCENARIOS)
@pytest.mark.parametrize('conf', ('A', 'B'))
def test_mlcc_identical_on_both_paths(monkeypatch, scenarios, name, conf):
    sc = scenarios[name]
    tr = tracker(sc, conf)
    py = run(monkeypatch, 'python', evaluate_mlcc, tr, sc.payload, sc.search)
    cc = run(monkeypatch, 'compiled', evaluate_mlcc, tr, sc.payload, sc.search)
    assert cc.lambda_max == py.lambda_max
    assert cc.evaluations == py.evaluations and cc.refinements == py.refinements
    assert [e.lam for e in cc.trace] == [e.lam for e in py.trace]
    assert [e.feasible for e in cc.trace] == [e.feasible for e in py.trace]
    assert (cc.binding.kind, cc.binding.index) == (py.binding.kind, py.binding.index)
    assert cc.binding.time == py.binding.time
    assert_same_motion(cc.motion, py.motion)
    # Every early-exit run of the search stops at the same violation on both paths.
    for e_py, e_cc in zip(py.trace, cc.trace, strict=True):
        v_py, v_cc = e_py.detail.violation, e_cc.detail.violation
        assert (v_py is None) == (v_cc is None)
        if v_py is not None:
            assert (v_cc.kind, v_cc.index, v_cc.time) == (v_py.kind, v_py.index, v_py.time)
            assert v_cc.value == pytest.approx(v_py.value, rel=1e-9, abs=1e-12)


@needs_ext
@pytest.mark.parametrize('name', SCENARIOS)
@pytest.mark.parametrize('conf', ('A', 'B'))
def test_early_exit_runs_identical(monkeypatch, scenarios, name, conf):
    """Early-exit runs over lambda: same violation, same stop sample (array length), same arrays.

    The kernel checks every sample as it computes it, the Python loop every CHECK_BLOCK
    samples: both end the run at the sample of the first violation (asserted from its time).
    """
    sc = scenarios[name]
    tr = tracker(sc, conf)
    lengths = set()
    for lam in np.linspace(0.0, 1.0, 26):
        py = run(monkeypatch, 'python', tr.simulate, sc.payload, float(lam))
        cc = run(monkeypatch, 'compiled', tr.simulate, sc.payload, float(lam))
        assert cc.times.size == py.times.size
        assert (cc.feasible, cc.complete) == (py.feasible, py.complete)
        assert (py.violation is None) == (cc.violation is None)
        if py.violation is not None:
            v = py.violation
            assert (cc.violation.kind, cc.violation.index, cc.violation.time) == (
                v.kind, v.index, v.time)
            after = v.kind in (ConstraintKind.JOINT_ANGLE, ConstraintKind.BASE_ATTITUDE)
            assert py.times[-1] + (tr.task.dt if after else 0.0) == pytest.approx(v.time)
        assert_same_motion(cc, py)
        lengths.add(py.times.size)
    assert len(lengths) > 1          # the sweep stops at different blocks


def _limit_variants(sc, conf):
    """Limits under which each family binds first somewhere, infinite limits, asymmetric ranges."""
    lim = sc.limits
    q0 = sc.configuration(conf)
    n = q0.size
    return {
        'torque': dataclasses.replace(lim, tau_min=np.full(n, -40.0), tau_max=np.full(n, 15.0)),
        'angle': dataclasses.replace(lim, q_min=q0 - 0.02, q_max=q0 + np.linspace(0.01, 0.2, n)),
        'base_rate': dataclasses.replace(lim, base_rate_max=2e-4),
        'attitude': dataclasses.replace(lim, base_attitude_max=np.array([0.004, 0.02, 0.002])),
        'unbounded': dataclasses.replace(lim, q_min=np.full(n, -np.inf), q_max=np.full(n, np.inf),
                                         tau_min=np.full(n, -np.inf), tau_max=np.full(n, np.inf),
                                         qdot_max=np.full(n, np.inf)),
    }


@needs_ext
@pytest.mark.parametrize('variant', ('torque', 'angle', 'base_rate', 'attitude', 'unbounded'))
def test_compiled_checks_equal_the_block_checker(monkeypatch, scenarios, variant):
    """Every family, checked in C++ sample by sample, gives the Python block checker's violation.

    Per limit set each run's violation (kind, joint/axis, time, value, limit), its stop sample
    and its arrays are those of the Python loop, with and without early exit; the sets make a
    different family bind first (each set's expected kind is asserted, so that a check that never
    fires cannot pass).
    """
    expect = {'torque': ConstraintKind.JOINT_TORQUE, 'angle': ConstraintKind.JOINT_ANGLE,
              'base_rate': ConstraintKind.BASE_RATE, 'attitude': ConstraintKind.BASE_ATTITUDE,
              'unbounded': ConstraintKind.BASE_ATTITUDE}[variant]
    kinds = set()
    for name in SCENARIOS:
        sc = scenarios[name]
        for conf in ('A', 'B'):
            lim = _limit_variants(sc, conf)[variant]
            tr = TrajectoryTracker(sc.system, sc.task(sc.configuration(conf)), lim)
            assert kernel.fallback_reason(tr) is None
            for lam in (0.0, 0.35, 1.0):
                for early_exit in (True, False):
                    if name == 'paper' and not early_exit and lam > 0.0:
                        continue    # the near-singular passage (see the paper full-run test)
                    py = run(monkeypatch, 'python', tr.simulate, sc.payload, lam, early_exit)
                    cc = run(monkeypatch, 'compiled', tr.simulate, sc.payload, lam, early_exit)
                    assert cc.times.size == py.times.size
                    assert (cc.feasible, cc.complete) == (py.feasible, py.complete)
                    assert (py.violation is None) == (cc.violation is None)
                    if py.violation is not None:
                        a, b = cc.violation, py.violation
                        assert (a.kind, a.index, a.time, a.limit) == (b.kind, b.index, b.time,
                                                                      b.limit)
                        assert a.value == pytest.approx(b.value, rel=1e-9, abs=1e-12)
                        kinds.add(b.kind)
                    assert_same_motion(cc, py)
    assert expect in kinds
    if variant == 'unbounded':           # no joint limits left: only the attitude can bind
        assert kinds == {ConstraintKind.BASE_ATTITUDE}


@needs_ext
@pytest.mark.parametrize('conf', ('A', 'B'))
def test_full_run_equals_python_loop_variant(monkeypatch, scenarios, conf):
    sc = scenarios['variant_base_inertia']
    tr = tracker(sc, conf)
    for lam in (0.0, 0.3, 1.0):
        py = run(monkeypatch, 'python', tr.simulate, sc.payload, lam,
                 early_exit=False)
        cc = run(monkeypatch, 'compiled', tr.simulate, sc.payload, lam,
                 early_exit=False)
        assert py.complete and cc.complete
        assert cc.feasible == py.feasible
        assert_same_motion(cc, py)


LAM_PASSAGE = 0.3          # the golden full runs' coefficient: the passage ends the prefix


@needs_ext
@pytest.mark.parametrize('conf', ('A', 'B'))
def test_full_run_paper_through_the_near_singular_passage(monkeypatch, scenarios, conf):
    """The printed arm's path passes J* with sigma_min ~ 1e-3 (lambda 0.3: A ~ 25 s, B ~ 24 s).

    There a rounding difference of 1e-16 grows to O(1) within tens of samples.  The kernel, the
    Python loop and the reference formulation (pinv) agree to 1e-9 on the trusted prefix that a
    1e-14 shadow of the Python loop measures (golden.py); after it they are three rounding
    realizations of the passage, none more right than the others, and each still conserves the
    momentum and realizes Eq. 10 to rounding.
    """
    sc = scenarios['paper']
    tr = tracker(sc, conf)
    py = run(monkeypatch, 'python', tr.simulate, sc.payload, LAM_PASSAGE, early_exit=False)
    cc = run(monkeypatch, 'compiled', tr.simulate, sc.payload, LAM_PASSAGE, early_exit=False)
    ref = reference_run(tr, sc.payload, LAM_PASSAGE)
    q0 = tr.task.q_ini
    shadows = [run(monkeypatch, 'python', TrajectoryTracker(
        sc.system, sc.task(q0 * (1.0 + s * golden.SHADOW)), sc.limits).simulate, sc.payload,
        LAM_PASSAGE, early_exit=False) for s in (1, -1)]
    k = golden.trusted_samples(py, shadows)
    assert 150 < k < 400, k            # the passage (sigma_min(J*) < 0.05 from ~21 s) ends it
    assert_same_motion(cc, py, samples=k)
    assert np.abs(py.q[:k] - ref['q'][:k]).max() < 1e-9
    assert py.complete and cc.complete
    for name, res in (('python', py), ('kernel', cc)):
        golden.check_invariants(tr, res, sc.payload, LAM_PASSAGE, name, start=k)


@needs_ext
def test_singularity_reported_on_both_paths(monkeypatch):
    """An indefinite H_b (base mass made negative): both paths stop at t = 0 as singular."""
    sc = load_scenario('variant_base_inertia')          # own copy: its model is changed here
    m = sc.system.model
    base = m.inertias[1].copy()
    base.mass = -100.0 * base.mass
    m.inertias[1] = base
    tr = tracker(sc, 'A')
    for early_exit in (True, False):
        py = run(monkeypatch, 'python', tr.simulate, sc.payload, 0.2, early_exit)
        cc = run(monkeypatch, 'compiled', tr.simulate, sc.payload, 0.2, early_exit)
        assert py.violation.kind == ConstraintKind.SINGULARITY
        assert (cc.violation.kind, cc.violation.time) == (py.violation.kind, 0.0)
        assert not cc.feasible and cc.times.size == py.times.size == 1
        assert np.array_equal(cc.base, py.base)


def test_fallback_decisions(monkeypatch, scenarios):
    sc = scenarios['variant_base_inertia']
    monkeypatch.setenv('FFSM_KERNEL', 'python')
    assert kernel.fallback_reason(tracker(sc, 'A')) == 'FFSM_KERNEL=python'
    monkeypatch.setenv('FFSM_KERNEL', 'auto')
    if kernel.available():
        assert kernel.fallback_reason(tracker(sc, 'A')) is None
        assert 'feedback' in kernel.fallback_reason(tracker(sc, 'A', feedback_gain=0.5))
        tr2 = tracker(sc, 'A', mode=TrackingMode.POSITION_FIXED_BASE_ATTITUDE)
        assert 'mode 2' in kernel.fallback_reason(tr2)
        tr3 = tracker(sc, 'A', momentum=np.r_[0.0, 0.0, 0.0, 0.0, 0.0, 10.0])
        assert 'momentum' in kernel.fallback_reason(tr3)
        tr4 = tracker(sc, 'A', redundancy='kinetic_energy')
        assert 'redundancy' in kernel.fallback_reason(tr4)
        lim = dataclasses.replace(sc.limits, ee_position_error_max=0.01)
        tr5 = TrajectoryTracker(sc.system, sc.task(sc.configuration('A')), lim)
        assert 'tracking-error' in kernel.fallback_reason(tr5)
    monkeypatch.setenv('FFSM_KERNEL', 'bogus')
    with pytest.raises(ValueError, match='FFSM_KERNEL'):
        kernel.mode()


def test_missing_extension_falls_back_or_raises(monkeypatch, scenarios):
    sc = scenarios['variant_base_inertia']
    tr = tracker(sc, 'B')
    monkeypatch.setattr(kernel, '_EXT', None)
    monkeypatch.setattr(kernel, '_REASON', 'ffsm_kernel extension not built (test)')
    monkeypatch.setenv('FFSM_KERNEL', 'auto')
    assert 'not built' in kernel.status()
    r = tr.simulate(sc.payload, 0.3, early_exit=False)       # the Python loop
    rec = reference_run(tr, sc.payload, 0.3)
    assert np.allclose(r.q, rec['q'], atol=1e-12)
    monkeypatch.setenv('FFSM_KERNEL', 'compiled')
    with pytest.raises(kernel.KernelUnavailable, match='not built'):
        tr.simulate(sc.payload, 0.3)


@needs_ext
def test_kernel_rejects_wrong_arrays(scenarios):
    from ffsm_kernel import _ffsm_kernel as ext

    s = scenarios['variant_base_inertia'].system
    mot = ext.Motion(s.model, s.ee_id)
    nq, nv, n = s.model.nq, s.model.nv, s.n
    k = 4
    checks = ext.Checks([(0, True, False, -np.ones(n), np.ones(n))], np.r_[0.0, 0.0, 0.0, 1.0])
    args = [np.zeros((k, 6)), 0.1, True, checks, np.zeros(nq), np.zeros((k, nq)),
            np.zeros((k, nv)), np.zeros((k, n)), np.zeros((k, n)), np.zeros((k, 3))]
    bad = list(args)
    bad[6] = np.zeros((k, nv))[:, ::1].T.copy().T           # Fortran order: refused, not copied
    with pytest.raises(ValueError, match='C-contiguous'):
        mot.track(*bad)
    bad = list(args)
    bad[7] = np.zeros((k + 1, n))
    with pytest.raises(ValueError, match='shapes'):
        mot.track(*bad)
    bad = list(args)
    bad[3] = ext.Checks([(3, False, False, -np.ones(3), np.ones(3))], np.r_[0.0, 0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match='family does not match'):
        mot.track(*bad)
    with pytest.raises(ValueError, match='quantity'):
        ext.Checks([(9, True, False, np.ones(1), np.ones(1))], np.r_[0.0, 0.0, 0.0, 1.0])
    with pytest.raises(TypeError, match='pinocchio.Model'):
        ext.Motion(object(), 0)
    assert os.environ.get('FFSM_KERNEL', 'auto') in kernel.MODES


def test_ci_builds_the_extension():
    """CI (CI=true, `make test` from a fresh clone) must have built and loaded the kernel."""
    if os.environ.get('CI', '').lower() != 'true':
        pytest.skip('not a CI run (CI != true): a missing extension is allowed (Python fallback)')
    assert kernel.available(), kernel.status()


@pytest.fixture(scope='module')
def golden_scenarios():
    return {n: load_scenario(n) for n in golden.SCENARIOS}


@needs_ext
@pytest.mark.parametrize('key', golden.golden_params(variants=('m1',)))
def test_kernel_reproduces_the_golden_values(golden_scenarios, key):
    """The golden keys that the kernel takes (mode 1 open loop: 3 scenarios x 2 configurations
    x MLCC and full run), compared as test_golden does (the others run the Python loop there)."""
    sc = golden_scenarios[key.split('/')[0]]
    tr = golden.check_golden_key(sc, key, golden.load_5f8875d()[key],
                                 golden.load_conditioning()['runs'][key])
    assert kernel.fallback_reason(tr) is None
