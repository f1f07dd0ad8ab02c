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


def exponential_tables(mech: Mechanism, h: float, cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Tabulate the exact step over one mesh cycle.

    Args:
        mech: The mechanism.
        h: Time step [s].
        cells: Intervals G over a mesh cycle (G + 1 rolls, the last = the first).

    Returns:
        ``(phi, gamma)``: arrays (G + 1, 8, 8) and (G + 1, 8, 3), the state
        transition and the response to (T [N m], F_rack [N], delta1 [m]).
    """
    u = np.arange(cells + 1) / cells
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
    aug = np.zeros((cells + 1, 11, 11))
    aug[:, :4, 4:8] = np.eye(4)
    aug[:, 4:8, :4] = -inv_m[:, None] * np.einsum('ji,nj,jk->nik', proj, k, proj)
    aug[:, 4:8, 4:8] = -inv_m[:, None] * damping
    aug[:, 4:8, 8] = inv_m * b_torque
    aug[:, 4:8, 9] = inv_m * b_force
    aug[:, 4:8, 10] = -inv_m * ((k * delta_unit) @ proj)
    step = expm(aug * h)
    return np.ascontiguousarray(step[:, :8, :8]), np.ascontiguousarray(step[:, :8, 8:11])
