#!/usr/bin/env python3
"""Time-optimal timing (TOPP-RA) against the best uniform scaling of the task's timing.

For each case (scenario, configuration, payload coefficient lambda) this prints

* ``uniform``: the shortest uniform time scaling of the task's own timing that carries lambda
  (:func:`ffsm_analysis.capacity.duration.minimum_duration`, bisection on the control grid, every
  candidate an ordinary tracking run) and the family that fails one control period below it;
* ``TOPP-RA``: the time-optimal timing of the same path
  (:func:`ffsm_analysis.capacity.time_optimal.time_optimal_timing`), its duration on the control
  grid,
  the safety factor it needed, whether the ordinary tracker passes it (every family), the share
  of its tracker samples with a joint rate or torque within 5 % of its limit (bang-bang: the
  timing rides a limit everywhere), the largest end-effector position deviation of that run
  from the path (open-loop tracking drifts by the Euler step) and the ratio of the two durations.

The cases are the labelled variant's configurations A and B on the straight line and on the
waypoint path, and the 6-DOF smallsat (attitude-bound at 0.297 / 0.321 on its 60 s task, so
lambda 0.25 keeps the attitude free and leaves the timing to the rate and torque limits).

Usage: ``python doc/time_optimal_study.py [--reduced]`` (about 25 s on one core; ``--reduced``:
variant A only).
"""

# ruff: noqa: E402  (the package is imported after the source-tree path is set)
from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

import numpy as np

sys.path.insert(1, str(Path(__file__).resolve().parents[1]))

from ffsm_analysis.capacity.duration import minimum_duration, time_scaled
from ffsm_analysis.capacity.time_optimal import time_optimal_timing
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario

# (scenario, configuration, lambda, control period override or None).  The smallsat's optimal
# motions last 2-4 s: a 0.01 s period resolves them (at its own 0.1 s, 25-40 samples).
CASES = (('variant_base_inertia', 'A', 0.2, None), ('variant_base_inertia', 'B', 0.4, None),
         ('variant_base_inertia', 'B', 0.572, None), ('variant_waypoints', 'A', 0.3, None),
         ('variant_waypoints', 'B', 0.3, None), ('smallsat_6dof', 'A', 0.25, 0.01),
         ('smallsat_6dof', 'B', 0.25, 0.01))
REDUCED = CASES[:1]


def saturated_share(run, limits, within: float = 0.05) -> float:
    """Share of samples with some joint rate or torque within ``within`` of its limit."""
    rate = np.max(np.abs(run.qdot) / limits.qdot_max, axis=1)
    tau = np.max(np.where(run.tau >= 0.0, run.tau / limits.tau_max, run.tau / limits.tau_min),
                 axis=1)
    return float(np.mean(np.maximum(rate, tau) >= 1.0 - within))


def study(cases=CASES) -> list[dict]:
    """One row per case (see the module docstring)."""
    rows = []
    for name, cfg, lam, dt in cases:
        sc = load_scenario(name)
        task = sc.task(sc.configuration(cfg), **({'dt': dt} if dt else {}))
        t0 = time.perf_counter()
        # t_min of one control period would be trivially feasible (the trapezoid's first
        # Euler step does not move), so the search starts at 10 periods or 2 % of the task.
        uni = minimum_duration(sc.system, task, sc.limits, sc.payload, lam,
                               max(10 * task.dt, 0.02 * task.duration), 4.0 * task.duration)
        t_uni = time.perf_counter() - t0
        below = None
        if uni.duration is not None and uni.duration > task.dt:
            shorter = TrajectoryTracker(sc.system, time_scaled(task, uni.duration - task.dt),
                                        sc.limits)
            v = shorter.simulate(sc.payload, lam, early_exit=True).violation
            below = v.kind.name.lower() if v is not None else None
        t0 = time.perf_counter()
        r = time_optimal_timing(sc.system, task, sc.limits, sc.payload, lam)
        t_opt = time.perf_counter() - t0
        rows.append(dict(
            scenario=name, configuration=cfg, lam=lam, nominal=task.duration, dt=task.dt,
            uniform=uni.duration, uniform_binding=below, optimal=r.duration,
            feasible=r.feasible, safety=r.safety,
            saturated=saturated_share(r.check, sc.limits) if r.check is not None else None,
            ee_error=float(r.check.ee_error[:, 0].max()) if r.check is not None else None,
            ratio=(r.duration / uni.duration if r.duration and uni.duration else None),
            uniform_time=t_uni, optimal_time=t_opt))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--reduced', action='store_true', help='variant A only')
    args = ap.parse_args(argv)
    rows = study(REDUCED if args.reduced else CASES)
    print('| scenario | conf. | lambda | task (period) | uniform (binds below) | TOPP-RA | '
          'ratio | checked | saturated | safety | EE error | wall (uniform / TOPP-RA) |')
    print('|---|---|---|---|---|---|---|---|---|---|---|---|')
    for r in rows:
        print(f"| {r['scenario']} | {r['configuration']} | {r['lam']:g} "
              f"| {r['nominal']:.0f} s ({r['dt']:g} s) "
              f"| {r['uniform']:.4g} s ({r['uniform_binding']}) | {r['optimal']:.4g} s "
              f"| {r['ratio']:.3f} | {'feasible' if r['feasible'] else 'VIOLATED'} "
              f"| {100 * r['saturated']:.1f} % | {r['safety']:.3g} "
              f"| {1e3 * r['ee_error']:.1f} mm "
              f"| {r['uniform_time']:.1f} / {r['optimal_time']:.1f} s |")
    return 0 if all(r['feasible'] and r['ratio'] <= 1.0 for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
