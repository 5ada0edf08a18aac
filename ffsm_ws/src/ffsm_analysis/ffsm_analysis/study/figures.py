"""Figures of the analysis (headless matplotlib): Figs. 4-5 and 10-13 of the paper."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
import textwrap
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.transforms import blended_transform_factory  # noqa: E402
import numpy as np  # noqa: E402

from ffsm_analysis.study.intervals import (  # noqa: E402
    Interval,
    feasible_intervals,
    format_intervals,
)

if TYPE_CHECKING:
    from ffsm_analysis.study.curves import ConstraintCurves, SensitivityResult

# --- figures ---------------------------------------------------------------------------------
_QUANTITIES = {'phi_b_max': ('Peak base attitude disturbance', 'phi_b,max [deg]', np.degrees),
               'tau_max': ('Peak joint torque', 'tau_max [N m]', lambda x: x)}


def _log_if_wide(ax: Any, y: np.ndarray, ratio: float = 1e3) -> None:
    pos = y[np.isfinite(y) & (y > 0)]
    if pos.size and pos.max() / max(pos.min(), 1e-300) > ratio:
        ax.set_yscale('log')


def _mark_singular(ax: Any, x: np.ndarray, status: Sequence[str], color: str,
                   label: str | None) -> None:
    xs = [xi for xi, s in zip(x, status, strict=True) if s == 'singular']
    if xs:
        tr = blended_transform_factory(ax.transData, ax.transAxes)
        ax.plot(xs, [0.03] * len(xs), 'x', color=color, transform=tr, ms=6, mew=1.5,
                label=label)


def _legend(ax: Any, **kw: Any) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


def _save(fig: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_constraint_curves(curves: Mapping[str, ConstraintCurves], out_dir: str | Path,
                           prefix: str = 'curves', shade: str = 'each',
                           allowable: Sequence[Interval] | None = None) -> list[Path]:
    """Figures 10 (phi_b_max) and 11 (tau_max) versus lambda, one line per configuration.

    ``shade='each'`` shades each configuration's feasible intervals in its colour,
    ``'union'`` shades ``allowable`` (default: the union of all feasible intervals) only.
    Singular points are marked with crosses at the bottom, not plotted as values.
    """
    if shade not in ('each', 'union', 'none'):
        raise ValueError(f"shade: one of 'each', 'union', 'none', got {shade!r}")
    if not curves:
        raise ValueError('curves: nothing to plot')
    out = Path(out_dir)
    many = len(curves) > 10
    written = []
    for fig_no, (key, (title, ylabel, conv)) in zip((10, 11), _QUANTITIES.items(), strict=True):
        fig, ax = plt.subplots(figsize=(7.0, 4.5))
        all_y = []
        for n, (label, c) in enumerate(curves.items()):
            x, y = np.asarray(c.lambdas), conv(np.asarray(getattr(c, key), dtype=float))
            all_y.append(y)
            line, = ax.plot(x, y, lw=0.8 if many else 1.5, alpha=0.6 if many else 1.0,
                            label=None if many else label)
            col = line.get_color()
            if shade == 'each':
                for lo, hi in c.intervals:
                    if hi > lo:
                        ax.axvspan(lo, hi, color=col, alpha=0.12, lw=0)
                    else:
                        ax.axvline(lo, color=col, alpha=0.3, lw=2)
            _mark_singular(ax, x, c.status, 'r',
                           'singular' if n == 0 and 'singular' in c.status else None)
        if shade == 'union':
            first = next(iter(curves.values()))
            spans = allowable if allowable is not None else feasible_intervals(
                first.lambdas, np.any([c.feasible for c in curves.values()], axis=0))
            for k, (lo, hi) in enumerate(spans):
                ax.axvspan(lo, max(hi, lo + 1e-3), color='g', alpha=0.15, lw=0,
                           label='allowable' if k == 0 else None)
        limit = getattr(next(iter(curves.values())).limits, key)
        ax.axhline(conv(limit), color='k', ls='--', lw=1.0, label='limit')
        _log_if_wide(ax, np.concatenate(all_y))
        ax.set_xlabel('payload coefficient lambda')
        ax.set_ylabel(ylabel)
        ax.set_title(f'Fig. {fig_no}: {title} vs lambda')
        ax.grid(True, alpha=0.3)
        _legend(ax, fontsize=7, ncol=2)
        written.append(_save(fig, out / f'{prefix}_fig{fig_no}_{key}.png'))
    return written


def plot_inertia_sensitivity(results: Mapping[str, SensitivityResult], out_dir: str | Path,
                             prefix: str = 'inertia') -> list[Path]:
    """Figures 12 (phi_b_max) and 13 (tau_max) versus the inertia scale k (log y if wide)."""
    if not results:
        raise ValueError('results: nothing to plot')
    out = Path(out_dir)
    written = []
    for fig_no, (key, (title, ylabel, conv)) in zip((12, 13), _QUANTITIES.items(), strict=True):
        fig, ax = plt.subplots(figsize=(7.0, 4.5))
        all_y = []
        for n, (label, r) in enumerate(results.items()):
            x, y = np.asarray(r.coefficient), conv(np.asarray(getattr(r, key), dtype=float))
            all_y.append(y)
            ok = np.array([s != 'singular' for s in r.status])
            ax.plot(x[ok], y[ok], 'o-', ms=3,
                    label=f'{label} (lambda = {r.lambda_value:.4f})')
            _mark_singular(ax, x, r.status, 'r',
                           'singular' if n == 0 and not ok.all() else None)
        limit = getattr(next(iter(results.values())).limits, key)
        ax.axhline(conv(limit), color='k', ls='--', lw=1.0, label='limit')
        _log_if_wide(ax, np.concatenate(all_y), ratio=30.0)
        ax.set_xlabel('inertia scale k (I = k c(lambda) I_load, mass fixed)')
        ax.set_ylabel(ylabel)
        ax.set_title(f'Fig. {fig_no}: {title} vs payload inertia')
        ax.grid(True, alpha=0.3)
        _legend(ax, fontsize=7)
        written.append(_save(fig, out / f'{prefix}_fig{fig_no}_{key}.png'))
    return written


def plot_pso_history(histories: Mapping[str, Sequence[float]], path: str | Path) -> Path:
    """Figures 4-5: best lambda_max per generation (NaN: no valid particle yet)."""
    if not histories:
        raise ValueError('histories: nothing to plot')
    fig, ax = plt.subplots(figsize=(7.0, 4.0))
    for label, h in histories.items():
        y = np.asarray(h, dtype=float)
        if y.ndim != 1 or y.size == 0:
            raise ValueError(f'histories[{label!r}]: expected a non-empty list of values')
        ax.plot(np.arange(1, y.size + 1), y, drawstyle='steps-post', label=label)
    ax.set_xlabel('generation')
    ax.set_ylabel('best lambda_max')
    ax.set_title('Figs. 4-5: PSO convergence')
    ax.grid(True, alpha=0.3)
    _legend(ax, fontsize=8)
    return _save(fig, Path(path))


def plot_attainable(lambda_max: Sequence[float], attainable: Sequence[Interval],
                    allowable: Sequence[Interval], path: str | Path,
                    bins: int = 50) -> Path:
    """Strip and histogram of attained lambda_max with the attainable/allowable unions."""
    v = np.asarray(lambda_max, dtype=float)
    v = v[np.isfinite(v)]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.0, 5.0), sharex=True,
                                   gridspec_kw={'height_ratios': (1, 2)})
    jitter = np.random.default_rng(0).uniform(-0.3, 0.3, v.size)
    ax1.plot(v, jitter, '|', ms=10, color='C0')
    for k, (lo, hi) in enumerate(attainable):
        ax1.axvspan(lo, max(hi, lo + 2e-3), color='C1', alpha=0.3, lw=0,
                    label='attainable lambda_max' if k == 0 else None)
    ax1.set_yticks([])
    ax1.set_ylim(-0.5, 0.5)
    ax1.set_title(textwrap.fill(f'Attainable lambda_max: {format_intervals(attainable)}', 110),
                  fontsize=7 if len(attainable) > 3 else 9)
    _legend(ax1, fontsize=7, loc='upper right')
    ax2.hist(v, bins=bins, range=(0.0, 1.0), color='C0', alpha=0.8)
    for k, (lo, hi) in enumerate(allowable):
        ax2.axvspan(lo, max(hi, lo + 2e-3), color='g', alpha=0.15, lw=0,
                    label='allowable payload range' if k == 0 else None)
    ax2.set_xlim(0.0, 1.0)
    ax2.set_xlabel('lambda')
    ax2.set_ylabel('configurations')
    ax2.set_title(textwrap.fill(f'Allowable: {format_intervals(allowable)}', 110),
                  fontsize=7 if len(allowable) > 3 else 9)
    _legend(ax2, fontsize=7)
    return _save(fig, Path(path))


def plot_capacity_vs_duration(points: Sequence[Any], path: str | Path, title: str = '') -> Path:
    """lambda_max and each family's own limit versus the duration (issue #21, item 1).

    ``points``: :class:`ffsm_analysis.capacity.duration.DurationCapacity` items whose results carry
    the
    capacity breakdown (``family_limits``); a family that holds up to ``lambda_upper`` is drawn
    at that value (the plot's top).
    """
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    t = np.array([p.duration for p in points])
    ax.plot(t, [p.result.lambda_max for p in points], 'k-o', lw=2.2, ms=4,
            label='lambda_max (all families)')
    names = [c.name for c in points[0].result.family_limits or ()]
    for name in names:
        lim = [next(c.lambda_limit for c in p.result.family_limits if c.name == name)
               for p in points]
        ax.plot(t, lim, '--', lw=1.2, label=f'{name} alone')
    ax.set(xlabel='duration T [s] (uniform time scaling of the same path)',
           ylabel='payload coefficient lambda', title=title or 'payload vs duration',
           ylim=(0.0, 1.05 * max(p.result.lambda_upper for p in points)))
    ax.grid(alpha=0.3)
    _legend(ax, fontsize=8)
    return _save(fig, Path(path))
