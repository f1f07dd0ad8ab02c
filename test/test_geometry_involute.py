"""Tests of the involute tooth geometry, undercut check and contact ratio."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from antibacklash_ros.model.geometry import (
    ContactLimit,
    GeometryWarning,
    Rack,
    SpurGear,
    gear_mesh_geometry,
    inverse_involute,
    involute,
    rack_mesh_geometry,
    tooth_geometry,
)

DEG = math.pi / 180.0

pytestmark = pytest.mark.filterwarnings(
    'ignore::antibacklash_ros.model.geometry.involute.GeometryWarning')


def test_involute_function_table_value():
    """inv(20 deg) = 0.014904 and inv(14.5 deg) = 0.005545 (printed involute tables)."""
    assert involute(20.0 * DEG) == pytest.approx(0.014904, abs=1e-6)
    assert involute(14.5 * DEG) == pytest.approx(0.005545, abs=1e-6)


@pytest.mark.parametrize('angle_deg', [5.0, 14.5, 20.0, 25.0, 35.0])
def test_inverse_involute_round_trip(angle_deg):
    assert inverse_involute(involute(angle_deg * DEG)) == pytest.approx(angle_deg * DEG,
                                                                          rel=1e-12)


@pytest.mark.parametrize(('z', 'm', 'alpha_deg', 'x', 'ha', 'hf'), [
    (24, 0.002, 14.5, 0.0, 1.0, 1.25),
    (40, 0.003, 20.0, 0.3, 1.0, 1.25),
    (17, 0.001, 25.0, -0.2, 1.0, 1.4),
])
def test_radii_closed_forms(z, m, alpha_deg, x, ha, hf):
    """Pitch, base, tip, root radii and base pitch (ISO 21771 defining formulas)."""
    g = tooth_geometry(SpurGear(z, m, alpha_deg * DEG, 0.01, addendum_coefficient=ha,
                                dedendum_coefficient=hf, profile_shift=x))
    r = m * z / 2.0
    assert g.pitch_radius == pytest.approx(r)
    assert g.base_radius == pytest.approx(r * math.cos(alpha_deg * DEG))
    assert g.tip_radius == pytest.approx(r + (ha + x) * m)
    assert g.root_radius == pytest.approx(r - (hf - x) * m)
    assert g.base_pitch == pytest.approx(math.pi * m * math.cos(alpha_deg * DEG))


def test_paper_pinion_dimensions():
    """Table 1 of the paper: z = 24, m = 2 mm gives the stated 48 mm pitch diameter."""
    g = tooth_geometry(SpurGear(24, 0.002, 14.5 * DEG, 0.02))
    assert 2.0 * g.pitch_radius == pytest.approx(0.048)
    assert g.root_inside_base  # 21.5 mm root < 23.24 mm base radius


def test_undercut_limit_and_warning():
    """z_min = 2/sin^2(alpha): about 32 at 14.5 deg and 17.1 at 20 deg (Maitra 1994;
    the classical 32-tooth limit of the 14.5 deg full-depth system)."""
    with pytest.warns(GeometryWarning, match='undercut'):
        g = tooth_geometry(SpurGear(24, 0.002, 14.5 * DEG, 0.02))
    assert g.undercut
    assert g.minimum_teeth_without_undercut == pytest.approx(2.0 / math.sin(14.5 * DEG) ** 2)
    assert g.minimum_teeth_without_undercut == pytest.approx(31.9, abs=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        ok = tooth_geometry(SpurGear(18, 0.002, 20.0 * DEG, 0.02))
    assert not ok.undercut
    assert ok.minimum_teeth_without_undercut == pytest.approx(17.1, abs=0.05)


def test_profile_shift_removes_undercut():
    """x >= 1 - z sin^2(alpha)/2 avoids undercut (Maitra 1994)."""
    z, alpha = 24, 14.5 * DEG
    x_min = 1.0 - z * math.sin(alpha) ** 2 / 2.0
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        g = tooth_geometry(SpurGear(z, 0.002, alpha, 0.02, profile_shift=x_min + 0.01))
    assert not g.undercut


def _contact_ratio_closed_form(z1, z2, m, alpha, ha=1.0):
    """eps = [sqrt(ra1^2 - rb1^2) + sqrt(ra2^2 - rb2^2) - a sin(alpha)] / (pi m cos alpha)."""
    r1, r2 = m * z1 / 2, m * z2 / 2
    ra1, ra2 = r1 + ha * m, r2 + ha * m
    rb1, rb2 = r1 * math.cos(alpha), r2 * math.cos(alpha)
    return (math.sqrt(ra1 ** 2 - rb1 ** 2) + math.sqrt(ra2 ** 2 - rb2 ** 2)
            - (r1 + r2) * math.sin(alpha)) / (math.pi * m * math.cos(alpha))


@pytest.mark.parametrize(('z1', 'z2'), [(20, 20), (19, 48), (30, 90), (25, 40)])
def test_contact_ratio_standard_20deg_pair(z1, z2):
    g1 = SpurGear(z1, 0.002, 20.0 * DEG, 0.02)
    g2 = SpurGear(z2, 0.002, 20.0 * DEG, 0.02)
    mesh = gear_mesh_geometry(g1, g2)
    assert not mesh.interference
    assert mesh.contact_ratio == pytest.approx(_contact_ratio_closed_form(z1, z2, 0.002,
                                                                          20.0 * DEG), rel=1e-9)


def test_contact_ratio_textbook_value():
    """A 20 deg full-depth 20/20 pair has the commonly quoted eps ~ 1.56."""
    g = SpurGear(20, 0.005, 20.0 * DEG, 0.05)
    assert gear_mesh_geometry(g, g).contact_ratio == pytest.approx(1.557, abs=0.01)


def test_rack_contact_ratio_closed_form():
    """eps = [sqrt(ra^2 - rb^2) - r sin(alpha) + ha m / sin(alpha)] / (pi m cos(alpha))."""
    z, m, alpha = 30, 0.002, 20.0 * DEG
    g = SpurGear(z, m, alpha, 0.02)
    rack = Rack(m, alpha, 0.02, 0.03)
    r = m * z / 2
    rb, ra = r * math.cos(alpha), r + m
    expected = (math.sqrt(ra ** 2 - rb ** 2) - r * math.sin(alpha) + m / math.sin(alpha)) \
        / (math.pi * m * math.cos(alpha))
    mesh = rack_mesh_geometry(g, rack)
    assert not mesh.interference
    assert mesh.contact_ratio == pytest.approx(expected, rel=1e-9)


def test_paper_rack_mesh_interferes_and_is_clipped():
    """At 14.5 deg a 24-tooth pinion meets the rack tip line beyond T1: contact is
    limited to the path from T1 (r sin alpha before the pitch point) to the pinion tip."""
    alpha = 14.5 * DEG
    g = SpurGear(24, 0.002, alpha, 0.02)
    rack = Rack(0.002, alpha, 0.02, 0.032)
    with pytest.warns(GeometryWarning, match='interference'):
        mesh = rack_mesh_geometry(g, rack)
    assert mesh.interference
    r, ra = 0.024, 0.026
    rb = r * math.cos(alpha)
    limited = math.sqrt(ra ** 2 - rb ** 2) / (math.pi * 0.002 * math.cos(alpha))
    assert mesh.contact_ratio == pytest.approx(limited, rel=1e-9)
    assert mesh.contact_ratio_base_circle == mesh.contact_ratio
    assert mesh.contact_ratio_unlimited > mesh.contact_ratio
    # the undercut pinion's involute starts above its base circle: the path is shorter still
    form = rack_mesh_geometry(g, rack, limit=ContactLimit.FORM_CIRCLE)
    assert form.contact_ratio == mesh.contact_ratio_form_circle
    assert form.contact_ratio < mesh.contact_ratio
    assert form.path_start == pytest.approx(
        math.sqrt(tooth_geometry(g).form_radius ** 2 - rb ** 2))


def test_paper_pinion_pair_contact_ratio():
    """The tip-to-tip contact ratio of two 24-tooth 14.5 deg pinions (closed form; the
    tips stay outside T1T2), not the paper's stated 1.97; undercut shortens the usable path."""
    g = SpurGear(24, 0.002, 14.5 * DEG, 0.02)
    mesh = gear_mesh_geometry(g, g)
    assert mesh.contact_ratio == pytest.approx(
        _contact_ratio_closed_form(24, 24, 0.002, 14.5 * DEG), rel=1e-9)
    assert mesh.contact_ratio_unlimited == pytest.approx(mesh.contact_ratio)
    assert 1.8 < mesh.contact_ratio < 1.97
    assert not mesh.interference
    assert mesh.form_interference
    form = gear_mesh_geometry(g, g, limit=ContactLimit.FORM_CIRCLE)
    assert 1.0 < form.contact_ratio < mesh.contact_ratio


@pytest.mark.parametrize(('z', 'alpha_deg', 'x'), [(30, 20.0, 0.0), (40, 14.5, 0.0),
                                                   (20, 20.0, 0.2), (50, 25.0, -0.3)])
def test_form_radius_without_undercut(z, alpha_deg, x):
    """Gear cut by a rack with tip fillet rho: the generated involute ends where the straight
    flank of the rack ends, d_Ff = sqrt(d_b^2 + [d sin(a) - 2 (h_fP - rho (1 - sin a) - x m)
    / sin(a)]^2) (ISO 21771 / DIN 3960, form diameter of rack-generated gears)."""
    m, alpha = 0.002, alpha_deg * DEG
    gear = SpurGear(z, m, alpha, 0.02, profile_shift=x)
    g = tooth_geometry(gear)
    d, db = m * z, m * z * math.cos(alpha)
    h = (1.25 - 0.38 * (1.0 - math.sin(alpha)) - x) * m
    d_ff = math.sqrt(db ** 2 + (d * math.sin(alpha) - 2.0 * h / math.sin(alpha)) ** 2)
    assert not g.undercut
    assert g.undercut_depth == 0.0
    assert 2.0 * g.form_radius == pytest.approx(d_ff, rel=1e-12)


def _swept_fillet_angle(gear, radius):
    """Brute force: smallest polar angle of the rack cutter's tip fillet over a dense set of
    rolling positions, near the given radius (an independent sweep of the cutter motion)."""
    g = tooth_geometry(gear, warn=False)
    m, alpha = gear.module, gear.pressure_angle
    r, rf, rho = g.pitch_radius, g.root_radius, gear.root_fillet_coefficient * gear.module
    xc = (math.pi / 4) * m + (r - rf - rho) * math.tan(alpha) + rho / math.cos(alpha)
    yc = rf + rho
    arc = np.linspace(math.pi + alpha, 1.5 * math.pi, 200)
    px, py = xc + rho * np.cos(arc), yc + rho * np.sin(arc)
    phi = np.linspace(-1.2, 1.2, 30001)[:, None]
    x, y = px[None, :] - r * phi, py[None, :]
    xg = np.cos(phi) * x + np.sin(phi) * y
    yg = -np.sin(phi) * x + np.cos(phi) * y
    near = np.abs(np.hypot(xg, yg) - radius) < 2e-6
    return np.arctan2(xg, yg)[near].min()


def test_undercut_form_radius_against_brute_force_sweep():
    """A 10-tooth 20 deg pinion is deeply undercut: above the form radius the swept
    fillet stays outside the involute, below it the fillet cuts into the involute."""
    gear = SpurGear(10, 0.002, 20.0 * DEG, 0.02)
    g = tooth_geometry(gear, warn=False)
    assert g.undercut and g.form_radius > g.base_radius
    assert g.undercut_depth > 1e-5

    def involute_angle(radius):
        a = math.acos(g.base_radius / radius)
        return g.base_half_angle - (math.tan(a) - a)

    above, below = g.form_radius + 20e-6, g.form_radius - 20e-6
    assert _swept_fillet_angle(gear, above) > involute_angle(above)
    assert _swept_fillet_angle(gear, below) < involute_angle(below)


def test_profile_shifted_pair_working_pressure_angle():
    """inv(alpha_w) = inv(alpha) + 2 tan(alpha)(x1 + x2)/(z1 + z2) (ISO 21771)."""
    g1 = SpurGear(18, 0.002, 20.0 * DEG, 0.02, profile_shift=0.4)
    g2 = SpurGear(40, 0.002, 20.0 * DEG, 0.02, profile_shift=0.1)
    mesh = gear_mesh_geometry(g1, g2)
    expected = involute(20.0 * DEG) + 2.0 * math.tan(20.0 * DEG) * 0.5 / 58
    assert involute(mesh.working_pressure_angle) == pytest.approx(expected, rel=1e-10)
    assert mesh.center_distance > 0.058


@pytest.mark.parametrize(('kwargs', 'name'), [
    ({'teeth': 3}, 'teeth'),
    ({'module': -0.002}, 'module'),
    ({'pressure_angle': 0.0}, 'pressure_angle'),
    ({'face_width': 0.0}, 'face_width'),
    ({'poisson_ratio': 0.5}, 'poisson_ratio'),
    ({'bore_diameter': 0.05}, 'bore_diameter'),
    ({'addendum_coefficient': 1.9, 'profile_shift': 1.0}, 'addendum_coefficient'),
])
def test_spur_gear_validation_names_argument(kwargs, name):
    args = {'teeth': 24, 'module': 0.002, 'pressure_angle': 20.0 * DEG, 'face_width': 0.02}
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        SpurGear(**args)


def test_rack_validation():
    with pytest.raises(ValueError, match='height'):
        Rack(0.002, 20.0 * DEG, 0.02, 0.004)
    with pytest.raises(ValueError, match='module'):
        rack_mesh_geometry(SpurGear(30, 0.002, 20.0 * DEG, 0.02),
                           Rack(0.003, 20.0 * DEG, 0.02, 0.03))
