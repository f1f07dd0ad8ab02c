"""Tests of the ISO 6336-1 method B single and mesh stiffness."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from antibacklash_ros.model.geometry import (
    Rack,
    SpurGear,
    basic_rack_factor,
    gear_mesh_geometry,
    iso6336_stiffness,
    single_stiffness_theoretical,
)

DEG = math.pi / 180.0

pytestmark = pytest.mark.filterwarnings(
    'ignore::antibacklash_ros.model.geometry.involute.GeometryWarning')


def test_typical_values_of_standard_steel_gears():
    """ISO 6336-1 / DIN 3990-1 quote c' ~ 14 N/(mm um) and c_gamma ~ 20 N/(mm um) as the
    typical (simplified-method) values for solid steel spur gears cut with the ISO 53 basic
    rack (20 deg, h_fP = 1.25 m, x = 0) at line loads of at least 100 N/mm. A 30/60 pair
    is such a typical gear; 10 % allows for the dependence on z that the typical value
    ignores."""
    g1 = SpurGear(30, 0.004, 20.0 * DEG, 0.04)
    g2 = SpurGear(60, 0.004, 20.0 * DEG, 0.04)
    iso = iso6336_stiffness(g1, g2)
    assert iso.c_prime_per_width == pytest.approx(14.0, rel=0.1)
    assert iso.c_gamma_per_width == pytest.approx(20.0, rel=0.1)


def test_basic_rack_factor_standard_profile():
    """C_B = [1 + 0.5 (1.2 - 1.25)] [1 - 0.02 (20 - 20)] = 0.975 for ISO 53 profile A."""
    assert basic_rack_factor(1.25, 20.0 * DEG) == pytest.approx(0.975)
    assert basic_rack_factor(1.25, 14.5 * DEG) == pytest.approx(0.975 * (1 - 0.02 * 5.5))


def test_theoretical_single_stiffness_polynomial():
    """q' for z1 = z2 = 24, x = 0: 0.04723 + 0.15551/24 + 0.25791/24 (ISO 6336-1 C1..C3);
    for a rack z_n2 = infinity drops the C3 term."""
    q, c_th = single_stiffness_theoretical(24, 24)
    assert q == pytest.approx(0.04723 + (0.15551 + 0.25791) / 24)
    assert c_th == pytest.approx(1.0 / q)
    q_rack, _ = single_stiffness_theoretical(24, math.inf)
    assert q_rack == pytest.approx(0.04723 + 0.15551 / 24)


def test_profile_shift_terms():
    """Profile-shift terms C4..C9 of q' (ISO 6336-1)."""
    q, _ = single_stiffness_theoretical(20, 50, 0.3, -0.1)
    expected = (0.04723 + 0.15551 / 20 + 0.25791 / 50 - 0.00635 * 0.3 - 0.11654 * 0.3 / 20
                - 0.00193 * -0.1 - 0.24188 * -0.1 / 50 + 0.00529 * 0.09 + 0.00182 * 0.01)
    assert q == pytest.approx(expected)


def test_units_and_mesh_stiffness_relation():
    """c' [N/m] = c' [N/(mm um)] * 1e9 [N/m^2 per N/(mm um)] * b [m];
    c_gamma = c' (0.75 eps_alpha + 0.25)."""
    g = SpurGear(24, 0.002, 20.0 * DEG, 0.02)
    iso = iso6336_stiffness(g, g)
    assert iso.c_prime == pytest.approx(iso.c_prime_per_width * 1e9 * 0.02)
    assert iso.c_gamma == pytest.approx(iso.c_gamma_per_width * 1e9 * 0.02)
    eps = gear_mesh_geometry(g, g).contact_ratio
    assert iso.contact_ratio == pytest.approx(eps)
    assert iso.c_gamma == pytest.approx(iso.c_prime * (0.75 * eps + 0.25))
    assert iso.c_prime_per_width == pytest.approx(iso.c_prime_theoretical * 0.8 * 0.975)
    override = iso6336_stiffness(g, g, contact_ratio=1.97)
    assert override.c_gamma == pytest.approx(iso.c_prime * (0.75 * 1.97 + 0.25))


def test_material_factor():
    """E/E_st with E = 2 E1 E2 / (E1 + E2), E_st = 206 000 N/mm^2 (ISO 6336-1)."""
    steel = SpurGear(30, 0.002, 20.0 * DEG, 0.02)
    alu = replace(steel, youngs_modulus=7.0e10, poisson_ratio=0.33)
    ref = iso6336_stiffness(steel, steel)
    mixed = iso6336_stiffness(steel, alu)
    factor = 2 * 2.06e11 * 7.0e10 / (2.06e11 + 7.0e10) / 2.06e11
    assert mixed.material_factor == pytest.approx(factor)
    assert mixed.c_prime == pytest.approx(ref.c_prime * factor)


def test_low_line_load_factor():
    """Below 100 N/mm c' is multiplied by (F_t K_A / b / 100)^0.25 (ISO 6336-1)."""
    g = SpurGear(30, 0.002, 20.0 * DEG, 0.02)
    full = iso6336_stiffness(g, g)
    light = iso6336_stiffness(g, g, specific_load=50e3)  # 50 N/mm
    assert light.c_prime == pytest.approx(full.c_prime * 0.5 ** 0.25)
    assert iso6336_stiffness(g, g, specific_load=300e3).c_prime == pytest.approx(full.c_prime)


def test_rack_and_validation():
    g = SpurGear(24, 0.002, 20.0 * DEG, 0.02)
    rack = Rack(0.002, 20.0 * DEG, 0.02, 0.03)
    iso_rack = iso6336_stiffness(g, rack)
    iso_gear = iso6336_stiffness(g, g)
    assert iso_rack.c_prime > iso_gear.c_prime  # a rack tooth is stiffer (z_n2 = inf)
    with pytest.raises(ValueError, match='gear_blank_factor'):
        iso6336_stiffness(g, g, gear_blank_factor=1.5)
    with pytest.raises(ValueError, match='contact_ratio'):
        iso6336_stiffness(g, g, contact_ratio=0.5)
