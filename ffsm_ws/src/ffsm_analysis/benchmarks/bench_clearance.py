"""What the clearance constraint (issue #30) costs: the MLCC with and without it.

Run from the package root::

    python benchmarks/bench_clearance.py [--repeat 5] [--quick]

Per case, the *minimum* wall time over ``--repeat`` MLCC searches (the minimum: on a shared
machine load only adds time) of one tracker with clearance off and on, their ratio, lambda_max
and binding with clearance on, and the distance queries per simulated sample the clearance
check made (the motion-bound skip of ``CollisionScene.first_below``; 1.0 would be one query per
sample).  Two clearance limits: ``-inf``-like (-100 m: never binds, the pure overhead at the same
lambda_max) and the case's own limit.  Cases: the paper's variant with a 4 m cubic body
(``variant_clearance``, configurations A and B) and Canadarm2 on the ISS (7-DOF, a URDF arm with
capsules and a two-part station body).  Compiled kernel and Python loop (``FFSM_KERNEL``).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path
import platform
import sys
import time

try:
    import ffsm_analysis  # noqa: F401
except ImportError:  # running from the source tree without the workspace sourced
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ffsm_analysis.capacity.mlcc import evaluate_mlcc  # noqa: E402
from ffsm_analysis.model import geometry  # noqa: E402
from ffsm_analysis.motion import kernel  # noqa: E402
from ffsm_analysis.motion.tracking import TrajectoryTracker  # noqa: E402
from ffsm_analysis.scenario.config import load_scenario  # noqa: E402

CASES = (('variant_clearance', 'A', 0.05), ('variant_clearance', 'B', 0.05),
         ('canadarm2_iss', 'A', 0.05))


def best_time(fn, repeat: int) -> float:
    """Minimum wall time of ``fn()`` over ``repeat`` calls (s)."""
    best = float('inf')
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def case(name: str, conf: str, limit: float, repeat: int) -> list[str]:
    """Rows of one scenario/configuration: off, never-binding, its limit."""
    sc = load_scenario(name)
    task = sc.task(sc.configuration(conf))
    rows, base = [], None
    for label, value in (('off', ()), ('on, -100 m', -100.0), (f'on, {limit:g} m', limit)):
        limits = dataclasses.replace(sc.limits, clearance_min=value)
        tr = TrajectoryTracker(sc.system, task, limits)
        res = evaluate_mlcc(tr, sc.payload, sc.search)
        geometry.STATS.update(queries=0, samples=0)
        t = best_time(lambda tr=tr: evaluate_mlcc(tr, sc.payload, sc.search), repeat)
        q, n = geometry.STATS['queries'], geometry.STATS['samples']
        base = t if base is None else base
        b = res.binding
        rows.append(f'{name + " " + conf:24s} {label:13s} {t * 1e3:9.1f} {t / base:6.2f} '
                    f'{res.lambda_max:8.4f}  {b.kind_name + " " + b.label:34s} '
                    f'{q / n if n else float("nan"):8.3f}')
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeat', type=int, default=5)
    ap.add_argument('--quick', action='store_true', help='one repeat, the variant B case only')
    args = ap.parse_args(argv)
    cases = CASES[1:2] if args.quick else CASES
    repeat = 1 if args.quick else args.repeat
    print(f'# {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load '
          f'{os.getloadavg()[0]:.2f}; minimum of {repeat} MLCC searches')
    for backend in ('auto', 'python'):
        os.environ['FFSM_KERNEL'] = backend
        print(f'\n## {kernel.status()}')
        print(f'{"case":24s} {"clearance":13s} {"MLCC ms":>9s} {"ratio":>6s} {"lam_max":>8s}  '
              f'{"binding":34s} {"q/sample":>8s}')
        for name, conf, limit in cases:
            for line in case(name, conf, limit, repeat):
                print(line)
        if args.quick:
            break
    return 0


if __name__ == '__main__':
    sys.exit(main())
