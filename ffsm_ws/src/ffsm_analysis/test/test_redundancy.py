"""Redundancy resolution: the self-motion leaves the task and the momentum alone (Eqs. 2, 10)."""

import numpy as np
import pytest

from ffsm_analysis.motion.redundancy import (
    SCHEMES,
    RedundancyError,
    _minimax_1d,
    _minimax_lp,
    redundancy_resolution,
)
from ffsm_analysis.motion.tracking import TrackingMode, TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario

pytestmark = pytest.mark.golden          # cross-path comparisons (golden.py, issue #19)

NULL_SPACE = [s for s in SCHEMES if s != 'min_norm']


@pytest.fixture(scope='module')
def sc():
    return load_scenario('variant_base_inertia')


def _run(sc, scheme, gain=1.0, lam=0.3, **kw):
    tr = TrajectoryTracker(sc.system, sc.task(sc.configuration('A'), redundancy=scheme,
                                              redundancy_gain=gain, **kw), sc.limits)
    res = tr.simulate(sc.payload, lam, early_exit=False)
    # A run leaves the system's model as loaded (the payload is its input); the second
    # formulations below evaluate the system's own model, so the payload is fused there.
    sc.system.set_payload(sc.payload, lam)
    return tr, res


@pytest.mark.parametrize('scheme', NULL_SPACE)
def test_self_motion_keeps_the_ee_velocity_and_zero_momentum(sc, scheme):
    tr, res = _run(sc, scheme, gain=0.5)
    _, ref = _run(sc, 'min_norm')
    sysm = tr.system
    moved = 0.0
    for i in range(0, res.times.size, 40):
        q = np.r_[res.base[i], res.q[i]]
        g = sysm.generalized_jacobian(q)           # second formulation of J* (free_floating)
        qd = res.qdot[i]
        # Open-loop mode 1: J* qdot is the desired EE twist whatever the self-motion.
        np.testing.assert_allclose(g.j_star @ qd, tr.path.velocity[i], atol=1e-9)
        # Zero momentum (Eq. 2): the base-row block of M v vanishes.
        m = sysm.mass_matrix(q)
        v = np.r_[res.base_twist_local[i], qd]
        assert np.abs(m[:6] @ v).max() < 1e-9 * max(1.0, np.abs(m[:6]).max())
        # The self-motion itself: qdot - A^+ b lies in the null space of J*.
        qd0 = np.linalg.pinv(g.j_star) @ tr.path.velocity[i]
        np.testing.assert_allclose(g.j_star @ (qd - qd0), 0.0, atol=1e-9)
        moved = max(moved, float(np.abs(qd - qd0).max()))
    assert moved > 1e-6                              # it did use the self-motion
    assert np.abs(res.q - ref.q).max() > 1e-4


def test_kinetic_energy_scheme_is_the_inertia_weighted_inverse(sc):
    """k = 1 gives qdot = H*^-1 J*^T (J* H*^-1 J*^T)^-1 xdot (dynamically consistent inverse)."""
    tr, res = _run(sc, 'kinetic_energy', lam=0.0)
    sysm = tr.system
    for i in (0, 100, 400, 700):
        q = np.r_[res.base[i], res.q[i]]
        g = sysm.generalized_jacobian(q)
        m = sysm.mass_matrix(q)
        h_star = m[6:, 6:] - m[6:, :6] @ np.linalg.solve(m[:6, :6], m[:6, 6:])
        hi_jt = np.linalg.solve(h_star, g.j_star.T)
        expect = hi_jt @ np.linalg.solve(g.j_star @ hi_jt, tr.path.velocity[i])
        np.testing.assert_allclose(res.qdot[i], expect, rtol=1e-7, atol=1e-12)


def test_objectives_are_minimized_at_the_same_state(sc):
    """At one state each scheme's objective is no larger than the minimum-norm solution's."""
    tr, res = _run(sc, 'min_norm', lam=0.0)
    sysm = tr.system
    q = np.r_[res.base[300], res.q[300]]
    g = sysm.generalized_jacobian(q)
    m = sysm.mass_matrix(q)
    a, b = g.j_star, tr.path.velocity[300]
    qd0 = np.linalg.pinv(a) @ b
    j_bm = g.j_bm_local
    h_star = m[6:, 6:] + m[6:, :6] @ j_bm
    objectives = {'base_reaction': lambda qd: np.linalg.norm(j_bm[3:] @ qd),
                  'kinetic_energy': lambda qd: qd @ h_star @ qd,
                  'joint_rate': lambda qd: np.abs(qd / sc.limits.qdot_max).max()}
    for name, f in objectives.items():
        scheme = redundancy_resolution(name, 1.0, sc.limits.qdot_max)
        qd = scheme.resolve(qd0, a, m, j_bm)
        assert f(qd) < f(qd0) * (1 - 1e-6), name
        # Optimal over the (1-D) null space: a small step either way does not improve it.
        z = scheme.null_basis(a)[:, 0]
        for eps in (1e-6, -1e-6):
            assert f(qd + eps * z) >= f(qd) - 1e-15, name
        half = redundancy_resolution(name, 0.5, sc.limits.qdot_max).resolve(qd0, a, m, j_bm)
        np.testing.assert_allclose(half, qd0 + 0.5 * (qd - qd0), atol=1e-14)


def test_without_redundancy_every_scheme_is_min_norm():
    sc6 = load_scenario('smallsat_6dof')
    q = sc6.configuration('A')
    ref = TrajectoryTracker(sc6.system, sc6.task(q), sc6.limits).simulate(sc6.payload, 0.2)
    for scheme in NULL_SPACE:
        res = TrajectoryTracker(sc6.system, sc6.task(q, redundancy=scheme),
                                sc6.limits).simulate(sc6.payload, 0.2)
        np.testing.assert_allclose(res.q, ref.q, atol=1e-9)


def test_mode_2_base_reaction_has_nothing_left_to_minimize(sc):
    """Mode 2 already holds the base attitude: its base-reaction self-motion is zero."""
    _, ref = _run(sc, 'min_norm', lam=0.0, mode=TrackingMode(2))
    _, res = _run(sc, 'base_reaction', lam=0.0, mode=TrackingMode(2))
    np.testing.assert_allclose(res.qdot, ref.qdot, atol=1e-9)


def test_minimax_exact_1d_against_linprog():
    rng = np.random.default_rng(0)
    for _ in range(50):
        c, d = rng.normal(size=7), rng.normal(size=7)
        w1 = _minimax_1d(c, d)
        w2 = _minimax_lp(c, d[:, None])[0]
        f1, f2 = np.abs(c + w1 * d).max(), np.abs(c + w2 * d).max()
        assert f1 == pytest.approx(f2, rel=1e-7, abs=1e-12)


def test_bad_settings_name_the_field(sc):
    with pytest.raises(RedundancyError, match='task.redundancy_resolution'):
        redundancy_resolution('pseudo_inverse')
    with pytest.raises(RedundancyError, match='task.redundancy_gain'):
        redundancy_resolution('base_reaction', 1.5)
