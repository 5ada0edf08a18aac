"""Capacity breakdown: what each constraint family alone allows, and singularity diagnostics.

The MLCC (Section 3.3) is the largest lambda at which *every* constraint holds; it reports one
binding constraint.  A planner also needs the margin to the next one: :func:`family_capacities`
runs the paper's repeated line search once per constraint family with only that family checked
(Eqs. 17-19 one at a time, plus the optional kinds), and returns the coefficient at which each is
first violated.  The binding family of the MLCC is the one with the smallest such limit (the
family that would still stop the payload if all the others were relaxed), not the first one
violated in time at some infeasible lambda.

The motion does not depend on the checks (Eqs. 10-13), so one complete run per coefficient
serves every family: runs are cached by lambda and shared between the searches.

A dynamic singularity of the generalized Jacobian J* (Eq. 3) makes joint rates, and with them
torques, blow up; the family that then "binds" is an accident of which limit is reached first.
:func:`singular_values` gives sigma_min(J*) along a motion, and :func:`singularity_binding` turns
a binding reached through such a blow-up into a singularity binding.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ffsm_analysis.capacity.mlcc import (
    Binding,
    Evaluation,
    SearchSettings,
    ranked_limits,
    repeated_line_search,
)
from ffsm_analysis.model.free_floating import LWA
from ffsm_analysis.motion.constraints import Constraint, ConstraintKind, index_name

if TYPE_CHECKING:
    from ffsm_analysis.model.payload import Payload
    from ffsm_analysis.motion.tracking import TrajectoryTracker


@dataclass(frozen=True)
class FamilyCapacity:
    """The payload coefficient at which one constraint family alone is first violated.

    ``lambda_limit``: the largest feasible coefficient found by the line search with only this
    family checked (``lambda_upper`` when the family holds up to it: ``binds`` False).  ``index``
    and ``time``: the joint/axis violated and the time of its first violation at the infeasible
    end of the search's final bracket (-1 and nan when it never binds).
    """

    kind: ConstraintKind
    name: str
    lambda_limit: float
    binds: bool
    index: int = -1
    time: float = math.nan
    evaluations: int = 0
    label: str = ''              # the index's name when the run names it (a clearance pair)
    # sigma_min(J*) along the run just above ``lambda_limit`` up to this family's violation
    # (nan: not measured).  ``singular``: it is below the near-singular threshold, so this
    # limit is a singularity's blow-up, not the family's own: the singularity row reports it
    # and the binding, ``next:`` and :func:`binding_family` skip this row
    # (:func:`ffsm_analysis.capacity.mlcc.ranked_limits`).
    min_singular_value: float = math.nan
    singular: bool = False


@dataclass
class _Outcome:
    """One complete run seen by one family: its first violation (None: feasible)."""

    violation: Any
    feasible: bool


@dataclass
class _RunCache:
    """Complete runs by lambda, reduced to what the per-family searches read."""

    tracker: TrajectoryTracker
    payload: Payload
    families: list[Constraint]
    cancel: Any = None
    runs: dict[float, dict[str, _Outcome]] = field(default_factory=dict)

    def outcome(self, lam: float, name: str) -> _Outcome:
        got = self.runs.get(lam)
        if got is None:
            got = self._reduce(self.tracker.simulate(self.payload, lam, early_exit=False,
                                                     cancel=self.cancel))
            self.runs[lam] = got
        return got[name]

    def _reduce(self, res: Any) -> dict[str, _Outcome]:
        out = {}
        singular = (res.violation if res.violation is not None
                    and res.violation.kind == ConstraintKind.SINGULARITY else None)
        for f in self.families:
            x = res.series(f.quantity)
            ex = f.excess(x[1:] if f.after_step else x)
            bad = np.nonzero(np.any(ex > 0.0, axis=1))[0]
            v = None
            if bad.size:
                r = int(bad[0]) + (1 if f.after_step else 0)
                v = f.violation(x[r], int(np.argmax(ex[bad[0]])), float(res.times[r]))
                v.label = res.index_label(v.kind, v.index)
            out[f.name] = _Outcome(v, v is None)
        out['singularity'] = _Outcome(singular, singular is None)
        return out


DEFAULT_NEAR_SINGULAR = 1e-2    # sigma_min(J*) threshold (node parameter near_singular_threshold)


def family_capacities(tracker: TrajectoryTracker, payload: Payload,
                      settings: SearchSettings | None = None,
                      cancel: Any = None,
                      near_singular_threshold: float = DEFAULT_NEAR_SINGULAR
                      ) -> list[FamilyCapacity]:
    """Per constraint family: the MLCC with only that family checked (Section 3.3's search).

    Families in the paper's order, then the extras, then exact singularity.  Unlike the MLCC
    search, each family's search does not stop at its Eq. 21 tolerance (S_2): it refines all
    ``max_refinements`` times, to ``initial_step 2^-max_refinements`` (6e-7 with the defaults),
    so that families whose limits lie within a tolerance of each other are ordered correctly
    (variant B: torque alone 0.5748, base attitude alone 0.5728).  A complete run that hits a
    singular J* (Cholesky failure) is infeasible for the singularity pseudo-family only; the
    other families are judged on the samples before it.

    Each binding family's limit is then checked for a singularity: when sigma_min(J*) of the
    run just above it falls below ``near_singular_threshold`` before that family's violation,
    the row is ``singular`` (a blow-up by 1 / sigma_min, whatever the family: kinematic or
    payload-dependent) and the singularity row binds at the smallest such limit
    (:func:`_singularity_row`), so the binding, ``next:`` and these rows agree.
    """
    st = (settings or SearchSettings()).validated()
    cache = _RunCache(tracker, payload, list(tracker.families), cancel)
    out, uppers = [], []
    for name, kind in [(f.name, f.kind) for f in cache.families] + [
            ('singularity', ConstraintKind.SINGULARITY)]:

        def evaluate(lam: float, name: str = name) -> Evaluation:
            o = cache.outcome(lam, name)
            return Evaluation(lam, o.feasible, False, o)

        sr = repeated_line_search(evaluate, st, lambda best, upper: False)
        above = [e for e in sr.trace if not e.feasible and e.lam > sr.lambda_max]
        first = min(above, key=lambda e: e.lam) if above else None
        v = first.detail.violation if first is not None else None
        uppers.append(first.lam if first is not None and sr.competent else math.nan)
        out.append(FamilyCapacity(
            kind=kind, name=name, lambda_limit=sr.lambda_max if sr.competent else 0.0,
            binds=bool(above) or not sr.competent,
            index=int(v.index) if v is not None else -1,
            time=float(v.time) if v is not None else math.nan,
            evaluations=sr.evaluations, label=v.label if v is not None else ''))
    return _singular_rows(tracker, payload, out, uppers, near_singular_threshold, cancel)


def _singular_rows(tracker: TrajectoryTracker, payload: Payload, rows: list[FamilyCapacity],
                   uppers: list[float], threshold: float, cancel: Any) -> list[FamilyCapacity]:
    """sigma_min(J*) above each binding family's limit; blow-ups fold into the last row."""
    runs: dict[float, tuple[Any, np.ndarray]] = {}
    out = []
    for row, lam in zip(rows[:-1], uppers[:-1], strict=True):
        if not (row.binds and math.isfinite(lam)):
            out.append(row)
            continue
        if lam not in runs:
            res = tracker.simulate(payload, lam, early_exit=False, cancel=cancel)
            runs[lam] = (res, singular_values(tracker, res, payload, lam))
        res, sv = runs[lam]
        upto = res.times <= row.time if math.isfinite(row.time) else np.ones(sv.size, bool)
        upto &= sv > 0.0                   # 0: base inertia not positive definite (exact row)
        if not upto.any():
            out.append(row)
            continue
        k = int(np.flatnonzero(upto)[np.argmin(sv[upto])])
        out.append(replace(row, min_singular_value=float(sv[k]),
                           singular=bool(sv[k] < threshold)))
    names = list(getattr(tracker.system, 'joint_names', []))
    out.append(_singularity_row(rows[-1], out, runs, uppers, threshold, names))
    return out


def _singularity_row(exact: FamilyCapacity, rows: list[FamilyCapacity],
                     runs: dict[float, tuple[Any, np.ndarray]], uppers: list[float],
                     threshold: float, joint_names: list[str]) -> FamilyCapacity:
    """The singularity row: exact (a singular base inertia) or the smallest blow-up limit."""
    blown = [(r, lam) for r, lam in zip(rows, uppers[:-1], strict=True) if r.singular]
    if not blown:
        return exact
    r, lam = min(blown, key=lambda p: p[0].lambda_limit)
    if exact.binds and exact.lambda_limit <= r.lambda_limit:
        return exact
    res, sv = runs[lam]
    k = int(np.flatnonzero(sv == r.min_singular_value)[0])
    what = f'{r.name} {r.label or index_name(r.kind, r.index, joint_names)}'.strip()
    return replace(exact, lambda_limit=r.lambda_limit, binds=True, index=-1,
                   time=float(res.times[k]), min_singular_value=r.min_singular_value,
                   singular=True,
                   label=f'sigma_min(J*) {r.min_singular_value:.2g} < {threshold:g}: '
                         f'{what} blows up')


def binding_family(capacities: list[FamilyCapacity]) -> FamilyCapacity | None:
    """The family with the smallest limit among those that bind (paper order breaks ties).

    A singularity's blow-up counts as the singularity row's (:func:`mlcc.ranked_limits`).
    """
    ranked = ranked_limits(capacities)
    return ranked[0] if ranked else None


def singular_values(tracker: TrajectoryTracker, res: Any, payload: Payload,
                    lam: float) -> np.ndarray:
    """(k,) smallest singular value of J* (Eq. 3, rows [v; w] in m/s and rad/s) per sample.

    Computed from the recorded states with the payload fused at ``lam`` (it changes H_b, H_bm
    and so J*); samples whose base inertia is not positive definite give 0.
    """
    s = tracker.system.with_payload(payload, lam)     # private: the system is shared
    out = np.zeros(res.times.size)
    for i in range(res.times.size):
        q = np.r_[res.base[i], res.q[i]]
        m = pin.crba(s.model, s.data, q)
        jac = pin.computeFrameJacobian(s.model, s.data, q, s.ee_id, LWA)
        try:
            c = np.linalg.cholesky(m[:6, :6])
        except np.linalg.LinAlgError:
            continue
        j_bm = -np.linalg.solve(c.T, np.linalg.solve(c, m[:6, 6:]))
        j_star = jac[:, 6:] + jac[:, :6] @ j_bm
        out[i] = float(np.linalg.svd(j_star, compute_uv=False)[-1])
    return out


@dataclass(frozen=True)
class SingularityReport:
    """sigma_min(J*) along the motion at lambda_max, and whether the binding is a blow-up."""

    min_singular_value: float           # along the motion at lambda_max
    time: float                         # where it is smallest (s)
    threshold: float                    # node parameter near_singular_threshold
    near_singular: bool                 # the motion at lambda_max or just above passes below it
    upper_min_singular_value: float = math.nan   # along the infeasible run just above lambda_max
    upper_time: float = math.nan


def singularity_report(tracker: TrajectoryTracker, payload: Payload, motion: Any, lam: float,
                       upper: Any | None, upper_lam: float, threshold: float
                       ) -> SingularityReport:
    """sigma_min(J*) of the motion at lambda_max and of the infeasible run above it.

    ``upper``: that run's record up to its first violation, or None.
    """
    sv = singular_values(tracker, motion, payload, lam)
    k = int(np.argmin(sv)) if sv.size else 0
    u_min, u_t = math.nan, math.nan
    if upper is not None and upper.times.size:
        su = singular_values(tracker, upper, payload, upper_lam)
        u_min, u_t = float(su.min()), float(upper.times[int(np.argmin(su))])
    smin = float(sv[k]) if sv.size else math.nan
    near = bool(smin < threshold or (math.isfinite(u_min) and u_min < threshold))
    return SingularityReport(smin, float(motion.times[k]) if sv.size else math.nan, threshold,
                             near, u_min, u_t)


def singularity_binding(binding: Binding, report: SingularityReport) -> Binding:
    """A binding reached through a near-singular blow-up becomes ``SINGULARITY``.

    The infeasible run just above lambda_max passes J* below the threshold: its violation
    (whatever family) comes from joint rates amplified by 1 / sigma_min, so the result is
    bound by the singularity, reported at its sample with sigma_min as value and the threshold
    as limit.
    """
    if (binding.kind in (ConstraintKind.NONE, ConstraintKind.SINGULARITY)
            or not math.isfinite(report.upper_min_singular_value)
            or report.upper_min_singular_value >= report.threshold):
        return binding
    return Binding(ConstraintKind.SINGULARITY, -1, report.upper_time,
                   report.upper_min_singular_value, report.threshold)


def evaluate_capacity(tracker: TrajectoryTracker, payload: Payload,
                      settings: SearchSettings | None = None,
                      near_singular_threshold: float = DEFAULT_NEAR_SINGULAR,
                      cancel: Any = None) -> Any:
    """The MLCC (:func:`ffsm_analysis.capacity.mlcc.evaluate_mlcc`) with its capacity breakdown.

    Adds ``family_limits`` (:func:`family_capacities`) and the ``singularity`` report, and
    reports as binding the first of :func:`~ffsm_analysis.capacity.mlcc.ranked_limits` (the
    family with the smallest limit, at its worst sample at lambda_max, or the singularity when
    that limit is a blow-up: value sigma_min, limit the threshold), or ``Binding.none()`` when
    nothing binds up to ``lambda_upper``: the binding, the summary's ``next:`` and the rows are
    one computation.  ``cancel`` is handed to every run (``tracking.RunCanceled``).
    """
    from ffsm_analysis.capacity.mlcc import evaluate_mlcc

    if not (math.isfinite(near_singular_threshold) and near_singular_threshold >= 0.0):
        raise ValueError('near_singular_threshold: must be finite and >= 0')
    st = (settings or SearchSettings()).validated()
    res = evaluate_mlcc(tracker, payload, st, cancel=cancel)
    if res.unreachable:                  # no family limit means anything beyond the reach
        res.family_limits = []
        res.singularity = singularity_report(tracker, payload, res.motion, 0.0, None, 0.0,
                                             near_singular_threshold)
        return res
    caps = family_capacities(tracker, payload, st, cancel, near_singular_threshold)
    res.family_limits = caps
    above = [e for e in res.trace if not e.feasible and e.lam > res.lambda_max]
    fam = binding_family(caps)
    if res.binding.kind != ConstraintKind.NONE and fam is not None:
        if fam.kind == ConstraintKind.SINGULARITY:
            res.binding = Binding(ConstraintKind.SINGULARITY, -1, fam.time,
                                  fam.min_singular_value,
                                  near_singular_threshold if fam.singular else math.nan,
                                  fam.label)
        elif fam.index >= 0:
            res.binding = res.motion.peak(fam.kind, fam.index)
    upper = upper_lam = None
    if res.competent and above:
        upper_lam = min(e.lam for e in above)
        upper = tracker.simulate(payload, upper_lam, early_exit=True, cancel=cancel)
    res.singularity = singularity_report(tracker, payload, res.motion, res.lambda_max, upper,
                                         upper_lam or 0.0, near_singular_threshold)
    return res
