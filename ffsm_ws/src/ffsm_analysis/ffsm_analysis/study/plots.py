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


def animate_motion(scene, path: str | Path, title: str = '', frames: int = 40,
                   fps: int = 8, dpi: int = 70) -> Path:
    """GIF of a free-floating motion (``scene.MotionScene``): arm, base axes, payload, EE path.

    The base triad rotates with the base attitude; the end-effector path is traced as it goes.
    ``frames`` samples of the motion are drawn (Pillow writer, a few hundred kB).
    """
    from matplotlib.animation import FuncAnimation, PillowWriter

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    k = len(scene.times)
    idx = np.unique(np.linspace(0, k - 1, max(2, frames)).round().astype(int))
    pts = np.concatenate([scene.chain.reshape(-1, 3), scene.payload])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    mid, half = (lo + hi) / 2, (hi - lo).max() / 2 + 0.5
    fig = plt.figure(figsize=(5.5, 4.5))
    ax = fig.add_subplot(projection='3d')
    for setlim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid, strict=True):
        setlim(c - half, c + half)
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z [m]')
    ax.plot(*scene.ee.T, color='0.75', lw=1, ls='--', label='EE path')
    arm, = ax.plot([], [], [], 'o-', color='tab:blue', lw=2, ms=3, label='arm')
    trace, = ax.plot([], [], [], color='tab:green', lw=2, label='EE so far')
    load, = ax.plot([], [], [], 'o', color='tab:orange', ms=12, label='payload')
    axes = [ax.plot([], [], [], color=c, lw=2)[0] for c in ('r', 'g', 'b')]
    text = ax.set_title('')
    ax.legend(loc='upper left', fontsize=7)
    size = 0.25 * half

    def draw(i: int):
        c = scene.chain[i]
        arm.set_data_3d(c[:, 0], c[:, 1], c[:, 2])
        trace.set_data_3d(*scene.ee[:i + 1].T)
        load.set_data_3d([scene.payload[i, 0]], [scene.payload[i, 1]], [scene.payload[i, 2]])
        for j, line in enumerate(axes):
            end = c[0] + size * scene.base_rotation[i][:, j]
            line.set_data_3d([c[0, 0], end[0]], [c[0, 1], end[1]], [c[0, 2], end[2]])
        text.set_text(f'{title}  t = {scene.times[i]:.0f} s')
        return [arm, trace, load, *axes, text]

    anim = FuncAnimation(fig, draw, frames=idx, blit=False)
    anim.save(path, writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
    return path
