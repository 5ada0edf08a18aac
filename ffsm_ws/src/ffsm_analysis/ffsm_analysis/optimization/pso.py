"""Seeded particle swarm optimization over a box (Section 4, Eq. 25).

For particle i in generation k with position x and velocity v (all numbers in [lo, hi]^r)::

    v_{k+1} = chi v_k + c1 r1 (p_best - x_k) + c2 r2 (g_best - x_k)        (Eq. 25, first line)
    x_{k+1} = x_k + v_{k+1}                                                 (standard form)

Eq. 25 as printed steps with the *old* velocity, ``x_{k+1} = x_k + v_k``.  That is a typo
relative to standard PSO (Kennedy and Eberhart 1995; Shi and Eberhart 1998): with the printed form
the velocity just computed from the newest personal/global bests is not used in the step it was
computed for, so the swarm reacts to every new best one generation late.  The standard form is the
default; ``update='paper'`` reproduces the printed one.

Choices (see :class:`PsoSettings`):

* inertia weight chi: default the Shi-Eberhart linearly decreasing schedule 0.9 -> 0.4, the
  setting published together with c1 = c2 = 2 (the paper's acceleration constants).  A constant
  chi = 0.729 is the Clerc-Kennedy constriction value, but that one belongs with c1 = c2 = 1.49;
  with c1 = c2 = 2 it lies outside the second-order stability region (Poli 2009:
  c1 + c2 < 24 (1 - chi^2) / (7 - 5 chi) = 3.35) and only velocity clamping keeps it bounded.
  A float gives a constant weight, a pair (start, end) a linear schedule.
* velocity clamp: |v_j| <= velocity_clamp (hi_j - lo_j), default 0.2.
* boundary: ``'clip'`` (default, "absorbing wall"): a coordinate that leaves the box is set on the
  bound and its velocity component zeroed, so optima on the boundary (joint limits) stay reachable
  and no particle keeps pushing outward; ``'reflect'`` mirrors the position into the box and
  reverses that velocity component.
* generations counts evaluated swarms including the initial one: ``particles * generations``
  fitness evaluations in a complete run, one entry of ``history`` per generation.

Threshold-aware evaluation: a ``map_fn`` with a truthy attribute ``takes_thresholds`` is called
as ``map_fn(fitness, xs, thresholds)`` from the second generation on, ``thresholds`` the particles'
personal best values.  A generation's values enter only through ``value < personal best``, so
such a ``map_fn`` may return any value ``>= threshold`` where the exact value is ``>=`` it, and
must return the exact value where it is smaller: the run is then bit-identical to one with exact
values (``optimization.initial_configuration`` uses this to cut MLCC searches short).

Determinism: every random number comes from one ``numpy.random.Generator(seed)`` drawn in a fixed
order on the caller's process (initial positions, initial velocities, then r1 and r2 per
generation); fitness values only enter through comparisons, so the result does not depend on how
``map_fn`` distributes or orders the evaluations.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
import math
import time
from typing import Any

import numpy as np

from ffsm_analysis.scenario.parallel import EvaluationCanceled

UPDATES = ('standard', 'paper')
BOUNDARIES = ('clip', 'reflect')

MapFn = Callable[[Callable[[np.ndarray], float], list], Sequence[Any]]
# callback(generation (1-based count done), best value, evaluations so far, elapsed s) -> stop?
Callback = Callable[[int, float, int, float], Any]


@dataclass
class PsoSettings:
    """Swarm parameters of Eq. 25 (defaults: the paper's 100 x 100, c1 = c2 = 2)."""

    particles: int = 100
    generations: int = 100
    c1: float = 2.0
    c2: float = 2.0
    inertia_weight: float | tuple[float, float] = (0.9, 0.4)
    velocity_clamp: float = 0.2
    seed: int = 1
    update: str = 'standard'
    boundary: str = 'clip'

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None, base: PsoSettings | None = None
                  ) -> PsoSettings:
        """Settings from a mapping such as ``Scenario.pso``; unknown keys raise ``ValueError``."""
        d = dict(d or {})
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ValueError(f'pso.{unknown[0]}: unknown setting; known: {sorted(names)}')
        w = d.get('inertia_weight')
        if isinstance(w, Sequence) and not isinstance(w, str):
            d['inertia_weight'] = tuple(float(x) for x in w)
        return replace(base or cls(), **d).validated()

    def weight(self, k: int) -> float:
        """Inertia weight chi for the velocity update that produces generation ``k`` (>= 1)."""
        w = self.inertia_weight
        if isinstance(w, tuple):
            frac = (k - 1) / max(self.generations - 2, 1)
            return float(w[0] + (w[1] - w[0]) * min(max(frac, 0.0), 1.0))
        return float(w)

    def validated(self) -> PsoSettings:
        """Check ranges; raise ``ValueError`` naming the field."""
        for name in ('particles', 'generations', 'seed'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise ValueError(f'pso.{name}: must be an integer, got {v!r}')
        if self.particles < 1:
            raise ValueError(f'pso.particles: must be >= 1, got {self.particles}')
        if self.generations < 1:
            raise ValueError(f'pso.generations: must be >= 1, got {self.generations}')
        if self.seed < 0:
            raise ValueError(f'pso.seed: must be >= 0, got {self.seed}')
        for name in ('c1', 'c2'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f'pso.{name}: must be finite and >= 0, got {v}')
        w = self.inertia_weight
        ws = w if isinstance(w, tuple) else (w,)
        if len(ws) not in (1, 2) or not all(math.isfinite(x) and 0.0 <= x < 1.5 for x in ws):
            raise ValueError(f'pso.inertia_weight: a number or a (start, end) pair in [0, 1.5), '
                             f'got {w!r}')
        if not (self.velocity_clamp > 0.0):
            raise ValueError(f'pso.velocity_clamp: must be > 0 (inf: no clamping), '
                             f'got {self.velocity_clamp}')
        if self.update not in UPDATES:
            raise ValueError(f'pso.update: one of {UPDATES}, got {self.update!r}')
        if self.boundary not in BOUNDARIES:
            raise ValueError(f'pso.boundary: one of {BOUNDARIES}, got {self.boundary!r}')
        return self


@dataclass
class PsoResult:
    """Best point and value, per-generation best (Figs. 4-5) and run statistics."""

    x_best: np.ndarray
    f_best: float
    history: list[float]             # best value after each generation
    evaluations: int                 # fitness evaluations (particles x generations_done)
    generations_done: int
    wall_time: float                 # s
    canceled: bool
    settings: PsoSettings = field(default_factory=PsoSettings)


def serial_map(fn: Callable[[np.ndarray], float], items: list) -> list:
    """Default ``map_fn``: evaluate in order in this process."""
    return [fn(x) for x in items]


def check_bounds(lo: Sequence[float], hi: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Bounds as float arrays; raise ``ValueError`` naming ``bounds`` when invalid."""
    lo_a = np.atleast_1d(np.asarray(lo, dtype=float))
    hi_a = np.atleast_1d(np.asarray(hi, dtype=float))
    if lo_a.ndim != 1 or lo_a.shape != hi_a.shape or lo_a.size == 0:
        raise ValueError(f'bounds: lo and hi must be 1-D of the same length, got shapes '
                         f'{lo_a.shape} and {hi_a.shape}')
    if not (np.all(np.isfinite(lo_a)) and np.all(np.isfinite(hi_a))):
        raise ValueError('bounds: lo and hi must be finite')
    if not np.all(lo_a < hi_a):
        k = int(np.argmin(hi_a - lo_a))
        raise ValueError(f'bounds: need lo < hi in every coordinate, coordinate {k}: '
                         f'{lo_a[k]} >= {hi_a[k]}')
    return lo_a, hi_a


def _values(raw: Sequence[Any], p: int) -> np.ndarray:
    f = np.asarray([float(v) for v in raw], dtype=float)
    if f.shape != (p,):
        raise ValueError(f'map_fn: returned {f.size} values for {p} particles')
    f[np.isnan(f)] = np.inf            # an undefined value never wins
    return f


def _map_against(mapper: Any, fitness: Callable[[np.ndarray], float], x: np.ndarray,
                 pbest_f: np.ndarray) -> Sequence[Any]:
    """One generation's values; the personal bests as thresholds where ``mapper`` takes them."""
    if getattr(mapper, 'takes_thresholds', False):
        return mapper(fitness, list(x.copy()), [float(t) for t in pbest_f])
    return mapper(fitness, list(x.copy()))


def particle_swarm(fitness: Callable[[np.ndarray], float], lo: Sequence[float],
                   hi: Sequence[float], settings: PsoSettings | Mapping[str, Any] | None = None,
                   *, map_fn: MapFn | None = None, callback: Callback | None = None) -> PsoResult:
    """Minimize ``fitness`` over [lo, hi] by particle swarm optimization (Eq. 25).

    ``map_fn(fitness, xs) -> values`` evaluates one whole generation (a list of positions) and may
    run in parallel, e.g. ``executor.map``.  ``callback(generation, f_best, evaluations, elapsed)``
    runs after every generation; a truthy return stops the run after that generation and the best
    so far is returned with ``canceled=True`` (unless it was the last generation anyway).
    ``map_fn`` may raise :class:`~ffsm_analysis.scenario.parallel.EvaluationCanceled` to stop
    inside a generation (that generation is discarded; the best so far is returned, canceled).
    """
    st = (settings if isinstance(settings, PsoSettings)
          else PsoSettings.from_dict(settings)).validated()
    lo_a, hi_a = check_bounds(lo, hi)
    mapper = map_fn or serial_map
    t0 = time.perf_counter()
    rng = np.random.default_rng(st.seed)
    p, r = st.particles, lo_a.size
    span = hi_a - lo_a
    vmax = st.velocity_clamp * span
    vfinite = np.where(np.isfinite(vmax), vmax, span)
    x = lo_a + rng.random((p, r)) * span
    v = (2.0 * rng.random((p, r)) - 1.0) * vfinite

    try:
        f = _values(mapper(fitness, list(x.copy())), p)
    except EvaluationCanceled:       # canceled inside the first generation: nothing is known
        return PsoResult(x[0].copy(), math.inf, [], 0, 0, time.perf_counter() - t0, True, st)
    pbest, pbest_f = x.copy(), f.copy()
    i = int(np.argmin(f))
    gbest, gbest_f = x[i].copy(), float(f[i])
    history = [gbest_f]
    evaluations = p
    canceled = False
    k = 1
    while True:
        if callback is not None and callback(k, gbest_f, evaluations, time.perf_counter() - t0):
            canceled = k < st.generations
            break
        if k >= st.generations:
            break
        r1 = rng.random((p, r))
        r2 = rng.random((p, r))
        v_new = (st.weight(k) * v + st.c1 * r1 * (pbest - x) + st.c2 * r2 * (gbest - x))
        v_new = np.clip(v_new, -vmax, vmax)
        x = x + (v_new if st.update == 'standard' else v)
        v = v_new
        if st.boundary == 'clip':
            out = (x < lo_a) | (x > hi_a)
            x = np.clip(x, lo_a, hi_a)
            v[out] = 0.0
        else:
            below, above = x < lo_a, x > hi_a
            x = np.where(below, 2.0 * lo_a - x, np.where(above, 2.0 * hi_a - x, x))
            x = np.clip(x, lo_a, hi_a)
            v[below | above] *= -1.0
        try:
            f = _values(_map_against(mapper, fitness, x, pbest_f), p)
        except EvaluationCanceled:   # within one particle evaluation: keep the best so far
            canceled = True
            break
        evaluations += p
        better = f < pbest_f
        pbest[better] = x[better]
        pbest_f[better] = f[better]
        i = int(np.argmin(pbest_f))
        if pbest_f[i] < gbest_f:
            gbest, gbest_f = pbest[i].copy(), float(pbest_f[i])
        history.append(gbest_f)
        k += 1
    return PsoResult(gbest, gbest_f, history, evaluations, len(history),
                     time.perf_counter() - t0, canceled, st)
