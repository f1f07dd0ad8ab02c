"""Figures of the command line (matplotlib, drawn off-screen to PNG files)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence

    from matplotlib.figure import Figure

    from antibacklash_ros.model.analysis import PreloadCurve
    from antibacklash_ros.model.mechanisms.comparison import CompareCase, MechanismResult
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
    """Write a figure whole or not at all, in the format its extension names, and release it."""
    from matplotlib import pyplot as plt

    from antibacklash_ros.cli.common import atomic_output

    try:
        with atomic_output(path) as tmp:
            fig.savefig(tmp, dpi=120, format=Path(path).suffix.lstrip('.').lower() or None)
    finally:
        plt.close(fig)


def te_tex(definition: str) -> str:
    """A TE definition as TeX: ``x - R1 theta1`` -> ``x - R_1\\theta_{1}``, ``theta_a`` -> ``\\theta_{a}``."""
    text = re.sub(r'theta_?(\w)', r'\\theta_{\1}', definition)
    text = re.sub(r'\btheta\b', r'\\theta', text)
    return re.sub(r'R(\d)', r'R_\1', text)


def mesh_labels(symbols: Sequence[str]) -> tuple[str, ...]:
    """Axis labels of mesh coordinates: ``x12`` -> ``$x_{12}$``, ``x_a`` -> ``$x_{a}$``."""
    return tuple(f'$x_{{{s[1:].lstrip("_")}}}$' for s in symbols)


def transmission_errors(runs: dict[str, Trajectory], path: str | Path, title: str,
                        labels: Sequence[str] = MESH_LABELS, te_label: str = 'x - R_1\\theta_1') -> None:
    """Total TE against time for several runs, and the mesh coordinates of the first (Fig. 3).

    Args:
        runs: Trajectories by legend label.
        path: PNG file.
        title: Figure title.
        labels: Label of each mesh coordinate.
        te_label: The TE definition (TeX, without dollars).
    """
    fig, axes = figure(2, 1, (9.0, 7.0))
    for label, traj in runs.items():
        axes[0, 0].plot(traj.time * 1e3, traj.te * 1e6, lw=0.9, label=label)
    axes[0, 0].set(xlabel='time [ms]', ylabel=f'total transmission error ${te_label}$ [µm]', title=title)
    axes[0, 0].grid(alpha=0.3)
    axes[0, 0].legend()
    label, traj = next(iter(runs.items()))
    for i in range(traj.mesh.shape[1]):
        axes[1, 0].plot(traj.time * 1e3, traj.mesh[:, i] * 1e6, lw=0.8, label=labels[i])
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
    order = np.argsort(torque, kind='stable')  # a line through the torques in order, whatever order given
    torque = torque[order]
    for name in ('static', 'paper', 'harmonic', 'nonlinear'):
        values = getattr(curve, name)
        if values is None:
            continue
        values = values.reshape(curve.shape)[order]
        for j in range(n_s):
            rpm = curve.speed.reshape(curve.shape)[0, j] * 60 / (2 * np.pi)
            suffix = f', {rpm:.0f} rpm' if n_s > 1 else ''
            ax.plot(torque, values[:, j] * 1e6, marker='o', ms=3, label=f'{name}{suffix}')
    ax.set(xlabel='input torque T [N m]', ylabel='minimum preload $\\delta_1$ [µm]',
           title='Minimum preload for no tooth separation')
    ax.grid(alpha=0.3)
    ax.legend()
    save(fig, path)


def comparison(results: Sequence[MechanismResult], case: CompareCase, path: str | Path) -> None:
    """TE of every mechanism: the step (paper's case), the reversal, the reversal with rigid teeth."""
    rigid = any(r.rigid is not None for r in results)
    fig, axes = figure(3 if rigid else 2, 1, (9.0, 10.0 if rigid else 7.0))
    panels = [('step', f'torque step {case.torque:g} N m at t = 0 (the paper\'s case)'),
              ('reversal', f'torque reversal +{case.torque:g} -> -{case.torque:g} N m')]
    for row, (name, title) in enumerate(panels):
        ax = axes[row, 0]
        for r in results:
            traj = getattr(r.elastic, name)
            ax.plot(traj.time * 1e3, traj.te * 1e6, lw=0.9, label=r.label)
        ax.set(xlabel='time [ms]', ylabel='TE [µm]', title=title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize='small')
    if rigid:
        ax = axes[2, 0]
        for r in results:
            if r.rigid is not None:
                ax.plot(r.rigid.reversal.time * 1e3, r.rigid.reversal.te * 1e6, lw=0.9, label=r.label)
        ax.set_yscale('symlog', linthresh=0.01)
        ax.set(xlabel='time [ms]', ylabel='TE [µm] (linear within ±0.01)',
               title=f'reversal with rigid teeth (mesh stiffness x {case.rigid_factor:g})')
        ax.grid(alpha=0.3)
        ax.legend(fontsize='small')
    save(fig, path)


def required_preload_curve(torque: np.ndarray, columns: dict[str, np.ndarray], unit: str, title: str,
                           path: str | Path) -> None:
    """Required preload against torque, one line per method (any mechanism, values in ``unit``)."""
    fig, axes = figure()
    ax = axes[0, 0]
    for name, values in columns.items():
        ax.plot(torque, values, marker='o', ms=3, label=name)
    ax.set(xlabel='input torque T [N m]', ylabel=f'required preload [{unit}]', title=title)
    ax.grid(alpha=0.3)
    ax.legend()
    save(fig, path)
