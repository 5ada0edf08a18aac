#!/usr/bin/env python3
"""How much payload does the self-motion buy? MLCC under each redundancy resolution of Eq. 10.

The paper resolves Eq. 10 by the minimum-norm solution ``A^+ b`` (``min_norm``).  A 7-joint arm
tracking a 6-D end-effector twist has a one-dimensional self-motion, and
:mod:`ffsm_analysis.motion.redundancy` offers three objectives for it, each with a null-space gain
``k`` in [0, 1] (``k = 1``: the minimizer over the null space at each sample):

* ``base_reaction``  the base angular rate ``|J_bm,w qdot|`` (Eq. 12), the attitude disturbance;
* ``kinetic_energy`` ``qdot^T H* qdot`` at zero momentum (the dynamically consistent inverse);
* ``joint_rate``     the largest joint rate over its limit, ``max_i |qdot_i| / qdot_max_i``.

For the ``paper``, ``variant_base_inertia`` and ``smallsat_6dof`` scenarios, configurations A and
B, this prints lambda_max by the paper's search (Sec. 3.3, :func:`evaluate_mlcc`), the payload
mass m_MLCC = lambda_max m_load and the binding constraint, for ``min_norm`` and for each other
scheme at every gain of :data:`GAINS` (README, "Redundancy resolution: how much payload the
self-motion buys").  Nothing here changes the product: every row is ``evaluate_mlcc`` on the
shipped scenario with ``Scenario.task(q, redundancy=..., redundancy_gain=...)``.

The full set also prints the motion of a few schemes at lambda = 0.5725 on the variant
(:func:`diagnose`: attitude, peak rate ratio, torque, joint acceleration, drift of the joint path
from min_norm's), which is what explains the table.

Usage: ``python doc/redundancy_study.py [--reduced] [--figure PATH]``; the full set is 78 MLCC
searches and takes about 2 min on one core, ``--reduced`` (:data:`REDUCED`, for the test)
about 12 s.
"""

# ruff: noqa: E402  (the package is imported after the source-tree path is set)
from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys
import time

import numpy as np

# A fresh clone without an install overlay: import the package from the source tree.
sys.path.insert(1, str(Path(__file__).resolve().parents[1]))

from ffsm_analysis.capacity.mlcc import MlccResult, evaluate_mlcc
from ffsm_analysis.motion.constraints import AXIS_NAMES, ConstraintKind
from ffsm_analysis.motion.redundancy import SCHEMES
from ffsm_analysis.motion.tracking import TrajectoryTracker
from ffsm_analysis.scenario.config import load_scenario

SCENARIOS = ('paper', 'variant_base_inertia', 'smallsat_6dof')
CONFS = ('A', 'B')
GAINS = (0.03, 0.1, 0.3, 1.0)
NULL_SPACE = tuple(s for s in SCHEMES if s != 'min_norm')
# (scheme, gain) of every row; min_norm has no gain (None).
CASES = (('min_norm', None),) + tuple((s, k) for s in NULL_SPACE for k in GAINS)
# --reduced: (scenario, configuration, scheme, gain) -- what test_redundancy_study.py checks.
REDUCED = (
    ('smallsat_6dof', 'A', 'min_norm', None),
    ('smallsat_6dof', 'A', 'kinetic_energy', 1.0),
    ('smallsat_6dof', 'A', 'joint_rate', 1.0),
    ('variant_base_inertia', 'A', 'min_norm', None),
    ('variant_base_inertia', 'A', 'kinetic_energy', 0.1),
    ('variant_base_inertia', 'A', 'kinetic_energy', 0.3),
    ('variant_base_inertia', 'B', 'min_norm', None),
    ('variant_base_inertia', 'B', 'kinetic_energy', 0.3),
    ('paper', 'A', 'min_norm', None),
    ('paper', 'A', 'kinetic_energy', 0.3),
)


def full_cases() -> tuple[tuple, ...]:
    """Every (scenario, configuration, scheme, gain) of the full study."""
    return tuple((name, conf, s, k) for name in SCENARIOS for conf in CONFS for s, k in CASES)


def run(cases: tuple[tuple, ...] | None = None) -> list[dict]:
    """Rows ``{scenario, conf, scheme, gain, result}`` for ``cases`` (default: the full set)."""
    cases = full_cases() if cases is None else cases
    loaded = {}
    rows = []
    for name, conf, scheme, gain in cases:
        sc = loaded.get(name) or loaded.setdefault(name, load_scenario(name))
        over = dict(redundancy=scheme)
        if gain is not None:
            over['redundancy_gain'] = gain
        tr = TrajectoryTracker(sc.system, sc.task(sc.configuration(conf), **over), sc.limits)
        res = evaluate_mlcc(tr, sc.payload, sc.search)
        rows.append(dict(scenario=name, conf=conf, scheme=scheme, gain=gain, result=res))
    for sc in loaded.values():
        sc.system.set_payload(None)
    return rows


def binding_name(res: MlccResult) -> str:
    """Short label of the binding constraint, e.g. ``tau2``, ``qdot1``, ``gamma_b (x)``."""
    if res.competent and res.lambda_max >= 1.0:
        return 'none (feasible at 1)'
    name = constraint_name(res.binding.kind, res.binding.index)
    # Incompetent: the first violation at lambda = 0 (evaluate_mlcc's binding then).
    return name if res.competent else f'incompetent ({name} at {res.binding.time:.1f} s)'


def constraint_name(kind: ConstraintKind, index: int) -> str:
    """``tau2``, ``qdot1``, ``q6``, ``gamma_b (x)``, ``singularity``."""
    if kind == ConstraintKind.BASE_ATTITUDE:
        return AXIS_NAMES[index]
    prefix = {ConstraintKind.JOINT_RATE: 'qdot', ConstraintKind.JOINT_ANGLE: 'q',
              ConstraintKind.JOINT_TORQUE: 'tau'}.get(kind)
    return f'{prefix}{index + 1}' if prefix else kind.name.lower()


def _cell(res: MlccResult | None) -> str:
    if res is None:
        return ' - | - | - '
    lam = f'{res.lambda_max:.4g}' if res.competent else '-'
    return f'{lam} | {res.payload_mass:.1f} | {binding_name(res)}'


def format_table(rows: list[dict]) -> str:
    """One Markdown table per scenario: a row per scheme and gain, A and B side by side."""
    by = {(r['scenario'], r['conf'], r['scheme'], r['gain']): r['result'] for r in rows}
    confs = [c for c in CONFS if any(r['conf'] == c for r in rows)]
    out = []
    for name in dict.fromkeys(r['scenario'] for r in rows):
        out.append(f'**{name}**\n')
        head = ' | '.join(f'{c}: lambda_max | {c}: payload [kg] | {c}: binding' for c in confs)
        out.append(f'| scheme | k | {head} |')
        out.append('|---|---|' + '---|---|---|' * len(confs))
        for scheme, gain in dict.fromkeys((r['scheme'], r['gain']) for r in rows
                                          if r['scenario'] == name):
            cells = ' | '.join(_cell(by.get((name, c, scheme, gain))) for c in confs)
            k = '-' if gain is None else f'{gain:g}'
            label = f'**{scheme}** (paper)' if scheme == 'min_norm' else scheme
            out.append(f'| {label} | {k} | {cells} |')
        out.append('')
    return '\n'.join(out).rstrip()


# Why: the motion of each scheme at one payload, the variant's attitude ceiling (kinetic_energy
# k = 0.3 reaches it from A and B), run to the end (no early exit).
DIAG_SCENARIO = 'variant_base_inertia'
DIAG_LAMBDA = 0.5725
DIAG_CASES = (('min_norm', None), ('base_reaction', 0.03), ('kinetic_energy', 0.3),
              ('kinetic_energy', 1.0), ('joint_rate', 0.3))


def diagnose(name: str = DIAG_SCENARIO, lam: float = DIAG_LAMBDA,
             cases: tuple[tuple, ...] = DIAG_CASES, confs: tuple[str, ...] = CONFS) -> list[dict]:
    """Per configuration and (scheme, gain): the whole motion at ``lam`` against min_norm's.

    ``phi`` phi_b_max (deg), ``rate`` max_i,t |qdot_i| / qdot_max_i, ``tau`` tau_max (N m),
    ``qdd`` max |qddot| (deg/s^2), ``drift`` max_i,t |q_i - q_i(min_norm)| (deg), ``violation``
    the first violation (``None``: feasible).
    """
    sc = load_scenario(name)
    qd_max = sc.limits.validated(sc.system.n).qdot_max
    rows = []
    for conf in confs:
        ref = None
        for scheme, gain in (('min_norm', None),) + tuple(c for c in cases
                                                          if c[0] != 'min_norm'):
            over = dict(redundancy=scheme)
            if gain is not None:
                over['redundancy_gain'] = gain
            tr = TrajectoryTracker(sc.system, sc.task(sc.configuration(conf), **over), sc.limits)
            r = tr.simulate(sc.payload, lam, early_exit=False)
            ref = r if ref is None else ref
            k = min(r.q.shape[0], ref.q.shape[0])
            rows.append(dict(
                scenario=name, conf=conf, scheme=scheme, gain=gain, lam=lam,
                phi=math.degrees(r.phi_b_max), rate=float((np.abs(r.qdot) / qd_max).max()),
                tau=r.tau_max, qdd=math.degrees(float(np.abs(r.qddot).max())),
                drift=math.degrees(float(np.abs(r.q[:k] - ref.q[:k]).max())),
                violation=r.violation))
    sc.system.set_payload(None)
    return rows


def format_diagnosis(rows: list[dict]) -> str:
    """Markdown table of :func:`diagnose`."""
    out = [f'Motion at lambda = {rows[0]["lam"]:g} ({rows[0]["scenario"]}, whole path):\n',
           '| conf | scheme | k | phi_b_max [deg] | max qdot/qdot_max | tau_max [N m] | '
           'max qddot [deg/s^2] | drift from min_norm [deg] | first violation |',
           '|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        v = r['violation']
        first = 'none' if v is None else f'{constraint_name(v.kind, v.index)} at {v.time:.1f} s'
        k = '-' if r['gain'] is None else f'{r["gain"]:g}'
        out.append(f'| {r["conf"]} | {r["scheme"]} | {k} | {r["phi"]:.3f} | {r["rate"]:.2f} | '
                   f'{r["tau"]:.0f} | {r["qdd"]:.3f} | {r["drift"]:.1f} | {first} |')
    return '\n'.join(out)


MARKERS = {ConstraintKind.JOINT_RATE: ('o', 'joint rate'),
           ConstraintKind.JOINT_ANGLE: ('s', 'joint angle'),
           ConstraintKind.BASE_ATTITUDE: ('^', 'base attitude'),
           ConstraintKind.JOINT_TORQUE: ('D', 'joint torque')}
COLORS = {'min_norm': 'black', 'base_reaction': 'tab:blue', 'kinetic_energy': 'tab:green',
          'joint_rate': 'tab:orange'}


def write_figure(rows: list[dict], path: Path) -> Path:
    """lambda_max vs gain per scheme, a panel per scenario and configuration (PNG, Agg).

    The minimum-norm value is a horizontal line; the marker says which family binds.
    """
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib.lines import Line2D
    import matplotlib.pyplot as plt

    panels = list(dict.fromkeys((r['scenario'], r['conf']) for r in rows))
    names = list(dict.fromkeys(p[0] for p in panels))
    fig, axes = plt.subplots(len(names), len(CONFS), figsize=(10.0, 3.0 * len(names) + 0.6),
                             squeeze=False, sharex=True)
    for i, name in enumerate(names):
        for j, conf in enumerate(CONFS):
            ax = axes[i][j]
            sel = [r for r in rows if (r['scenario'], r['conf']) == (name, conf)]
            if not sel:
                ax.set_visible(False)
                continue
            for r in sel:
                if r['scheme'] == 'min_norm':
                    ax.axhline(r['result'].lambda_max, color=COLORS['min_norm'], ls='--', lw=1.2)
            for scheme in NULL_SPACE:
                pts = sorted((r['gain'], r['result']) for r in sel if r['scheme'] == scheme)
                if not pts:
                    continue
                ax.plot([g for g, _ in pts], [res.lambda_max for _, res in pts],
                        color=COLORS[scheme], lw=1.2, alpha=0.8)
                for g, res in pts:
                    ax.plot(g, res.lambda_max, color=COLORS[scheme], ls='none', ms=6,
                            marker=MARKERS.get(res.binding.kind, ('x', ''))[0],
                            mfc=COLORS[scheme] if res.competent else 'none')
            ref = [r['result'].lambda_max for r in sel if r['scheme'] == 'min_norm']
            if ref and all(r['result'].lambda_max == ref[0] for r in sel):
                ax.text(0.5, 0.15, 'no self-motion: every scheme = min_norm',
                        transform=ax.transAxes, ha='center', fontsize=9)
            ax.set_xscale('log')
            ax.set_title(f'{name}, configuration {conf}'
                         + (' (printed case, degenerate)' if name == 'paper' else ''),
                         fontsize=10)
            ax.grid(True, alpha=0.3)
            if j == 0:
                ax.set_ylabel('lambda_max')
            if i == len(names) - 1:
                ax.set_xlabel('null-space gain k')
    handles = [Line2D([], [], color=COLORS['min_norm'], ls='--', label='min_norm (paper)')]
    handles += [Line2D([], [], color=COLORS[s], label=s) for s in NULL_SPACE]
    handles += [Line2D([], [], color='grey', ls='none', marker=m, label=f'binds: {lab}')
                for m, lab in MARKERS.values()]
    handles.append(Line2D([], [], color='grey', ls='none', marker='o', mfc='none',
                          label='hollow: incompetent (binds at lambda = 0)'))
    fig.legend(handles=handles, loc='lower center', ncol=5, fontsize=8, frameon=False)
    fig.suptitle('MLCC vs redundancy resolution of Eq. 10 (lambda_max by the Sec. 3.3 search)',
                 fontsize=11)
    fig.tight_layout(rect=(0, 0.07, 1, 0.97))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    """Command line: print the table, optionally write the figure."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--reduced', action='store_true',
                    help=f'only the {len(REDUCED)} cases of REDUCED (for the test)')
    ap.add_argument('--figure', type=Path, metavar='PATH',
                    help='also write lambda_max vs gain (PNG) to PATH')
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = run(REDUCED if args.reduced else None)
    print('lambda_max: paper search (Sec. 3.3, Eq. 21 on the straddled constraint); payload = '
          'lambda_max m_load; k: null-space gain (redundancy.py).\n')
    print(format_table(rows))
    if not args.reduced:
        print('\n' + format_diagnosis(diagnose()))
    if args.figure is not None:
        print(f'\nfigure: {write_figure(rows, args.figure)}')
    print(f'\n{len(rows)} MLCC searches, wall time {time.perf_counter() - t0:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
