"""doc/redundancy_study.py (README, "Redundancy resolution: how much payload the self-motion
buys") on its reduced set.

Runs the script's reduced set (``REDUCED``, about 15-25 s) and checks the facts the README reads
from the full table, each for its own reason:

* ``smallsat_6dof`` has 6 joints and tracks a 6-D twist (mode 1): J* is square and of full rank,
  so there is no self-motion and every scheme must return the minimum-norm solution itself --
  the same bits, hence the same search, lambda_max, binding and peaks (``==``, not approx).  The
  rank is checked independently of the redundancy module (singular values of J*).
* ``variant_base_inertia`` A: the minimum-norm MLCC 0.24 is bound by the 1 deg/s rate of joint 1;
  the kinetic-energy self-motion lowers that rate, lambda_max grows with the gain (measured 0.42
  at k = 0.1, 0.5725 at k = 0.3) until the base attitude binds.  0.5725 is the task's attitude
  ceiling (the README's sweep: every configuration clusters below it), and the diagnostic run
  shows why no scheme can lift it: at that payload phi_b_max is within 0.02 deg for all schemes
  (the payload's own momentum, fixed by the task, dominates what the base absorbs).
* ``variant_base_inertia`` B: min_norm is torque-bound at 0.57 and the kinetic-energy scheme
  attitude-bound at 0.5725: a different binding family but the same capacity within the search's
  resolution (the tolerance-free lambda* of min_norm is 0.5728, README forensics table).
* ``paper`` A: the printed case stays degenerate (min_norm 0, kinetic_energy k = 0.3 below 0.005,
  i.e. under 150 kg of 30 t).
* Myopic schemes: at the ceiling payload base_reaction k = 0.03 drives a joint rate to several
  times its limit; joint_rate k = 0.3 (a minimax whose active joints switch) makes qddot much
  rougher than min_norm's.  Measured: 3.98x the rate limit; 6.4 vs 0.072 deg/s^2.
"""

import importlib.util
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

from ffsm_analysis.motion.constraints import ConstraintKind
from ffsm_analysis.scenario.config import load_scenario

SCRIPT = Path(__file__).resolve().parents[1] / 'doc' / 'redundancy_study.py'


def _load():
    spec = importlib.util.spec_from_file_location('ffsm_redundancy_study', SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


rs = _load()


pytestmark = pytest.mark.usefixtures('python_loop')   # see conftest.python_loop


@pytest.fixture(scope='module')
def rows():
    return rs.run(rs.REDUCED)


@pytest.fixture(scope='module')
def res(rows):
    return {(r['scenario'], r['conf'], r['scheme'], r['gain']): r['result'] for r in rows}


@pytest.fixture(scope='module')
def diag():
    cases = (('base_reaction', 0.03), ('kinetic_energy', 0.3), ('joint_rate', 0.3))
    return {(r['conf'], r['scheme']): r for r in rs.diagnose(cases=cases)}


def test_reduced_set_is_what_ran(rows):
    assert [(r['scenario'], r['conf'], r['scheme'], r['gain']) for r in rows] == list(rs.REDUCED)
    assert len(rs.full_cases()) == 3 * 2 * (1 + 3 * len(rs.GAINS))


def test_no_null_space_on_the_6_joint_arm(res):
    sc = load_scenario('smallsat_6dof')
    q = sc.system.configuration(sc.configuration('A'), sc.task().base_pose_ini)
    s = np.linalg.svd(sc.system.generalized_jacobian(q).j_star, compute_uv=False)
    assert s.size == 6 and s.min() > 1e-3 * s.max()           # square, full rank: r = 0
    ref = res[('smallsat_6dof', 'A', 'min_norm', None)]
    assert ref.competent and 0.0 < ref.lambda_max < 1.0
    for scheme in ('kinetic_energy', 'joint_rate'):
        r = res[('smallsat_6dof', 'A', scheme, 1.0)]
        assert r.lambda_max == ref.lambda_max
        assert (r.binding.kind, r.binding.index) == (ref.binding.kind, ref.binding.index)
        assert r.tau_max == ref.tau_max and r.phi_b_max == ref.phi_b_max
        assert r.evaluations == ref.evaluations
        assert np.array_equal(r.motion.q, ref.motion.q)


def test_kinetic_energy_lifts_the_rate_bound_configuration(res):
    mn = res[('variant_base_inertia', 'A', 'min_norm', None)]
    k1 = res[('variant_base_inertia', 'A', 'kinetic_energy', 0.1)]
    k3 = res[('variant_base_inertia', 'A', 'kinetic_energy', 0.3)]
    assert (mn.binding.kind, mn.binding.index) == (ConstraintKind.JOINT_RATE, 0)
    assert mn.lambda_max == pytest.approx(0.24, abs=0.005)
    assert k1.binding.kind == ConstraintKind.JOINT_RATE
    assert k1.lambda_max == pytest.approx(0.42, abs=0.005)
    assert k3.binding.kind == ConstraintKind.BASE_ATTITUDE
    assert k3.lambda_max == pytest.approx(0.5725, abs=0.005)
    assert mn.lambda_max < k1.lambda_max < k3.lambda_max
    assert k3.payload_mass > 2.0 * mn.payload_mass            # 17.2 t against 7.2 t


def test_torque_bound_configuration_gains_only_the_search_resolution(res):
    mn = res[('variant_base_inertia', 'B', 'min_norm', None)]
    ke = res[('variant_base_inertia', 'B', 'kinetic_energy', 0.3)]
    assert mn.binding.kind == ConstraintKind.JOINT_TORQUE
    assert ke.binding.kind == ConstraintKind.BASE_ATTITUDE
    assert ke.lambda_max >= mn.lambda_max and ke.lambda_max - mn.lambda_max < 0.005
    assert ke.tau_max < mn.tau_max                            # the torque is no longer binding
    # Both stop at the configuration-independent attitude ceiling reached from A.
    a = res[('variant_base_inertia', 'A', 'kinetic_energy', 0.3)]
    assert ke.lambda_max == a.lambda_max


def test_the_attitude_ceiling_does_not_move(diag):
    for conf in ('A', 'B'):
        ref = diag[(conf, 'min_norm')]['phi']
        assert 4.95 < ref < 5.0 + 0.02                        # at the 5 deg limit (tol 0.02)
        for scheme in ('base_reaction', 'kinetic_energy', 'joint_rate'):
            assert abs(diag[(conf, scheme)]['phi'] - ref) < 0.02, (conf, scheme)


def test_why_kinetic_energy_helps_and_the_others_do_not(diag):
    mn, ke = diag[('A', 'min_norm')], diag[('A', 'kinetic_energy')]
    assert mn['rate'] > 1.0 and mn['violation'].kind == ConstraintKind.JOINT_RATE
    assert ke['rate'] < 1.0 and ke['violation'] is None       # feasible at the ceiling
    assert ke['drift'] > 5.0                                  # by a different joint path
    br, jr = diag[('A', 'base_reaction')], diag[('A', 'joint_rate')]
    assert br['rate'] > 3.0 and br['violation'].kind == ConstraintKind.JOINT_RATE
    # The minimax optimum switches its active joints: a rough joint acceleration, and its
    # peak rate over the path exceeds min_norm's although it is smaller at every instant
    # for the configuration it is applied at.
    assert jr['qdd'] > 10.0 * mn['qdd'] and jr['rate'] > mn['rate']


def test_paper_case_stays_degenerate(res):
    mn = res[('paper', 'A', 'min_norm', None)]
    ke = res[('paper', 'A', 'kinetic_energy', 0.3)]
    assert mn.competent and mn.lambda_max == 0.0 and mn.binding.kind == ConstraintKind.JOINT_RATE
    assert 0.0 < ke.lambda_max < 0.005 and ke.payload_mass < 150.0


def test_table_and_figure(rows, tmp_path):
    text = rs.format_table(rows)
    for name in ('paper', 'variant_base_inertia', 'smallsat_6dof'):
        assert f'**{name}**' in text
    assert text.count('| **min_norm** (paper) |') == 3
    assert '| kinetic_energy | 0.3 | 0.5725 | 17175.0 | gamma_b (x) |' in text
    png = rs.write_figure(rows, tmp_path / 'f' / 'redundancy.png')
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_script_runs_standalone():
    out = subprocess.run([sys.executable, str(SCRIPT), '--help'], capture_output=True,
                         text=True, check=True, timeout=60)
    assert '--reduced' in out.stdout and '--figure' in out.stdout
