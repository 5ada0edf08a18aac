"""Processes: the installed ``ffsm_mount`` command, and a node refusing its configuration.

* ``ffsm_mount`` (the console script ``ros2 run`` starts) on the shipped Canadarm2 URDF and on a
  xacro arm written here: the floating-base URDF and the scenario skeleton it writes load with
  ``load_scenario`` (limits from the URDF, the placeholder task runs); bad values: exit 2 and one
  line naming the option;
* an analysis node given a scenario for another joint count than its robot_description ends with
  exit status 1 and one line naming both counts (before: a 15-line traceback at launch).
"""

import importlib.util
from pathlib import Path
import subprocess
import sys

from conftest import separate_domain_env
import numpy as np
import pytest
import yaml

from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario

PKG = Path(__file__).resolve().parents[1]
CANADARM2 = PKG / 'models' / 'SSRMS_Canadarm2.urdf'
LIB = PKG.parents[1] / 'install' / 'ffsm_analysis' / 'lib' / 'ffsm_analysis'
ENV = separate_domain_env(3)


def _mount_cmd() -> list[str]:
    script = LIB / 'ffsm_mount'
    return [str(script)] if script.is_file() else [sys.executable, '-m',
                                                    'ffsm_analysis.model.mounting']


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(_mount_cmd() + args, cwd=cwd, capture_output=True, text=True,
                          timeout=120, env=ENV)


def test_ffsm_mount_canadarm2_writes_a_loadable_scenario(tmp_path):
    p = _run([str(CANADARM2), '--mass', '418190', '--inertia', '1.24e8', '1.30e8', '2.54e8',
              '--mount-xyz', '0', '5', '4', '-o', 'out'], tmp_path)
    assert p.returncode == 0, p.stderr
    assert "massless root link 'world' and its fixed joint replaced" in p.stdout
    urdf = tmp_path / 'out' / 'SSRMS_Canadarm2_mounted.urdf'
    assert '2006bbb44beca0fbb61144e8b0f6b2f1' in urdf.read_text()      # provenance header
    sc = load_scenario(tmp_path / 'out' / 'SSRMS_Canadarm2_mounted.yaml')
    assert sc.system.model.inertias[1].mass == pytest.approx(418190.0 + 243.66, rel=1e-12)
    assert set(sc.limit_sources.values()) == {'model'} and sc.warnings == []
    np.testing.assert_array_equal(sc.limits.tau_max, np.full(7, 2332.0))
    # the same model as the scenario key on the unmodified URDF
    ref = load_scenario('canadarm2_iss').system
    q = ref.configuration(np.radians([35.0, -40.0, -65.0, -120.0, -145.0, -90.0, -5.0]))
    np.testing.assert_allclose(sc.system.mass_matrix(q), ref.mass_matrix(q), rtol=1e-12,
                               atol=1e-6)
    text = (tmp_path / 'out' / 'SSRMS_Canadarm2_mounted.yaml').read_text()
    assert 'R = Rz(phi_1) Ry(phi_2) Rx(phi_3)' in text and 'TODO' in text
    assert '#   qdot_max: [0.0698132' in text and '#   tau_max:  [2332' in text
    # the placeholder task (0.1 m from a well-conditioned 'home') runs within every limit
    run = TrajectoryTracker(sc.system, sc.task(), sc.limits).simulate(None, 0.0,
                                                                       early_exit=False)
    assert run.complete and run.feasible, run.violation


XACRO = """<?xml version="1.0"?>
<robot name="planar_two" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="L" value="0.6"/>
  <xacro:macro name="seg" params="name parent x roll">
    <link name="${name}"><inertial><origin xyz="${L/2} 0 0"/><mass value="2.0"/>
      <inertia ixx="0.002" iyy="${2.0*L*L/12}" izz="${2.0*L*L/12}" ixy="0" ixz="0" iyz="0"/>
    </inertial></link>
    <joint name="${name}_joint" type="revolute"><parent link="${parent}"/><child link="${name}"/>
      <origin xyz="${x} 0 0" rpy="${roll} 0 0"/>
      <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" velocity="0.4" effort="15"/></joint>
  </xacro:macro>
  <link name="flange"><inertial><mass value="0.5"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <xacro:seg name="upper" parent="flange" x="0" roll="${pi/2}"/>
  <xacro:seg name="lower" parent="upper" x="${L}" roll="0"/>
</robot>
"""


def test_ffsm_mount_expands_a_xacro_arm(tmp_path):
    (tmp_path / 'planar_two.urdf.xacro').write_text(XACRO)
    p = _run(['planar_two.urdf.xacro', '--mass', '80', '--inertia', '8', '9', '10',
              '--com', '0.1', '0', '0', '--mount-xyz', '0.5', '0', '0.2', '--mount-rpy', '0',
              '0', '1.5707963267948966', '-o', 'mounted'], tmp_path)
    assert p.returncode == 0, p.stderr
    assert 'massless root link' not in p.stdout         # the flange has mass: kept, fixed
    sc = load_scenario(tmp_path / 'mounted' / 'planar_two_mounted.yaml')
    assert sc.system.joint_names == ['upper_joint', 'lower_joint']
    assert sc.system.model.inertias[1].mass == pytest.approx(80.5)
    np.testing.assert_allclose(sc.limits.qdot_max, [0.4, 0.4])
    # the tip link 'lower' at q = 0: its joint is L along the arm's x, which the mount (0.5, 0,
    # 0.2, yaw pi/2) turns into the spacecraft's y
    ee = sc.system.ee_pose(sc.system.configuration(np.zeros(2)))
    np.testing.assert_allclose(ee.translation, [0.5, 0.6, 0.2], atol=1e-12)


@pytest.mark.parametrize('args,message', [
    (['--mass', '-3', '--inertia', '1', '1', '1'], '--mass: must be > 0'),
    (['--mass', '3', '--inertia', '1', '1', '5'], '--inertia: .*triangle inequality'),
    (['--mass', '3', '--inertia', '1', '1'], '--inertia: expected 3 or 9 values'),
])
def test_ffsm_mount_refuses_bad_values_in_one_line(tmp_path, args, message):
    import re

    p = _run([str(CANADARM2), *args, '-o', 'x'], tmp_path)
    assert p.returncode == 2 and not (tmp_path / 'x').exists()
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and re.search(message, lines[0]), p.stderr


def test_node_with_a_scenario_for_another_joint_count_ends_with_one_line(tmp_path):
    params = tmp_path / 'params.yaml'
    params.write_text(yaml.safe_dump({'/ffsm/analysis': {'ros__parameters': {
        'scenario': 'smallsat_6dof', 'robot_description': CANADARM2.read_text(),
        'end_effector_frame': 'EE_SSRMS'}}}))
    script = LIB / 'analysis_node'
    cmd = ([str(script)] if script.is_file() else
           [sys.executable, '-m', 'ffsm_analysis.nodes.analysis_node'])
    p = subprocess.run(cmd + ['--ros-args', '-r', '__ns:=/ffsm', '--params-file', str(params)],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120, env=ENV)
    assert p.returncode == 1, p.stdout + p.stderr
    out = p.stdout + p.stderr
    assert 'Traceback' not in out, out
    errors = [ln for ln in out.splitlines() if 'configuration error' in ln]
    assert len(errors) == 1, out
    assert "written for 6 joints" in errors[0] and 'robot_description has 7 joints' in errors[0]


def test_launch_arguments_give_both_nodes_the_mount():
    """``spacecraft_mass:=418190 spacecraft_inertia:="[1.24e8, ...]"``: numbers for the nodes
    (YAML reads 1.24e8 as a string: converted), empty = the node default."""
    pytest.importorskip('launch_ros')
    spec = importlib.util.spec_from_file_location('ffsm_launch', PKG / 'launch' / 'ffsm.launch.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    arg = {name: default for name, default, _ in mod.ARGUMENTS}
    arg.update(spacecraft_mass='418190', spacecraft_inertia='[1.24e8, 1.30e8, 2.54e8]',
               mount_xyz='[0, 5, 4]')
    common = mod.common_parameters(arg)
    assert common['spacecraft_mass'] == 418190.0
    assert common['spacecraft_inertia'] == [1.24e8, 1.30e8, 2.54e8]
    assert common['mount_xyz'] == [0.0, 5.0, 4.0] and 'mount_rpy' not in common
    with pytest.raises(RuntimeError, match='mount_rpy: expected a number or a list'):
        mod.common_parameters(dict(arg, mount_rpy='[0, up, 0]'))
