"""Compliance of a straight-sided rack tooth by the potential-energy method.

Derivation. The rack tooth is a trapezoid: a cantilever of face width L whose
half thickness falls linearly from h_0 at the root line to the tip,

    h(y) = h_0 - y tan(alpha),   h_0 = pi m / 4 + h_f* m tan(alpha),

with y the height above the root line. The flanks are straight, so the
normal to the flank, and with it the load, keeps one direction: it makes the
angle alpha (the pressure angle) with the rack datum line whatever the
contact height. A unit normal force at height y_c (half thickness
h_c = h(y_c)) splits into F_b = cos(alpha) across the tooth and a
compressive F_a = sin(alpha) along it, and the bending moment at height y is
(same sign convention as Tian 2004 for the gear tooth)

    M(y) = cos(alpha) (y_c - y) - sin(alpha) h_c.

With I = 2 h^3 L / 3, A = 2 h L, G = E / (2 (1 + nu)) and U = F^2/(2k):

    1/k_b = int_0^y_c M^2 / (E I) dy,
    1/k_s = int_0^y_c 1.2 cos^2(alpha) / (G A) dy,
    1/k_a = int_0^y_c sin^2(alpha) / (E A) dy.

Substituting h for y (dy = -dh / t with t = tan(alpha), y_c - y = (h - h_c)/t)
turns the moment into M = (cos^2(alpha) h - h_c) / sin(alpha), and the
integrals are elementary (c = cos alpha, s = sin alpha):

    1/k_b = 3 / (2 E L s^2 t) [c^4 ln(h_0/h_c) - 2 c^2 h_c (1/h_c - 1/h_0)
                               + (h_c^2 / 2)(1/h_c^2 - 1/h_0^2)]
    1/k_s = 1.2 (1 + nu) c^2 ln(h_0/h_c) / (E L t)
    1/k_a = s^2 ln(h_0/h_c) / (2 E L t)

These are the limits of the gear-tooth integrals of
:mod:`~antibacklash_ros.model.geometry.potential_energy` for a tooth of
straight flanks and constant load angle alpha_1 = alpha.

Foundation term. The Sainsot, Velex & Duverger (2004) formula is a fit for
gear bodies with a bore (its variables are theta_f = S_f / (2 r_f) and
h_fi = r_f / r_int); for a rack r_f is infinite, theta_f -> 0 and its
1/theta_f^2 terms diverge, so it has no rack limit. The rack body of the
paper is deep (32 mm rack, 4.5 mm teeth: 27.5 mm of body, about 6 tooth
heights) and is supported along its length, so its bending is negligible.
By default (:attr:`RackFoundation.RIGID`) the rack body is therefore taken
as rigid; this omits the local elastic yielding of the body at the tooth
root and makes the rack tooth somewhat too stiff. As an upper bound on that
omission, :attr:`RackFoundation.MATING_PINION` gives the rack tooth the
fillet-foundation compliance of the mating pinion tooth at the same contact.

References:
    Tian, X. (2004) MSc thesis, University of Alberta (gear-tooth energies).
    Timoshenko, S., Gere, J. (1972) Mechanics of Materials: strain energy
    of a cantilever (shear factor 1.2 for a rectangle).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from antibacklash_ros.model.geometry.involute import Rack
from antibacklash_ros.model.geometry.potential_energy import SHEAR_FACTOR


class RackFoundation(enum.Enum):
    """How the foundation (rack body) compliance of a rack tooth is modelled."""

    #: Rigid rack body: 1/k_f = 0.
    RIGID = 'rigid'
    #: The fillet-foundation compliance of the mating pinion tooth (upper estimate).
    MATING_PINION = 'mating_pinion'


@dataclass(frozen=True)
class RackToothCompliance:
    """Compliances of one rack tooth for a unit normal load [m/N].

    Attributes:
        contact_height: Height of the contact above the rack root line [m].
        bending: 1/k_b [m/N].
        shear: 1/k_s [m/N].
        axial: 1/k_a [m/N].
    """

    contact_height: NDArray[np.float64]
    bending: NDArray[np.float64]
    shear: NDArray[np.float64]
    axial: NDArray[np.float64]

    @property
    def total(self) -> NDArray[np.float64]:
        """Bending + shear + axial compliance [m/N]."""
        return self.bending + self.shear + self.axial


def rack_tooth_compliance(rack: Rack, contact_height: ArrayLike) -> RackToothCompliance:
    """Bending, shear and axial compliance of a rack tooth (closed form above).

    Args:
        rack: The rack.
        contact_height: Height y_c of the contact point above the root line [m],
            0 <= y_c <= (h_a* + h_f*) m.

    Returns:
        The compliances at each contact height.

    Raises:
        ValueError: If a contact height is outside the tooth.
    """
    y_c = np.atleast_1d(np.asarray(contact_height, dtype=float))
    top = rack.tooth_height
    tol = 1e-9 * top
    bad = (y_c < -tol) | (y_c > top + tol)
    if np.any(bad):
        raise ValueError(f'contact_height = {float(y_c[bad][0])!r} is outside the allowed range '
                         f'[0, {top:g}] m')
    y_c = np.clip(y_c, 0.0, top)
    alpha = rack.pressure_angle
    c, s, t = math.cos(alpha), math.sin(alpha), math.tan(alpha)
    e_l = rack.youngs_modulus * rack.face_width
    h0 = rack.root_half_thickness
    h_c = h0 - y_c * t
    log_ratio = np.log(h0 / h_c)
    bending = 3.0 / (2.0 * e_l * s ** 2 * t) * (
        c ** 4 * log_ratio - 2.0 * c ** 2 * h_c * (1.0 / h_c - 1.0 / h0)
        + 0.5 * h_c ** 2 * (1.0 / h_c ** 2 - 1.0 / h0 ** 2))
    shear = SHEAR_FACTOR * (1.0 + rack.poisson_ratio) * c ** 2 * log_ratio / (e_l * t)
    axial = s ** 2 * log_ratio / (2.0 * e_l * t)
    return RackToothCompliance(contact_height=y_c, bending=bending, shear=shear, axial=axial)
