"""Write ``golden_conditioning.json``: the trusted prefix of every golden run (issue #19).

For each of the 48 golden keys (``regression_5f8875d.json``) the run is repeated with
``q_ini * (1 +- SHADOW)`` on the Python loop; its trusted prefix is the samples before any
recorded field of a shadow differs from the nominal run by more than ``TRUST_DIVERGENCE``
(``test/golden.py``).  A run trusted to its end must equal the 5f8875d values (checked here,
the script stops otherwise); for the others the summary of the prefix is recorded.

    FFSM_KERNEL=python python test/data/write_golden_conditioning.py   # from ffsm_analysis/

The prefix lengths are a property of the runs, not of this machine: a 1e-14 input perturbation
is ~100 x the rounding of one step, and the divergence grows by orders of magnitude within a
few samples where it grows at all (the file records the machine that wrote it).
"""

from __future__ import annotations

import datetime
import json
import os
from pathlib import Path
import platform
import sys

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import golden  # noqa: E402


def main() -> None:
    os.environ['FFSM_KERNEL'] = 'python'
    os.environ.pop('FFSM_TEST_PERTURB', None)
    import numpy as np
    import pinocchio as pin

    from ffsm_analysis.scenario.config import load_scenario

    scenarios = {n: load_scenario(n) for n in golden.SCENARIOS}
    ref = golden.load_5f8875d()
    runs = {}
    for key in sorted(ref):
        sc = scenarios[key.split('/')[0]]
        tr, mlcc, motion = golden.golden_run(sc, key)
        lam = mlcc.lambda_max if mlcc is not None else float(key.split('/')[3][4:])
        shadows = []
        for f in (1.0 + golden.SHADOW, 1.0 - golden.SHADOW):
            _, m2, mo2 = golden.golden_run(sc, key, f)
            if mlcc is not None:          # the search itself must not move
                assert (m2.lambda_max, m2.evaluations) == (mlcc.lambda_max, mlcc.evaluations), key
            shadows.append(mo2)
        k = golden.trusted_samples(motion, shadows)
        n = motion.times.size
        entry = {'samples_total': n, 'trusted_samples': k, 'lambda': lam}
        if k == n:
            golden.compare_5f8875d(motion, ref[key] if mlcc is None else ref[key]['motion'], key)
        else:
            entry['prefix'] = golden.summary(golden.prefix(motion, k))
        golden.check_invariants(tr, motion, sc.payload, lam, key)
        runs[key] = entry
        print(f'{key:36s} trusted {k:4d} / {n}')
    out = {
        'about': ('Trusted prefix of each golden run of regression_5f8875d.json: samples before '
                  f'q_ini * (1 +- {golden.SHADOW:g}) moves a recorded field by more than '
                  f'{golden.TRUST_DIVERGENCE:g} (relative); summary of the prefix where it is '
                  'shorter than the run.  Written by test/data/write_golden_conditioning.py.'),
        'shadow': golden.SHADOW, 'trust_divergence': golden.TRUST_DIVERGENCE,
        'written_on': {'date': datetime.date.today().isoformat(), 'machine': platform.machine(),
                       'processor': _cpu(), 'python': platform.python_version(),
                       'numpy': np.__version__, 'pinocchio': pin.__version__},
        'runs': runs,
    }
    golden.CONDITIONING.write_text(json.dumps(out, indent=1, sort_keys=True) + '\n')
    print('wrote', golden.CONDITIONING)


def _cpu() -> str:
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


if __name__ == '__main__':
    main()
