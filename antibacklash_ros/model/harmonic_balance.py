"""Harmonic approximation of the full-contact response and its minimum preload (Eq. 7-8).

While no mesh separates, ``f(delta + x) = delta + x`` (Eq. 5) and the model is the
linear time-periodic system (MODEL.md, per body)::

    M q'' + P^T C P q' + P^T K(t) (delta + P q) = Q,     Q = [T, 0, 0, -T/R1]

with ``K(t) = diag(k12, k13, k24, k34)``. All four meshes roll with the
rigid-body coordinate r (``Mechanism.rigid_weights``, as the simulator does),
which the mesh forces cannot accelerate under the constant-speed load: r moves
at exactly ``R1 Omega``, every mesh runs at the mesh frequency
``omega = Z1 Omega`` and the roll in mesh cycles is
``s = r / p = omega t / (2 pi)`` (p the circular pitch; ``s = Z1 theta1 / (2 pi)``
in rigid motion, time origin at ``r = 0``). The system is therefore exactly
linear time-periodic while all meshes touch, and the full harmonic balance
converges to the simulator's steady state as m grows. Both the response
and the stiffness are expanded in harmonics of omega (Eq. 7)::

    x(t) = x0 + sum_n xa_n cos(n omega t) + xb_n sin(n omega t)          # Eq. 7a
    K(t) = K0 + sum_n Ka_n cos(n omega t) + Kb_n sin(n omega t)          # Eq. 7b

Two ways of finding the coefficients are offered (:class:`HarmonicMethod`):

``paper``
    Eq. 8 as printed. Reading it in mesh coordinates: Eq. 3-4 write the
    accelerations as ``x'' = K'(t) (delta + x) + C' x' + F'`` with
    ``K'(t) = -P M^-1 P^T K(t)`` and ``F' = P M^-1 Q`` (MODEL.md). Eq. 8 keeps
    only the stiffness terms (quasi-static: no inertia, no damping), so
    ``K0 = -P M^-1 P^T diag(k̄)`` and ``F = F' = P M^-1 Q``, and it is a first-order
    perturbation: each harmonic ``x_an`` is driven by ``K_an x0`` only, the
    products of stiffness and response harmonics (``K_an x_ap``) are dropped.
    The preload drops out as the paper says ("due to inherent symmetry"):
    ``K0 delta = 0`` for the force-balance preload (all four forces equal lie in
    the null space of P^T), but ``K_an delta`` is dropped too, which is exact
    only when the pinion-pinion and rack-pinion stiffness have proportional
    shapes and equal phases (as the default wave model has). ``K0`` is singular
    (rank 3: the four meshes form a loop); every equation is solved together
    with the loop compatibility ``x12 + x13 + x24 + x34 = 0`` (Eq. 1), which
    makes it unique. Because ``P M^-1`` is one-to-one on forces orthogonal to the
    rigid-body mode, Eq. 8a is exactly the static equilibrium, so ``x0`` is the
    closed form of :mod:`~antibacklash_ros.model.preload_static` and the masses
    do not matter.

``full``
    Harmonic balance of the whole linear system with m harmonics: inertia,
    damping, the preload force ``K(t) delta`` and every product of stiffness and
    response harmonics (Galerkin truncation). The rigid-body mode has no
    stiffness; with the constant-speed load it is not forced (``Q`` and the mesh
    forces do no work on it) and its speed stays constant, so the equations are
    solved in the 3 elastic coordinates ``q = V z`` with ``V^T M q_r = 0``
    (``q_r = [1/R1, 1/R2, 1/R3, 1]`` the rigid motion).

What the difference amounts to: with equal stiffness shapes ``k = k̄ s(t)`` at low
speed the exact quasi-static need is ``static / s_min`` (all four forces share
``k̄p delta1 s(t)``), while Eq. 8's first order gives ``static (2 - s_min)``, less;
and the paper's m = 2 sees little of a stiffness that switches within a few
per cent of a cycle. Inertia matters once harmonics of omega reach the elastic
modes (10-19 kHz, i.e. harmonics 25-50 at 1000 rpm): ``full`` needs m of 64-128
there, ``paper`` cannot see it at all.

Minimum preload: in full contact x is linear in T and delta1,
``x(t) = x_T(t) + delta1 x_delta(t)``; no mesh separates while
``delta1 (d_ij + x_delta,ij(t)) + x_T,ij(t) >= 0`` with ``d = delta / delta1``, so
``delta1_min = max over meshes and the cycle of -x_T,ij(t) / (d_ij + x_delta,ij(t))``,
evaluated on a fine grid of the cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from antibacklash_ros.model.mechanism import LoadMode

if TYPE_CHECKING:
    from antibacklash_ros.model.mechanism import Mechanism

__all__ = [
    'HarmonicMethod',
    'HarmonicResult',
    'harmonic_balance',
    'natural_frequencies',
    'stiffness_harmonics',
]

class HarmonicMethod(str, Enum):
    """How the harmonic coefficients are found."""

    PAPER = 'paper'
    """Eq. 8 as printed: quasi-static, first order in the stiffness variation."""
    FULL = 'full'
    """Harmonic balance with inertia, damping and all stiffness-response products."""


@dataclass(frozen=True)
class HarmonicResult:
    """Periodic full-contact response in harmonics of the mesh frequency (Eq. 7a).

    Coefficients are for the roll in mesh cycles ``s = r / p``
    (``Mechanism.mesh_fraction(q)``; ``Z1 theta1 / (2 pi)`` in rigid motion):
    ``x(s) = x0 + sum_n xa[n-1] cos(2 pi n s) + xb[n-1] sin(2 pi n s)``.

    Attributes:
        method: How it was computed.
        harmonics: m, the number of harmonics.
        torque: Input torque T [N m].
        speed: Speed of pinion 1, Omega [rad/s].
        delta1: Preload delta1 of the response x0, xa, xb [m].
        mesh_frequency: omega = Z1 Omega [rad/s].
        natural_frequencies: Elastic modes with the mean stiffness [rad/s], (3,).
        x0: Mean of x12, x13, x24, x34 [m], (4,).
        xa: Cosine coefficients [m], (m, 4).
        xb: Sine coefficients [m], (m, 4).
        amplitude: max |x_ij(t)| over a cycle [m], (4,) (Eq. 9 for delta1 = 0).
        preload_x0: Mean response to delta1 = 1 m at T = 0 [m/m], (4,).
        preload_xa: Its cosine coefficients [m/m], (m, 4).
        preload_xb: Its sine coefficients [m/m], (m, 4).
        min_preload: Smallest delta1 with delta_ij + x_ij(t) >= 0 for all meshes
            over the cycle [m] (inf when no preload suffices).
        critical_mesh: Index (0..3 for 12, 13, 24, 34) of the mesh that sets it.
        critical_phase: Mesh-cycle phase s in [0, 1) where it is set.
    """

    method: HarmonicMethod
    harmonics: int
    torque: float
    speed: float
    delta1: float
    mesh_frequency: float
    natural_frequencies: np.ndarray
    x0: np.ndarray
    xa: np.ndarray
    xb: np.ndarray
    amplitude: np.ndarray
    preload_x0: np.ndarray
    preload_xa: np.ndarray
    preload_xb: np.ndarray
    min_preload: float
    critical_mesh: int
    critical_phase: float

    def waveform(self, phase: np.ndarray | float) -> np.ndarray:
        """Evaluate x12, x13, x24, x34 at mesh-cycle phases ``s`` (Eq. 7a) [m].

        Args:
            phase: Roll in mesh cycles ``s = Mechanism.mesh_fraction(q)`` (period 1).

        Returns:
            Array (..., 4) [m].
        """
        return _evaluate(self.x0, self.xa, self.xb, phase)

    def waveform_at(self, phase: np.ndarray | float, delta1: float) -> np.ndarray:
        """x12..x34 at phases ``s`` for another preload delta1 [m] (superposition)."""
        base = _evaluate(self.x0, self.xa, self.xb, phase)
        unit = _evaluate(self.preload_x0, self.preload_xa, self.preload_xb, phase)
        return base + (delta1 - self.delta1) * unit


def _evaluate(x0: np.ndarray, xa: np.ndarray, xb: np.ndarray, phase: np.ndarray | float) -> np.ndarray:
    s = np.asarray(phase, dtype=float)[..., None, None]
    n = np.arange(1, xa.shape[0] + 1)[:, None]
    arg = 2.0 * math.pi * n * s
    return x0 + np.sum(xa * np.cos(arg) + xb * np.sin(arg), axis=-2)


def stiffness_harmonics(mech: Mechanism, count: int, samples: int | None = None) -> np.ndarray:
    """Complex Fourier coefficients of each mesh's stiffness over a mesh cycle.

    ``k_ij(s) = sum_{l=-count}^{count} c_l e^{2 pi i l s}`` with ``c_{-l} = conj(c_l)``
    and s the roll in mesh cycles (``Mechanism.mesh_fraction``: all four meshes
    roll with the rigid-body coordinate), so that ``K0 = c_0``,
    ``Ka_n = 2 Re c_n``, ``Kb_n = -2 Im c_n`` (Eq. 7b).

    Args:
        mech: The mechanism (its splines and phases).
        count: Highest harmonic wanted.
        samples: Samples per cycle for the FFT (default: 16 per spline cell, at
            least 8 per highest harmonic).

    Returns:
        Array (4, count + 1) of c_0..c_count [N/m].
    """
    cells = max(s.size for s in mech.splines)
    n = samples or max(16 * cells, 8 * count + 8, 1024)
    s = np.arange(n) / n
    k = np.stack([mech.splines[i](s + mech.phases[i]) for i in range(4)])
    c = np.fft.rfft(k, axis=1) / n
    if c.shape[1] < count + 1:
        raise ValueError(f'{n} samples cannot give {count} harmonics')
    return c[:, : count + 1]


def _rigid_mode(mech: Mechanism) -> np.ndarray:
    r1, r2, r3 = mech.radii
    return np.array([1.0 / r1, 1.0 / r2, 1.0 / r3, 1.0])


def _elastic_basis(mech: Mechanism) -> np.ndarray:
    """V (4, 3): a basis of q that is M-orthogonal to the rigid-body motion."""
    mq = mech.mass_matrix @ _rigid_mode(mech)
    return scipy.linalg.null_space(mq[None, :])


def natural_frequencies(mech: Mechanism) -> np.ndarray:
    """Undamped elastic natural frequencies with the mean stiffness [rad/s], ascending (3,)."""
    v = _elastic_basis(mech)
    g = mech.projection @ v
    mz = v.T @ mech.mass_matrix @ v
    kz = g.T @ np.diag(mech.mean_stiffness) @ g
    return np.sqrt(np.sort(scipy.linalg.eigvalsh(kz, mz)))


def _load(mech: Mechanism, torque: float) -> np.ndarray:
    """Q = [T, 0, 0, -T/R1], the constant-speed load (MODEL.md)."""
    return np.array([torque, 0.0, 0.0, -torque / mech.radii[0]])


def _solve_paper(mech: Mechanism, torque: float, harmonics: int, coef: np.ndarray) -> np.ndarray:
    """Eq. 8 in mesh coordinates; returns complex X_n, n = 0..m, shape (m + 1, 4)."""
    p = mech.projection
    pm = p @ np.linalg.inv(mech.mass_matrix)
    ppt = pm @ p.T  # P M^-1 P^T, rank 3
    k0 = -ppt @ np.diag(coef[:, 0].real)  # K0 of Eq. 7b in Eq. 4's form
    force = pm @ _load(mech, torque)  # F' = P M^-1 Q
    scale = np.abs(k0).max()
    # Append the loop compatibility 1^T x = 0 (Eq. 1): K0 is singular.
    a = np.vstack([k0, scale * np.ones((1, 4))])
    x = np.zeros((harmonics + 1, 4), dtype=complex)
    x0, *_ = np.linalg.lstsq(a, np.append(-force, 0.0), rcond=None)  # Eq. 8a
    x[0] = x0
    for n in range(1, harmonics + 1):
        kn = -ppt @ np.diag(coef[:, n])  # complex form of K_an, K_bn: c_n = (Ka - i Kb) / 2
        rhs = np.append(-kn @ x0, 0.0)
        xr, *_ = np.linalg.lstsq(a, rhs.real, rcond=None)  # Eq. 8b, 8c
        xi, *_ = np.linalg.lstsq(a, rhs.imag, rcond=None)
        x[n] = xr + 1j * xi
    return x


def _solve_full(
    mech: Mechanism, torque: float, speed: float, harmonics: int, coef: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Harmonic balance in elastic coordinates; complex X_n (m + 1, 4) for T and for delta1 = 1."""
    m = harmonics
    size = 2 * m + 1
    v = _elastic_basis(mech)
    g = mech.projection @ v  # x = G z
    mz = v.T @ mech.mass_matrix @ v
    cz = g.T @ np.diag(mech.damping) @ g
    omega = mech.teeth[0] * speed
    order = np.arange(-m, m + 1)
    # Stiffness harmonics c_l for l = n - p in -2m..2m.
    lag = order[:, None] - order[None, :]
    c = coef[:, np.abs(lag)]  # (4, size, size)
    c = np.where(lag[None] < 0, np.conj(c), c)
    blocks = np.einsum('ia,inp,ib->napb', g, c, g)
    for idx, n in enumerate(order):
        blocks[idx, :, idx, :] += -(n * omega) ** 2 * mz + 1j * n * omega * cz
    a = blocks.reshape(3 * size, 3 * size)
    rhs = np.zeros((size, 3, 2), dtype=complex)
    rhs[m, :, 0] = v.T @ _load(mech, torque)
    # Preload forcing -G^T diag(c_n) d for delta1 = 1.
    d = mech.preloads(1.0)
    cn = coef[:, np.abs(order)]
    cn = np.where(order[None] < 0, np.conj(cn), cn)  # (4, size)
    rhs[:, :, 1] = -np.einsum('ia,in,i->na', g, cn, d)
    z = scipy.linalg.solve(a, rhs.reshape(3 * size, 2)).reshape(size, 3, 2)
    x = np.einsum('ia,nak->kni', g, z)[:, m:]  # n = 0..m
    return x[0], x[1]


def _real_coefficients(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Complex X_n (n = 0..m) to x0, xa, xb of Eq. 7a."""
    return x[0].real.copy(), 2.0 * x[1:].real, -2.0 * x[1:].imag


def _cycle_grid(harmonics: int) -> np.ndarray:
    n = max(4096, 32 * harmonics)
    return np.arange(n) / n


def harmonic_balance(
    mech: Mechanism,
    torque: float,
    speed: float,
    harmonics: int = 2,
    method: HarmonicMethod | str = HarmonicMethod.FULL,
    delta1: float = 0.0,
) -> HarmonicResult:
    """Periodic full-contact response and minimum preload by Eq. 7-8 or full harmonic balance.

    Args:
        mech: The mechanism; its load mode must be constant speed (F_rack = -T/R1).
        torque: Input torque T [N m].
        speed: Speed of pinion 1, Omega [rad/s] (0: quasi-static along the roll).
        harmonics: m >= 0, the number of harmonics (the paper used m = 2).
        method: ``'paper'`` (Eq. 8 as printed) or ``'full'`` (see the module docstring).
        delta1: Preload of the returned response [m]; 0 gives the load part (Eq. 9).

    Returns:
        The coefficients, amplitudes and the minimum preload.

    Raises:
        ValueError: For a load mode other than constant speed or m < 0.
    """
    method = HarmonicMethod(method)
    if mech.load_mode != LoadMode.CONSTANT_SPEED:
        raise ValueError('harmonic balance needs load.mode = constant_speed (F_rack = -T/R)')
    if harmonics < 0:
        raise ValueError(f'harmonics = {harmonics}: must be >= 0')
    if not math.isfinite(speed):
        raise ValueError(f'speed = {speed!r}: must be finite (rad/s)')
    coef = stiffness_harmonics(mech, 2 * harmonics)
    if method is HarmonicMethod.PAPER:
        x_t = _solve_paper(mech, torque, harmonics, coef)
        x_d = np.zeros_like(x_t)  # the preload drops out of Eq. 8
    else:
        x_t, x_d = _solve_full(mech, torque, speed, harmonics, coef)
    t0, ta, tb = _real_coefficients(x_t)
    d0, da, db = _real_coefficients(x_d)
    grid = _cycle_grid(harmonics)
    load = _evaluate(t0, ta, tb, grid)  # (n, 4)
    gap = mech.preloads(1.0) + _evaluate(d0, da, db, grid)  # compression per metre of delta1
    need = np.where(gap > 0, -load / np.where(gap > 0, gap, 1.0), np.where(load < 0, np.inf, 0.0))
    flat = int(np.argmax(need))
    worst_phase, worst_mesh = divmod(flat, 4)
    min_preload = max(0.0, float(need.flat[flat]))
    x0, xa, xb = t0 + delta1 * d0, ta + delta1 * da, tb + delta1 * db
    amplitude = np.abs(load + delta1 * (gap - mech.preloads(1.0))).max(axis=0)
    return HarmonicResult(
        method=method,
        harmonics=harmonics,
        torque=float(torque),
        speed=float(speed),
        delta1=float(delta1),
        mesh_frequency=mech.teeth[0] * float(speed),
        natural_frequencies=natural_frequencies(mech),
        x0=x0,
        xa=xa,
        xb=xb,
        amplitude=amplitude,
        preload_x0=d0,
        preload_xa=da,
        preload_xb=db,
        min_preload=min_preload,
        critical_mesh=worst_mesh,
        critical_phase=float(grid[worst_phase]),
    )
