"""Single tooth-pair stiffness of involute spur gears by the potential-energy method.

The tooth is a cantilever of varying section on the gear body. A unit normal
force F acting along the line of action at the contact point is split into a
bending/shear component F_b = F cos(alpha_1) (perpendicular to the tooth
centre line) and a compressive component F_a = F sin(alpha_1), where alpha_1
is the angle between the force and the normal to the centre line. The strain
energies U = F^2 / (2 k) of bending, shear and axial compression give the
compliances 1/k_b, 1/k_s, 1/k_a; the Hertzian contact and the
fillet-foundation (gear body) deflection add in series:

    1/k_pair = 1/k_h + sum over both teeth (1/k_b + 1/k_s + 1/k_a + 1/k_f)

Involute part (Yang & Lin 1987; Tian 2004; Chaari et
al. 2009), integration variable alpha from -alpha_1 (contact point) to
alpha_2 (base circle), half thickness h = r_b [sin a + (alpha_2 - a) cos a],
dx = r_b (alpha_2 - a) cos a da:

    1/k_b = int 3 {1 + cos a1 [(a2 - a) sin a - cos a]}^2 (a2 - a) cos a
                / (2 E L [sin a + (a2 - a) cos a]^3) da
    1/k_s = int 1.2 (1 + nu) (a2 - a) cos a cos^2 a1 / (E L [sin a + (a2 - a) cos a]) da
    1/k_a = int (a2 - a) cos a sin^2 a1 / (2 E L [sin a + (a2 - a) cos a]) da

The contact point of the involute at roll angle s/r_b has
alpha_1 = s / r_b - alpha_2 (its pressure angle alpha_k satisfies
tan alpha_k = s / r_b and the polar half angle is alpha_2 - inv alpha_k).

Root circle inside the base circle (Chen & Shao 2011; Wan et al.
2014): between the root circle and the base circle the flank is modelled as
straight, of constant half thickness h_b = r_b sin(alpha_2), from
x_r = sqrt(r_f^2 - h_b^2) to x_b = r_b cos(alpha_2) on the centre line. With
the bending moment M(x) = F [cos a1 (x_c - x) - sin a1 h_c] (x_c, h_c: the
contact point) the beam integrals are closed form:

    1/k_b,straight = 3 [A(x_r)^3 - A(x_b)^3] / (2 E L h_b^3 * 3 cos a1),
        A(x) = cos a1 (x_c - x) - sin a1 h_c
    1/k_s,straight = 1.2 (1 + nu) cos^2 a1 (x_b - x_r) / (E L h_b)
    1/k_a,straight = sin^2 a1 (x_b - x_r) / (2 E L h_b)

If the root circle lies outside the base circle, the involute integrals
stop at the root circle instead (alpha = alpha_2 - sqrt((r_f/r_b)^2 - 1)).

The fillet foundation term is that of Sainsot, Velex & Duverger (2004), their
formula and table of coefficients (see :func:`fillet_foundation_compliance`). E is used as is
(plane stress, as in Tian 2004); the Hertzian stiffness is the
load-independent closed form of Yang & Sun (1985),
k_h = pi E L / (4 (1 - nu^2)) for equal materials.

References:
    Yang, D.C.H., Lin, J.Y. (1987) Hertzian damping, tooth friction and
    bending elasticity in gear impact dynamics. J. Mech. Trans. Autom. Des.
    109:189-196.
    Yang, D.C.H., Sun, Z.S. (1985) A rotary model for spur gear dynamics.
    J. Mech. Trans. Autom. Des. 107:529-535.
    Tian, X. (2004) Dynamic simulation for system response of gearbox
    including localized gear faults. MSc thesis, University of Alberta.
    Sainsot, P., Velex, P., Duverger, O. (2004) Contribution of gear body to
    tooth deflections -- a new bidimensional analytical formula. J. Mech.
    Des. 126:748-752.
    Chen, Z., Shao, Y. (2011) Dynamic simulation of spur gear with tooth root
    crack propagating along tooth width and crack depth. Eng. Fail. Anal.
    18:2149-2164.
    Wan, Z., Cao, H., Zi, Y., He, W., He, Z. (2014) An improved time-varying
    mesh stiffness algorithm and dynamic modeling of gear-rotor system with
    tooth root crack. Eng. Fail. Anal. 42:157-177.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import quad_vec

from antibacklash_ros.model.geometry.involute import SpurGear, tooth_geometry
from antibacklash_ros.model.geometry.validation import check_range

#: Sainsot et al. (2004), table of coefficients A_i..F_i of
#: X_i*(h_fi, theta_f) = A_i/theta_f^2 + B_i h_fi^2 + C_i h_fi/theta_f + D_i/theta_f
#: + E_i h_fi + F_i, rows L*, M*, P*, Q*.
SAINSOT_COEFFICIENTS = np.array([
    # A_i         B_i          C_i          D_i          E_i      F_i
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],   # L*
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],   # M*
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],    # P*
    [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],  # Q*
])

#: h_fi = r_f / r_int used when no bore is given (bore_diameter = 0). In the model of
#: Sainsot et al. the body deflection is measured against a rigid bore (the shaft seat),
#: so a "solid" gear still needs an r_int: the formula's h_fi^2 terms make the compliance
#: grow without bound as r_int -> 0. 3.0 stands for a shaft of a third of the root
#: diameter (14.3 mm for the paper's 43 mm root-diameter pinion); give the real bore
#: when it is known.
SOLID_GEAR_HFI = 3.0

#: Shear correction factor of a rectangular section (Tian 2004).
SHEAR_FACTOR = 1.2


@dataclass(frozen=True)
class ToothCompliance:
    """Compliances of one tooth for a unit load at each contact point [m/N].

    Attributes:
        load_angle: alpha_1, angle of the load with the normal to the tooth
            centre line, at each contact point [rad].
        bending: 1/k_b [m/N].
        shear: 1/k_s [m/N].
        axial: 1/k_a [m/N].
        foundation: 1/k_f, fillet foundation (gear body) [m/N].
    """

    load_angle: NDArray[np.float64]
    bending: NDArray[np.float64]
    shear: NDArray[np.float64]
    axial: NDArray[np.float64]
    foundation: NDArray[np.float64]

    @property
    def total(self) -> NDArray[np.float64]:
        """Sum of the four compliances of the tooth [m/N]."""
        return self.bending + self.shear + self.axial + self.foundation


def hertz_stiffness(
    face_width: float,
    youngs_modulus_a: float,
    poisson_ratio_a: float,
    youngs_modulus_b: float | None = None,
    poisson_ratio_b: float | None = None,
) -> float:
    """Load-independent Hertzian contact stiffness of a line contact [N/m].

    k_h = pi L / (2 [(1 - nu_a^2)/E_a + (1 - nu_b^2)/E_b]), which for equal
    materials is the closed form k_h = pi E L / (4 (1 - nu^2)) of Yang & Sun
    (1985) (also Tian 2004).

    Args:
        face_width: Contact length L [m].
        youngs_modulus_a: E of body a [Pa].
        poisson_ratio_a: nu of body a [-].
        youngs_modulus_b: E of body b [Pa]; defaults to body a.
        poisson_ratio_b: nu of body b [-]; defaults to body a.

    Returns:
        k_h [N/m].

    Example:
        >>> round(hertz_stiffness(0.02, 2.06e11, 0.3) / 1e9, 4)
        3.5559
    """
    check_range('face_width', face_width, 0.0, None, low_inclusive=False, unit='m')
    e_a = check_range('youngs_modulus_a', youngs_modulus_a, 0.0, None, low_inclusive=False)
    nu_a = check_range('poisson_ratio_a', poisson_ratio_a, 0.0, 0.5, high_inclusive=False)
    e_b = e_a if youngs_modulus_b is None else check_range(
        'youngs_modulus_b', youngs_modulus_b, 0.0, None, low_inclusive=False)
    nu_b = nu_a if poisson_ratio_b is None else check_range(
        'poisson_ratio_b', poisson_ratio_b, 0.0, 0.5, high_inclusive=False)
    return math.pi * face_width / (2.0 * ((1.0 - nu_a ** 2) / e_a + (1.0 - nu_b ** 2) / e_b))


def fillet_foundation_compliance(
    load_angle: ArrayLike,
    u_f: ArrayLike,
    s_f: float,
    theta_f: float,
    h_fi: float,
    youngs_modulus: float,
    face_width: float,
) -> NDArray[np.float64]:
    """Fillet-foundation (gear body) compliance of Sainsot et al. (2004) [m/N].

    1/k_f = cos^2(alpha_m)/(E L) {L* (u_f/S_f)^2 + M* (u_f/S_f) + P* (1 + Q* tan^2 alpha_m)}
    (Sainsot, Velex & Duverger 2004), with L*, M*, P*, Q* the
    fitted polynomials in h_fi = r_f / r_int and theta_f [rad]
    (:data:`SAINSOT_COEFFICIENTS`).

    Args:
        load_angle: alpha_m, angle of the load with the normal to the tooth
            centre line [rad].
        u_f: Distance along the centre line from the root circle to the point
            where the line of action crosses the centre line [m].
        s_f: Tooth root thickness on the root circle, S_f = 2 r_f theta_f [m].
        theta_f: Half angle subtended by the tooth root on the root circle [rad].
        h_fi: r_f / r_int [-] (the fit of Sainsot et al. covers gears with a
            bore; values far outside about 1.4-7 are an extrapolation).
        youngs_modulus: E [Pa].
        face_width: L [m].

    Returns:
        1/k_f for each load angle [m/N].
    """
    alpha_m = np.asarray(load_angle, dtype=float)
    u = np.asarray(u_f, dtype=float)
    variables = np.array([1.0 / theta_f ** 2, h_fi ** 2, h_fi / theta_f, 1.0 / theta_f, h_fi, 1.0])
    l_star, m_star, p_star, q_star = SAINSOT_COEFFICIENTS @ variables
    ratio = u / s_f
    return np.cos(alpha_m) ** 2 / (youngs_modulus * face_width) * (
        l_star * ratio ** 2 + m_star * ratio + p_star * (1.0 + q_star * np.tan(alpha_m) ** 2))


def load_angle_at(gear: SpurGear, path_position: ArrayLike) -> NDArray[np.float64]:
    """alpha_1 = s / r_b - alpha_2 for contact at distance s from the gear's own T point.

    Args:
        gear: The gear.
        path_position: Distance s along the line of action from the tangency
            point with this gear's base circle [m].

    Returns:
        alpha_1 [rad].
    """
    g = tooth_geometry(gear, warn=False)
    return np.asarray(path_position, dtype=float) / g.base_radius - g.base_half_angle


def gear_tooth_compliance(gear: SpurGear, path_position: ArrayLike) -> ToothCompliance:
    """Bending, shear, axial and fillet-foundation compliance of one gear tooth.

    Args:
        gear: The gear.
        path_position: Distance s along the line of action from the tangency
            point with this gear's base circle to the contact point [m];
            0 <= s <= sqrt(r_a^2 - r_b^2).

    Returns:
        The compliances at each contact point (formulas in the module docstring).

    Raises:
        ValueError: If a contact point lies outside the involute of the tooth.
    """
    g = tooth_geometry(gear, warn=False)
    s = np.atleast_1d(np.asarray(path_position, dtype=float))
    s_tip = math.sqrt(g.tip_radius ** 2 - g.base_radius ** 2)
    s_root = math.sqrt(max(g.root_radius ** 2 - g.base_radius ** 2, 0.0))
    tol = 1e-9 * g.tip_radius
    bad = (s < s_root - tol) | (s > s_tip + tol)
    if np.any(bad):
        raise ValueError(f'path_position = {float(s[bad][0])!r} is outside the allowed range '
                         f'[{s_root:g}, {s_tip:g}] m (the involute of the tooth)')
    s = np.clip(s, s_root, s_tip)
    e_mod = gear.youngs_modulus
    width = gear.face_width
    nu = gear.poisson_ratio
    rb = g.base_radius
    a2 = g.base_half_angle
    a1 = s / rb - a2
    cos1 = np.cos(a1)
    sin1 = np.sin(a1)
    # integration end on the root side: the base circle, or the root circle if above it
    a_root = a2 - s_root / rb

    def integrand(t: float) -> NDArray[np.float64]:
        # alpha runs from -a1 (t = 0) to a_root (t = 1); dalpha = (a_root + a1) dt
        span = a_root + a1
        a = -a1 + span * t
        lever = a2 - a
        half = np.sin(a) + lever * np.cos(a)  # h / r_b
        dx = lever * np.cos(a) * span  # (dx / r_b) / dt
        bend = 3.0 * (1.0 + cos1 * (lever * np.sin(a) - np.cos(a))) ** 2 * dx / (2.0 * half ** 3)
        shear = SHEAR_FACTOR * (1.0 + nu) * cos1 ** 2 * dx / half
        axial = sin1 ** 2 * dx / (2.0 * half)
        return np.stack([bend, shear, axial])

    integral, _ = quad_vec(integrand, 0.0, 1.0, epsrel=1e-10, epsabs=0.0)
    bending = integral[0] / (e_mod * width)
    shear = integral[1] / (e_mod * width)
    axial = integral[2] / (e_mod * width)

    # contact point on the centre line frame: x_c (along), h_c (half thickness)
    x_c = rb * (cos1 + (a1 + a2) * np.sin(a1))
    h_c = rb * ((a1 + a2) * cos1 - sin1)
    if g.root_inside_base:
        # straight flank between root and base circle (Chen & Shao 2011)
        h_b = g.base_half_thickness
        x_b = rb * math.cos(a2)
        x_r = math.sqrt(g.root_radius ** 2 - h_b ** 2)
        length = x_b - x_r

        def arm(x: float) -> NDArray[np.float64]:
            return cos1 * (x_c - x) - sin1 * h_c

        bending = bending + (arm(x_r) ** 3 - arm(x_b) ** 3) / (
            2.0 * e_mod * width * h_b ** 3 * cos1)
        shear = shear + SHEAR_FACTOR * (1.0 + nu) * cos1 ** 2 * length / (e_mod * width * h_b)
        axial = axial + sin1 ** 2 * length / (2.0 * e_mod * width * h_b)
        theta_f = math.asin(h_b / g.root_radius)
    else:
        alpha_f = math.acos(rb / g.root_radius)
        theta_f = a2 - (math.tan(alpha_f) - alpha_f)

    # fillet foundation (Sainsot et al. 2004)
    r_f = g.root_radius
    r_int = 0.5 * gear.bore_diameter
    h_fi = r_f / r_int if r_int > 0.0 else SOLID_GEAR_HFI
    u_f = x_c - h_c * np.tan(a1) - r_f
    foundation = fillet_foundation_compliance(a1, u_f, 2.0 * r_f * theta_f, theta_f, h_fi,
                                              e_mod, width)
    return ToothCompliance(load_angle=a1, bending=bending, shear=shear, axial=axial,
                           foundation=foundation)
