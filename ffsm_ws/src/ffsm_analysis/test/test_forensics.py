"""doc/forensics.py (README, "What could explain the paper's numbers") on its reduced set."""

import importlib.util
import math
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.constraints import ConstraintKind
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario

pytestmark = pytest.mark.golden          # cross-path comparisons (golden.py, issue #19)

SCRIPT = Path(__file__).resolve().parents[1] / 'doc' / 'forensics.py'


def _load():
    spec = importlib.util.spec_from_file_location('ffsm_forensics', SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod                  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


fx = _load()


@pytest.fixture(scope='module')
def rows():
    return {(r['hypothesis'], r['conf']): r['result'] for r in fx.run(fx.REDUCED)}


def product(name, conf):
    sc = load_scenario(name)
    tr = TrajectoryTracker(sc.system, sc.task(sc.configuration(conf)), sc.limits)
    return evaluate_mlcc(tr, sc.payload, sc.search)


def same(a, b):
    assert a.competent == b.competent and a.lambda_max == b.lambda_max
    assert (a.binding.kind, a.binding.index) == (b.binding.kind, b.binding.index)
    assert a.tau_max == pytest.approx(b.tau_max, rel=1e-9)
    assert a.phi_b_max == pytest.approx(b.phi_b_max, rel=1e-9)


@pytest.mark.parametrize('conf', ['A', 'B'])
def test_h0_and_h3_reproduce_the_product(rows, conf):
    # H0 is the product on the printed case; H3 x100 (base inertia rescaled in the script) is
    # the shipped variant scenario (scaled in the model description).
    same(rows[('H0', conf)], product('paper', conf))
    same(rows[('H3 x100', conf)], product('variant_base_inertia', conf))
    assert rows[('H0', conf)].lambda_max < 0.005 and rows[('H3 x100', conf)].lambda_max > 0.2


def test_h1_gives_the_papers_pattern_not_its_numbers(rows):
    for scheme in ('pb', 'fixed'):
        a, b = rows[(f'H1 {scheme}', 'A')], rows[(f'H1 {scheme}', 'B')]
        # A torque-bound near 0.6 (paper 0.6103 / 499.43 N m / 4.77 deg) ...
        assert a.binding.kind == ConstraintKind.JOINT_TORQUE
        assert 0.5 < a.lambda_max < 0.8 and abs(a.lambda_max - 0.6103) > 0.03
        assert 495.0 <= a.tau_max <= 500.0
        assert 4.5 < math.degrees(a.phi_b_max) < 4.8
        # ... and B attitude-bound near 0.06-0.08 (paper 0.0753 / 4.98 deg).
        assert b.binding.kind == ConstraintKind.BASE_ATTITUDE
        assert 0.04 < b.lambda_max < 0.09
        assert 4.9 < math.degrees(b.phi_b_max) <= 5.0
    assert rows[('H1 pb', 'A')].lambda_max > rows[('H1 fixed', 'A')].lambda_max


def test_split_tracker_is_the_product_when_consistent():
    # kin_scale = 1 with free-floating ID is consistent physics: the wrapper's torque recomputation
    # and its violation order must give the product's own run.
    sc = load_scenario('variant_base_inertia')
    task = sc.task(sc.configuration('A'))
    ref = TrajectoryTracker(sc.system, task, sc.limits)
    split = fx.SplitPayloadTracker(sc.system, task, sc.limits, 1.0, 'ff')
    for lam in (0.3, 0.9):
        for early in (True, False):
            r, s = ref.simulate(sc.payload, lam, early), split.simulate(sc.payload, lam, early)
            assert r.feasible == s.feasible
            assert (r.violation is None) == (s.violation is None)
            if r.violation is not None:
                assert (r.violation.kind, r.violation.index, r.violation.time) == (
                    s.violation.kind, s.violation.index, s.violation.time)
            k = min(r.times.size, s.times.size)
            assert np.allclose(r.tau[:k], s.tau[:k], rtol=1e-8, atol=1e-6)


def test_h2_base_motion_does_not_see_the_payload():
    sc = load_scenario('paper')
    split = fx.SplitPayloadTracker(sc.system, sc.task(sc.configuration('B')), sc.limits,
                                   0.0, 'pb')
    r0, r1 = (split.simulate(sc.payload, lam, early_exit=False) for lam in (0.0, 0.5))
    assert np.array_equal(r0.base, r1.base) and np.array_equal(r0.q, r1.q)
    assert r1.tau_max > 3.0 * r0.tau_max          # the torques carry the payload in full


def test_script_runs_standalone():
    out = subprocess.run([sys.executable, str(SCRIPT), '--help'], capture_output=True,
                         text=True, check=True, timeout=60)
    assert '--reduced' in out.stdout
