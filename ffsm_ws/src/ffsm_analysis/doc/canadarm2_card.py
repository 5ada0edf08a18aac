#!/usr/bin/env python3
"""Capacity card of Canadarm2 on a free-floating ISS (README, "Canadarm2 on the ISS").

Scenario ``config/canadarm2_iss.yaml``: the unmodified space-ros URDF (its own limits: 2332 N m,
4 deg/s, +-270 deg) mounted on a 418 t station with an estimated inertia; a cylinder payload
(CoM 5.5 m from the end effector) of 1000 t nominal, so lambda_max * 1000 t is the capacity.
For a straight translation of the end effector along the station's -x by ``d`` (1 m and 10 m)
in ``T`` seconds (trapezoid, a quarter of T to accelerate and a quarter to brake), from the
named configuration A, this prints per (d, T):

* lambda_max by the paper's search (Sec. 3.3, :func:`evaluate_mlcc`) and the capacity in t;
* the binding constraint (the first violation just above lambda_max) and the peak station
  attitude excursion |Phi_b| at lambda_max;
* per-family limits: one more search per family (joint rate, joint angle, base attitude, joint
  torque) with the other three families switched off; the smallest is the binding family;
* an independent estimate of the station's payload-induced rotation (momentum conservation,
  :func:`ffsm_analysis.motion.estimates.base_rotation_estimate`, no inverse kinematics) against the
  simulated one (phi at lambda_max minus phi at 0);
* for the torque-bound 1 m case, the first-order estimate ``tau = m a L`` (trapezoid
  ``a = 16 d / (3 T^2)``), with ``L`` the lever of the binding joint's axis for the motion
  direction at t = 0, against the measured capacity, and the shortest duration that moves
  116 t (the real arm's rating) over 1 m (bisection on T, feasibility along the whole path).

The Eq. 21 tolerances are tightened to 0.1 % of the limits so that lambda_max resolves the
scaling laws (the scenario's 1 % gives the same figures to about 1 %).

Usage: ``python doc/canadarm2_card.py [--quick] [--json PATH]``; the full card is about 40 MLCC
searches (~1 min on one core), ``--quick`` (:data:`QUICK`, what ``test_canadarm2_card.py``
runs) a few seconds.
"""

# ruff: noqa: E402  (the package is imported after the source-tree path is set)
from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass, replace
import json
import math
from pathlib import Path
import sys
import time

import numpy as np
import pinocchio as pin

# A fresh clone without an install overlay: import the package from the source tree.
sys.path.insert(1, str(Path(__file__).resolve().parents[1]))

from ffsm_analysis.capacity.mlcc import SearchSettings, check_feasibility, evaluate_mlcc
from ffsm_analysis.motion.constraints import ConstraintKind, ConstraintLimits, index_name
from ffsm_analysis.motion.estimates import base_rotation_estimate
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import Scenario, load_scenario

SCENARIO = 'canadarm2_iss'
CONFIGURATION = 'A'
DIRECTION = np.array([-1.0, 0.0, 0.0])       # the motion: along the station's -x
FULL = ((1.0, (30.0, 60.0, 120.0, 240.0)), (10.0, (120.0, 240.0, 480.0)))
QUICK = ((1.0, (30.0, 60.0)), (10.0, (120.0, 240.0)))
RATED_MASS = 116_000.0                       # kg, Canadarm2's rating (NASA / CSA)
FAMILIES = ('joint_rate', 'joint_angle', 'base_attitude', 'joint_torque')
SEARCH = SearchSettings(initial_step=0.02, max_refinements=20, lambda_upper=1.0)


@dataclass
class Row:
    """One (distance, duration) line of the card."""

    distance: float                 # m
    duration: float                 # s
    lambda_max: float
    capacity_t: float               # lambda_max * nominal, t
    binding: str                    # kind_name joint
    phi_b_max_deg: float            # station attitude excursion at lambda_max
    tau_max: float                  # N m at lambda_max
    family_t: dict                  # capacity of each family alone, t (inf: not binding <= 1)
    rotation_sim_deg: float         # simulated payload-induced rotation, phi(lam) - phi(0)
    rotation_est_deg: float         # momentum estimate of the same
    evaluations: int
    seconds: float


def tight(limits: ConstraintLimits) -> ConstraintLimits:
    """Eq. 21 tolerances at 0.1 % of the limits (the search resolves lambda to ~0.1 %)."""
    return replace(limits, tol_q=np.full_like(limits.tol_q, math.radians(0.1)),
                   tol_qdot=1e-3 * limits.qdot_max, tol_tau=1e-3 * limits.tau_max,
                   tol_base_attitude=1e-3 * limits.base_attitude_max)


def only(limits: ConstraintLimits, family: str) -> ConstraintLimits:
    """``limits`` with every family but ``family`` switched off."""
    off = np.full_like(limits.q_min, np.inf)
    kw = {}
    if family != 'joint_angle':
        kw.update(q_min=-off, q_max=off)
    if family != 'joint_rate':
        kw.update(qdot_max=off)
    if family != 'joint_torque':
        kw.update(tau_min=-off, tau_max=off)
    if family != 'base_attitude':
        kw.update(base_attitude_max=np.full(3, 1e6))
    return replace(limits, **kw)


def translation_task(sc: Scenario, q: np.ndarray, distance: float, duration: float):
    """Straight line along DIRECTION, same orientation, trapezoid with T/4 ramps."""
    start = sc.system.ee_pose(sc.system.configuration(q, sc.base_pose_ini))
    goal = pin.SE3(start.rotation, start.translation + distance * DIRECTION)
    return sc.task(q, ee_pose_des=goal, total_time=duration, accel_time=duration / 4,
                   decel_time=duration / 4)


def lever(sc: Scenario, q: np.ndarray, joint: str) -> float:
    """|axis . ((p_L - o_j) x u)|: torque about ``joint`` per newton along the motion at t = 0."""
    sysm, payload = sc.system, sc.payload
    qf = sysm.configuration(q, sc.base_pose_ini)
    pin.framesForwardKinematics(sysm.model, sysm.data, qf)
    jid = sysm.model.getJointId(joint)
    o = sysm.data.oMi[jid]
    axis = o.rotation @ _axis(sysm.model, jid)
    p_l = sysm.data.oMi[sysm.last_joint].act(np.asarray(payload.com))
    return abs(float(axis @ np.cross(p_l - o.translation, DIRECTION)))


def _axis(model: pin.Model, jid: int) -> np.ndarray:
    """A revolute joint's axis in its own frame (its motion subspace, angular part)."""
    data = model.createData()
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    j = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.LOCAL)
    return j[3:, model.joints[jid].idx_v]


def card_row(sc: Scenario, distance: float, duration: float) -> Row:
    """MLCC, per-family limits and the rotation estimate of one translation."""
    t0 = time.perf_counter()
    q = sc.configuration(CONFIGURATION)
    task = translation_task(sc, q, distance, duration)
    limits = tight(sc.limits)
    res = evaluate_mlcc(TrajectoryTracker(sc.system, task, limits), sc.payload, SEARCH)
    kind, index = ConstraintKind(int(res.binding.kind)), int(res.binding.index)
    name = index_name(kind, index, sc.system.joint_names)
    families = {}
    for fam in FAMILIES:
        r = evaluate_mlcc(TrajectoryTracker(sc.system, task, only(limits, fam)), sc.payload,
                          SEARCH)
        families[fam] = (r.lambda_max * sc.payload.mass / 1e3 if r.lambda_max < 1.0
                         else math.inf)
    tracker = TrajectoryTracker(sc.system, task, limits)
    phi0 = check_feasibility(tracker, sc.payload, 0.0).phi_b_max
    est = base_rotation_estimate(tracker, sc.payload, res.lambda_max)
    return Row(distance, duration, res.lambda_max, res.payload_mass / 1e3,
               f'{kind.name.lower()} {name}', math.degrees(res.phi_b_max), res.tau_max,
               families, math.degrees(res.phi_b_max - phi0), math.degrees(est),
               res.evaluations, time.perf_counter() - t0)


def first_order(sc: Scenario, row: Row) -> dict:
    """``tau = m a L`` for the binding joint: the capacity it predicts, against the measured."""
    joint = row.binding.split(' ', 1)[1]
    q = sc.configuration(CONFIGURATION)
    arm = lever(sc, q, joint)
    tau = float(sc.limits.tau_max[sc.system.joint_names.index(joint)])
    accel = 16.0 * row.distance / (3.0 * row.duration ** 2)
    # the payload's share of the peak torque, measured: tau(lambda_max) - tau(0) at that joint
    task = translation_task(sc, q, row.distance, row.duration)
    tracker = TrajectoryTracker(sc.system, task, tight(sc.limits))
    j = sc.system.joint_names.index(joint)
    full = check_feasibility(tracker, sc.payload, row.lambda_max)
    empty = check_feasibility(tracker, sc.payload, 0.0)
    k = int(np.argmax(np.abs(full.tau[:, j])))
    share = abs(float(full.tau[k, j] - empty.tau[k, j]))
    return {'joint': joint, 'lever_m': arm, 'accel_m_s2': accel,
            'capacity_estimate_t': tau / (accel * arm) / 1e3,
            'capacity_measured_t': row.capacity_t,
            'arm_own_torque_Nm': abs(float(empty.tau[k, j])),
            'payload_torque_Nm': share,
            'payload_torque_estimate_Nm': row.capacity_t * 1e3 * accel * arm}


def time_for(sc: Scenario, mass: float, distance: float, lo: float = 4.0,
             hi: float = 600.0) -> float:
    """Shortest duration (s) in which ``mass`` is feasible over ``distance``.

    To 0.4 s: whole control periods for T and T/4.
    """
    q = sc.configuration(CONFIGURATION)
    lam = mass / sc.payload.mass
    limits = tight(sc.limits)

    def feasible(t: float) -> bool:
        task = translation_task(sc, q, distance, t)
        return bool(check_feasibility(TrajectoryTracker(sc.system, task, limits), sc.payload,
                                      lam).feasible)

    n_lo, n_hi = round(lo / 0.4), round(hi / 0.4)
    if not feasible(0.4 * n_hi):
        return math.inf
    while n_hi - n_lo > 1:
        mid = (n_lo + n_hi) // 2
        n_lo, n_hi = (n_lo, mid) if feasible(0.4 * mid) else (mid, n_hi)
    return round(0.4 * n_hi, 1)


def run(cases=FULL) -> dict:
    """The card: rows per case, the first-order comparison and the 116 t duration."""
    sc = load_scenario(SCENARIO)
    rows = [card_row(sc, d, t) for d, durations in cases for t in durations]
    torque_rows = [r for r in rows if r.binding.startswith('joint_torque') and r.distance == 1.0]
    out = {'rows': [asdict(r) for r in rows],
           'first_order': [first_order(sc, r) for r in torque_rows]}
    out['rated_1m_s'] = time_for(sc, RATED_MASS, 1.0)
    if torque_rows:
        f = out['first_order'][0]
        tau = float(sc.limits.tau_max[0])
        out['rated_1m_estimate_s'] = {
            'trapezoid, lever of the model': math.sqrt(16 * RATED_MASS * f['lever_m'] / (
                3 * tau)),
            'trapezoid, 15 m lever': math.sqrt(16 * RATED_MASS * 15.0 / (3 * tau)),
            'bang-bang, 15 m lever': 2.0 * math.sqrt(RATED_MASS * 15.0 / tau)}
    return out


def _t(x: float) -> str:
    return '> 1000' if math.isinf(x) else f'{x:.1f}'


def print_card(out: dict) -> None:
    """Markdown tables, as in the README."""
    print('| translation | duration | capacity (lambda_max x 1000 t) | binding | station '
          'attitude excursion | rate alone | angle alone | attitude alone | torque alone |')
    print('|---|---|---|---|---|---|---|---|---|')
    for r in out['rows']:
        f = r['family_t']
        print(f"| {r['distance']:g} m | {r['duration']:g} s | {r['capacity_t']:.1f} t | "
              f"{r['binding']} | {r['phi_b_max_deg']:.2f} deg (estimate "
              f"{r['rotation_est_deg']:.2f}, simulated payload part "
              f"{r['rotation_sim_deg']:.2f}) | {_t(f['joint_rate'])} | "
              f"{_t(f['joint_angle'])} | {_t(f['base_attitude'])} | {_t(f['joint_torque'])} |")
    for f in out['first_order']:
        print(f"first order, {f['joint']}: lever {f['lever_m']:.2f} m, a = "
              f"{f['accel_m_s2']:.3e} m/s^2 -> {f['capacity_estimate_t']:.1f} t "
              f"(measured {f['capacity_measured_t']:.1f} t); payload torque "
              f"{f['payload_torque_Nm']:.0f} N m (m a L: {f['payload_torque_estimate_Nm']:.0f}),"
              f" the arm's own {f['arm_own_torque_Nm']:.0f} N m")
    print(f"116 t over 1 m: shortest feasible duration {out['rated_1m_s']:.1f} s")
    for k, v in out.get('rated_1m_estimate_s', {}).items():
        print(f'  first-order estimate, {k}: {v:.1f} s')


def main(argv: list[str] | None = None) -> int:
    """Print the card (``--quick``: the reduced set); ``--json PATH`` writes it too."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    ap.add_argument('--quick', action='store_true', help='the reduced set (QUICK)')
    ap.add_argument('--json', default='', help='write the figures to this JSON file')
    args = ap.parse_args(argv)
    out = run(QUICK if args.quick else FULL)
    print_card(out)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
