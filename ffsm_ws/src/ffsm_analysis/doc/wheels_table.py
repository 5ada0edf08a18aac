#!/usr/bin/env python3
"""Capacity with the base attitude held by wheels / CMGs (README, "Attitude control by wheels").

Scenario ``config/variant_wheels.yaml`` (the paper's variant, base inertia x100, with an ISS-class
CMG array) from configurations A and B, or ``--scenario canadarm2_iss_cmg`` (Canadarm2 on the ISS
with its CMGs), one line per base control:

* ``free_floating``: the paper (no wheels);
* ``attitude_hold``, unbounded wheels: what the arm needs the wheels to absorb;
* ``attitude_hold`` with the CMG array as constraints (10993 N m s, 596 N m per axis);
* ``attitude_hold`` with a large servicer's reaction wheels as constraints (HR16-class,
  Honeywell's HR16 data sheet: up to 100 N m s, 0.2 N m);
* ``wheel_controller`` (the scenario's PD gains) saturating at those reaction wheels, and at the
  scenario's CMG array: the base rotates once the devices saturate.

Each line: lambda_max by the paper's search with the capacity breakdown (``evaluate_capacity``:
the binding family is the one with the smallest per-family limit), the payload in t, the peak
wheel momentum per base axis and the peak base attitude at lambda_max.

Usage: ``python doc/wheels_table.py [--scenario NAME] [--configurations A B] [--dt 0.1]`` (about
2 min on one core for the variant's A and B at the scenario's 0.1 s period).
"""

# ruff: noqa: E402  (the package is imported after the source-tree path is set)
from __future__ import annotations

import argparse
from dataclasses import replace
import math
from pathlib import Path
import sys
import time

import numpy as np

sys.path.insert(1, str(Path(__file__).resolve().parents[1]))

from ffsm_analysis.capacity.breakdown import evaluate_capacity
from ffsm_analysis.motion.attitude_control import BaseControl
from ffsm_analysis.motion.constraints import index_name
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import base_control_of, load_scenario

INF3 = np.full(3, math.inf)
HR16_MOMENTUM = np.full(3, 100.0)       # N m s per axis (HR16 data sheet: 50-100 N m s)
HR16_TORQUE = np.full(3, 0.2)           # N m per axis (HR16: 0.1-0.2 N m)


def cases(sc):
    """(label, BaseControl, wheel_momentum_max, wheel_torque_max) of the table's lines."""
    lim = sc.limits
    sc_ctrl = base_control_of(sc.task_defaults)          # the scenario's gains and CMG array
    pd = replace(sc_ctrl, mode='wheel_controller', torque_saturation=HR16_TORQUE,
                 momentum_saturation=HR16_MOMENTUM)
    return [
        ('free floating', BaseControl(), (), ()),
        ('attitude hold, unbounded wheels', BaseControl('attitude_hold'), (), ()),
        ('attitude hold, ISS-class CMG array', BaseControl('attitude_hold'),
         lim.wheel_momentum_max, lim.wheel_torque_max),
        ('attitude hold, HR16-class wheels', BaseControl('attitude_hold'), HR16_MOMENTUM,
         HR16_TORQUE),
        ('PD controller saturating at HR16-class wheels', pd, (), ()),
        ('PD controller saturating at the CMG array', replace(
            pd, torque_saturation=sc_ctrl.torque_saturation,
            momentum_saturation=sc_ctrl.momentum_saturation), (), ()),
    ]


def figure(sc, path: str, name: str = 'B', lam: float = 0.5) -> None:
    """h_w(t) and the base attitude at ``lam`` from ``name``: free, held and PD-controlled."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    ctrl = base_control_of(sc.task_defaults)
    runs = {}
    for label, c in (('free floating', BaseControl()), ('attitude hold', BaseControl(
            'attitude_hold')), ('PD, saturating at the CMG array', replace(
            ctrl, mode='wheel_controller'))):
        tr = TrajectoryTracker(sc.system, sc.task(sc.configuration(name), base_control=c),
                               replace(sc.limits, wheel_momentum_max=(), wheel_torque_max=()))
        runs[label] = tr.simulate(sc.payload, lam, early_exit=False)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for label, r in runs.items():
        ax1.plot(r.times, np.degrees(np.abs(r.base_euler)).max(1), label=label)
    ax1.axhline(5.0, color='k', ls=':', lw=0.8, label='limit (5 deg)')
    ax1.set(xlabel='t [s]', ylabel='max_k |phi_b,k| [deg]', title='Base attitude')
    ax1.legend(fontsize=8)
    for label, ls in (('attitude hold', '-'), ('PD, saturating at the CMG array', '--')):
        r = runs[label]
        for k, axis in enumerate('xyz'):
            ax2.plot(r.times, r.wheel_momentum[:, k], ls=ls, color=f'C{k}',
                     label=f'h_w,{axis} ({label})')
    for v in (-1.0, 1.0):
        ax2.axhline(v * ctrl.momentum_saturation[0], color='k', ls=':', lw=0.8)
    ax2.set(xlabel='t [s]', ylabel='h_w [N m s] (base axes)',
            title='Wheel (CMG) momentum; dotted: array limit')
    ax2.legend(fontsize=7)
    fig.suptitle(f'{sc.name}, configuration {name}, lambda = {lam} '
                 f'({lam * sc.payload.mass / 1e3:.0f} t)')
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--configurations', nargs='+', default=['A', 'B'])
    ap.add_argument('--scenario', default='variant_wheels',
                    help='variant_wheels or canadarm2_iss_cmg (any scenario with wheel limits)')
    ap.add_argument('--dt', type=float, default=0.0, help='control period (0: the scenario\'s)')
    ap.add_argument('--figure', default='', help='also write the h_w(t) / attitude figure here')
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    if args.figure:
        figure(sc, args.figure)
    print('| config | base control | lambda_max | payload (t) | binding | peak h_w x, y, z '
          '(N m s) | peak phi_b (deg) |')
    print('|---|---|---|---|---|---|---|')
    t0 = time.time()
    for name in args.configurations:
        for label, ctrl, h_max, tau_max in cases(sc):
            over = {'base_control': ctrl}
            if args.dt > 0.0:
                over['dt'] = args.dt
            lim = replace(sc.limits, wheel_momentum_max=h_max, wheel_torque_max=tau_max)
            tr = TrajectoryTracker(sc.system, sc.task(sc.configuration(name), **over), lim)
            res = evaluate_capacity(tr, sc.payload, sc.search)
            b = res.binding
            which = index_name(b.kind, b.index, sc.system.joint_names)
            peak = ', '.join(f'{v:.0f}' for v in res.wheel_momentum_peak)
            lam = f'{res.lambda_max:.4f}' if res.competent else 'incompetent'
            print(f'| {sc.name} {name} | {label} | {lam} | {res.payload_mass / 1e3:.2f} | '
                  f'{b.kind.name.lower()} {which} | {peak} | '
                  f'{math.degrees(res.phi_b_max):.3f} |', flush=True)
    print(f'({time.time() - t0:.0f} s)', file=sys.stderr)


if __name__ == '__main__':
    main()
