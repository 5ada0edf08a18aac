"""Golden and cross-path comparisons that hold on any CPU, BLAS and compiler (issue #19).

A tracking run integrates ``qdot(q)`` explicitly (Eqs. 10-13).  Where that map is expansive -- J*
or the mode's Eq. 10 matrix near-singular (the paper arm's passage, sigma_min(J*) ~ 1e-3), or an
unstable discretization (mode 2 on the 6-DOF arm, whose joint rates flip sign every step) -- a
rounding difference of 1e-16 grows to O(1) within tens of samples, and what follows is decided by
the machine's rounding (BLAS kernels, FMA contraction, summation order), not by the inputs.  No
second machine, and no second formulation, can reproduce it to any tolerance.

So every golden run has a **trusted prefix**: the samples before a rounding-level perturbation
of its input, ``q_ini * (1 +- SHADOW)``, moves any recorded quantity by more than
``TRUST_DIVERGENCE`` (relative to the quantity's scale).  ``data/write_golden_conditioning.py``
measured it once per run into ``data/golden_conditioning.json``; there:

* well-conditioned runs (prefix = the whole run, 26 of the 48 golden runs; the MLCC motions) are
  compared with the values of commit 5f8875d (``data/regression_5f8875d.json``) at
  ``RTOL`` = 1e-9, as before;
* the others are compared on their prefix with the summary recorded there (violation, binding,
  margins, Eq. 21 flag, joint angles at five samples), at the same tolerance: on the prefix a
  1e-14 perturbation moves nothing by more than 1e-10, 10x below it;
* after the prefix only what physics fixes is checked, on every machine: the run is finite,
  the momentum is the initial one (Eq. 2), and the recorded velocity realizes the tracking
  mode's commanded rows (Eq. 10) at the recorded state.

MLCC searches (lambda_max, evaluation counts, the binding's kind and joint) stay exact: their
runs end at violations inside their trusted prefixes.

``FFSM_TEST_PERTURB`` (a relative factor, default 0) scales every named configuration
(``conftest.py``): ``test_numeric_robustness.py`` runs the golden and cross-path tests with 1e-14
and in other numeric environments, proving that none of them holds only on the machine (and the
input bits) that wrote its values.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

DATA_DIR = Path(__file__).resolve().parent / 'data'
GOLDEN_5F8875D = DATA_DIR / 'regression_5f8875d.json'
CONDITIONING = DATA_DIR / 'golden_conditioning.json'

SHADOW = 1e-14             # relative input perturbation that measures the trusted prefix
TRUST_DIVERGENCE = 1e-10   # largest relative divergence still trusted (10x below RTOL)
RTOL = 1e-9                # golden tolerance, relative to each quantity's scale
# Fields compared sample by sample; tau and the base twist relative to their largest value
# (tau = M qddot + h with qddot a finite difference of qdot: 1e3 x the rounding of qdot).
FIELDS = ('q', 'qdot', 'tau', 'base', 'base_euler', 'base_twist_local')
SCALED = ('tau', 'base_twist_local')
Q_SAMPLES = 5              # joint angles recorded at this many samples of a trusted prefix

VARIANTS = {'m1': {}, 'm1K': {'feedback_gain': 0.5}, 'm2': {'mode': 2},
            'mom': {'momentum': [0.1, 0, 0, 0, 0, 2.0]}}
SCENARIOS = ('paper', 'variant_base_inertia', 'smallsat_6dof')


def task_kwargs(variant: str) -> dict[str, Any]:
    """Task overrides of a golden variant (numpy/enum values)."""
    from ffsm_analysis.motion.tracking import TrackingMode

    kw = dict(VARIANTS[variant])
    if 'mode' in kw:
        kw['mode'] = TrackingMode(kw['mode'])
    if 'momentum' in kw:
        kw['momentum'] = np.array(kw['momentum'], dtype=float)
    return kw


def golden_tracker(sc: Any, cfg: str, variant: str, factor: float = 1.0) -> Any:
    """The tracker of a golden key (its named q_ini scaled by ``factor``)."""
    from ffsm_analysis.motion.tracking import TrajectoryTracker

    q = sc.configuration(cfg) * factor
    return TrajectoryTracker(sc.system, sc.task(q, **task_kwargs(variant)), sc.limits)


def golden_run(sc: Any, key: str, factor: float = 1.0) -> tuple[Any, Any, Any]:
    """``(tracker, MlccResult or None, motion)`` of a golden key at its inputs."""
    from ffsm_analysis.capacity.mlcc import evaluate_mlcc

    name, cfg, variant, *rest = key.split('/')
    tr = golden_tracker(sc, cfg, variant, factor)
    if rest:                                   # 'full0.3': a complete run at lambda 0.3
        lam = float(rest[0][4:])
        return tr, None, tr.simulate(sc.payload, lam, early_exit=False)
    r = evaluate_mlcc(tr, sc.payload, sc.search)
    return tr, r, r.motion


def divergence(a: Any, b: Any) -> np.ndarray:
    """(k,) largest relative difference per sample between two runs' recorded fields."""
    k = min(a.times.size, b.times.size)
    out = np.zeros(k)
    for f in FIELDS:
        x, y = getattr(a, f), getattr(b, f)
        if x is None or y is None:
            continue
        x, y = x[:k], y[:k]
        scale = max(float(np.nanmax(np.abs(x))), 1e-300) if f in SCALED else 1.0
        d = np.abs(x - y).max(axis=1) / scale
        out = np.maximum(out, np.where(np.isfinite(d), d, np.inf))
    if a.times.size != b.times.size:
        out[-1] = np.inf
    return out


def trusted_samples(nominal: Any, shadows: list[Any]) -> int:
    """Length of the prefix on which every shadow run stays within ``TRUST_DIVERGENCE``."""
    k = nominal.times.size
    for s in shadows:
        d = divergence(nominal, s)
        over = np.nonzero(d > TRUST_DIVERGENCE)[0]
        k = min(k, int(over[0]) if over.size else d.size)
    return k


def violation_sample(res: Any) -> int:
    """Row of the recorded arrays holding the violating value (q/Phi_b: t_{j+1})."""
    v = res.violation
    if v is None:
        return -1
    return int(round(v.time / float(res.times[1] - res.times[0]))) if res.times.size > 1 else 0


def prefix(res: Any, k: int) -> Any:
    """The run's first ``k`` samples as a ``TrackingResult`` (a later violation dropped)."""
    if k >= res.times.size:
        return res
    v = res.violation if 0 <= violation_sample(res) < k else None
    cut = {f: getattr(res, f)[:k] for f in ('times', 'q', 'qdot', 'qddot', 'tau', 'base',
                                            'base_euler')}
    if res.base_twist_local is not None:
        cut['base_twist_local'] = res.base_twist_local[:k]
    ee = res.ee_error[:k] if res.limits.needs_ee_error else None
    return dataclasses.replace(res, violation=v, feasible=False, complete=False, _ee_error=ee,
                               **cut)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else repr(x)          # 'inf', '-inf', 'nan'
    if isinstance(x, (np.integer, int)):
        return int(x)
    return x


def _num(x: Any) -> np.ndarray:
    """Back from JSON: 'inf'/'nan' strings to floats."""
    if isinstance(x, list):
        return np.array([float(v) for v in x], dtype=float)
    return np.array(float(x))


def summary(res: Any) -> dict[str, Any]:
    """What a golden comparison reads of a (prefix of a) run, JSON-ready."""
    v = res.violation
    b = res.binding()
    k = res.times.size
    picks = np.unique(np.linspace(0, k - 1, Q_SAMPLES).round().astype(int))
    scales = {f.name: max(1.0, float(np.nanmax(np.abs(res.series(f.quantity)))),
                          float(np.nanmax(np.abs(np.where(np.isfinite(lim), lim, 0.0)))))
              for f in res.families() for lim in [_limit_array(f)]}
    return _jsonable({
        'samples': k,
        'violation': None if v is None else [int(v.kind), v.index, v.time, v.value, v.limit],
        'binding': [int(b.kind), int(b.index), b.time, b.value, b.limit],
        'margins': res.margins(), 'scales': scales, 'near': res.near_boundary(),
        'q_at': {str(i): res.q[i] for i in picks},
    })


def _limit_array(f: Any) -> np.ndarray:
    return np.asarray(f.limit if hasattr(f, 'limit') else np.r_[f.lo, f.hi], dtype=float)


def close(a: Any, b: Any, what: str, scale: float = 1.0) -> None:
    """``a == b`` to ``RTOL`` of ``scale`` (and of the values), infinities and NaN alike."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, what
    assert np.allclose(a, b, rtol=RTOL, atol=RTOL * scale, equal_nan=True), (what, a, b)


def compare_summary(res: Any, ref: dict[str, Any], what: str) -> None:
    """The run's prefix of ``ref['samples']`` samples against a recorded :func:`summary`."""
    p = prefix(res, ref['samples'])
    assert p.times.size == ref['samples'], what
    v = p.violation
    if ref['violation'] is None:
        assert v is None, (what, v)
    else:
        assert [int(v.kind), v.index] == ref['violation'][:2], (what, v)
        close([v.time, v.value, v.limit], _num(ref['violation'][2:]), what,
              max(1.0, abs(v.limit)))
    b = p.binding()
    assert [int(b.kind), int(b.index)] == ref['binding'][:2], (what, b)
    close([b.time, b.value, b.limit], _num(ref['binding'][2:]), f'{what} binding',
          max(1.0, abs(b.limit)))
    margins = p.margins()
    assert set(margins) == set(ref['margins']), what
    for name, m in margins.items():
        close(m, _num(ref['margins'][name]), f'{what} margin {name}', ref['scales'][name])
    assert p.near_boundary() == ref['near'], what
    for i, q in ref['q_at'].items():
        close(p.q[int(i)], _num(q), f'{what} q[{i}]', math.pi)


def compare_5f8875d(res: Any, ref: dict[str, Any], what: str) -> None:
    """A whole (trusted) run against the summary commit 5f8875d recorded."""
    assert res.feasible == ref['feasible'] and res.complete == ref['complete'], what
    v = res.violation
    if ref['violation'] is None:
        assert v is None, what
    else:
        assert [int(v.kind), v.index] == ref['violation'][:2], what
        close([v.time, v.value, v.limit], ref['violation'][2:], what, max(1.0, abs(v.limit)))
    b = res.binding()
    assert [int(b.kind), b.index] == [int(x) for x in ref['binding'][:2]], what
    close([b.time, b.value, b.limit], ref['binding'][2:], what, max(1.0, abs(b.limit)))
    assert set(res.margins()) == set(ref['margins']), what
    fams = {f.name: f for f in res.families()}
    for k, m in res.margins().items():
        scale = max(1.0, float(np.abs(res.series(fams[k].quantity)).max()))
        close(m, ref['margins'][k], f'{what} margin {k}', scale)
    assert res.near_boundary() == ref['near'], what


# --- physics that holds after the trusted prefix too ------------------------------------------

def momentum_residual(tracker: Any, res: Any, payload: Any, lam: float, start: int = 0) -> float:
    """Largest |h(t) - h0| / scale over the run (Eq. 2 and its non-zero-momentum form).

    ``h`` is Pinocchio's centroidal momentum of the recorded state and velocity (a second
    formulation of the base motion); the scale is the largest momentum the arm's joint motion
    alone would carry, so that the residual is relative to what the base had to cancel.
    """
    s = tracker.system
    s.set_payload(payload, lam)
    h0 = np.zeros(6) if tracker.task.momentum is None else np.asarray(tracker.task.momentum)
    worst, scale = 0.0, float(np.abs(h0).max())
    for i in range(start, res.times.size):
        q = np.r_[res.base[i], res.q[i]]
        ag = pin.computeCentroidalMap(s.model, s.data, q)
        scale = max(scale, float(np.abs(ag[:, 6:] @ res.qdot[i]).max()))
        h = ag @ np.r_[res.base_twist_local[i], res.qdot[i]]
        worst = max(worst, float(np.abs(h - h0).max()))
    return worst / max(scale, 1e-300)


EPS = float(np.finfo(float).eps)
ROWS_FACTOR = 100.0        # headroom over the normal-equation error bound eps cond(A)^2
ROWS_FLOOR = 1e-9          # relative residual always allowed (well-conditioned rows)


def tracking_rows_residual(tracker: Any, res: Any, payload: Any, lam: float,
                           start: int = 0) -> float:
    """Largest residual of the commanded rows of Eq. 10 over the run, in units of its bound.

    At every recorded sample the actual velocity (base twist included) must realize what the
    tracking mode commands: the end-effector twist ``v_d + K e`` (mode 1), or the tracked rows
    plus the base angular rate ``w_d + K e_b`` (modes 2/3).  ``b`` comes from the mode's own row
    builder at the recorded state, the left side straight from Pinocchio's Jacobian.  The
    residual relative to |b| is divided by its rounding bound ``max(ROWS_FLOOR, ROWS_FACTOR eps
    cond(A)^2)``: a value <= 1 means the rows hold as well as double precision allows.
    """
    from ffsm_analysis.model.free_floating import LWA
    from ffsm_analysis.motion.tracking_modes import PoseTracking

    s, rows = tracker.system, tracker.rows
    s.set_payload(payload, lam)
    worst = 0.0
    for i in range(start, res.times.size):
        q = np.r_[res.base[i], res.q[i]]
        v = np.r_[res.base_twist_local[i], res.qdot[i]]
        m = pin.crba(s.model, s.data, q)
        jac = pin.computeFrameJacobian(s.model, s.data, q, s.ee_id, LWA)
        j_bm = -np.linalg.solve(m[:6, :6], m[:6, 6:])
        j_star = jac[:, 6:] + jac[:, :6] @ j_bm
        a, b = rows.rows(i, q, j_star, j_bm)
        ee = jac @ v
        if isinstance(rows, PoseTracking):
            lhs = ee
        else:
            r_b = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
            lhs = np.r_[ee[rows.rows_slice], r_b @ v[3:6]]
        sv = np.linalg.svd(a, compute_uv=False)
        # Eq. 10 is solved through the normal matrix A A^T: its backward error is
        # eps * cond(A)^2 relative to |b| (Higham, Accuracy and Stability, Sec. 20.4).
        bound = ROWS_FACTOR * EPS * (sv[0] / sv[-1]) ** 2
        err = float(np.abs(lhs - b).max()) / max(float(np.abs(b).max()), 1e-6)
        worst = max(worst, err / max(bound, ROWS_FLOOR))
    return worst


def check_invariants(tracker: Any, res: Any, payload: Any, lam: float, what: str,
                     start: int = 0) -> None:
    """Physics of the run from sample ``start`` on (after a trusted prefix; module docstring)."""
    singular = res.violation is not None and int(res.violation.kind) == 5
    for f in FIELDS:
        x = getattr(res, f)
        assert x is None or singular or np.all(np.isfinite(x)), (what, f)
    mom = momentum_residual(tracker, res, payload, lam, start)
    assert mom < 1e-9, (what, 'momentum', mom)
    rows = tracking_rows_residual(tracker, res, payload, lam, start)
    assert rows <= 1.0, (what, 'Eq. 10 rows (in units of the rounding bound)', rows)


def load_conditioning() -> dict[str, Any]:
    return json.loads(CONDITIONING.read_text())


def load_5f8875d() -> dict[str, Any]:
    return json.loads(GOLDEN_5F8875D.read_text())


def check_golden_key(sc: Any, key: str, ref: dict[str, Any], cond: dict[str, Any]) -> Any:
    """One golden key on the current tracking path; returns its tracker.

    The MLCC search exact (lambda_max, evaluations, the binding's kind and joint); a trusted
    motion against 5f8875d (``ref``), else its prefix against ``cond['prefix']`` and the physics
    after it; whole-run extrema (the binding's value, tau_max, phi_b_max) of trusted motions only.
    """
    tr, r, motion = golden_run(sc, key)
    if r is not None:
        assert r.lambda_max == ref['lam'] and r.evaluations == ref['ev'], key
        assert [int(r.binding.kind), r.binding.index] == [int(x) for x in ref['binding'][:2]], key
    whole = cond['trusted_samples'] == cond['samples_total']
    assert motion.times.size == cond['samples_total'], key
    if whole:
        compare_5f8875d(motion, ref if r is None else ref['motion'], key)
    else:
        compare_summary(motion, cond['prefix'], key)
        check_invariants(tr, motion, sc.payload, cond['lambda'], key,
                         start=cond['trusted_samples'])
    if r is not None and whole:
        b = r.binding
        close([b.time, b.value, b.limit], ref['binding'][2:], key, max(1.0, abs(b.limit)))
        close([r.tau_max, r.phi_b_max], [ref['tau'], ref['phi']], key, max(1.0, r.tau_max))
    return tr


def golden_params(variants: tuple[str, ...] = tuple(VARIANTS)) -> list[Any]:
    """The golden keys of ``variants`` as pytest parameters.

    The MLCC searches of the variants that run on the Python loop (~1 s each) are marked slow.
    """
    import pytest

    return [pytest.param(k, marks=() if '/full' in k or k.split('/')[2] == 'm1'
                         else pytest.mark.slow, id=k)
            for k in sorted(load_5f8875d()) if k.split('/')[2] in variants]
