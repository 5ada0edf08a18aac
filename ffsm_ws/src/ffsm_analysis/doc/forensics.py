#!/usr/bin/env python3
"""DIAGNOSTIC: which modelling slip could turn the printed case into the paper's MLCC numbers?

Runs the Section 5.2 task from configurations A and B under a few hypotheses and prints, next to
the paper's numbers, lambda_max by the paper's search (Sec. 3.3, ``evaluate_mlcc``), the binding
constraint, tau_max and phi_b_max at lambda_max (README, "What could explain the paper's numbers";
prior study: ``shared/research/paper_forensics.md``).

* H0  consistent physics: the product, ``evaluate_mlcc`` on the ``paper`` scenario.
* H1  PHYSICALLY INCONSISTENT: the payload enters the base-motion equations (H_b, H_bm, hence J*
      and J_bm, Eqs. 2-4, 10-13) 1000x too light (mass and inertia, a kg/t slip), while the joint
      torques use the full payload, by one of three schemes:
      ``ff``    free-floating inverse dynamics with zero base wrench (as the product does);
      ``pb``    RNE with the base motion prescribed from the kinematic pass;
      ``fixed`` RNE with the base at rest.
* H2  PHYSICALLY INCONSISTENT: the payload left out of the base motion (scale 0), same schemes.
* H3  consistent physics, base inertia x10 / x14 / x100 (x100 = ``variant_base_inertia``).

The inconsistent variants exist only here (:class:`SplitPayloadTracker`); they are not a product
mode, option or scenario.  Usage: ``python doc/forensics.py [--reduced]``; the full set also
gives lambda* (tolerance-free bisection) and takes about 40 s on one core.
"""

# ruff: noqa: E402  (the package is imported after the source-tree path is set)
from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
import math
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np
import pinocchio as pin

# A fresh clone without an install overlay: import the package from the source tree.
sys.path.insert(1, str(Path(__file__).resolve().parents[1]))

from ffsm_analysis.capacity.mlcc import (
    Evaluation,
    MlccResult,
    SearchSettings,
    evaluate_mlcc,
    repeated_line_search,
)
from ffsm_analysis.model.free_floating import FreeFloatingManipulator
from ffsm_analysis.model.payload import Payload
from ffsm_analysis.motion.constraints import ConstraintKind, ConstraintLimits
from ffsm_analysis.motion.tracking import AXIS_NAMES, TrackingResult, TrajectoryTracker, Violation
from ffsm_analysis.scenario.config import Scenario, load_scenario

# Sec. 5.2; slope: lower bound on d(binding)/d lambda implied by the search trace (study, sec. 2).
PAPER = {'A': dict(lam=0.6103, binding='joint torque', tau=499.43, phi=4.77, slope='>= 1.8e3 N m'),
         'B': dict(lam=0.0753, binding='base attitude', tau=math.nan, phi=4.98,
                   slope='>= 48 deg')}
# lambda_max (paper search with Eq. 21 on *any* constraint) reported by paper_forensics.md.
STUDY = {'H0': (0.0, 5.9e-5), 'H1 ff': (1.0, 0.06), 'H1 pb': (0.72, 0.06),
         'H1 fixed': (0.56, 0.06), 'H2 ff': (1.0, 1.0), 'H2 pb': (0.72, 0.59),
         'H2 fixed': (0.58, 0.48), 'H3 x10': (0.04, 0.0525), 'H3 x14': (0.06, 0.0756),
         'H3 x100': (0.24, 0.56)}
SCHEMES = ('ff', 'pb', 'fixed')
BIG = 1e30                                        # "no torque limit" for the kinematic pass


def scaled_payload(payload: Payload, scale: float) -> Payload:
    """The payload with mass and inertia times ``scale`` (same CoM, axes and c(lambda))."""
    return Payload(payload.mass * scale, payload.principal_inertia * scale, payload.com,
                   payload.rotation, payload.coefficients)


class SplitPayloadTracker(TrajectoryTracker):
    """DIAGNOSTIC ONLY, physically inconsistent unless ``kin_scale = 1`` and ``scheme = 'ff'``.

    The motion (Eqs. 10-13) is simulated with the payload scaled by ``kin_scale`` (0: none); the
    joint torques along that motion are recomputed with the full payload by ``scheme``, and the
    first violation is found again in the paper's order qdot_j -> q_{j+1} -> Phi_b -> tau_j.
    """

    def __init__(self, system: FreeFloatingManipulator, task, limits: ConstraintLimits,
                 kin_scale: float, scheme: str) -> None:
        if scheme not in SCHEMES:
            raise ValueError(f'scheme: one of {SCHEMES}, got {scheme!r}')
        n = system.n
        self.true_limits = limits.validated(n)
        kin_limits = replace(self.true_limits, tau_min=np.full(n, -BIG),
                             tau_max=np.full(n, BIG))
        super().__init__(system, task, kin_limits)
        self.kin_scale, self.scheme = kin_scale, scheme

    def simulate(self, payload: Payload | None = None, lam: float = 0.0,
                 early_exit: bool = True, cancel: Any = None) -> TrackingResult:
        """Kinematic pass with the scaled payload, torques and checks with the full one."""
        light = None if payload is None or self.kin_scale == 0.0 else scaled_payload(
            payload, self.kin_scale)
        res = super().simulate(light, lam, early_exit=early_exit, cancel=cancel)
        self.system.set_payload(payload, lam)
        tau = self.torques(res)
        violation = self._first_violation(res, tau)
        return replace(res, tau=tau, violation=violation, limits=self.true_limits,
                       feasible=violation is None and res.feasible)

    def torques(self, res: TrackingResult) -> np.ndarray:
        """(k, n) joint torques (N m) along ``res`` with the system's current payload."""
        sysm, dt = self.system, self.task.dt
        model, data = sysm.model, sysm.data
        k, n = res.times.size, sysm.n
        vb = res.base_twist_local
        ab = np.diff(np.vstack((np.zeros(6), vb)), axis=0) / dt    # as qddot: backward, v_-1 = 0
        tau = np.zeros((k, n))
        for i in range(k):
            q = np.r_[res.base[i], res.q[i]]
            if self.scheme == 'ff':
                tau[i] = sysm.inverse_dynamics(q, np.r_[vb[i], res.qdot[i]], res.qddot[i])[0]
            elif self.scheme == 'pb':
                tau[i] = pin.rnea(model, data, q, np.r_[vb[i], res.qdot[i]],
                                  np.r_[ab[i], res.qddot[i]])[6:]
            else:
                tau[i] = pin.rnea(model, data, q, np.r_[np.zeros(6), res.qdot[i]],
                                  np.r_[np.zeros(6), res.qddot[i]])[6:]
        return tau

    def _first_violation(self, res: TrackingResult, tau: np.ndarray) -> Violation | None:
        """Earliest violation in the paper's order, given the kinematic pass's own one."""
        lim, dt = self.true_limits, self.task.dt
        kin = res.violation
        # Sample index of the kinematic violation (angle/attitude are reported at t_{j+1}).
        j_kin = res.times.size
        if kin is not None:
            shift = 1 if kin.kind in (ConstraintKind.JOINT_ANGLE,
                                      ConstraintKind.BASE_ATTITUDE) else 0
            j_kin = int(round(kin.time / dt)) - shift
        bad = np.maximum(tau - lim.tau_max, lim.tau_min - tau)
        rows = np.nonzero(np.any(bad > 0.0, axis=1))[0]
        rows = rows[rows < j_kin]                        # tau_j is checked after qdot/q/Phi of j
        if rows.size == 0:
            return kin
        r = int(rows[0])
        j = int(np.argmax(bad[r]))
        val = float(tau[r, j])
        return Violation(ConstraintKind.JOINT_TORQUE, j, float(res.times[r]), val,
                         float(lim.tau_max[j] if val > lim.tau_max[j] else lim.tau_min[j]))


def scaled_base_system(sc: Scenario, scale: float) -> FreeFloatingManipulator:
    """The scenario's manipulator with the base inertia (about its CoM) times ``scale``."""
    sc.system.set_payload(None)
    model = sc.system.model.copy()
    b = model.inertias[1]
    model.inertias[1] = pin.Inertia(b.mass, b.lever, b.inertia * scale)
    return FreeFloatingManipulator(model)


@dataclass
class Hypothesis:
    """One row family: a label and how to build the tracker for a configuration."""

    label: str
    kind: str            # 'product', 'split' or 'base'
    kin_scale: float = 1.0
    scheme: str = 'ff'
    base_scale: float = 1.0


HYPOTHESES = ([Hypothesis('H0', 'product')]
              + [Hypothesis(f'H1 {s}', 'split', 1e-3, s) for s in SCHEMES]
              + [Hypothesis(f'H2 {s}', 'split', 0.0, s) for s in SCHEMES]
              + [Hypothesis(f'H3 x{k:g}', 'base', base_scale=k) for k in (10.0, 14.0, 100.0)])
REDUCED = ('H0', 'H1 pb', 'H1 fixed', 'H3 x100')


def make_tracker(sc: Scenario, h: Hypothesis, conf: str) -> TrajectoryTracker:
    """Tracker of hypothesis ``h`` for named configuration ``conf`` of scenario ``sc``."""
    task = sc.task(sc.configuration(conf))
    if h.kind == 'product':
        return TrajectoryTracker(sc.system, task, sc.limits)
    if h.kind == 'split':
        return SplitPayloadTracker(sc.system, task, sc.limits, h.kin_scale, h.scheme)
    return TrajectoryTracker(scaled_base_system(sc, h.base_scale), task, sc.limits)


def bracket_lambda(tracker: TrajectoryTracker, payload: Payload, halvings: int = 12) -> float:
    """lambda* by the same descent and halving without the Eq. 21 stop (tolerance-free)."""

    def evaluate(lam: float) -> Evaluation:
        r = tracker.simulate(payload, lam, early_exit=True)
        return Evaluation(lam, r.feasible, False, r)

    sr = repeated_line_search(evaluate, SearchSettings(0.02, halvings, 1.0),
                              lambda best, upper: False)
    return sr.lambda_max


def binding_slope(tracker: TrajectoryTracker, payload: Payload, res: MlccResult,
                  step: float = 2e-4) -> float:
    """d(binding quantity)/d lambda at lambda_max (N m or rad per unit lambda), forward difference.

    The paper's search trace implies >= 1.8e3 N m (A, torque) and >= 48 deg (B, attitude)
    (paper_forensics.md, section 2).
    """
    kind, index = res.binding.kind, res.binding.index
    if not res.competent or res.lambda_max >= 1.0 or kind not in (
            ConstraintKind.JOINT_TORQUE, ConstraintKind.BASE_ATTITUDE, ConstraintKind.JOINT_RATE):
        return math.nan
    lam = res.lambda_max
    f0, f1 = (abs(tracker.simulate(payload, x, early_exit=False).peak(kind, index).value)
              for x in (lam, lam + step))
    return (f1 - f0) / step


def binding_name(res: MlccResult) -> str:
    """Short label of the binding constraint, e.g. ``tau2``, ``qdot1``, ``gamma_b (x)``."""
    kind, index = res.binding.kind, res.binding.index
    if res.competent and res.lambda_max >= 1.0:
        return 'none (feasible at 1)'
    if kind == ConstraintKind.BASE_ATTITUDE:
        return AXIS_NAMES[index]
    prefix = {ConstraintKind.JOINT_RATE: 'qdot', ConstraintKind.JOINT_ANGLE: 'q',
              ConstraintKind.JOINT_TORQUE: 'tau'}.get(kind)
    return f'{prefix}{index + 1}' if prefix else kind.name.lower()


def run(labels: tuple[str, ...] | None = None, confs: tuple[str, ...] = ('A', 'B'),
        bracket: bool = False) -> list[dict]:
    """Rows ``{hypothesis, conf, result, lam_star}`` for the selected hypotheses."""
    sc = load_scenario('paper')
    rows = []
    for h in HYPOTHESES:
        if labels is not None and h.label not in labels:
            continue
        for conf in confs:
            tr = make_tracker(sc, h, conf)
            res = evaluate_mlcc(tr, sc.payload, sc.search)
            lam_star = bracket_lambda(tr, sc.payload) if bracket else math.nan
            rows.append(dict(hypothesis=h.label, conf=conf, result=res, lam_star=lam_star,
                             slope=binding_slope(tr, sc.payload, res)))
    sc.system.set_payload(None)
    return rows


def slope_text(res: MlccResult, slope: float) -> str:
    """Slope with its unit: N m (torque) or deg (attitude, rate in deg/s) per unit lambda."""
    if math.isnan(slope):
        return '-'
    if res.binding.kind == ConstraintKind.JOINT_TORQUE:
        return f'{slope:.3g} N m'
    rate = res.binding.kind == ConstraintKind.JOINT_RATE
    return f'{math.degrees(slope):.3g} deg' + ('/s' if rate else '')


def format_table(rows: list[dict]) -> str:
    """Markdown table of ``rows`` with the paper's and the study's numbers."""
    out = ['| hypothesis | conf | lambda_max | lambda* | binding | tau_max [N m] | '
           'phi_b_max [deg] | slope | study lambda_max |',
           '|---|---|---|---|---|---|---|---|---|']
    for conf, p in PAPER.items():
        tau = '-' if math.isnan(p['tau']) else f'{p["tau"]:.2f}'
        out.append(f'| **paper** | {conf} | **{p["lam"]}** | | {p["binding"]} | {tau} | '
                   f'{p["phi"]:.2f} | {p["slope"]} | |')
    for r in rows:
        res = r['result']
        study = STUDY.get(r['hypothesis'], (math.nan, math.nan))[0 if r['conf'] == 'A' else 1]
        lam = f'{res.lambda_max:.4g}' if res.competent else 'incompetent'
        star = '' if math.isnan(r['lam_star']) else f'{r["lam_star"]:.4g}'
        out.append(f'| {r["hypothesis"]} | {r["conf"]} | {lam} | {star} | {binding_name(res)} | '
                   f'{res.tau_max:.1f} | {math.degrees(res.phi_b_max):.2f} | '
                   f'{slope_text(res, r["slope"])} | {study:g} |')
    return '\n'.join(out)


def main(argv: list[str] | None = None) -> int:
    """Command line: print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--reduced', action='store_true',
                    help=f'only {", ".join(REDUCED)} and no lambda* (for the test)')
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = run(REDUCED if args.reduced else None, bracket=not args.reduced)
    print('DIAGNOSTIC: H1/H2 are physically inconsistent on purpose (README, "What could '
          'explain the paper\'s numbers").')
    print('lambda_max: paper search (Sec. 3.3, Eq. 21 on the straddled constraint); values at '
          'lambda_max; phi_b as ZYX Euler.\n')
    print(format_table(rows))
    print(f'\nwall time {time.perf_counter() - t0:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
