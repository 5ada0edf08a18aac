"""Where the model and its limits come from: scenario model keys, robot_description, limit policy.

* every ``model`` key of a scenario applies to a ``robot_description`` model exactly as to the
  same URDF given as ``model.file`` (issue #25 N7: ``base_inertia_scale`` was dropped), or is
  refused; a test per key, and a test that every key has one;
* a robot given by ``robot_description`` takes its joint limits from its URDF: a *shipped*
  scenario's limits (the paper arm's 1 deg/s) never apply to it, the operator's own file's do;
* a scenario written for another joint count is one error line naming both counts;
* worker processes rebuild the same mounted model from a ``ScenarioSource``.
"""

from pathlib import Path
import pickle

import numpy as np
import pytest
import yaml

from ffsm_analysis.model.description import ModelError
from ffsm_analysis.model.mounting import SpacecraftSpec
from ffsm_analysis.scenario import config
from ffsm_analysis.scenario.config import ScenarioSource, load_scenario

PKG = Path(__file__).resolve().parents[1]
MODELS = PKG / 'models'
SMALLSAT = MODELS / 'smallsat_6dof.urdf'
CANADARM2 = MODELS / 'SSRMS_Canadarm2.urdf'
ISS_LIKE = {'mass': 4.0e5, 'com': [0.5, -0.2, 0.1], 'inertia': [1.2e8, 1.0e8, 2.0e8],
            'mount_xyz': [2.0, 1.0, 4.0], 'mount_rpy': [0.0, 0.1, 0.2]}


def _write(tmp_path: Path, name: str, cfg: dict) -> Path:
    p = tmp_path / f'{name}.yaml'
    p.write_text(yaml.safe_dump(cfg))
    return p


def _same_system(a, b) -> None:
    """Same bodies, frames and limits: mass matrices and EE poses at two configurations."""
    assert a.system.joint_names == b.system.joint_names
    ia, ib = a.system.model.inertias[1], b.system.model.inertias[1]
    assert ia.isApprox(ib, 1e-12), (ia, ib)
    rng = np.random.default_rng(4)
    for q in (np.zeros(a.system.n), rng.uniform(-1.0, 1.0, a.system.n)):
        qa, qb = a.system.configuration(q), b.system.configuration(q)
        np.testing.assert_allclose(a.system.mass_matrix(qa), b.system.mass_matrix(qb),
                                   rtol=1e-12, atol=1e-9)
        assert a.system.ee_pose(qa).isApprox(b.system.ee_pose(qb), 1e-12)
    for name in ('q_min', 'q_max', 'qdot_max', 'tau_min', 'tau_max'):
        np.testing.assert_array_equal(getattr(a.limits, name), getattr(b.limits, name))


def _both(tmp_path: Path, model_extra: dict, urdf: Path = SMALLSAT):
    """The same scenario with the URDF as model.file and as robot_description."""
    base = yaml.safe_load((PKG / 'config' / 'smallsat_6dof.yaml').read_text())
    base['model'] = {'file': str(urdf), 'end_effector_frame': 'gripper_tcp', **model_extra}
    if 'end_effector_frame' in model_extra:         # the shipped payload frame is on link6
        base['payload'] = {**base['payload'], 'frame': ''}
    as_file = load_scenario(_write(tmp_path, 'as_file', base))
    return as_file, load_scenario(_write(tmp_path, 'as_rd', base), urdf.read_text())


def _case_file(tmp_path):
    a, b = _both(tmp_path, {})
    _same_system(a, b)
    assert b.model_file == 'robot_description' and a.model_file == str(SMALLSAT)
    assert any("robot_description replaces the scenario's model.file" in n for n in b.notes)


def _case_end_effector_frame(tmp_path):
    a, b = _both(tmp_path, {'end_effector_frame': 'link5'})
    _same_system(a, b)
    m = b.system.model
    assert m.frames[b.system.ee_id].parentJoint == m.getJointId('wrist_2')


def _case_base_inertia_scale(tmp_path):
    a, b = _both(tmp_path, {'base_inertia_scale': 3.0})
    _same_system(a, b)
    np.testing.assert_allclose(b.system.model.inertias[1].inertia,
                               3.0 * np.diag([95.0, 110.0, 80.0]))


def _case_base(tmp_path):
    a, b = _both(tmp_path, {'base': {'mass': 900.0, 'com': [0.1, 0.0, 0.0]}})
    _same_system(a, b)
    assert b.system.model.inertias[1].mass == 900.0


def _case_spacecraft(tmp_path):
    a, b = _both(tmp_path, {'spacecraft': ISS_LIKE})
    _same_system(a, b)
    assert b.system.model.inertias[1].mass == pytest.approx(4.0e5 + 480.0)   # + the fixed root
    assert b.warnings == [] and 'spacecraft' in b.urdf_text


MODEL_CASES = {'file': _case_file, 'end_effector_frame': _case_end_effector_frame,
               'base_inertia_scale': _case_base_inertia_scale, 'base': _case_base,
               'spacecraft': _case_spacecraft}


def test_every_model_key_has_a_case():
    assert set(MODEL_CASES) == set(config.MODEL_KEYS)


@pytest.mark.parametrize('key', sorted(MODEL_CASES))
def test_model_key_applies_to_robot_description(key, tmp_path):
    MODEL_CASES[key](tmp_path)


def test_unknown_or_conflicting_model_keys_are_refused(tmp_path):
    with pytest.raises(ModelError, match=r"model.colour: unknown key; known: \['file'"):
        _both(tmp_path, {'colour': 'red'})
    with pytest.raises(ModelError, match='model.base: exclusive with model.spacecraft'):
        _both(tmp_path, {'spacecraft': ISS_LIKE, 'base': {'mass': 10.0}})
    cfg = yaml.safe_load((PKG / 'config' / 'paper.yaml').read_text())
    cfg['model']['spacecraft'] = ISS_LIKE
    with pytest.raises(ModelError, match='model.spacecraft: a DH YAML description has its own'):
        load_scenario(_write(tmp_path, 'dh', cfg))


def test_base_inertia_scale_applies_to_the_shipped_urdf_as_robot_description():
    """Issue #25 N7: the shipped URDF under variant_base_inertia is the variant (7.5e6 kg m^2),
    the same system as the DH model (before: 7.5e4, i.e. the printed case, silently)."""
    dh = load_scenario('variant_base_inertia')
    rd = load_scenario('variant_base_inertia', (MODELS / 'paper_7dof.urdf').read_text())
    np.testing.assert_allclose(np.diag(rd.system.model.inertias[1].inertia), [7.5e6] * 3)
    q = dh.system.configuration(dh.configuration('A'))
    np.testing.assert_allclose(rd.system.mass_matrix(q), dh.system.mass_matrix(q),
                               rtol=1e-9, atol=1e-6)


# --- the limit policy -------------------------------------------------------------------------
def test_shipped_scenario_limits_never_apply_to_a_robot_description():
    """robot_description + the default scenario: the URDF's 4 deg/s, 2332 N m, +-270 deg (before:
    the paper arm's 1 deg/s, 500 N m, +-180 deg, 'limits from: ... scenario')."""
    sc = load_scenario('paper', CANADARM2.read_text())
    np.testing.assert_array_equal(sc.limits.qdot_max, np.full(7, 0.0698132))
    np.testing.assert_array_equal(sc.limits.tau_max, np.full(7, 2332.0))
    np.testing.assert_array_equal(sc.limits.q_max, np.full(7, 4.71239))
    assert set(sc.limit_sources.values()) == {'model'}
    assert any("shipped scenario 'paper'" in n for n in sc.notes)
    # the shipped scenario's own robot keeps its scenario limits
    assert load_scenario('paper').limit_sources['qdot_max'] == 'scenario'


def test_the_operators_own_scenario_limits_apply_to_a_robot_description(tmp_path):
    """A file the operator wrote (here inheriting the shipped paper.yaml) overrides the URDF with
    the keys it sets itself; the inherited shipped keys still do not apply."""
    own = _write(tmp_path, 'mine', {'inherit': str(PKG / 'config' / 'paper.yaml'),
                                    'limits': {'qdot_max_deg_s': 2.0}})
    sc = load_scenario(own, CANADARM2.read_text())
    np.testing.assert_allclose(sc.limits.qdot_max, np.radians(2.0))
    np.testing.assert_array_equal(sc.limits.tau_max, np.full(7, 2332.0))
    assert sc.limit_sources['qdot_max'] == 'scenario' and sc.limit_sources['tau_max'] == 'model'
    copy = tmp_path / 'copy.yaml'                       # a copied file is the operator's own
    copy.write_text((PKG / 'config' / 'paper.yaml').read_text())
    sc = load_scenario(copy, CANADARM2.read_text())
    np.testing.assert_allclose(sc.limits.qdot_max, np.radians(1.0))
    assert sc.limit_sources['tau_max'] == 'scenario'


def test_missing_urdf_rate_and_torque_limits_are_still_refused():
    """Placeholder rate and effort limits (1e9) stay unbounded under the paper scenario (not the
    paper arm's 1 deg/s and 500 N m, as before): an analysis needs the values from the
    operator's scenario or the request."""
    from ffsm_analysis.nodes.conversions import RequestError, require_bounded

    text = CANADARM2.read_text().replace('effort="2332" velocity="0.0698132"',
                                         'effort="1e9" velocity="1e9"')
    sc = load_scenario('paper', text)
    assert np.all(np.isinf(sc.limits.qdot_max)) and np.all(np.isinf(sc.limits.tau_max))
    with pytest.raises(RequestError, match=r"limits.qdot_max: joints \['Base_Joint'"):
        require_bounded(sc.limits, sc.system.joint_names)


# --- joint counts -----------------------------------------------------------------------------
def test_a_scenario_for_another_joint_count_is_one_line_naming_both():
    with pytest.raises(ModelError) as err:
        load_scenario('smallsat_6dof', CANADARM2.read_text(), 'EE_SSRMS')
    msg = str(err.value)
    assert '\n' not in msg
    assert "scenario 'smallsat_6dof' is written for 6 joints" in msg
    assert 'robot_description has 7 joints (Base_Joint, Shoulder_Roll' in msg


def test_a_per_joint_limit_list_of_another_length_is_named(tmp_path):
    cfg = yaml.safe_load((PKG / 'config' / 'smallsat_6dof.yaml').read_text())
    cfg['model']['file'] = str(SMALLSAT)
    cfg['limits']['tau_max'] = [1.0, 2.0, 3.0]
    with pytest.raises(ModelError, match=r'limits.tau_max has 3 values\) but the model '
                                         r'\(smallsat_6dof.urdf\) has 6 joints'):
        load_scenario(_write(tmp_path, 'bad', cfg))


# --- workers ----------------------------------------------------------------------------------
def _base_mass(source) -> float:
    from ffsm_analysis.scenario.parallel import cached_scenario

    return float(cached_scenario(source).system.model.inertias[1].mass)


def test_worker_processes_build_the_mounted_model():
    from ffsm_analysis.scenario.parallel import ProcessExecutor, scenario_key

    spec = SpacecraftSpec.parse(ISS_LIKE)
    source = scenario_key(ScenarioSource('paper', CANADARM2.read_text(), 'EE_SSRMS', spec))
    assert isinstance(source, ScenarioSource) and source.spacecraft == spec
    assert pickle.loads(pickle.dumps(source)) == source and hash(source) == hash(
        pickle.loads(pickle.dumps(source)))
    only_mount = scenario_key(ScenarioSource('smallsat_6dof', spacecraft=spec))
    assert isinstance(only_mount, ScenarioSource)        # a mount alone is an override too
    expected = 4.0e5 + 243.66
    assert _base_mass(source) == pytest.approx(expected)
    with ProcessExecutor(2, scenario=source) as ex:
        assert ex.map(_base_mass, [source] * 3) == [pytest.approx(expected)] * 3
