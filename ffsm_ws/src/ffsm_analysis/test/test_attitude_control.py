"""Base attitude control by wheels (issue #22): physics checks against independent formulations.

The wheel array is modelled as stored angular momentum h_w (base frame) in attitude_control.py.
The independent evidence here: Pinocchio's centroidal momentum of the bodies (total momentum),
Pinocchio's RNEA on a second multibody model in which the wheels are real rotor bodies on three
revolute joints of the base (joint torques, wheel reaction and gyroscopic coupling), and the
RNEA base wrench integrated over time (the momentum the wheels absorb).
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from ffsm_analysis.capacity.breakdown import family_capacities
from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion import kernel
from ffsm_analysis.motion.attitude_control import BaseControl, BaseControlError
from ffsm_analysis.motion.constraints import ConstraintKind, LimitsError
from ffsm_analysis.motion.tracking import TrackingMode, TrajectoryTracker
from ffsm_analysis.motion.trajectory import TaskError
from ffsm_analysis.scenario.config import base_control_of, load_scenario

LAM = 0.5                          # variant B: feasible free-floating, phi_b ~ 4.4 deg
I_BASE = 7.5e6                     # variant base inertia per axis (kg m^2)


@pytest.fixture(scope='module')
def sc():
    return load_scenario('variant_base_inertia')


def run(sc, control, lam=LAM, momentum=None, limits=None, **task):
    tr = TrajectoryTracker(sc.system, sc.task(sc.configuration('B'), base_control=control,
                                              momentum=momentum, **task),
                           limits or sc.limits)
    res = tr.simulate(sc.payload, lam, early_exit=False)
    # A run leaves the system's model as loaded (the payload is its input): the checks here
    # evaluate the system's own dynamics, so the run's payload is fused there explicitly.
    sc.system.set_payload(sc.payload, lam)
    return tr, res


def pd(omega, zeta=1.0, **kw):
    """Inertia-scaled PD gains of natural frequency ``omega`` (rad/s) on the variant's base."""
    return BaseControl('wheel_controller', I_BASE * omega ** 2, 2.0 * zeta * omega * I_BASE, **kw)


def arm_momentum_scale(tr, res):
    """max_t |H_bm qdot| (N m s): the momentum the arm's motion carries (the test scale)."""
    out = 0.0
    for q, base, qd in zip(res.q, res.base, res.qdot, strict=True):
        m = pin.crba(tr.system.model, tr.system.data, np.r_[base, q])
        out = max(out, float(np.linalg.norm(m[:6, 6:] @ qd)))
    return out


def total_momentum(tr, res):
    """(k, 6) bodies' centroidal momentum plus the wheels' R_b h_w, inertial axes."""
    out = np.zeros((res.times.size, 6))
    for i in range(res.times.size):
        q = np.r_[res.base[i], res.q[i]]
        v = np.r_[res.base_twist_local[i], res.qdot[i]]
        out[i] = tr.system.centroidal_momentum(q, v)
        if res.wheel_momentum is not None:
            out[i, 3:] += pin.XYZQUATToSE3(res.base[i]).rotation @ res.wheel_momentum[i]
    return out


@pytest.mark.parametrize('control', ['attitude_hold', pd(0.3),
                                     pd(0.3, torque_saturation=[200.0, 200.0, 200.0])],
                         ids=['hold', 'pd', 'pd_saturated'])
@pytest.mark.parametrize('h0', [None, [3.0, -2.0, 1.0, 400.0, -300.0, 250.0]],
                         ids=['zero', 'initial'])
def test_total_momentum_of_bodies_and_wheels_is_conserved(sc, control, h0):
    """Bodies (Pinocchio's centroidal momentum) + wheels = h0 at every sample, to 1e-9.

    The run solves the momentum equation in base coordinates about the base origin; the check
    is about the system CoM in inertial axes, from Pinocchio's centroidal map: only rounding of
    the 6x6 solves separates them (1e-9 of the arm's momentum scale is ~1e5 rounding units).
    """
    tr, res = run(sc, control, momentum=h0)
    assert res.complete
    h = total_momentum(tr, res)
    want = np.zeros(6) if h0 is None else np.asarray(h0)
    scale = arm_momentum_scale(tr, res)
    assert scale > 1e3                                  # the arm does carry momentum
    assert np.max(np.abs(h - want)) <= 1e-9 * scale
    assert np.max(np.abs(res.wheel_momentum)) > 1e-2 * scale     # and the wheels take part


def test_free_floating_has_no_wheels_and_the_paper_momentum(sc):
    tr, res = run(sc, 'free_floating')
    assert res.wheel_momentum is None
    assert np.all(res.wheel_momentum_peak == 0.0)
    assert np.max(np.abs(total_momentum(tr, res))) <= 1e-9 * arm_momentum_scale(tr, res)


def test_attitude_hold_keeps_the_attitude_and_translates_the_base(sc):
    """w_b = 0 exactly, so the attitude stays R_b0 to rounding; the base still translates."""
    _, free = run(sc, 'free_floating')
    _, hold = run(sc, 'attitude_hold')
    assert np.degrees(free.phi_b_max) > 4.0             # what the held base avoids
    assert np.max(np.abs(hold.base_twist_local[:, 3:])) == 0.0
    assert hold.phi_b_max < 1e-12
    r0 = pin.XYZQUATToSE3(hold.base[0]).rotation
    for b in hold.base[::50]:
        assert np.linalg.norm(pin.log3(r0.T @ pin.XYZQUATToSE3(b).rotation)) < 1e-12
    assert np.linalg.norm(hold.base[-1, :3] - hold.base[0, :3]) > 1e-3


def test_zero_gains_equal_free_floating(sc):
    """kp = kd = 0: h_w stays 0 and the motion is the free-floating one (another code path).

    The free-floating run may take the compiled kernel, the wheel run the Python loop: they agree
    to rounding on this well-conditioned run (1e-9 of each quantity's scale, as test_golden).
    """
    _, free = run(sc, 'free_floating')
    _, zero = run(sc, BaseControl('wheel_controller', 0.0, 0.0))
    assert np.all(zero.wheel_momentum == 0.0)
    for a, b in ((free.q, zero.q), (free.base, zero.base), (free.tau, zero.tau),
                 (free.base_euler, zero.base_euler)):
        np.testing.assert_allclose(b, a, rtol=0.0, atol=1e-9 * max(1.0, np.max(np.abs(a))))


def test_wheel_controller_converges_to_attitude_hold_as_gains_grow(sc):
    """Unbounded wheels: the attitude error falls ~ 1/omega^2 and h_w(t) tends to hold's.

    The disturbance torque is set by the arm; a PD loop of natural frequency omega leaves an
    error ~ disturbance / (I omega^2): each doubling of omega must cut it by > 2.5 (4 ideal).
    The base's residual rate, and with it the momentum the wheels do not take, falls ~ 1/omega
    (> 1.6 per doubling, 2 ideal).
    """
    _, hold = run(sc, 'attitude_hold')
    phi, dh = [], []
    for omega in (0.1, 0.2, 0.4, 0.8):
        _, res = run(sc, pd(omega))
        phi.append(res.phi_b_max)
        dh.append(np.max(np.abs(res.wheel_momentum - hold.wheel_momentum)))
    scale = np.max(np.abs(hold.wheel_momentum))
    assert all(a > 2.5 * b for a, b in zip(phi, phi[1:], strict=False))
    assert all(a > 1.6 * b for a, b in zip(dh, dh[1:], strict=False))
    assert dh[-1] < 0.03 * scale and np.degrees(phi[-1]) < 0.01
    np.testing.assert_allclose(res.tau, hold.tau, rtol=0.0, atol=0.02 * np.max(np.abs(hold.tau)))


def test_attitude_hold_wheel_momentum_is_what_the_base_would_absorb(sc):
    """h_w(t) = -integral of the base torque RNEA requires to hold the attitude (independent).

    With w_b = 0 the base's required wrench (Pinocchio RNEA with the run's finite-difference base
    and joint accelerations) is the wheels' torque on the base, -dh_w/dt; its integral over the
    run is -h_w.  The finite differences and the rectangle rule differ from the run's own
    momentum bookkeeping by O(dt) of the motion's time scale (20 s): within 2 % of the peak.
    """
    tr, res = run(sc, 'attitude_hold')
    model, data = tr.system.model, tr.system.data
    dt = tr.task.dt
    f_int = np.zeros(3)
    err = 0.0
    v_prev = np.zeros(model.nv)
    for i in range(res.times.size):
        q = np.r_[res.base[i], res.q[i]]
        v = np.r_[res.base_twist_local[i], res.qdot[i]]
        a = (v - v_prev) / dt
        v_prev = v
        f = pin.rnea(model, data, q, v, a)[:6]
        f_int += f[3:] * dt
        err = max(err, float(np.max(np.abs(-f_int - res.wheel_momentum[i]))))
    assert err <= 0.02 * np.max(np.abs(res.wheel_momentum))


def rotor_model(system, inertia=1.0):
    """The manipulator plus three rotors (spin axes x, y, z of the base, axial inertia only)."""
    model = system.model.copy()
    for axis, joint in zip('XYZ', (pin.JointModelRX(), pin.JointModelRY(), pin.JointModelRZ()),
                           strict=True):
        jid = model.addJoint(1, joint, pin.SE3.Identity(), f'rotor_{axis}')
        i3 = np.zeros((3, 3))
        i3['XYZ'.index(axis), 'XYZ'.index(axis)] = inertia
        model.appendBodyToJoint(jid, pin.Inertia(0.0, np.zeros(3), i3), pin.SE3.Identity())
    return model


@pytest.mark.parametrize('control', ['attitude_hold', pd(0.3)], ids=['hold', 'pd'])
def test_joint_torques_with_wheel_reaction_match_a_rotor_multibody_model(sc, control):
    """Joint torques with the wheels' reaction = RNEA of a model whose wheels are rotor bodies.

    In the second model the wheels are bodies on revolute joints with axial inertia J: the
    stored momentum is h_w = J (w_b + Omega), the motor torques J (dw_b/dt + dOmega/dt).  Given
    the run's q, qdot, qddot, h_w and dh_w/dt, the base acceleration is solved so that the base
    wrench is zero (free floating); the arm torques and the motor torques must equal the run's
    tau and dh_w/dt, to rounding of the 6x6 solves (1e-9 of the torque scale).
    """
    tr, res = run(sc, control)
    n = tr.system.n
    jw = 10.0
    model = rotor_model(tr.system, jw)
    data = model.createData()
    scale = max(np.max(np.abs(res.tau)), np.max(np.abs(res.wheel_torque)))
    assert np.max(np.abs(res.wheel_torque)) > 1.0           # the wheels do work
    for i in range(0, res.times.size, 40):
        w = res.base_twist_local[i, 3:]
        q = np.r_[res.base[i], res.q[i], np.zeros(3)]
        v = np.r_[res.base_twist_local[i], res.qdot[i], res.wheel_momentum[i] / jw - w]

        def acc(a_b, i=i):
            return np.r_[a_b, res.qddot[i], res.wheel_torque[i] / jw - a_b[3:]]

        f0 = pin.rnea(model, data, q, v, acc(np.zeros(6)))[:6].copy()
        cols = np.column_stack([pin.rnea(model, data, q, v, acc(e))[:6] - f0
                                for e in np.eye(6)])
        a_b = np.linalg.solve(cols, -f0)
        tau = pin.rnea(model, data, q, v, acc(a_b))
        assert np.max(np.abs(tau[:6])) <= 1e-9 * scale
        np.testing.assert_allclose(tau[6:6 + n], res.tau[i], rtol=0.0, atol=1e-9 * scale)
        np.testing.assert_allclose(tau[6 + n:], res.wheel_torque[i], rtol=0.0,
                                   atol=1e-9 * scale)


def test_the_rotor_check_can_fail(sc):
    """Without the wheel reaction (a free-floating ID on the held motion) the torques differ."""
    tr, res = run(sc, 'attitude_hold')
    i = int(np.argmax(np.max(np.abs(res.wheel_torque), axis=1)))
    q = np.r_[res.base[i], res.q[i]]
    v = np.r_[res.base_twist_local[i], res.qdot[i]]
    tau_ff, _ = tr.system.inverse_dynamics(q, v, res.qddot[i])
    assert np.max(np.abs(tau_ff - res.tau[i])) > 1.0


def test_saturated_wheels_let_the_base_rotate(sc):
    """Torque saturation well below the hold's need: the attitude error grows, bounded by free."""
    _, hold = run(sc, 'attitude_hold')
    need = np.max(np.abs(hold.wheel_torque), axis=0)
    _, sat = run(sc, pd(0.8, torque_saturation=0.2 * need))
    _, free = run(sc, 'free_floating')
    assert np.all(np.max(np.abs(sat.wheel_torque), axis=0) <= 0.2 * need * (1 + 1e-12))
    assert np.degrees(sat.phi_b_max) > 0.1
    assert sat.phi_b_max < free.phi_b_max
    _, msat = run(sc, pd(0.8, momentum_saturation=[1000.0, 1000.0, 1000.0]))
    assert np.max(np.abs(msat.wheel_momentum)) <= 1000.0
    assert np.degrees(msat.phi_b_max) > 0.1


def smallest(caps):
    return min((c for c in caps if c.binds), key=lambda c: c.lambda_limit)


def test_wheel_families_bind_the_held_capacity(sc):
    """Attitude hold removes the attitude bound of B; a wheel momentum limit binds instead.

    Binding family = the smallest per-family capacity (capacity.py, as the nodes report it;
    README: B is attitude-bound at 0.5728, torque alone 0.5748).  Margins read the run's h_w.
    """
    st = sc.search
    lim = sc.limits
    free = family_capacities(TrajectoryTracker(sc.system, sc.task(sc.configuration('B')), lim),
                             sc.payload, st)
    assert smallest(free).kind == ConstraintKind.BASE_ATTITUDE
    tr = TrajectoryTracker(sc.system, sc.task(sc.configuration('B'),
                                              base_control='attitude_hold'), lim)
    held = {c.name: c for c in family_capacities(tr, sc.payload, st)}
    assert not held['base_attitude'].binds
    assert smallest(held.values()).lambda_limit > smallest(free).lambda_limit
    res_h = evaluate_mlcc(tr, sc.payload, st)
    peak = res_h.motion.wheel_momentum_peak
    assert np.all(peak > 0.0)
    cap = 0.5 * peak
    lim_w = type(lim)(**{**lim.__dict__, 'wheel_momentum_max': cap})
    tr_w = TrajectoryTracker(sc.system, sc.task(sc.configuration('B'),
                                                base_control='attitude_hold'), lim_w)
    res = evaluate_mlcc(tr_w, sc.payload, st)
    assert res.binding.kind == ConstraintKind.WHEEL_MOMENTUM
    assert res.lambda_max < res_h.lambda_max
    assert np.all(res.motion.wheel_momentum_peak <= cap)
    m = res.motion.margins()['wheel_momentum']
    np.testing.assert_allclose(m, cap - res.motion.wheel_momentum_peak)
    caps = family_capacities(tr_w, sc.payload, st)
    assert smallest(caps).kind == ConstraintKind.WHEEL_MOMENTUM
    assert smallest(caps).lambda_limit == pytest.approx(res.lambda_max, abs=0.02)


def test_wheel_torque_family(sc):
    _, hold = run(sc, 'attitude_hold')
    need = np.max(np.abs(hold.wheel_torque), axis=0)
    lim = sc.limits
    lim_t = type(lim)(**{**lim.__dict__, 'wheel_torque_max': 0.5 * need})
    tr, res = run(sc, 'attitude_hold', limits=lim_t)
    assert not res.feasible and res.violation.kind == ConstraintKind.WHEEL_TORQUE
    lim_ok = type(lim)(**{**lim.__dict__, 'wheel_torque_max': 1.01 * need})
    _, ok = run(sc, 'attitude_hold', limits=lim_ok)
    assert ok.violation is None or ok.violation.kind != ConstraintKind.WHEEL_TORQUE


def test_kernel_falls_back_for_wheels(sc):
    tr, _ = run(sc, 'attitude_hold')
    assert kernel.task_reason(1, 0.0, False, None, 'min_norm', sc.limits,
                              'attitude_hold') is not None
    if kernel.mode() != 'python' and kernel.available():
        assert 'base_control' in kernel.fallback_reason(tr)


@pytest.mark.parametrize('bad, field', [
    (dict(base_control='magnetorquer'), 'task.base_control'),
    (dict(base_control='wheel_controller', attitude_kp=math.nan), 'task.attitude_kp'),
    (dict(base_control='wheel_controller', attitude_kd=-1.0), 'task.attitude_kd'),
    (dict(base_control='wheel_controller', attitude_kp=1e30), 'task.attitude_kp'),
    (dict(base_control='wheel_controller', wheel_torque_saturation=[1.0, -1.0, 1.0]),
     'task.wheel_torque_saturation'),
    (dict(base_control='wheel_controller', wheel_momentum_saturation=[1.0, 2.0]),
     'task.wheel_momentum_saturation'),
])
def test_bad_controls_are_refused_naming_the_field(bad, field):
    with pytest.raises(BaseControlError, match=field.replace('.', r'\.')):
        base_control_of(bad)


@pytest.mark.parametrize('key, value', [('wheel_momentum_max', [-1.0, 1.0, 1.0]),
                                        ('wheel_torque_max', [math.nan, 1.0, 1.0]),
                                        ('wheel_torque_max', [1.0, 1.0])])
def test_bad_wheel_limits_are_refused_naming_the_field(sc, key, value):
    lim = sc.limits
    with pytest.raises(LimitsError, match=f'limits.{key}'):
        type(lim)(**{**lim.__dict__, key: value}).validated(7)


def test_wheels_need_pose_tracking(sc):
    with pytest.raises(TaskError, match='task.base_control'):
        TrajectoryTracker(sc.system, sc.task(sc.configuration('B'), base_control='attitude_hold',
                                             mode=TrackingMode.POSITION_FIXED_BASE_ATTITUDE),
                          sc.limits)


def test_planner_check_counts_the_wheel_momentum(sc):
    """plan_check: a held motion conserves bodies + wheels; without h_w it looks forged."""
    from ffsm_analysis.motion.plan_check import MOMENTUM_TOLERANCE, momentum_drift

    _, res = run(sc, 'attitude_hold', lam=0.3)
    payload = sc.payload.inertia_of(0.3)
    twist = res.base_velocity()
    assert momentum_drift(sc.system, res.base, res.q, res.qdot, twist, payload,
                          wheels=res.wheel_momentum) < 1e-9
    assert momentum_drift(sc.system, res.base, res.q, res.qdot, twist,
                          payload) > MOMENTUM_TOLERANCE
    assert momentum_drift(sc.system, res.base, res.q, res.qdot, twist, payload,
                          wheels=0.9 * res.wheel_momentum) > MOMENTUM_TOLERANCE


@pytest.mark.parametrize('name', ['variant_wheels', 'canadarm2_iss_cmg'])
def test_shipped_wheel_scenarios(name):
    """The scenarios' device figures (ISS CMGs: 4 x 4760 N m s, 4 x 258 N m; the per-axis cube
    inside the sphere) reach the task and the limits."""
    s = load_scenario(name)
    ctrl = base_control_of(s.task_defaults)
    assert ctrl.mode == 'attitude_hold' and s.task().base_control.mode == 'attitude_hold'
    np.testing.assert_allclose(s.limits.wheel_momentum_max, 4 * 4760.0 / math.sqrt(3), rtol=1e-4)
    np.testing.assert_allclose(s.limits.wheel_torque_max, 4 * 258.0 / math.sqrt(3), rtol=1e-3)
    np.testing.assert_allclose(ctrl.momentum_saturation, s.limits.wheel_momentum_max)
    names = [f.name for f in s.limits.families()]
    assert 'wheel_momentum' in names and 'wheel_torque' in names


def test_workers_get_the_base_control(sc):
    """Optimizations and sweeps hand TrackingTask overrides to worker processes (pickled)."""
    import pickle

    from ffsm_analysis.scenario.problem import Problem

    ctrl = pd(0.3, torque_saturation=[10.0, 20.0, 30.0])
    problem = pickle.loads(pickle.dumps(Problem.from_overrides('variant_base_inertia',
                                                               {'base_control': ctrl})))
    tr = problem.tracker(sc.configuration('B'))
    assert tr.base_control == ctrl.validated() and tr.base_control != BaseControl()
    np.testing.assert_array_equal(tr.base_control.torque_saturation, [10.0, 20.0, 30.0])


def test_the_readme_table_script_runs(monkeypatch, capsys):
    """doc/wheels_table.py (README table) on B at a coarse period: every line, held != free."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / 'doc' / 'wheels_table.py'
    spec = importlib.util.spec_from_file_location('wheels_table', path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    monkeypatch.setattr('sys.argv', ['wheels_table.py', '--configurations', 'B', '--dt', '1.0'])
    mod.main()
    rows = [r for r in capsys.readouterr().out.splitlines() if r.startswith('| variant')]
    assert len(rows) == 6
    assert 'base_attitude' in rows[0] and 'base_attitude' not in rows[1]
    assert 'incompetent' in rows[3] and 'wheel_torque' in rows[3]
