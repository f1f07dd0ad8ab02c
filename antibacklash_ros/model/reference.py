"""A tight reference solution with scipy, written independently of the compiled loop.

The right-hand side here is the matrix form of the equations of motion,
``M q'' = -P^T F + Q`` (MODEL.md), evaluated with numpy from the
:class:`~antibacklash_ros.model.mechanism.Mechanism`, and integrated by
``scipy.integrate.solve_ivp``. It is slow and exists to prove the fast
integrators: tests and benchmarks compare against it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.integrate import solve_ivp

from antibacklash_ros.model.mechanism import LoadMode

if TYPE_CHECKING:
    from antibacklash_ros.model.mechanism import Mechanism


@dataclass(frozen=True)
class ReferenceSolution:
    """Samples of a reference run.

    Attributes:
        time: Sample times [s].
        state: y at the samples (n, 8).
        te: Transmission error x - R1 theta1 (Eq. 6) [m].
        evaluations: Right-hand-side evaluations used.
    """

    time: np.ndarray
    state: np.ndarray
    te: np.ndarray
    evaluations: int


def right_hand_side(mech: Mechanism, torque: float, rack_force: float, delta1: float):
    """Return ``f(t, y)`` of the model for constant inputs (numpy, no numba).

    Args:
        mech: The mechanism.
        torque: T [N m].
        rack_force: External rack force [N] (external load mode).
        delta1: Preload [m].
    """
    proj = mech.projection
    inv_m = 1.0 / np.diag(mech.mass_matrix)
    delta = mech.preloads(delta1)
    b = np.array(mech.backlash)
    c = np.array(mech.damping)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        q, qd = y[:4], y[4:]
        x, xd = proj @ q, proj @ qd
        k = mech.stiffness_at(q)
        zeta = delta + x
        f = np.where(zeta > 0, zeta, np.where(zeta > -b, 0.0, zeta + b))  # Eq. 5
        touching = (zeta > 0) | (zeta <= -b)
        damp = c * xd if mech.damping_when_separated else np.where(touching, c * xd, 0.0)
        force = k * f + damp
        if mech.load_mode == LoadMode.CONSTANT_SPEED:
            f_rack = -torque / mech.radii[0]
        else:
            v = qd[3]
            f_rack = rack_force - mech.viscous * v - mech.coulomb * np.tanh(v / mech.coulomb_velocity)
        if mech.travel_limits:
            lo, hi = mech.travel
            if q[3] > hi:
                f_rack -= mech.stop_stiffness * (q[3] - hi) + mech.stop_damping * qd[3]
            elif q[3] < lo:
                f_rack -= mech.stop_stiffness * (q[3] - lo) + mech.stop_damping * qd[3]
        load = np.array([torque, 0.0, 0.0, f_rack])
        return np.concatenate([qd, inv_m * (load - proj.T @ force)])

    return rhs


def reference_solution(
    mech: Mechanism,
    y0: np.ndarray,
    times: np.ndarray,
    *,
    torque: float,
    rack_force: float = 0.0,
    delta1: float,
    method: str = 'DOP853',
    rtol: float = 1e-10,
    atol: float = 1e-16,
    max_step: float = np.inf,
) -> ReferenceSolution:
    """Integrate the model with scipy ``solve_ivp`` and sample it at ``times``.

    Args:
        mech: The mechanism.
        y0: Initial state (8,).
        times: Increasing sample times [s], the first is the start.
        torque: T [N m], constant.
        rack_force: External rack force [N], constant.
        delta1: Preload [m], constant.
        method: A ``solve_ivp`` method ('DOP853', 'Radau', 'RK45', ...).
        rtol: Relative tolerance.
        atol: Absolute tolerance (angles and metres alike: keep it tiny).
        max_step: Longest step [s].

    Returns:
        The samples.

    Raises:
        RuntimeError: When the solver fails.
    """
    times = np.asarray(times, dtype=float)
    sol = solve_ivp(
        right_hand_side(mech, torque, rack_force, delta1),
        (times[0], times[-1]), np.asarray(y0, dtype=float), method=method, t_eval=times,
        rtol=rtol, atol=atol, max_step=max_step,
    )
    if not sol.success:
        raise RuntimeError(f'solve_ivp failed: {sol.message}')
    state = sol.y.T
    return ReferenceSolution(sol.t, state, state[:, 3] - mech.radii[0] * state[:, 0], int(sol.nfev))
