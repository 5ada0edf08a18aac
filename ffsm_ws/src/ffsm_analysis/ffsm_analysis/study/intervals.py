"""Unions of closed payload-coefficient intervals (paper Section 5.3, Figures 10-11).

An interval is a pair ``(lo, hi)`` with ``lo <= hi`` of payload coefficients lambda; a set of
coefficients is a sorted list of disjoint intervals.  The functions are pure and validate their
inputs (``ValueError`` naming the argument):

* :func:`feasible_intervals`: feasibility samples on a lambda grid -> the runs of feasible samples
  as closed intervals whose ends are grid points (the true ends lie within one grid step);
* :func:`merge_intervals` / :func:`union`: union of intervals, joining those whose gap is at most
  ``gap`` (a grid step when the intervals come from a grid: adjacent feasible grid points of
  different configurations are as connected as adjacent ones of the same configuration);
* :func:`cluster_values`: attainable MLCC values lambda_max (one per initial configuration) ->
  the attainable ranges, clustering sorted values whose gaps are at most ``gap``; the paper's
  Section 5.3 finds [0.0753, 0.1098] U [0.3882, 0.4543] U [0.5895, 0.6103];
* :func:`add_feasible_point`: refine grid intervals with a coefficient known to be feasible (the
  line search's lambda_max lies between grid points);
* :func:`allowable_range`: union over configurations of their feasible sets, the payloads the
  task can carry from *some* initial configuration (the paper: [0, 0.1098] U [0.3882, 0.6103]).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
import math

import numpy as np

Interval = tuple[float, float]


def _finite_1d(values: object, name: str) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name}: expected a sequence of numbers') from exc
    if arr.ndim != 1:
        raise ValueError(f'{name}: expected a 1-D sequence, got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise ValueError(f'{name}: values must be finite')
    return arr


def _gap(gap: float, name: str = 'gap') -> float:
    try:
        g = float(gap)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name}: expected a number, got {gap!r}') from exc
    if not (math.isfinite(g) and g >= 0.0):
        raise ValueError(f'{name}: must be finite and >= 0, got {gap!r}')
    return g


def check_interval(interval: object, name: str = 'interval') -> Interval:
    """A validated ``(lo, hi)`` pair of finite floats with ``lo <= hi``."""
    try:
        lo, hi = (float(x) for x in interval)  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{name}: expected a pair (lo, hi), got {interval!r}') from exc
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f'{name}: ends must be finite, got {interval!r}')
    if lo > hi:
        raise ValueError(f'{name}: lo > hi in {interval!r}')
    return lo, hi


def feasible_intervals(lambdas: Sequence[float], feasible: Sequence[bool]) -> list[Interval]:
    """Closed intervals of consecutive feasible samples on a strictly increasing lambda grid.

    A run of feasible samples ``lambdas[i..j]`` gives ``(lambdas[i], lambdas[j])``; an isolated
    feasible sample gives a degenerate interval ``(lam, lam)``.
    """
    lam = _finite_1d(lambdas, 'lambdas')
    try:
        ok = np.asarray(feasible)
    except (TypeError, ValueError) as exc:   # pragma: no cover - numpy accepts nearly anything
        raise ValueError('feasible: expected a sequence of booleans') from exc
    if ok.ndim != 1 or ok.shape != lam.shape:
        raise ValueError(f'feasible: expected {lam.size} flags, one per lambda, got shape '
                         f'{ok.shape}')
    if ok.size and not (ok.dtype == bool or np.all(np.isin(ok, (0, 1)))):
        raise ValueError('feasible: flags must be booleans (or 0/1)')
    if np.any(np.diff(lam) <= 0.0):
        raise ValueError('lambdas: must be strictly increasing')
    ok = ok.astype(bool)
    out: list[Interval] = []
    i = 0
    while i < ok.size:
        if ok[i]:
            j = i
            while j + 1 < ok.size and ok[j + 1]:
                j += 1
            out.append((float(lam[i]), float(lam[j])))
            i = j + 1
        else:
            i += 1
    return out


def merge_intervals(intervals: Iterable[Interval], gap: float = 0.0) -> list[Interval]:
    """Sorted disjoint union of ``intervals``; neighbours at most ``gap`` apart are joined."""
    g = _gap(gap)
    items = sorted(check_interval(iv, f'intervals[{k}]') for k, iv in enumerate(intervals))
    out: list[list[float]] = []
    for lo, hi in items:
        if out and lo - out[-1][1] <= g:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [(lo, hi) for lo, hi in out]


def union(*interval_sets: Iterable[Interval], gap: float = 0.0) -> list[Interval]:
    """Union of several interval sets (see :func:`merge_intervals`)."""
    return merge_intervals((iv for s in interval_sets for iv in s), gap)


def cluster_values(values: Sequence[float], gap: float) -> list[Interval]:
    """Attainable ranges: sorted values split where consecutive gaps exceed ``gap``.

    Each cluster becomes ``(min, max)`` of its values, so the ranges are the convex hulls of
    groups of attained lambda_max values (Section 5.3's three intervals).
    """
    v = np.sort(_finite_1d(values, 'values'))
    g = _gap(gap)
    if v.size == 0:
        return []
    cuts = np.nonzero(np.diff(v) > g)[0]
    starts = np.r_[0, cuts + 1]
    ends = np.r_[cuts, v.size - 1]
    return [(float(v[a]), float(v[b])) for a, b in zip(starts, ends, strict=True)]


def allowable_range(feasible_sets: Sequence[Sequence[Interval]],
                    gap: float = 0.0) -> list[Interval]:
    """Allowable payload range of the task: union over configurations of their feasible sets."""
    if isinstance(feasible_sets, (str, bytes)) or not isinstance(feasible_sets, Sequence):
        raise ValueError('feasible_sets: expected a sequence of interval lists')
    checked = []
    for k, s in enumerate(feasible_sets):
        if isinstance(s, (str, bytes)) or not isinstance(s, Iterable):
            raise ValueError(f'feasible_sets[{k}]: expected a list of (lo, hi) intervals')
        checked.append([check_interval(iv, f'feasible_sets[{k}]') for iv in s])
    return union(*checked, gap=gap)


def add_feasible_point(lambdas: Sequence[float], intervals: Sequence[Interval],
                       value: float) -> list[Interval]:
    """Refine grid intervals with one coefficient known to be feasible (e.g. lambda_max).

    ``intervals`` come from :func:`feasible_intervals` on ``lambdas``.  A ``value`` inside an
    interval changes nothing; one in the grid cell just above (below) an interval, with no
    sample in between, moves that end to ``value`` (the true end lies in that cell); any other
    value is added as ``(value, value)``.
    """
    lam = _finite_1d(lambdas, 'lambdas')
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f'value: must be finite, got {value!r}')
    ivs = [check_interval(iv, f'intervals[{k}]') for k, iv in enumerate(intervals)]
    if any(lo <= x <= hi for lo, hi in ivs):
        return merge_intervals(ivs)
    out = []
    placed = False
    for lo, hi in ivs:
        if not placed and hi < x and not np.any((lam > hi) & (lam <= x)):
            hi, placed = x, True
        elif not placed and x < lo and not np.any((lam >= x) & (lam < lo)):
            lo, placed = x, True
        out.append((lo, hi))
    if not placed:
        out.append((x, x))
    return merge_intervals(out)


def contains(intervals: Iterable[Interval], value: float, tolerance: float = 0.0) -> bool:
    """True when ``value`` lies in some interval, ends widened by ``tolerance``."""
    tol = _gap(tolerance, 'tolerance')
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f'value: must be finite, got {value!r}')
    return any(lo - tol <= x <= hi + tol
               for lo, hi in (check_interval(iv, 'intervals') for iv in intervals))


def total_length(intervals: Iterable[Interval]) -> float:
    """Measure of a union of intervals (overlaps counted once)."""
    return float(sum(hi - lo for lo, hi in merge_intervals(intervals)))


def format_intervals(intervals: Iterable[Interval], digits: int = 4) -> str:
    """``[a, b] U [c, d]`` (or ``empty``)."""
    parts = [f'[{lo:.{digits}f}, {hi:.{digits}f}]' for lo, hi in intervals]
    return ' U '.join(parts) if parts else 'empty'
