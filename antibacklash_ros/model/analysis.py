"""Minimum-preload analyses: static closed form, harmonic approximation, nonlinear search.

The preload delta1 of the adjusting screw must keep all four meshes 12, 13, 24,
34 in contact (``delta_ij + x_ij >= 0``). Three estimates, from cheap to exact:

* :func:`static_min_preload`: constant mean stiffness, closed form (MODEL.md),
  ``|T| / (2 R k̄p)`` for the force-balance preload.
* :func:`harmonic_balance`: the periodic full-contact response in harmonics of
  the mesh frequency, Eq. 7-8 as printed (``method='paper'``) or a full harmonic
  balance with inertia and damping (``method='full'``).
* :func:`min_preload_search`: bisection on full nonlinear simulations, with the
  torque-step transient (``'step'``) or in the steady state (``'steady'``).

:func:`min_preload_curve` sweeps any of them over torques and speeds. This
module is pure Python (no ROS) and re-exports the three building blocks
(:mod:`.preload_static`, :mod:`.harmonic_balance`, :mod:`.preload_search`).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.model.harmonic_balance import (
    HarmonicMethod,
    HarmonicResult,
    harmonic_balance,
    natural_frequencies,
    stiffness_harmonics,
)
from antibacklash_ros.model.mechanism import Mechanism
from antibacklash_ros.model.preload_search import (
    PreloadSearchResult,
    SeparationCriterion,
    min_preload_search,
    separation_gap,
    simulator_for,
)
from antibacklash_ros.model.preload_static import (
    preload_force_per_delta1,
    static_mesh_deflections,
    static_min_preload,
    static_transmission_error,
)

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from antibacklash_ros.config.schema import Config

__all__ = [
    'CurveMethod',
    'HarmonicMethod',
    'HarmonicResult',
    'PreloadCurve',
    'PreloadSearchResult',
    'SeparationCriterion',
    'harmonic_balance',
    'min_preload_curve',
    'min_preload_search',
    'natural_frequencies',
    'preload_force_per_delta1',
    'separation_gap',
    'simulator_for',
    'static_mesh_deflections',
    'static_min_preload',
    'static_transmission_error',
    'stiffness_harmonics',
]


class CurveMethod(str, Enum):
    """The estimates :func:`min_preload_curve` can compute."""

    STATIC = 'static'
    """Closed form with the mean stiffness."""
    PAPER = 'paper'
    """Eq. 8 as printed, ``harmonics`` harmonics."""
    HARMONIC = 'harmonic'
    """Full harmonic balance, ``harmonics`` harmonics."""
    NONLINEAR = 'nonlinear'
    """Bisection on nonlinear simulations with ``criterion``."""


@dataclass(frozen=True)
class PreloadCurve:
    """Minimum preload at a set of operating points (torque-major grid).

    Point ``k`` is ``torque[k], speed[k]``; with ``n_t`` torques and ``n_s``
    speeds, ``values.reshape(shape)`` gives ``[torque index, speed index]``.
    A method that was not asked for is None.

    Attributes:
        torque: Input torque T of each point [N m], (n,).
        speed: Speed of pinion 1 of each point [rad/s], (n,).
        shape: (n_t, n_s).
        static: Static closed form [m], (n,).
        paper: Eq. 8 as printed [m], (n,).
        harmonic: Full harmonic balance [m], (n,).
        nonlinear: Nonlinear bisection [m], (n,).
        harmonics: m used by ``paper``.
        criterion: Separation criterion used by ``nonlinear``.
        full_harmonics: m used by ``harmonic``.
    """

    torque: np.ndarray
    speed: np.ndarray
    shape: tuple[int, int]
    static: np.ndarray | None
    paper: np.ndarray | None
    harmonic: np.ndarray | None
    nonlinear: np.ndarray | None
    harmonics: int
    criterion: SeparationCriterion
    full_harmonics: int = 0


PAPER_HARMONICS = 2
"""m of Eq. 7-8 by default: the paper's."""
FULL_HARMONICS = 64
"""m of the full harmonic balance by default: converged for the paper's case to the nonlinear
search (1.883 um at 24 N m, 1000 rpm; m = 2 gave 1.156 um, 16 gave 1.511 um)."""


def min_preload_curve(
    config: Config,
    torques: Sequence[float] | np.ndarray,
    speeds: Sequence[float] | np.ndarray | None = None,
    methods: Sequence[CurveMethod | str] = ('static', 'harmonic', 'nonlinear'),
    progress: Callable[[float], None] | None = None,
    *,
    harmonics: int | None = None,
    criterion: SeparationCriterion | str = SeparationCriterion.STEADY,
    duration: float | None = None,
    settle: float = 0.01,
    tol: float = 5e-9,
) -> PreloadCurve:
    """Minimum preload against torque (and speed) by several methods.

    Args:
        config: Configuration (mechanism, integrator, initial state).
        torques: Input torques T [N m].
        speeds: Speeds of pinion 1 [rad/s]; ``[config.initial.speed]`` when None.
        methods: Any of ``'static'``, ``'paper'``, ``'harmonic'``, ``'nonlinear'``.
        progress: Called with the fraction done (0..1).
        harmonics: m for both harmonic methods; None: :data:`PAPER_HARMONICS` for ``paper`` (as
            printed) and :data:`FULL_HARMONICS` for ``harmonic`` (converged).
        criterion: ``'step'`` or ``'steady'`` for the nonlinear search.
        duration: Run length of the nonlinear search [s] (its default when None).
        settle: Settling time of the ``steady`` criterion [s].
        tol: Bisection tolerance [m].

    Returns:
        The curve; a method not in ``methods`` is None.
    """
    wanted = {CurveMethod(m) for m in methods}
    paper_m = PAPER_HARMONICS if harmonics is None else harmonics
    full_m = FULL_HARMONICS if harmonics is None else harmonics
    criterion = SeparationCriterion(criterion)
    mech = Mechanism.from_config(config)
    t_axis = np.atleast_1d(np.asarray(torques, dtype=float))
    s_axis = np.atleast_1d(np.asarray([config.initial.speed] if speeds is None else speeds, dtype=float))
    grid_t, grid_s = np.meshgrid(t_axis, s_axis, indexing='ij')
    torque, speed = grid_t.ravel(), grid_s.ravel()
    n = torque.size
    out = {m: (np.full(n, np.nan) if m in wanted else None) for m in CurveMethod}
    sims = {}  # one simulator per speed, reset for every run
    for k in range(n):
        if progress is not None:
            progress(k / n)
        t, s = float(torque[k]), float(speed[k])
        if CurveMethod.STATIC in wanted:
            out[CurveMethod.STATIC][k] = static_min_preload(mech, t)
        if CurveMethod.PAPER in wanted:
            out[CurveMethod.PAPER][k] = harmonic_balance(mech, t, s, paper_m, 'paper').min_preload
        if CurveMethod.HARMONIC in wanted:
            out[CurveMethod.HARMONIC][k] = harmonic_balance(mech, t, s, full_m, 'full').min_preload
        if CurveMethod.NONLINEAR in wanted:
            inner = None
            if progress is not None:
                def inner(fraction: float, k: int = k) -> None:
                    progress((k + fraction) / n)
            if s not in sims:
                sims[s] = simulator_for(config, s)
            found = min_preload_search(config, t, s, criterion, duration, settle, tol, inner,
                                       simulator=sims[s])
            out[CurveMethod.NONLINEAR][k] = found.delta1
    if progress is not None:
        progress(1.0)
    return PreloadCurve(
        torque=torque,
        speed=speed,
        shape=(t_axis.size, s_axis.size),
        static=out[CurveMethod.STATIC],
        paper=out[CurveMethod.PAPER],
        harmonic=out[CurveMethod.HARMONIC],
        nonlinear=out[CurveMethod.NONLINEAR],
        harmonics=paper_m,
        criterion=criterion,
        full_harmonics=full_m,
    )
