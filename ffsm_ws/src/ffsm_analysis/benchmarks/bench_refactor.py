#!/usr/bin/env python3
"""Speed of this checkout's tracking run and MLCC against a baseline git revision, interleaved.

Usage (from the repository, after ``source ffsm_ws/tools/env.sh``)::

    python ffsm_ws/src/ffsm_analysis/benchmarks/bench_refactor.py [--baseline 5f8875d] [--rounds 3]

The baseline's ``ffsm_analysis`` package is exported with ``git archive`` into a temporary folder
and both versions run the same measurement in alternating subprocesses (so machine load hits
both alike): the minimum and median of 15 complete 801-sample runs at lambda = 0 and of 5 MLCC
searches, for paper A and variant B.  Default baseline: the revision before the constraint /
tracking-mode refactor of issue #10.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile

PKG = Path(__file__).resolve().parents[1]
REPO = PKG.parents[2]

MEASURE = r'''
import json, statistics, time
from ffsm_analysis.scenario.config import load_scenario
from ffsm_analysis.capacity.mlcc import evaluate_mlcc
from ffsm_analysis.motion.tracking import TrajectoryTracker
out = {}
for name, cfg in (('paper', 'A'), ('variant_base_inertia', 'B')):
    sc = load_scenario(name)
    tr = TrajectoryTracker(sc.system, sc.task(sc.configuration(cfg)), sc.limits)
    runs, mlcc = [], []
    for _ in range(15):
        t = time.perf_counter(); tr.simulate(sc.payload, 0.0, early_exit=False)
        runs.append(time.perf_counter() - t)
    for _ in range(5):
        t = time.perf_counter(); r = evaluate_mlcc(tr, sc.payload, sc.search)
        mlcc.append(time.perf_counter() - t)
    out[f'{name} {cfg}'] = [min(runs), statistics.median(runs), min(mlcc),
                            statistics.median(mlcc), r.lambda_max]
print(json.dumps(out))
'''


def run(pythonpath: str | None) -> dict:
    env = dict(os.environ)
    if pythonpath:
        env['PYTHONPATH'] = pythonpath + os.pathsep + env.get('PYTHONPATH', '')
    out = subprocess.run([sys.executable, '-c', MEASURE], env=env, check=True,
                         capture_output=True, text=True, cwd=tempfile.gettempdir())
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--baseline', default='5f8875d')
    ap.add_argument('--rounds', type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(['git', '-C', str(REPO), 'archive', args.baseline,
                                  'ffsm_ws/src/ffsm_analysis/ffsm_analysis'],
                                 check=True, capture_output=True).stdout
        subprocess.run(['tar', '-x', '-C', tmp], input=archive, check=True)
        base_path = str(Path(tmp) / 'ffsm_ws/src/ffsm_analysis')
        rows: dict[str, list] = {}
        for _ in range(args.rounds):
            for label, path in ((args.baseline, base_path), ('this checkout', str(PKG))):
                for case, vals in run(path).items():
                    rows.setdefault(case, []).append((label, vals))
    print('| case | version | run min (ms) | run median (ms) | MLCC min (ms) | '
          'MLCC median (ms) | lambda_max |\n|---|---|---|---|---|---|---|')
    for case, entries in rows.items():
        for label in (args.baseline, 'this checkout'):
            vals = [v for lab, v in entries if lab == label]
            best = [min(v[i] for v in vals) for i in range(4)]
            med = sorted(v[1] for v in vals)[len(vals) // 2]
            mmed = sorted(v[3] for v in vals)[len(vals) // 2]
            print(f'| {case} | {label} | {1e3 * best[0]:.1f} | {1e3 * med:.1f} | '
                  f'{1e3 * best[2]:.0f} | {1e3 * mmed:.0f} | {vals[0][4]:.4f} |')


if __name__ == '__main__':
    main()
