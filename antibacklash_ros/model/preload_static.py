"""Static mesh deflections and the static minimum preload, in closed form.

With constant stiffness (the mean k̄p of meshes 12, 13 and k̄r of meshes 24, 34),
full contact and the paper's constant-speed load ``F_rack = -T / R`` (the rigid
body does not accelerate), body equilibrium gives the mesh forces
(``shared/MODEL.md``, "Closed-form checks")::

    F12 = F24 = F0 - T / (2 R)        F13 = F34 = F0 + T / (2 R)

and the load part of the mesh deflections::

    x12 = -T / (2 R k̄p)   x13 = +T / (2 R k̄p)   x24 = -T / (2 R k̄r)   x34 = +T / (2 R k̄r)
    TE  = x24 + x12 = -T / (2 R) (1 / k̄p + 1 / k̄r)                       # Eq. 6

The preload part: the four preload compressions ``delta_ij`` must satisfy the loop
compatibility ``x12 + x13 + x24 + x34 = 0`` (Eq. 1), so the mesh forces they cause
are all equal, ``F0 = lambda``, with ``sum_ij (F0 / k̄_ij - delta_ij) = 0``::

    F0 = (delta12 + delta13 + delta24 + delta34) / (1/k̄12 + 1/k̄13 + 1/k̄24 + 1/k̄34)

and the effective compression of mesh ij is ``F0 / k̄_ij``. With the force-balance
preload ``delta2 = delta1 k̄p / k̄r`` (MODEL.md) this is ``delta_ij`` itself
(``F0 = k̄p delta1``, no deflection at T = 0); with the paper's printed ratio
``delta2 = delta1 k̄r / k̄p`` the preload moves the meshes (``x != 0`` at T = 0).

A mesh stays in contact while ``F0 / k̄_ij + x_ij > 0``, i.e. while its force is
positive. Both lightly loaded meshes (12 and 24) lose contact together when
``F0 = |T| / (2 R)``, so the static minimum preload is::

    delta1_min = |T| / (2 R F0(delta1 = 1))

which for the force-balance preload is ``|T| / (2 R k̄p)``, the larger (here: the
equal) of the pinion-pinion condition ``delta1 > |T| / (2 R k̄p)`` and the
rack-pinion condition ``delta2 > |T| / (2 R k̄r)`` expressed in ``delta1``.
For T = 24 N m, R = 24 mm, k̄p = 4.48e8 N/m this is 1.116 µm, the paper's
"1.1 µm pertained to pinion-pinion teeth".
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from antibacklash_ros.model.mechanism import Mechanism

__all__ = [
    'static_mesh_deflections',
    'static_min_preload',
    'static_transmission_error',
    'preload_force_per_delta1',
]


def _check_symmetric(mech: Mechanism) -> tuple[float, float, float]:
    """Return R, k̄p, k̄r; raise when the closed form does not apply."""
    r1, r2, r3 = mech.radii
    k12, k13, k24, k34 = mech.mean_stiffness
    if not (math.isclose(r1, r2, rel_tol=1e-12) and math.isclose(r1, r3, rel_tol=1e-12)):
        raise ValueError(f'radii {mech.radii}: the closed form needs R1 = R2 = R3')
    if not (math.isclose(k12, k13, rel_tol=1e-9) and math.isclose(k24, k34, rel_tol=1e-9)):
        raise ValueError(
            f'mean stiffness {mech.mean_stiffness}: the closed form needs k12 = k13 and k24 = k34'
        )
    return r1, k12, k24


def preload_force_per_delta1(mech: Mechanism) -> float:
    """Mesh force F0 that a preload delta1 = 1 m causes in all four meshes [N/m].

    ``F0 = sum(delta_ij) / sum(1 / k̄_ij)`` (loop compatibility, Eq. 1); equal to
    k̄12 for the force-balance preload ratio.

    Args:
        mech: The mechanism (mean stiffness and preload ratio are used).

    Returns:
        F0 per metre of delta1 [N/m].
    """
    d = mech.preloads(1.0)
    return float(np.sum(d) / np.sum(1.0 / np.asarray(mech.mean_stiffness)))


def static_mesh_deflections(mech: Mechanism, torque: float, delta1: float = 0.0) -> np.ndarray:
    """Static mesh deflections x12, x13, x24, x34 under a torque, full contact [m].

    The paper's constant-speed load (``F_rack = -T / R``), mean stiffness, closed
    form of MODEL.md. ``delta1 = 0`` gives the load part alone, which is the
    paper's Eq. 9 (its magnitudes {1.115, 1.115, 0.88, 0.88} µm at 24 N m).

    Args:
        mech: The mechanism (R1 = R2 = R3, k12 = k13, k24 = k34).
        torque: Input torque T [N m].
        delta1: Preload delta1 [m]; adds the deflection a preload that is not
            force-balanced causes (zero for the force-balance ratio).

    Returns:
        Array (4,) [m].

    Raises:
        ValueError: When the mechanism is not symmetric.
    """
    radius, k_p, k_r = _check_symmetric(mech)
    half = torque / (2.0 * radius)  # T / (2R) [N]
    load = np.array([-half / k_p, half / k_p, -half / k_r, half / k_r])
    if delta1 == 0.0:
        return load
    k = np.asarray(mech.mean_stiffness)
    return load + delta1 * (preload_force_per_delta1(mech) / k - mech.preloads(1.0))


def static_transmission_error(mech: Mechanism, torque: float) -> float:
    """Static total transmission error TE = x24 + x12 = -T/(2R) (1/k̄p + 1/k̄r) [m] (Eq. 6)."""
    x = static_mesh_deflections(mech, torque)
    return float(x[0] + x[2])


def static_min_preload(mech: Mechanism, torque: float) -> float:
    """Smallest delta1 that keeps all four meshes in contact statically [m].

    ``delta1_min = |T| / (2 R F0(delta1 = 1))``; for the force-balance preload
    ``|T| / (2 R k̄p)``, the larger of ``delta1 > |T|/(2 R k̄p)`` and
    ``delta2 = ratio delta1 > |T|/(2 R k̄r)`` (they coincide). Linear in |T|,
    even in T.

    Args:
        mech: The mechanism (R1 = R2 = R3, k12 = k13, k24 = k34).
        torque: Input torque T [N m].

    Returns:
        delta1_min [m].
    """
    radius, _, _ = _check_symmetric(mech)
    return abs(torque) / (2.0 * radius * preload_force_per_delta1(mech))
