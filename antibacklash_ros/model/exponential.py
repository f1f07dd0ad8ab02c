"""Exponential steps: the linear regime of the model integrated exactly.

While all four meshes are in contact (the antibacklash mechanism's normal
state) and the load is linear (constant-speed case, or external force with
viscous friction), the equations of motion are linear with a stiffness that
depends only on the roll, i.e. on the rigid-body coordinate (mechanism.py):

    y' = A(u) y + B(u) [T, F_rack, delta1],   y = [q, q'],
    A = [[0, I], [-M^-1 P^T K(u) P, -M^-1 (P^T C P + C_v)]]
    B = [[0], [M^-1 b_T, M^-1 e_x, -M^-1 P^T K(u) delta_unit]]

from M q'' = -P^T (K (delta + P q) + C P q') + Q (MODEL.md). Over one step h
the stiffness is frozen at the mid-step roll (the exponential midpoint rule)
and the step is exact for it: [y_{n+1}; u] = expm(h [[A, B], [0, 0]]) [y_n; u].
The matrices are tabulated at G + 1 rolls over a mesh cycle and interpolated
linearly. The elastic modes (10-19 kHz) are then followed exactly whatever the
step, which is what lets the step grow far beyond what RK4 allows at the same
accuracy. Outside that regime (a mesh separated, Coulomb friction, an end stop
near) the kernel takes RK4 substeps instead.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import expm

from antibacklash_ros.model.mechanism import LoadMode

if TYPE_CHECKING:
    from antibacklash_ros.model.mechanism import Mechanism


def augmented_matrices(mech: Mechanism, fraction: np.ndarray) -> np.ndarray:
    """The matrices [[A, B], [0, 0]] (n, 11, 11) at mesh-cycle fractions ``fraction``."""
    u = np.asarray(fraction, dtype=float).ravel()
    k = np.stack([mech.splines[i](u + mech.phases[i]) for i in range(4)], axis=-1)
    proj = mech.projection
    inv_m = 1.0 / np.diag(mech.mass_matrix)
    damping = proj.T @ np.diag(mech.damping) @ proj
    external = mech.load_mode == LoadMode.EXTERNAL
    if external:
        damping = damping + np.diag([0.0, 0.0, 0.0, mech.viscous])
    b_torque = np.array([1.0, 0.0, 0.0, 0.0 if external else -1.0 / mech.radii[0]])
    b_force = np.array([0.0, 0.0, 0.0, 1.0 if external else 0.0])
    delta_unit = np.array([1.0, 1.0, mech.preload_ratio, mech.preload_ratio])
    aug = np.zeros((u.size, 11, 11))
    aug[:, :4, 4:8] = np.eye(4)
    aug[:, 4:8, :4] = -inv_m[:, None] * np.einsum('ji,nj,jk->nik', proj, k, proj)
    aug[:, 4:8, 4:8] = -inv_m[:, None] * damping
    aug[:, 4:8, 8] = inv_m * b_torque
    aug[:, 4:8, 9] = inv_m * b_force
    aug[:, 4:8, 10] = -inv_m * ((k * delta_unit) @ proj)
    return aug


def _flatten(step: np.ndarray) -> np.ndarray:
    """[Phi | Gamma] of step matrices (n, 11, 11) as (n, 88), column-major (kernel layout)."""
    return np.ascontiguousarray(step[:, :8, :11].transpose(0, 2, 1).reshape(step.shape[0], 88))


def frozen_step_table(mech: Mechanism, h: float, cells: int) -> np.ndarray:
    """Exact steps of ``h`` seconds with the stiffness frozen, at G + 1 rolls of a cycle.

    Args:
        mech: The mechanism.
        h: Time step [s] (may be negative: the composition uses a backward step).
        cells: Intervals G over a mesh cycle (G + 1 rolls, the last = the first).

    Returns:
        Array (G + 1, 88): [Phi | Gamma] column by column, the state transition
        and the response to (T [N m], F_rack [N], delta1 [m]).
    """
    u = np.arange(cells + 1) / cells
    return _flatten(expm(augmented_matrices(mech, u) * h))


def rolling_step_table(mech: Mechanism, h: float, speed: float, cells: int,
                       substeps: int = 8, start: float = 0.0) -> np.ndarray:
    """Exact steps of ``h`` seconds while the roll advances at a constant speed.

    In the constant-speed load case the rigid-body coordinate is not forced, so
    the roll advances exactly as ``u(t) = u0 + speed t / p``: the model is then a
    linear time-periodic system whose step from roll ``u0`` depends on ``u0``
    only. The step is the product of ``substeps`` exponential midpoint steps
    (error ~ (h / substeps)^2, far below the interpolation in u0).

    Args:
        mech: The mechanism (constant-speed load).
        h: Time step [s].
        speed: Rigid-body speed dr/dt [m/s].
        cells: Intervals G over a mesh cycle.
        substeps: Midpoint steps per step.
        start: Roll of the first row [cycles].

    Returns:
        Array (G + 1, 88) as :func:`frozen_step_table`, indexed by the roll at
        the start of the step: row j at ``start + j / G``.
    """
    u0 = start + np.arange(cells + 1) / cells
    dt = h / substeps
    du = speed * dt / mech.circular_pitch
    step = np.broadcast_to(np.eye(11), (cells + 1, 11, 11)).copy()
    for m in range(substeps):
        sub = expm(augmented_matrices(mech, u0 + (m + 0.5) * du) * dt)
        step = np.matmul(sub, step)
    return _flatten(step)
