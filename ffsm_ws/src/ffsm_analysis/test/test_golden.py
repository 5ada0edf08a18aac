"""Golden results: the 48 runs of commit 5f8875d on any CPU, BLAS and compiler (issue #19).

How each run is compared, and why at which tolerance, is in ``golden.py``: well-conditioned
runs against 5f8875d's values at 1e-9 of each quantity's scale; runs through a near-singular
passage or an unstable discretization only on their trusted prefix (measured by a rounding-level
input perturbation), and after it on the physics (momentum, Eq. 10 rows).
"""

import dataclasses

import golden
import numpy as np
import pytest

from ffsm_analysis.scenario.config import load_scenario

pytestmark = [pytest.mark.usefixtures('python_loop'),     # see conftest.python_loop
              pytest.mark.golden]


@pytest.fixture(scope='module')
def scenarios():
    return {n: load_scenario(n) for n in golden.SCENARIOS}


REF = golden.load_5f8875d()
COND = golden.load_conditioning()


def test_the_golden_set_is_complete():
    assert set(COND['runs']) == set(REF) and len(REF) == 48
    whole = [k for k, c in COND['runs'].items() if c['trusted_samples'] == c['samples_total']]
    # The other 18 pass the paper arm's near-singular passage or an unstable mode-2 run.
    assert len(whole) == 30


@pytest.mark.parametrize('key', golden.golden_params())
def test_golden_run(scenarios, key):
    golden.check_golden_key(scenarios[key.split('/')[0]], key, REF[key], COND['runs'][key])


def test_conditioning_file_matches_the_shadow_runs(scenarios):
    """The recorded prefixes are what a 1e-14 shadow measures here (two chaotic, one tame run).

    A prefix may end a few samples earlier or later on another machine (the divergence crosses
    1e-10 at a slightly different sample); it must never move by much, or the file is stale.
    """
    runs = COND['runs']
    for key in ('paper/A/m1/full0.3', 'smallsat_6dof/B/m2/full0.3', 'variant_base_inertia/B/m1'):
        sc = scenarios[key.split('/')[0]]
        _, _, nominal = golden.golden_run(sc, key)
        shadows = [golden.golden_run(sc, key, 1.0 + s * golden.SHADOW)[2] for s in (1, -1)]
        k = golden.trusted_samples(nominal, shadows)
        assert abs(k - runs[key]['trusted_samples']) <= 10, (key, k)


def test_invariants_catch_a_wrong_motion(scenarios):
    """The after-prefix checks can fail: a base twist or joint rate off by 1e-6 is caught."""
    sc = scenarios['variant_base_inertia']
    tr, _, motion = golden.golden_run(sc, 'variant_base_inertia/A/m1/full0.3')
    golden.check_invariants(tr, motion, sc.payload, 0.3, 'nominal')
    bad = dataclasses.replace(motion, base_twist_local=motion.base_twist_local * (1.0 + 1e-6))
    assert golden.momentum_residual(tr, bad, sc.payload, 0.3) > 1e-9
    bad = dataclasses.replace(motion, qdot=motion.qdot + 1e-6 * np.abs(motion.qdot).max())
    assert golden.tracking_rows_residual(tr, bad, sc.payload, 0.3) > 1.0
    with pytest.raises(AssertionError, match='margin'):
        cond = golden.summary(golden.prefix(motion, 400))
        cond['margins']['joint_rate'][0] += 1e-7
        golden.compare_summary(motion, cond, 'shifted')
