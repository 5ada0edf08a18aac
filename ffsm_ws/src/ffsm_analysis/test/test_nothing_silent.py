"""Nothing silent (issue #35, item 2): each default, unit slip or ignored input is said.

Each case checks the warning or the refusal, and the value it is about: the paper's 5 deg
attitude limit applied to another robot (F4), degrees taken as radians (F6), a one-sided
torque range (F17), a bisection whose lower bound is already feasible (F9), a parameter
override the node does not know (F11), operator bounds as launch arguments (F12).
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from ffsm_analysis.capacity.duration import minimum_duration
from ffsm_analysis.model import mounting
from ffsm_analysis.model.mounting import SpacecraftSpec
from ffsm_analysis.motion.constraints import LimitsError
from ffsm_analysis.nodes import undeclared_overrides
from ffsm_analysis.nodes.bounds import RequestBounds
from ffsm_analysis.scenario.config import load_scenario

PKG = Path(__file__).resolve().parents[1]
SMALLSAT = PKG / 'models' / 'smallsat_6dof.urdf'


def scenario_file(tmp_path, limits=None, **extra):
    """A scenario of the 6-joint smallsat (not the paper's robot) with the given limits."""
    cfg = yaml.safe_load((PKG / 'config' / 'smallsat_6dof.yaml').read_text())
    cfg['model']['file'] = str(SMALLSAT)
    cfg.pop('limits')
    if limits is not None:
        cfg['limits'] = limits
    cfg.update(extra)
    p = tmp_path / 'mine.yaml'
    p.write_text(yaml.safe_dump(cfg))
    return p


def test_the_papers_defaults_on_another_robot_are_warnings(tmp_path):
    sc = load_scenario(scenario_file(tmp_path))
    w = [x for x in sc.warnings if "paper's defaults" in x]
    assert len(w) == 1 and 'base_attitude_max (5 deg)' in w[0] and 'tol_q' in w[0], sc.warnings
    np.testing.assert_allclose(sc.limits.base_attitude_max, math.radians(5.0))   # what it says
    # Set for this robot: no warning; and the paper's own robot takes its defaults silently.
    given = load_scenario(scenario_file(tmp_path, {
        'base_attitude_max_deg': [3, 3, 3], 'tol_q_deg': 1, 'tol_qdot_deg_s': 0.05,
        'tol_tau': 0.5, 'tol_base_attitude_deg': [0.02] * 3}))
    assert not [x for x in given.warnings if "paper's defaults" in x]
    assert load_scenario('paper').warnings == []


def test_shipped_limits_kept_for_a_robot_description_are_warnings():
    sc = load_scenario('smallsat_6dof', robot_description=SMALLSAT.read_text(),
                       end_effector_frame='gripper_tcp')
    assert any('shipped scenario' in w and 'base_attitude_max_deg' in w for w in sc.warnings)


def test_a_one_sided_torque_range_is_a_warning(tmp_path):
    sc = load_scenario(scenario_file(tmp_path, {'tau_max': 50.0,
                                                'base_attitude_max_deg': [5, 5, 5]}))
    assert any('tau_max is set without tau_min' in w for w in sc.warnings), sc.warnings
    assert not np.allclose(sc.limits.tau_min, -sc.limits.tau_max)      # indeed asymmetric
    both = load_scenario(scenario_file(tmp_path, {'tau_max': 50.0, 'tau_min': -50.0}))
    assert not any('without' in w for w in both.warnings)


@pytest.mark.parametrize('limits, key', [
    ({'base_attitude_max': [5, 5, 5]}, 'base_attitude_max_deg'),      # 5 rad: degrees surely
    ({'q_max': 170.0}, 'q_max_deg'),
    ({'tol_q': 5.0}, 'tol_q_deg'),
])
def test_degrees_given_as_radians_are_refused_naming_the_deg_key(tmp_path, limits, key):
    with pytest.raises(LimitsError, match=f'in degrees\\? use {key}'):
        load_scenario(scenario_file(tmp_path, limits))


def test_named_configurations_in_degrees_as_radians_are_refused(tmp_path):
    with pytest.raises(LimitsError, match='named_configurations_deg'):
        load_scenario(scenario_file(tmp_path, named_configurations={'C': [0, 90, 0, 0, 0, 0]}))


def test_a_mount_rpy_in_degrees_is_refused_and_the_deg_option_works(tmp_path, capsys):
    names = {'mass': '--mass', 'com': '--com', 'inertia': '--inertia',
             'mount_xyz': '--mount-xyz', 'mount_rpy': '--mount-rpy'}
    with pytest.raises(ValueError, match='--mount-rpy: 90 rad .* use --mount-rpy-deg'):
        SpacecraftSpec.validated(1000.0, [100.0] * 3, mount_rpy=[0, 90, 0], names=names)
    with pytest.raises(ValueError, match='model.spacecraft.mount_rpy_deg'):
        SpacecraftSpec.parse({'mass': 1000.0, 'inertia': [100.0] * 3, 'mount_rpy': [0, 90, 0]})
    arm = PKG / 'models' / 'chaser_6dof_thirdparty.urdf'
    base = [str(arm), '--mass', '1000', '--inertia', '100', '100', '100', '--ee-frame', 'EE_Link']
    assert mounting.main(base + ['--mount-rpy', '0', '90', '0', '-o', str(tmp_path)]) == 2
    assert '--mount-rpy-deg' in capsys.readouterr().err
    assert mounting.main(base + ['--mount-rpy-deg', '0', '90', '0', '-o', str(tmp_path)]) == 0
    assert 'rpy [0.0, 1.5707963' in capsys.readouterr().out          # pi / 2 rad


def test_a_feasible_lower_bound_of_the_bisection_is_said():
    sc = load_scenario('variant_base_inertia')
    task = sc.task(sc.configuration('B'), dt=0.5)
    lo = minimum_duration(sc.system, task, sc.limits, sc.payload, 0.1, 90.0, 160.0)
    assert lo.duration == 90.0 and lo.at_lower_bound and 'itself feasible' in lo.note
    found = minimum_duration(sc.system, task, sc.limits, sc.payload, 0.55, 20.0, 120.0)
    assert not found.at_lower_bound and found.note == '' and found.duration > 20.0


def test_undeclared_parameter_overrides_are_named_with_the_closest_declared():
    declared = ['scenario', 'robot_description', 'max_particles', 'use_sim_time']
    lines = undeclared_overrides(['robot_description_file', 'max_particle', 'scenario',
                                  'zzz'], declared)
    assert len(lines) == 3                                   # 'scenario' is declared
    text = '\n'.join(lines)
    assert "'robot_description_file' is not a parameter" in text and 'launch argument' in text
    assert "'max_particle'" in text and 'did you mean max_particles?' in text
    assert "'zzz'" in text and 'known: max_particles' in text


def test_operator_bounds_are_launch_arguments():
    pytest.importorskip('launch_ros', reason='launch_ros is not installed (make cli)')
    spec = importlib.util.spec_from_file_location('ffsm_launch', PKG / 'launch' / 'ffsm.launch.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    names = {a[0] for a in mod.ARGUMENTS}
    assert {f for f in RequestBounds.__dataclass_fields__} <= names
    assert mod.bound_parameters({'max_particles': '400', 'max_service_seconds': '1200'}) == {
        'max_particles': 400, 'max_service_seconds': 1200.0}
    with pytest.raises(RuntimeError, match='max_particles: expected an integer'):
        mod.bound_parameters({'max_particles': '4.5'})


def test_a_moved_module_names_where_it_went():
    with pytest.raises(ModuleNotFoundError, match="moved to 'ffsm_analysis.scenario.config'"):
        import ffsm_analysis.config  # noqa: F401
    changelog = (PKG.parents[2] / 'CHANGELOG.md').read_text()
    assert '`ffsm_analysis.config` | `ffsm_analysis.scenario.config`' in changelog
