"""Figures of the command line (matplotlib, drawn off-screen to PNG files)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from pathlib import Path

    from matplotlib.figure import Figure

    from antibacklash_ros.model.analysis import PreloadCurve
    from antibacklash_ros.model.simulator import Trajectory

MESH_LABELS = ('$x_{12}$', '$x_{13}$', '$x_{24}$', '$x_{34}$')


def figure(rows: int = 1, cols: int = 1, size: tuple[float, float] = (8.0, 4.5)) -> tuple[Figure, np.ndarray]:
    """A new off-screen figure and its axes (always a 2-D array)."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    fig, axes = plt.subplots(rows, cols, figsize=size, squeeze=False, constrained_layout=True)
    return fig, axes


def save(fig: Figure, path: str | Path) -> None:
    """Write a figure and release it."""
    from matplotlib import pyplot as plt

    fig.savefig(path, dpi=120)
    plt.close(fig)


def transmission_errors(runs: dict[str, Trajectory], path: str | Path, title: str) -> None:
    """Total TE against time for several runs, and the mesh coordinates of the first (Fig. 3)."""
    fig, axes = figure(2, 1, (9.0, 7.0))
    for label, traj in runs.items():
        axes[0, 0].plot(traj.time * 1e3, traj.te * 1e6, lw=0.9, label=label)
    axes[0, 0].set(xlabel='time [ms]', ylabel='total transmission error $x - R_1\\theta_1$ [µm]', title=title)
    axes[0, 0].grid(alpha=0.3)
    axes[0, 0].legend()
    label, traj = next(iter(runs.items()))
    for i in range(4):
        axes[1, 0].plot(traj.time * 1e3, traj.mesh[:, i] * 1e6, lw=0.8, label=MESH_LABELS[i])
    axes[1, 0].set(xlabel='time [ms]', ylabel=f'mesh coordinates [µm] ({label})')
    axes[1, 0].grid(alpha=0.3)
    axes[1, 0].legend(ncol=4)
    save(fig, path)


def preload_curve(curve: PreloadCurve, path: str | Path) -> None:
    """Minimum preload against torque, one line per method (and speed)."""
    fig, axes = figure()
    ax = axes[0, 0]
    n_t, n_s = curve.shape
    torque = curve.torque.reshape(curve.shape)[:, 0]
    for name in ('static', 'paper', 'harmonic', 'nonlinear'):
        values = getattr(curve, name)
        if values is None:
            continue
        values = values.reshape(curve.shape)
        for j in range(n_s):
            rpm = curve.speed.reshape(curve.shape)[0, j] * 60 / (2 * np.pi)
            suffix = f', {rpm:.0f} rpm' if n_s > 1 else ''
            ax.plot(torque, values[:, j] * 1e6, marker='o', ms=3, label=f'{name}{suffix}')
    ax.set(xlabel='input torque T [N m]', ylabel='minimum preload $\\delta_1$ [µm]',
           title='Minimum preload for no tooth separation')
    ax.grid(alpha=0.3)
    ax.legend()
    save(fig, path)
