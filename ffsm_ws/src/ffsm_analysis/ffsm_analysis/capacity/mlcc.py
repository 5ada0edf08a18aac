"""Maximum load-carrying capacity by repeated line search (Section 3.3, Fig. 2, Eqs. 14-21).

The search is written against a ``evaluate(lam) -> Evaluation`` callable so that it can be tested
on synthetic constraint functions and used with the tracking simulation alike:

* D = 1: from ``lambda_0 = lambda_upper`` (normally 1; above 1 asks for capacity beyond the
  nominal payload) downward with step ``d_lambda`` until a feasible coefficient is met; none
  down to 0 -> "incompetent"; feasible at ``lambda_upper`` -> nothing binds up to it;
* D = 2, 3, ...: in the bracket [lambda(p_{D-1}), lambda(p_{D-1} - 1)] (feasible below,
  infeasible above) with step ``2^-(D-1) d_lambda`` downward from the infeasible end;
* stop when the newest feasible coefficient lies in S_1 and S_2 (within the Eq. 21 tolerances
  of a constraint boundary), or after ``max_refinements`` refinements.

S_2 is ambiguous in the paper: Eq. 21 is a disjunction over *all* constraints, so a constraint that
sits near its limit at every lambda (e.g. a joint rate of 0.96 deg/s against 1 deg/s at lambda = 0)
would end the search at the first feasible point however far the feasible region extends above
it.  ``near_boundary(best, upper)`` therefore tests S_2 on the constraint violated at the
infeasible end of the bracket, the one whose boundary the bracket straddles (``mlcc.py``
:func:`evaluate_mlcc`); the synthetic form used in tests is the plain flag of :class:`Evaluation`.

Bounds (threshold-aware PSO, issue #32): a caller that only needs to know whether lambda_max
exceeds ``floor`` (or is below ``ceiling``) lets the search stop once that is decided.  The value
is always below every infeasible coefficient the search evaluates (each refinement scans below
the smallest infeasible one so far), so it stops at the first infeasible coefficient ``<= floor``
and returns it as ``lambda_max`` with ``pruned``: an upper bound (the value is smaller, or the
task incompetent).  The feasible coefficients met only grow, so it stops at the first feasible
one ``>= ceiling`` and returns it, ``pruned``: a lower bound (the value is not smaller).  A pruned
result's ``competent`` says whether a feasible coefficient was met; ``floor >= lambda_upper`` or
``ceiling <= 0`` settles it without any run (:func:`conclusive_bound`).  A search that is not
pruned is the full search, evaluation for evaluation.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
import math
import time
from typing import TYPE_CHECKING, Any, NamedTuple

from ffsm_analysis.model.errors import FfsmError
from ffsm_analysis.model.payload import check_coefficient
from ffsm_analysis.model.reach import path_reach
from ffsm_analysis.motion.constraints import Binding, ConstraintKind

if TYPE_CHECKING:
    from ffsm_analysis.model.payload import Payload
    from ffsm_analysis.motion.tracking import TrajectoryTracker


@dataclass
class Evaluation:
    """Outcome of one coefficient: feasible (S_1), near a boundary (S_2), and any detail."""

    lam: float
    feasible: bool
    near_boundary: bool
    detail: Any = None


@dataclass
class SearchSettings:
    """Initial step d_lambda, maximum refinements D_max - 1 and the start value lambda_0."""

    initial_step: float = 0.02
    max_refinements: int = 15
    lambda_upper: float = 1.0

    def validated(self) -> SearchSettings:
        """Check ranges; raise ``ValueError`` naming the field."""
        if not (0.0 < self.initial_step <= 1.0):
            raise ValueError(f'search.initial_step: must be in (0, 1], got {self.initial_step}')
        if not (0 <= int(self.max_refinements) <= 60):
            raise ValueError('search.max_refinements: must be in [0, 60]')
        if not (math.isfinite(self.lambda_upper) and self.lambda_upper > 0.0):
            raise ValueError(f'search.lambda_upper: must be finite and > 0, got '
                             f'{self.lambda_upper}')
        return self


@dataclass
class SearchResult:
    """lambda_max and the search trace."""

    competent: bool
    lambda_max: float
    best: Evaluation | None
    evaluations: int
    refinements: int
    converged: bool                      # final feasible point satisfies Eq. 21
    trace: list[Evaluation] = field(default_factory=list)
    compute_time: float = 0.0
    # Stopped at a bound (``floor``/``ceiling`` of :func:`repeated_line_search`): ``lambda_max``
    # is then not the search's value but a bound on it (see there).
    pruned: bool = False


def conclusive_bound(settings: SearchSettings, floor: float | None,
                     ceiling: float | None) -> float | None:
    """A bound that settles the search without any run, or None.

    lambda_max <= lambda_upper, so ``floor >= lambda_upper`` settles it (bound lambda_upper);
    lambda_max >= 0, so ``ceiling <= 0`` settles it (bound 0).
    """
    if floor is not None and floor >= settings.lambda_upper:
        return float(settings.lambda_upper)
    if ceiling is not None and ceiling <= 0.0:
        return 0.0
    return None


def repeated_line_search(
        evaluate: Callable[[float], Evaluation], settings: SearchSettings | None = None,
        near_boundary: Callable[[Evaluation, Evaluation], bool] | None = None, *,
        floor: float | None = None, ceiling: float | None = None) -> SearchResult:
    """Largest feasible payload coefficient in [0, lambda_upper] (Section 3.3).

    ``near_boundary(best, upper)`` decides S_2 for the feasible ``best`` given the infeasible
    bracket end ``upper``; by default ``best.near_boundary``.

    ``floor``/``ceiling``: the caller only needs the value if it is above ``floor`` / below
    ``ceiling``; the search may then stop early with ``pruned`` (module docstring).
    """
    st = (settings or SearchSettings()).validated()
    near = near_boundary or (lambda best, upper: best.near_boundary)
    t0 = time.perf_counter()
    trace: list[Evaluation] = []
    settled = conclusive_bound(st, floor, ceiling)
    if settled is not None:
        return SearchResult(False, settled, None, 0, 0, False, trace, 0.0, pruned=True)

    def ev(lam: float) -> Evaluation:
        e = evaluate(lam)
        trace.append(e)
        if ((e.feasible and ceiling is not None and e.lam >= ceiling)
                or (not e.feasible and floor is not None and e.lam <= floor)):
            raise _Bound(e)
        return e

    def done(competent: bool, best: Evaluation | None, refinements: int,
             converged: bool) -> SearchResult:
        return SearchResult(competent, best.lam if best else 0.0, best, len(trace), refinements,
                            converged, trace, time.perf_counter() - t0)

    try:
        return _line_search(ev, st, near, done)
    except _Bound as stop:
        best = max((e for e in trace if e.feasible), key=lambda e: e.lam, default=None)
        return SearchResult(best is not None, stop.at.lam, best, len(trace), 0, False, trace,
                            time.perf_counter() - t0, pruned=True)


class _Bound(FfsmError):
    """The search met its ``floor``/``ceiling`` at ``at`` (control flow, never leaves here)."""

    def __init__(self, at: Evaluation) -> None:
        super().__init__(at.lam)
        self.at = at


def _line_search(ev: Callable[[float], Evaluation], st: SearchSettings,
                 near: Callable[[Evaluation, Evaluation], bool],
                 done: Callable[..., SearchResult]) -> SearchResult:
    """The search of :func:`repeated_line_search` over ``ev`` (records each evaluation)."""
    # D = 1: coarse descent from lambda_0.
    step = st.initial_step
    k = 0
    upper: Evaluation | None = None
    best = None
    while True:
        lam = max(st.lambda_upper - k * step, 0.0)
        e = ev(lam)
        if e.feasible:
            best = e
            break
        if lam <= 0.0:
            return done(False, None, 0, False)
        upper = e
        k += 1
    if upper is None:
        return done(True, best, 0, True)        # feasible at lambda_0: the full payload
    if near(best, upper):
        return done(True, best, 0, True)
    # D >= 2: refine inside [best, upper] with halved steps.
    for d in range(1, st.max_refinements + 1):
        step = st.initial_step * 2.0 ** (-d)
        lam = upper.lam - step
        while lam > best.lam + 1e-15:
            e = ev(lam)
            if e.feasible:
                best = e
                break
            upper = e
            lam -= step
        if near(best, upper):
            return done(True, best, d, True)
    return done(True, best, st.max_refinements, False)


def ranked_limits(rows: Any) -> list[Any]:
    """The binding rows of a capacity breakdown, smallest limit first.

    Equal limits (e.g. several families infeasible even without payload) rank by the time of
    their first violation, then in paper order.  A row whose limit is a singularity's blow-up
    (``singular``, sigma_min(J*) below the threshold before its violation) is left out: the
    singularity row stands for it.  The binding (first), the summary's ``next:`` and the rows
    all read this one ranking.
    """
    kept = [c for c in rows or () if c.binds and not (getattr(c, 'singular', False)
                                                      and c.kind != ConstraintKind.SINGULARITY)]
    return sorted(kept, key=lambda c: (c.lambda_limit,
                                       c.time if math.isfinite(c.time) else math.inf))


class RunOutcome(NamedTuple):
    """What the search keeps of a tracking run it no longer needs in full."""

    feasible: bool
    violation: Any


@dataclass
class MlccResult:
    """MLCC of one task and joint path (Eqs. 15-16) with the motion at lambda_max."""

    competent: bool
    lambda_max: float
    payload_mass: float                  # kg, m_MLCC = lambda_max m_load
    payload_inertia: Any                 # 3x3 kg m^2, I_MLCC = diag(c(lambda_max)) I_load
    binding: Binding                     # kind, index, time, value, limit
    tau_max: float                       # N m
    phi_b_max: float                     # rad
    motion: Any                          # TrackingResult at lambda_max (or at 0 if incompetent)
    evaluations: int
    refinements: int
    converged: bool
    compute_time: float                  # s
    trace: list[Evaluation] = field(default_factory=list)
    lambda_upper: float = 1.0            # the search's start value (capacity asked up to)
    family_limits: list[Any] | None = None    # capacity.FamilyCapacity per family, if computed
    singularity: Any = None              # capacity.SingularityReport, if computed
    # The path leaves the arm's reach and the task is infeasible without payload
    # (``model.reach``): the message, with the distance from joint 1 and the reach; '' otherwise.
    unreachable: str = ''
    # The search stopped at its ``floor``/``ceiling`` (:func:`repeated_line_search`):
    # ``lambda_max`` is a bound, not the MLCC; binding and motion are those of the last run.
    pruned: bool = False

    @property
    def wheel_momentum_peak(self) -> Any:
        """(3,) peak |h_w,i| of the motion at lambda_max per base axis (N m s; issue #22)."""
        return self.motion.wheel_momentum_peak

    def summary(self, joint_names: list[str] | None = None) -> str:
        """One line for people: lambda_max, mass, binding, and the next family's limit."""
        if self.unreachable:
            return f'incompetent, {self.unreachable}'
        head = (f'lambda_max {self.lambda_max:.4f} ({self.payload_mass / 1e3:.4g} t)'
                if self.competent else 'incompetent (infeasible even without payload)')
        b = self.binding
        if b.kind == ConstraintKind.NONE:
            return f'{head}: no constraint binds up to lambda_upper {self.lambda_upper:g}'
        name = b.name(list(joint_names or []))
        text = f'{head}, bound by {b.kind_name}' + (f' {name}' if name else '')
        if math.isfinite(b.time):
            text += f' at t = {b.time:.1f} s'
        if b.kind == ConstraintKind.SINGULARITY and math.isfinite(b.value) and not b.label:
            text += f' (sigma_min(J*) {b.value:.2g})'
        others = [c for c in ranked_limits(self.family_limits) if c.kind != b.kind]
        if others:
            text += f'; next: {others[0].name} at lambda {others[0].lambda_limit:.4f}'
            if others[0].kind == ConstraintKind.SINGULARITY and others[0].label:
                text += f' ({others[0].label})'
        if self.singularity is not None and self.singularity.near_singular:
            text += (f'; near-singular J* (sigma_min {self.singularity.min_singular_value:.3g}'
                     f' < {self.singularity.threshold:g})')
        return text


def evaluate_mlcc(tracker: TrajectoryTracker, payload: Payload,
                  settings: SearchSettings | None = None,
                  complete_motion: bool = True,
                  cancel: Callable[[], bool] | None = None, *,
                  floor: float | None = None, ceiling: float | None = None) -> MlccResult:
    """MLCC of ``tracker``'s task for ``payload`` (Fig. 2): line search over tracking runs.

    The motion of an incompetent task (infeasible even at lambda = 0) is, with
    ``complete_motion``, the whole path at lambda = 0 (one more run without early exit) rather
    than the prefix up to the first violation; its ``complete``/``feasible`` say what it is.
    ``cancel`` is handed to every run (``tracking.RunCanceled`` ends the search).
    ``floor``/``ceiling``: stop as soon as the MLCC is known to be ``<= floor`` / ``>= ceiling``
    (:func:`repeated_line_search`); such a result has ``pruned`` and a bound as ``lambda_max``.
    """
    if (far := _unreachable(tracker, payload, settings, complete_motion, cancel)) is not None:
        return far
    kept: list[Evaluation] = []

    def evaluate(lam: float) -> Evaluation:
        r = tracker.simulate(payload, lam, early_exit=True, cancel=cancel)
        e = Evaluation(lam, r.feasible, r.feasible and r.near_boundary(), r)
        # Memory stays bounded by two motions: only the newest run and the newest feasible one
        # keep their arrays; the others keep what the search reads (feasible, violation).
        if e.feasible:
            for old in kept:
                old.detail = RunOutcome(old.detail.feasible, old.detail.violation)
            kept[:] = [e]
        else:
            for old in kept[1:]:
                old.detail = RunOutcome(old.detail.feasible, old.detail.violation)
            kept[:] = kept[:1] + [e]
        return e

    sr = repeated_line_search(evaluate, settings, _near, floor=floor, ceiling=ceiling)
    if sr.pruned:
        return _pruned(sr, payload, settings)
    motion = sr.best.detail if sr.best is not None else sr.trace[-1].detail
    lam = sr.lambda_max
    # Binding constraint: the one violated at the smallest infeasible lambda above lambda_max
    # (it keeps the payload from growing), reported with its worst value at lambda_max.
    above = [e for e in sr.trace if not e.feasible and e.lam > lam]
    if not sr.competent:
        if complete_motion and not motion.complete:
            motion = tracker.simulate(payload, 0.0, early_exit=False, cancel=cancel)
        binding = Binding.of(motion.violation)
    elif not above:
        binding = Binding.none()          # feasible at lambda_upper: nothing binds up to it
    elif above[-1].detail.violation is not None:
        v = min(above, key=lambda e: e.lam).detail.violation
        binding = motion.peak(v.kind, v.index)
    else:
        binding = motion.binding()
    return MlccResult(
        competent=sr.competent, lambda_max=lam, payload_mass=payload.mass_of(lam),
        payload_inertia=payload.inertia_matrix_of(lam), binding=binding,
        tau_max=motion.tau_max, phi_b_max=motion.phi_b_max, motion=motion,
        evaluations=sr.evaluations, refinements=sr.refinements, converged=sr.converged,
        compute_time=sr.compute_time, trace=sr.trace,
        lambda_upper=(settings or SearchSettings()).lambda_upper)


def _near(best: Evaluation, upper: Evaluation) -> bool:
    """S_2 on the constraint violated at the bracket's infeasible end (module docstring)."""
    v = upper.detail.violation
    if v is None:
        return best.near_boundary
    return best.detail.near_boundary(v.kind, v.index)


def _pruned(sr: SearchResult, payload: Payload, settings: SearchSettings | None) -> MlccResult:
    """The result of a search stopped at a bound: ``lambda_max`` the bound, the last run."""
    motion = sr.trace[-1].detail if sr.trace else None
    return MlccResult(
        competent=sr.competent, lambda_max=sr.lambda_max,
        payload_mass=payload.mass_of(sr.lambda_max),
        payload_inertia=payload.inertia_matrix_of(sr.lambda_max), binding=Binding.none(),
        tau_max=math.nan if motion is None else motion.tau_max,
        phi_b_max=math.nan if motion is None else motion.phi_b_max, motion=motion,
        evaluations=sr.evaluations, refinements=sr.refinements, converged=False,
        compute_time=sr.compute_time, trace=sr.trace,
        lambda_upper=(settings or SearchSettings()).lambda_upper, pruned=True)


def _unreachable(tracker: TrajectoryTracker, payload: Payload, settings: SearchSettings | None,
                 complete_motion: bool, cancel: Callable[[], bool] | None) -> MlccResult | None:
    """An incompetent result labelled unreachable, or None (the search decides).

    Unreachable: the path leaves the arm's reach and the run without payload fails (one run,
    no search).
    """
    far = path_reach(tracker)
    if far is None:
        return None
    t0 = time.perf_counter()
    motion = tracker.simulate(payload, 0.0, early_exit=not complete_motion, cancel=cancel)
    if motion.feasible:
        return None                        # the base's motion brought it in reach: search
    return MlccResult(
        competent=False, lambda_max=0.0, payload_mass=payload.mass_of(0.0),
        payload_inertia=payload.inertia_matrix_of(0.0), binding=Binding.none(),
        tau_max=motion.tau_max, phi_b_max=motion.phi_b_max, motion=motion, evaluations=1,
        refinements=0, converged=False, compute_time=time.perf_counter() - t0,
        trace=[Evaluation(0.0, False, False, motion)],
        lambda_upper=(settings or SearchSettings()).lambda_upper, unreachable=far.message)


def check_feasibility(tracker: TrajectoryTracker, payload: Payload, lam: float,
                      cancel: Callable[[], bool] | None = None) -> Any:
    """Feasibility of one known payload with full constraint margins.

    ``lam`` >= 0 is the payload coefficient (> 1: beyond the nominal payload); ``cancel`` as
    for :meth:`TrajectoryTracker.simulate`.
    """
    lam = check_coefficient(lam)
    return tracker.simulate(payload, lam, early_exit=False, cancel=cancel)
