#!/usr/bin/env python3
"""Collision geometry and clearance on the paper's variant (docs/geometry.md, issue #30).

``config/variant_clearance.yaml``: variant_base_inertia plus a stated 4 m cubic spacecraft body
and ``clearance_min`` 5 cm.  For configuration B this prints and draws

* the MLCC of the straight line with clearance off and on (the 5.8 m boom, link 3, ends at the
  cube's edge; the heavier the payload the more the base turns and the deeper it would go);
* the MLCC against the clearance asked for (a task bounded by clearance);
* the maximum-payload path (CMA-ES, :func:`optimize_trajectory`) with clearance off and on, and
  the closest approach of each returned motion to the spacecraft, recomputed independently with
  coal from the returned trajectory (pin forward kinematics, ``coal.distance`` per pair).

Figures: ``docs/figures/geometry_min_distance.png`` (distance to the body along each motion)
and ``docs/figures/geometry_capacity_vs_clearance.png``.

Usage: ``python doc/geometry_study.py [--reduced] [--budget N] [--out DIR]`` (about a minute
on one core; ``--reduced``: budget 4 and two clearance values, no figures).
"""

# ruff: noqa: E402  (the package is imported after the source-tree path is set)
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
import sys

import coal
import numpy as np
import pinocchio as pin

sys.path.insert(1, str(Path(__file__).resolve().parents[1]))

from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.tracking import TrajectoryTracker
import ffsm_analysis.optimization.trajectory_optimization as topt
from ffsm_analysis.scenario.config import load_scenario

FIGURES = Path(__file__).resolve().parents[4] / 'docs' / 'figures'


def coal_distances(system, scene, base: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(k, P) signed distances of the scene's pairs, recomputed with coal per pair and sample."""
    model, data = system.model, system.model.createData()
    geoms = [o.shape.geometry() for o in scene.objects]
    out = np.zeros((len(q), scene.size))
    req = coal.DistanceRequest()
    for i in range(len(q)):
        pin.forwardKinematics(model, data, np.r_[base[i], q[i]])
        poses = [(data.oMi[o.joint] if o.joint > 0 else pin.SE3.Identity()) * o.se3()
                 for o in scene.objects]
        for p, (a, b) in enumerate(scene.pairs):
            res = coal.DistanceResult()
            out[i, p] = coal.distance(
                geoms[a], coal.Transform3s(poses[a].rotation, poses[a].translation),
                geoms[b], coal.Transform3s(poses[b].rotation, poses[b].translation), req, res)
    return out


def motion_of(sc, task, limits, lam):
    """The complete motion of ``task`` at ``lam`` (times, base, q)."""
    run = TrajectoryTracker(sc.system, task, limits).simulate(sc.payload, lam, early_exit=False)
    return run.times, run.base, run.q


def body_distance(sc, motion) -> np.ndarray:
    """(k,) closest distance of any pair with the spacecraft along a motion (coal, per pair)."""
    scene = sc.system.geometry
    cols = [p for p, g in enumerate(scene.pair_groups) if 'spacecraft' in g]
    return coal_distances(sc.system, scene, motion[1], motion[2])[:, cols].min(1)


def optimized(sc, task, limits, budget: int):
    """CMA-ES maximum-payload path from configuration B (the test's small space)."""
    q = sc.configuration('B')
    space = topt.space_for_task(sc.system, task, 120.0, harmonics=2, max_deviation=2.5)
    return topt.optimize_trajectory((sc.system, task, limits), q, space, sc.payload, sc.search,
                                    topt.TrajectorySearch(budget=budget, seed=2, sigma0=0.15))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--reduced', action='store_true')
    ap.add_argument('--budget', type=int, default=40)
    ap.add_argument('--out', type=Path, default=FIGURES)
    args = ap.parse_args(argv)
    budget = 4 if args.reduced else args.budget
    sc = load_scenario('variant_clearance')
    task = sc.task(sc.configuration('B'))
    on, off = sc.limits, dataclasses.replace(sc.limits, clearance_min=())
    d_min = float(on.clearance_min[0])
    print(f'variant_clearance, configuration B, clearance_min {d_min:g} m; pairs '
          f'{sc.system.geometry.size}')
    rows, motions = [], {}
    for label, limits in (('off', off), ('on', on)):
        r = evaluate_mlcc(TrajectoryTracker(sc.system, task, limits), sc.payload, sc.search)
        motions[f'straight line, clearance {label}'] = (r.lambda_max,
                                                         motion_of(sc, task, off, r.lambda_max))
        rows.append((f'straight line, clearance {label}', r.lambda_max, r.binding))
    for label, limits in (('off', off), ('on', on)):
        res = optimized(sc, task, limits, budget)
        t = dataclasses.replace(task, ee_trajectory=res.trajectory)
        motions[f'optimized path, clearance {label}'] = (res.mlcc.lambda_max,
                                                         motion_of(sc, t, off,
                                                                   res.mlcc.lambda_max))
        rows.append((f'optimized path, clearance {label} ({res.evaluations} candidates)',
                     res.mlcc.lambda_max, res.mlcc.binding))
    print(f'{"motion":52s} {"lambda_max":>10s}  binding                         closest to the '
          'body (coal)')
    for (label, lam, b), (_, (_, m)) in zip(rows, motions.items(), strict=True):
        d = body_distance(sc, m)
        k = int(np.argmin(d))
        print(f'{label:52s} {lam:10.4f}  {b.kind_name + " " + b.label:30s}  {d[k]:+.3f} m at '
              f't = {m[0][k]:.1f} s')
    limits_grid = [0.0, 0.05] if args.reduced else [-0.2, -0.1, 0.0, 0.05, 0.1, 0.2, 0.3]
    caps = []
    for v in limits_grid:
        r = evaluate_mlcc(TrajectoryTracker(sc.system, task, dataclasses.replace(
            on, clearance_min=v)), sc.payload, sc.search)
        caps.append(r.lambda_max)
        print(f'clearance_min {v:+.2f} m: lambda_max {r.lambda_max:.4f} ({r.binding.kind_name} '
              f'{r.binding.label})')
    if not args.reduced:
        figures(sc, motions, d_min, limits_grid, caps, args.out)
    return 0


def figures(sc, motions, d_min, grid, caps, out: Path) -> None:
    """The two figures of docs/geometry.md."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for label, (lam, m) in motions.items():
        ax.plot(m[0], body_distance(sc, m), label=f'{label} (lambda {lam:.3f})')
    ax.axhline(d_min, color='k', ls='--', lw=0.8, label=f'clearance_min {d_min:g} m')
    ax.axhline(0.0, color='r', lw=0.8)
    ax.set_xlabel('t [s]')
    ax.set_ylabel('closest distance to the spacecraft body [m]')
    ax.set_title('variant_clearance, configuration B: the arm and the 4 m cube')
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / 'geometry_min_distance.png', dpi=110)
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    ax.plot(grid, caps, 'o-')
    ax.set_xlabel('clearance_min [m]')
    ax.set_ylabel('lambda_max')
    ax.set_title('Straight line of B: capacity bounded by clearance')
    fig.tight_layout()
    fig.savefig(out / 'geometry_capacity_vs_clearance.png', dpi=110)


if __name__ == '__main__':
    sys.exit(main())
