"""The scenario schema (issue #33): every key known, misspellings named, the page generated."""

from dataclasses import fields
from pathlib import Path

import pytest
import yaml

from ffsm_analysis.model.description import ModelError
from ffsm_analysis.model.errors import FfsmError
from ffsm_analysis.motion.constraints import (
    register_family,
    registered_families,
    unregister_family,
)
from ffsm_analysis.optimization.pso import PsoSettings
from ffsm_analysis.scenario import schema
from ffsm_analysis.scenario.config import load_config_dict, load_scenario

PKG = Path(__file__).resolve().parents[1]
PAGE = PKG.parents[2] / 'docs' / 'configuration.md'
SHIPPED = sorted((PKG / 'config').glob('*.yaml'))


def _limit_keys():
    return {k.name for k in schema.scenario_schema().keys if k.name == 'limits'
            for k in k.section.keys}


@pytest.mark.parametrize('path', SHIPPED, ids=[p.stem for p in SHIPPED])
def test_every_shipped_scenario_passes_the_schema(path):
    schema.validate(yaml.safe_load(path.read_text()))     # raises on any unknown key
    assert load_config_dict(path)['_path'] == str(path)


BAD = [
    ({'limts': {}}, 'limts', 'limits'),
    ({'task': {'tracking_mod': 2}}, 'task.tracking_mod', 'tracking_mode'),
    ({'model': {'spacecraft': {'mas': 1.0}}}, 'model.spacecraft.mas', 'mass'),
    ({'payload': {'coefficients': {'w': [0, 1]}}}, 'payload.coefficients.w', None),
    ({'payload': {'nominal_mas': 1.0}}, 'payload.nominal_mas', 'nominal_mass'),
    ({'limits': {'qdot_max_deg': 1.0}}, 'limits.qdot_max_deg', 'qdot_max_deg_s'),
    ({'limits': {'tol_clearence': 0.1}}, 'limits.tol_clearence', 'tol_clearance'),
    ({'geometry': {'spacecraft': {'bx': [1, 1, 1]}}}, 'geometry.spacecraft.bx', 'box'),
    ({'geometry': {'obstacles': [{'name': 'a', 'sphere': 1, 'rpy_dg': [0, 0, 0]}]}},
     r'geometry.obstacles\[0\].rpy_dg', 'rpy_deg'),
    ({'task': {'ee_trajectory': [{'tme': 0.0, 'pose': [0] * 6}]}},
     r'task.ee_trajectory\[0\].tme', 'time'),
    ({'search': {'initial_stepp': 0.1}}, 'search.initial_stepp', 'initial_step'),
    ({'ik': {'tolerence': 0.1}}, 'ik.tolerence', 'tolerance'),
    ({'pso': {'particle': 3}}, 'pso.particle', 'particles'),
]


@pytest.mark.parametrize('cfg, where, close', BAD, ids=[b[1] for b in BAD])
def test_a_misspelled_key_is_named_with_the_closest_valid_one(cfg, where, close):
    with pytest.raises(schema.SchemaError, match=rf'^{where}: unknown key') as info:
        schema.validate(cfg)
    text = str(info.value)
    assert (f'did you mean {close!r}?' in text) if close else ('did you mean' not in text)
    assert isinstance(info.value, ModelError | ValueError | FfsmError)
    assert info.value.field == where.replace('\\', '')


def test_load_scenario_refuses_a_misspelled_file_naming_it(tmp_path):
    cfg = yaml.safe_load((PKG / 'config' / 'paper.yaml').read_text())
    cfg['task']['feedbak_gain'] = cfg['task'].pop('feedback_gain')
    path = tmp_path / 'typo.yaml'
    path.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ValueError, match=r"task.feedbak_gain: unknown key \(did you mean "
                                         r"'feedback_gain'\?\).*typo.yaml"):
        load_scenario(path)
    child = tmp_path / 'child.yaml'             # an inherited file is checked too
    child.write_text(yaml.safe_dump({'inherit': 'typo.yaml'}))
    with pytest.raises(ValueError, match='feedbak_gain'):
        load_config_dict(child)


def test_sections_of_the_wrong_kind_are_refused():
    with pytest.raises(schema.SchemaError, match='task: expected a mapping'):
        schema.validate({'task': [1, 2]})
    with pytest.raises(schema.SchemaError, match='geometry.obstacles: expected a list'):
        schema.validate({'geometry': {'obstacles': {'box': [1, 1, 1]}}})
    schema.validate({'named_configurations_deg': {'anything': [0] * 7}})   # open names


def test_limit_keys_come_from_the_constraint_registry():
    expected = set()
    for cls in registered_families():
        for f in cls.fields:
            expected.add(f.name)
            if f.angle and f.shape != 'optional':
                expected.add(f.name + ('_deg_s' if '/s' in f.units else '_deg'))
    assert _limit_keys() == expected
    from test_registry import BaseSpeed  # a family registered at import time

    register_family(BaseSpeed)
    try:
        assert {'base_speed_max', 'tol_base_speed'} <= _limit_keys()
        schema.validate({'limits': {'base_speed_max': 0.1}})
    finally:
        unregister_family('base_speed')
    with pytest.raises(schema.SchemaError, match='limits.base_speed_max: unknown key'):
        schema.validate({'limits': {'base_speed_max': 0.1}})


def test_pso_keys_are_the_settings_fields():
    keys = {k.name: k.default for k in schema.PSO_KEYS}
    assert set(keys) == {f.name for f in fields(PsoSettings)}
    dft = PsoSettings()
    for name in ('particles', 'generations', 'c1', 'c2', 'velocity_clamp', 'seed'):
        assert float(keys[name]) == float(getattr(dft, name)), name
    assert keys['update'] == dft.update and keys['boundary'] == dft.boundary


def test_the_configuration_page_is_the_generated_one():
    assert PAGE.read_text(encoding='utf-8') == schema.markdown(), (
        'docs/configuration.md is stale: python -m ffsm_analysis.scenario.schema '
        'docs/configuration.md')
    page = PAGE.read_text(encoding='utf-8')
    for key in ('tracking_mode', 'clearance_min', 'qdot_max_deg_s', 'missing_mesh', 'mount_xyz'):
        assert f'`{key}`' in page
