"""The second shipped robot (URDF only, continuous joints, tip link ``gripper_tcp``)."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.model.description import ModelError, load_urdf
from ffsm_analysis.model.free_floating import FreeFloatingManipulator
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario

URDF = Path(__file__).resolve().parents[1] / 'models' / 'smallsat_6dof.urdf'


@pytest.fixture(scope='module')
def sc():
    return load_scenario('smallsat_6dof')


def test_continuous_joints_match_pinocchios_own_continuous_model(sc):
    """One angle coordinate (ours) vs Pinocchio's cos/sin joints: same M, J and bias forces."""
    native = pin.buildModelFromXML(URDF.read_text(), pin.JointModelFreeFlyer())
    native.gravity = pin.Motion.Zero()                # space: no gravity, as in ours
    assert native.nq == 7 + 6 + 3                      # three continuous joints, nq = 2 each
    ours = sc.system.model
    assert ours.nq == 7 + 6 and list(sc.system.unbounded) == [True, False, False, True,
                                                                 False, True]
    nd, od = native.createData(), ours.createData()
    rng = np.random.default_rng(4)
    ee = native.getFrameId('gripper_tcp')
    for _ in range(5):
        angles = rng.uniform(-3.0, 3.0, 6)
        base = pin.SE3ToXYZQUAT(pin.SE3.Random())
        q_ours = np.r_[base, angles]
        q_nat = [base]
        for j, a in zip(range(2, native.njoints), angles, strict=True):
            q_nat.append([np.cos(a), np.sin(a)] if native.joints[j].nq == 2 else [a])
        q_nat = np.concatenate(q_nat)
        v = rng.normal(size=12)
        assert np.allclose(pin.crba(ours, od, q_ours), pin.crba(native, nd, q_nat), atol=1e-10)
        assert np.allclose(pin.nonLinearEffects(ours, od, q_ours, v),
                           pin.nonLinearEffects(native, nd, q_nat, v), atol=1e-10)
        ja = pin.computeFrameJacobian(ours, od, q_ours, sc.system.ee_id, pin.LOCAL_WORLD_ALIGNED)
        jb = pin.computeFrameJacobian(native, nd, q_nat, ee, pin.LOCAL_WORLD_ALIGNED)
        assert np.allclose(ja, jb, atol=1e-10)


def test_unbounded_joints_have_no_angle_constraint_and_pi_bounds(sc):
    lim = sc.limits
    assert np.all(np.isinf(lim.q_min[[0, 3, 5]])) and np.all(np.isfinite(lim.q_min[[1, 2, 4]]))
    assert np.allclose(sc.system.q_min[[0, 3, 5]], -np.pi)     # IK wrap / PSO range
    assert np.allclose(lim.qdot_max, [0.1, 0.1, 0.1, 0.15, 0.15, 0.15])   # from the URDF
    assert sc.limit_sources['qdot_max'] == 'model'
    assert sc.limit_sources['q_min'].startswith('model (unbounded: shoulder_pan')


def test_mlcc_and_zero_momentum_on_the_second_robot(sc):
    tr = TrajectoryTracker(sc.system, sc.task(sc.configuration('A')), sc.limits)
    r = evaluate_mlcc(tr, sc.payload, sc.search)
    assert r.competent and 0.0 < r.lambda_max < 1.0
    res = tr.simulate(sc.payload, r.lambda_max, early_exit=False)
    assert res.feasible and res.complete
    sysm: FreeFloatingManipulator = sc.system
    sysm.set_payload(sc.payload, r.lambda_max)
    for i in range(0, res.times.size, 100):
        q = np.r_[res.base[i], res.q[i]]
        v = np.r_[res.base_twist_local[i], res.qdot[i]]
        assert np.allclose(sysm.centroidal_momentum(q, v), 0.0, atol=1e-8)


def test_end_effector_frame_selection():
    text = URDF.read_text()
    assert load_urdf(text).model.existFrame('ee')                 # tip link chosen
    with pytest.raises(ModelError, match="available: .*'gripper_tcp'"):
        load_urdf(text, 'ee_link')
    bad = text.replace('type="continuous"', 'type="planar"', 1)
    with pytest.raises(ModelError, match='robot_description'):
        load_urdf(bad)


def test_placeholder_limits_are_unbounded_with_a_note():
    text = URDF.read_text().replace(
        'lower="-2.9670597283903604" upper="2.9670597283903604"', 'lower="-1e9" upper="1e9"', 1)
    um = load_urdf(text, 'gripper_tcp')
    assert um.unbounded[1] and any('placeholder' in n for n in um.notes)


def test_base_override_is_the_labelled_variant(tmp_path):
    """``model.base`` overrides the spacecraft: inertia x100 by value == the variant scenario."""
    from ffsm_analysis.scenario.config import share_dir

    paper = share_dir() / 'config' / 'paper.yaml'
    (tmp_path / 'stiff.yaml').write_text(
        f'inherit: {paper}\nmodel:\n  file: paper_7dof.yaml\n  base:\n'
        '    inertia: {ixx: 7.5e6, iyy: 7.5e6, izz: 7.5e6}\n')
    stiff, variant = load_scenario(tmp_path / 'stiff.yaml'), load_scenario('variant_base_inertia')
    a, b = stiff.system.model.inertias[1], variant.system.model.inertias[1]
    assert a.mass == b.mass == 7.5e4 and np.allclose(a.inertia, b.inertia)
    res = [evaluate_mlcc(TrajectoryTracker(s.system, s.task(s.configuration('B'), dt=1.0),
                                           s.limits), s.payload, s.search).lambda_max
           for s in (stiff, variant)]
    assert res[0] == res[1] > 0.0
    (tmp_path / 'bad.yaml').write_text(f'inherit: {paper}\nmodel:\n  base:\n    mass: -1\n')
    with pytest.raises(ModelError, match='model.base.mass'):
        load_scenario(tmp_path / 'bad.yaml')


def test_relative_model_file_resolves_against_the_scenario_folder(tmp_path):
    (tmp_path / 'robots').mkdir()
    (tmp_path / 'robots' / 'arm.urdf').write_text(URDF.read_text())
    src = (Path(__file__).resolve().parents[1] / 'config' / 'smallsat_6dof.yaml').read_text()
    (tmp_path / 'mine.yaml').write_text(src.replace('../models/smallsat_6dof.urdf',
                                                    'robots/arm.urdf'))
    sc = load_scenario(tmp_path / 'mine.yaml')
    assert sc.model_file == str(tmp_path / 'robots' / 'arm.urdf')
    (tmp_path / 'missing.yaml').write_text(src.replace('../models/smallsat_6dof.urdf',
                                                       'robots/none.urdf'))
    with pytest.raises(ModelError, match='model.file'):
        load_scenario(tmp_path / 'missing.yaml')
