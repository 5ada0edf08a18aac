"""Tests of the payload model (Eqs. 5, 14, 16) and its fusion with the last link."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from ffsm_analysis.model.description import ModelError, build_model, load_description
from ffsm_analysis.model.free_floating import FreeFloatingManipulator
from ffsm_analysis.model.payload import Payload, PayloadError, composite_body, paper_payload

YAML_PATH = Path(__file__).resolve().parents[1] / 'models' / 'paper_7dof.yaml'
Q_A = np.deg2rad([-43.64, -30.52, -8.78, -80.62, 95.05, -155.86, 53.02])

# Section 5.2 of the paper: m_load = 3e4 kg, p_load = [0, 1.725, 0] m,
# I_load = diag(1.08e6, 7.6e4, 1.08e6) kg m^2, c = [0.035 l + 0.956 l^3, l, 0.035 l + 0.956 l^3].
M_LOAD = 3.0e4
P_LOAD = np.array([0.0, 1.725, 0.0])
I_LOAD = np.array([1.08e6, 7.6e4, 1.08e6])


def c_paper(lam):
    c13 = 0.035 * lam + 0.956 * lam ** 3
    return np.array([c13, lam, c13])


def random_body(rng):
    """A physical rigid body: mass, CoM and a rotated tensor with triangle-consistent moments."""
    mass = rng.uniform(1.0, 100.0)
    com = rng.uniform(-2.0, 2.0, 3)
    moments = rng.uniform(1.0, 2.0, 3) * rng.uniform(0.1, 10.0)  # max < sum of the others
    rot = Rotation.random(random_state=rng).as_matrix()
    return mass, com, rot @ np.diag(moments) @ rot.T


@pytest.fixture()
def system():
    return FreeFloatingManipulator(build_model(load_description(YAML_PATH)))


def test_composite_body_equals_spatial_inertia_sum():
    rng = np.random.default_rng(4)
    for _ in range(20):
        m_n, p_n, i_n = random_body(rng)
        m_l, p_l, i_l = random_body(rng)
        got = composite_body(m_n, p_n, i_n, m_l, p_l, i_l)
        ref = pin.Inertia(m_n, p_n, i_n) + pin.Inertia(m_l, p_l, i_l)
        assert got.mass == pytest.approx(ref.mass, rel=1e-14)
        np.testing.assert_allclose(got.lever, ref.lever, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(got.inertia, ref.inertia, rtol=1e-10,
                                   atol=1e-12 * np.abs(ref.inertia).max())
        # the 6x6 spatial inertia matrices agree (about the frame origin)
        np.testing.assert_allclose(got.matrix(), ref.matrix(), rtol=1e-10,
                                   atol=1e-12 * np.abs(ref.matrix()).max())


def test_composite_point_masses_parallel_axis():
    """Two 1 kg point-like bodies 2 m apart on x: I_yy = I_zz = 2 * 1 * 1^2 about the CoM."""
    tiny = np.eye(3) * 1e-9
    got = composite_body(1.0, np.array([-1.0, 0.0, 0.0]), tiny, 1.0, np.array([1.0, 0.0, 0.0]),
                         tiny)
    np.testing.assert_allclose(got.lever, 0.0, atol=1e-15)
    np.testing.assert_allclose(np.diag(got.inertia), [2e-9, 2.0 + 2e-9, 2.0 + 2e-9], rtol=1e-12)


def test_paper_payload_numbers():
    p = paper_payload()
    for lam in (0.0, 0.25, 0.5, 1.0):
        assert p.mass_of(lam) == pytest.approx(lam * M_LOAD)
        np.testing.assert_allclose(p.c_of(lam), c_paper(lam), atol=1e-15)
        np.testing.assert_allclose(p.inertia_matrix_of(lam), np.diag(c_paper(lam) * I_LOAD),
                                   atol=1e-9)
    assert p.inertia_of(0.0) is None
    np.testing.assert_allclose(p.inertia_of(1.0).lever, P_LOAD)
    # c(1) = [0.991, 1, 0.991]: full payload, I_1 = I_3 = 0.991 * 1.08e6
    np.testing.assert_allclose(p.c_of(1.0), [0.991, 1.0, 0.991])


def test_set_payload_updates_in_place_and_restores(system):
    model = system.model
    model_id = id(model)
    jid = system.last_joint
    assert model.names[jid] == 'joint7'
    link = model.inertias[jid].copy()
    q = system.configuration(Q_A)
    m_empty = pin.crba(model, system.data, q).copy()
    lam = 0.6
    system.set_payload(paper_payload(), lam)
    assert id(system.model) == model_id
    expected = link + pin.Inertia(lam * M_LOAD, P_LOAD, np.diag(c_paper(lam) * I_LOAD))
    got = system.model.inertias[jid]
    assert got.mass == pytest.approx(40.0 + lam * M_LOAD)
    np.testing.assert_allclose(got.lever, expected.lever, rtol=1e-12)
    np.testing.assert_allclose(got.inertia, expected.inertia, rtol=1e-10, atol=1e-6)
    # the dynamics see the payload: the system mass grows by lambda * m_load
    m_loaded = pin.crba(model, system.data, q)
    assert m_loaded[0, 0] == pytest.approx(m_empty[0, 0] + lam * M_LOAD)
    system.set_payload(None)
    restored = system.model.inertias[jid]
    assert restored.mass == link.mass
    assert np.array_equal(restored.lever, link.lever)
    assert np.array_equal(restored.inertia, link.inertia)
    assert np.array_equal(pin.crba(model, system.data, q), m_empty)
    assert system.payload_lambda == 0.0


def test_payload_increases_base_coupling(system):
    """With the payload the arm's joint motion pushes the base harder (more coupling)."""
    q = system.configuration(Q_A)
    qd = np.full(7, 0.01)
    g0 = system.generalized_jacobian(q)
    system.set_payload(paper_payload(), 1.0)
    g1 = system.generalized_jacobian(q)
    assert np.linalg.norm(g1.j_bm @ qd) > 2 * np.linalg.norm(g0.j_bm @ qd)


def _ok_kwargs():
    return dict(mass=M_LOAD, principal_inertia=I_LOAD, com=P_LOAD)


BAD_PAYLOADS = [
    ('negative_mass', dict(mass=-1.0), 'payload.nominal_mass'),
    ('nan_mass', dict(mass=float('nan')), 'payload.nominal_mass'),
    ('nan_com', dict(com=[0.0, float('nan'), 0.0]), 'payload.com'),
    ('short_com', dict(com=[0.0, 1.0]), 'payload.com'),
    ('negative_inertia', dict(principal_inertia=[1.0, -1.0, 1.0]), 'payload.principal_inertia'),
    ('scaled_matrix', dict(rotation=2 * np.eye(3)), 'payload.orientation'),
    ('reflection', dict(rotation=np.diag([1.0, 1.0, -1.0])), 'payload.orientation'),
    ('empty_coefficients', dict(coefficients=([], [0.0, 1.0], [0.0, 1.0])), 'payload.coeff_x'),
    ('nan_coefficients', dict(coefficients=([0.0, 1.0], [0.0, 1.0], [float('nan')])),
     'payload.coeff_z'),
    ('two_coefficients', dict(coefficients=([0.0, 1.0], [0.0, 1.0])), 'payload.coefficients'),
    ('negative_c', dict(coefficients=([0.0, -1.0], [0.0, 1.0], [0.0, 1.0])), 'payload.coeff_'),
    ('non_physical', dict(principal_inertia=[1.0, 1.0, 5.0]), 'payload:'),
]


@pytest.mark.parametrize('override,field', [(o, f) for _, o, f in BAD_PAYLOADS],
                         ids=[name for name, _, _ in BAD_PAYLOADS])
def test_bad_payload_raises_naming_field(override, field):
    kwargs = _ok_kwargs()
    kwargs.update(override)
    with pytest.raises(PayloadError) as info:
        Payload(**kwargs)
    assert str(info.value).startswith(field), str(info.value)
    assert isinstance(info.value, ModelError)


def test_good_payload_accepted():
    p = Payload(**_ok_kwargs())
    assert p.mass_of(1.0) == M_LOAD
    p = Payload(0.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    assert p.inertia_of(1.0) is None
