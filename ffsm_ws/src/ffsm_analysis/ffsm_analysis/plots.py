"""Headless matplotlib figures of a motion (paper Figures 6-9): angles, rates, torques, Phi_b."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

QUANTITIES = {
    'joint_angles': ('Joint angles', 'q [deg]', lambda m: np.degrees(m['q'])),
    'joint_rates': ('Joint rates', 'qdot [deg/s]', lambda m: np.degrees(m['qdot'])),
    'joint_torques': ('Joint torques', 'tau [N m]', lambda m: m['tau']),
    'base_attitude': ('Base attitude disturbance', 'Phi_b [deg]',
                      lambda m: np.degrees(m['euler'])),
}
ATTITUDE_LABELS = ('alpha_b (z)', 'beta_b (y)', 'gamma_b (x)')


def motion_figures(motions: dict[str, dict[str, np.ndarray]], out_dir: str | Path,
                   prefix: str, limits: dict[str, float] | None = None) -> list[Path]:
    """One PNG per quantity, one panel per labelled motion.

    ``motions`` maps a label (e.g. ``'A (lambda = 0.24)'``) to arrays ``t`` (s), ``q`` (rad),
    ``qdot`` (rad/s), ``tau`` (N m) and ``euler`` (rad).  ``limits`` optionally holds the
    symmetric limits ``qdot`` (rad/s), ``tau`` (N m) and ``euler`` (rad) drawn as dashed lines.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    limits = limits or {}
    limit_key = {'joint_rates': ('qdot', np.degrees), 'joint_torques': ('tau', lambda x: x),
                 'base_attitude': ('euler', np.degrees)}
    written = []
    for key, (title, ylabel, extract) in QUANTITIES.items():
        fig, axes = plt.subplots(1, len(motions), figsize=(6.0 * len(motions), 4.0),
                                 squeeze=False)
        for ax, (label, m) in zip(axes[0], motions.items(), strict=True):
            y = extract(m)
            names = (ATTITUDE_LABELS if key == 'base_attitude'
                     else [f'joint {k + 1}' for k in range(y.shape[1])])
            for k in range(y.shape[1]):
                ax.plot(m['t'], y[:, k], label=names[k], lw=1.2)
            if key in limit_key and limit_key[key][0] in limits:
                lim = limit_key[key][1](limits[limit_key[key][0]])
                for s in (-1, 1):
                    ax.axhline(s * lim, color='k', ls='--', lw=0.8)
            ax.set_title(f'{title}: {label}')
            ax.set_xlabel('t [s]')
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7, ncol=2)
        fig.tight_layout()
        path = out / f'{prefix}_{key}.png'
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
