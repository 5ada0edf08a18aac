"""Tests of free-floating kinematics and dynamics against physical laws and second formulations."""

import copy
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from ffsm_analysis.model.description import build_model, description_to_urdf
from ffsm_analysis.model.free_floating import FreeFloatingManipulator

pytestmark = pytest.mark.golden          # cross-path comparisons (golden.py, issue #19)

YAML_PATH = Path(__file__).resolve().parents[1] / 'models' / 'paper_7dof.yaml'
Q_A = np.deg2rad([-43.64, -30.52, -8.78, -80.62, 95.05, -155.86, 53.02])


def rel_err(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b)


def random_base(rng):
    return pin.SE3(Rotation.random(random_state=rng).as_matrix(), rng.uniform(-2.0, 2.0, 3))


@pytest.fixture(scope='module', params=['paper', 'smallsat_6dof'])
def system(request, desc):
    """Every law below on the paper's arm and on the second robot (URDF, continuous joints)."""
    if request.param == 'paper':
        return FreeFloatingManipulator(build_model(desc))
    from ffsm_analysis.scenario.config import load_scenario

    return load_scenario(request.param).system


@pytest.fixture(scope='module')
def q_a(system):
    """Configuration A of the robot under test."""
    if system.n == 7:
        return Q_A
    from ffsm_analysis.scenario.config import load_scenario

    return load_scenario('smallsat_6dof').configuration('A')


@pytest.fixture()
def states(system):
    """Random configurations (random base pose) with joint rates and accelerations."""
    rng = np.random.default_rng(7)
    out = []
    for _ in range(5):
        q = system.configuration(rng.uniform(-math.pi, math.pi, system.n), random_base(rng))
        out.append((q, rng.uniform(-0.1, 0.1, system.n), rng.uniform(-0.05, 0.05, system.n)))
    return out


def test_configuration_layout(system, q_a):
    base = pin.SE3(Rotation.from_euler('z', 0.3).as_matrix(), np.array([1.0, 2.0, 3.0]))
    q = system.configuration(q_a, base)
    assert q.shape == (7 + system.n,)
    np.testing.assert_allclose(q[:3], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(q[3:7], Rotation.from_euler('z', 0.3).as_quat())  # x, y, z, w
    np.testing.assert_allclose(q[7:], q_a)


# --- momentum conservation ----------------------------------------------------------------------
def test_zero_momentum_velocity(system, states):
    for q, qd, _ in states:
        v = system.velocity(q, qd)
        h = system.centroidal_momentum(q, v)
        h_fixed = system.centroidal_momentum(q, np.r_[np.zeros(6), qd])
        assert np.linalg.norm(h) < 1e-9 * np.linalg.norm(h_fixed)
        # consistency of the two code paths: velocity() and the generalized Jacobian's J_bm
        g = system.generalized_jacobian(q)
        np.testing.assert_allclose(system.velocity(q, qd)[:6], g.j_bm_local @ qd, atol=1e-14)


def test_prescribed_momentum_velocity(system, states):
    rng = np.random.default_rng(8)
    for q, qd, _ in states:
        h0 = rng.normal(size=6) * 10.0
        v = system.velocity(q, qd, momentum=h0)
        np.testing.assert_allclose(system.centroidal_momentum(q, v), h0, rtol=1e-9, atol=1e-9)


def test_center_of_mass_fixed_along_momentum_free_motion(system, q_a):
    """Kinematic simulation (midpoint rule) of 1 s: the system CoM stays put, the EE moves."""
    q = system.configuration(q_a)
    qd = np.array([0.05, -0.04, 0.06, -0.05, 0.04, 0.05, -0.06])[:system.n]
    com0 = system.center_of_mass(q)
    ee0 = system.ee_pose(q).translation
    dt = 0.01
    for _ in range(100):
        q_mid = pin.integrate(system.model, q, system.velocity(q, qd) * dt / 2)
        q = pin.integrate(system.model, q, system.velocity(q_mid, qd) * dt)
    assert np.linalg.norm(system.center_of_mass(q) - com0) < 1e-6
    assert np.linalg.norm(system.ee_pose(q).translation - ee0) > 0.05
    np.testing.assert_allclose(q[7:], q_a + qd, atol=1e-12)
    # the base did move (reaction): otherwise the test would be vacuous
    assert np.linalg.norm(q[:3]) > 1e-4


# --- generalized Jacobian -----------------------------------------------------------------------
def test_j_star_matches_finite_differences(system, states):
    eps = 1e-6
    for q, qd, _ in states:
        v = system.velocity(q, qd)
        qp = pin.integrate(system.model, q, v * eps)
        qm = pin.integrate(system.model, q, -v * eps)
        tp, tm = system.ee_pose(qp), system.ee_pose(qm)
        lin = (tp.translation - tm.translation) / (2 * eps)
        ang = pin.log3(tp.rotation @ tm.rotation.T) / (2 * eps)
        twist = np.r_[lin, ang]
        g = system.generalized_jacobian(q)
        assert rel_err(g.j_star @ qd, twist) < 1e-5


def test_j_bm_is_inertial_base_twist(system, states):
    eps = 1e-6
    for q, qd, _ in states:
        v = system.velocity(q, qd)
        bp = system.base_pose(pin.integrate(system.model, q, v * eps))
        bm = system.base_pose(pin.integrate(system.model, q, -v * eps))
        twist = np.r_[(bp.translation - bm.translation) / (2 * eps),
                      pin.log3(bp.rotation @ bm.rotation.T) / (2 * eps)]
        g = system.generalized_jacobian(q)
        assert rel_err(g.j_bm @ qd, twist) < 1e-5
        # J_m: EE twist with the base held fixed (finite differences in the joints only)
        qm_p = q.copy()
        qm_p[7:] += qd * eps
        qm_m = q.copy()
        qm_m[7:] -= qd * eps
        tp, tm = system.ee_pose(qm_p), system.ee_pose(qm_m)
        twist_m = np.r_[(tp.translation - tm.translation) / (2 * eps),
                        pin.log3(tp.rotation @ tm.rotation.T) / (2 * eps)]
        assert rel_err(g.j_m @ qd, twist_m) < 1e-5


def _rk4_step(system, q, v, tau, dt):
    model = system.model

    def acc(qq, vv):
        return system.forward_dynamics(qq, vv, tau)

    k1v, k1a = v, acc(q, v)
    q2 = pin.integrate(model, q, k1v * dt / 2)
    k2v, k2a = v + k1a * dt / 2, None
    k2a = acc(q2, k2v)
    q3 = pin.integrate(model, q, k2v * dt / 2)
    k3v = v + k2a * dt / 2
    k3a = acc(q3, k3v)
    q4 = pin.integrate(model, q, k3v * dt)
    k4v = v + k3a * dt
    k4a = acc(q4, k4v)
    q_next = pin.integrate(model, q, (k1v + 2 * k2v + 2 * k3v + k4v) * dt / 6)
    v_next = v + (k1a + 2 * k2a + 2 * k3a + k4a) * dt / 6
    return q_next, v_next


def test_internal_torques_keep_momentum_zero(system, q_a):
    """ABA with joint torques only (no base wrench): the base follows J_bm qdot."""
    q = system.configuration(q_a, random_base(np.random.default_rng(3)))
    qd0 = np.array([0.02, -0.01, 0.03, 0.01, -0.02, 0.02, 0.01])[:system.n]
    v = system.velocity(q, qd0)
    # Joint torques that accelerate the arm by ~1-10 rad/s^2 whatever its size.
    acc = np.array([10.0, -7.5, 5.0, -4.0, 2.5, -2.0, 1.5])[:system.n]
    tau = system.mass_matrix(q)[6:, 6:] @ acc
    dt = 1e-3
    for _ in range(10):
        q, v = _rk4_step(system, q, v, tau, dt)
    g = system.generalized_jacobian(q)
    assert rel_err(g.j_bm_local @ v[6:], v[:6]) < 1e-8
    assert np.linalg.norm(v[6:] - qd0) > 0.1 * np.linalg.norm(qd0)  # the torques did act
    h_scale = np.linalg.norm(system.centroidal_momentum(q, np.r_[np.zeros(6), v[6:]]))
    assert np.linalg.norm(system.centroidal_momentum(q, v)) < 1e-8 * h_scale


# --- dynamics -----------------------------------------------------------------------------------
def test_inverse_forward_dynamics_round_trip(system, states):
    for q, qd, qdd in states:
        v = system.velocity(q, qd)
        tau, a_b = system.inverse_dynamics(q, v, qdd)
        a = system.forward_dynamics(q, v, tau)
        assert rel_err(a, np.r_[a_b, qdd]) < 1e-8
        # full RNEA with these accelerations: zero wrench on the free base, tau at the joints
        f = pin.rnea(system.model, system.data, q, v, np.r_[a_b, qdd])
        scale = np.linalg.norm(pin.crba(system.model, system.data, q)[:6, :6] @ a_b)
        assert np.linalg.norm(f[:6]) < 1e-8 * scale
        assert rel_err(f[6:], tau) < 1e-10


def test_inverse_dynamics_with_base_velocity(system, states):
    """Non-zero momentum (drifting, tumbling base): the round trip still holds."""
    rng = np.random.default_rng(11)
    for q, qd, qdd in states:
        v = system.velocity(q, qd, momentum=rng.normal(size=6) * 100.0)
        tau, a_b = system.inverse_dynamics(q, v, qdd)
        assert rel_err(system.forward_dynamics(q, v, tau), np.r_[a_b, qdd]) < 1e-8


def test_base_reaction_newton_third_law(system, states):
    """The arm pushes the base with minus the spatial force the base transmits to joint 1."""
    for q, qd, qdd in states:
        v = system.velocity(q, qd)
        _, a_b = system.inverse_dynamics(q, v, qdd)
        pin.rnea(system.model, system.data, q, v, np.r_[a_b, qdd])
        # spatial force the base applies to the arm subtree, in joint 1's (moving) frame
        f_joint1 = system.data.f[2]
        # to the base frame, about the base origin: liMi = jointPlacements[2] * Rz(q_1)
        li_m_i = system.model.jointPlacements[2] * pin.exp6(pin.Motion(np.r_[0, 0, 0, 0, 0, q[7]]))
        np.testing.assert_allclose(li_m_i.homogeneous, system.data.liMi[2].homogeneous,
                                   atol=1e-12)
        f_base = li_m_i.act(f_joint1)
        rb = system.base_pose(q).rotation
        on_arm = np.r_[rb @ f_base.linear, rb @ f_base.angular]
        reaction = system.base_reaction(q, v, a_b)
        assert rel_err(reaction, -on_arm) < 1e-8
        # Newton's 2nd law for the base: the reaction drives the base CoM (base com at origin)
        m_b = system.model.inertias[1].mass
        lin_acc = rb @ (a_b[:3] + np.cross(v[3:6], v[:3]))  # classical acc of the base origin
        np.testing.assert_allclose(reaction[:3], m_b * lin_acc, rtol=1e-8,
                                   atol=1e-10 * np.linalg.norm(reaction[:3]))


def test_base_reaction_is_minus_arm_momentum_rate(system, q_a):
    """Total momentum is conserved, so the arm's linear momentum rate is minus the reaction."""
    q = system.configuration(q_a)
    qd = np.array([0.03, -0.02, 0.04, 0.01, -0.03, 0.02, 0.05])[:system.n]
    qdd = np.array([0.01, 0.02, -0.01, 0.015, -0.02, 0.01, -0.01])[:system.n]
    v = system.velocity(q, qd)
    _, a_b = system.inverse_dynamics(q, v, qdd)
    a = np.r_[a_b, qdd]
    model, data = system.model, system.data

    def arm_linear_momentum(qq, vv):
        pin.forwardKinematics(model, data, qq, vv)
        p = np.zeros(3)
        for jid in range(2, model.njoints):
            p += data.oMi[jid].rotation @ (model.inertias[jid] * data.v[jid]).linear
        return p

    eps = 1e-5
    # second-order Taylor motion through (q, v, a) on the configuration manifold
    qp = pin.integrate(model, q, v * eps + a * eps ** 2 / 2)
    qm = pin.integrate(model, q, -v * eps + a * eps ** 2 / 2)
    rate = (arm_linear_momentum(qp, v + a * eps)
            - arm_linear_momentum(qm, v - a * eps)) / (2 * eps)
    reaction = system.base_reaction(q, v, a_b)
    assert rel_err(-rate, reaction[:3]) < 1e-4


# --- fixed-base limit ---------------------------------------------------------------------------
def test_fixed_base_limit(desc):
    heavy = copy.deepcopy(desc)
    heavy.base.mass *= 1e9
    heavy.base.inertia = heavy.base.inertia * 1e9
    system = FreeFloatingManipulator(build_model(heavy))
    fixed = pin.buildModelFromXML(description_to_urdf(desc))  # base_link welded to the world
    fixed.gravity = pin.Motion.Zero()
    assert fixed.nq == 7
    fdata = fixed.createData()
    ee = fixed.getFrameId('ee_link')
    rng = np.random.default_rng(5)
    for _ in range(5):
        q_m = rng.uniform(-math.pi, math.pi, 7)
        qd, qdd = rng.uniform(-0.1, 0.1, 7), rng.uniform(-0.05, 0.05, 7)
        q = system.configuration(q_m)
        g = system.generalized_jacobian(q)
        j_fixed = pin.computeFrameJacobian(fixed, fdata, q_m, ee, pin.LOCAL_WORLD_ALIGNED)
        assert rel_err(g.j_m, j_fixed) < 1e-12
        assert rel_err(g.j_star, j_fixed) < 1e-6
        tau, _ = system.inverse_dynamics(q, system.velocity(q, qd), qdd)
        assert rel_err(tau, pin.rnea(fixed, fdata, q_m, qd, qdd)) < 1e-5


def test_light_base_differs_from_fixed_base(system, q_a):
    """Control for the limit test: with the paper's base J* is measurably not J_m."""
    g = system.generalized_jacobian(system.configuration(q_a))
    assert rel_err(g.j_star, g.j_m) > 1e-4


def test_momentum_drift_tells_a_motion_from_a_forgery():
    """plan_check: a computed motion conserves momentum on the model (drift ~1e-12); the same
    joint path with made-up joint rates or base twists does not (the planner's N2 check)."""
    from ffsm_analysis.motion.plan_check import MOMENTUM_TOLERANCE, momentum_drift
    from ffsm_analysis.motion.tracking import TrajectoryTracker
    from ffsm_analysis.scenario.config import load_scenario

    sc = load_scenario('variant_base_inertia')
    tr = TrajectoryTracker(sc.system, sc.task(sc.configuration('B')), sc.limits)
    res = tr.simulate(sc.payload, 0.3, early_exit=False)
    payload = sc.payload.inertia_of(0.3)
    twist = res.base_velocity()
    assert momentum_drift(sc.system, res.base, res.q, res.qdot, twist, payload) < 1e-9
    assert momentum_drift(sc.system, res.base, res.q, res.qdot * 1.05, twist,
                          payload) > MOMENTUM_TOLERANCE
    assert momentum_drift(sc.system, res.base, res.q, res.qdot, twist * 0.9,
                          payload) > MOMENTUM_TOLERANCE
    # Without the payload the same motion is not consistent either: the payload is part of it.
    assert momentum_drift(sc.system, res.base, res.q, res.qdot, twist) > MOMENTUM_TOLERANCE
