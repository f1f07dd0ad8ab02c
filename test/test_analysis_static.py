"""Static minimum preload: the closed forms of MODEL.md and the paper's figures (Eq. 9)."""

from __future__ import annotations

import numpy as np
import pytest

from antibacklash_ros.config import load_config
from antibacklash_ros.model.analysis import (
    static_mesh_deflections,
    static_min_preload,
    static_transmission_error,
)
from antibacklash_ros.model.mechanism import Mechanism

CONSTANT = ['stiffness.pinion_pinion.model=constant', 'stiffness.rack_pinion.model=constant']
R = 0.024  # pitch radius of Table 1: 48 mm pitch diameter [m]
KP, KR = 4.48e8, 5.68e8  # mean stiffness calibrated from Eq. 9 (MODEL.md) [N/m]
T = 24.0  # the paper's torque step [N m]


def mechanism(*overrides: str) -> Mechanism:
    """The paper's mechanism with the paper's mean stiffness, constant unless overridden."""
    base = [*CONSTANT, f'stiffness.pinion_pinion.mean={KP}', f'stiffness.rack_pinion.mean={KR}']
    return Mechanism.from_config(load_config(None, [*base, *overrides]))


def test_deflections_are_the_closed_form():
    x = static_mesh_deflections(mechanism(), T)
    half = T / (2 * R)
    np.testing.assert_allclose(x, [-half / KP, half / KP, -half / KR, half / KR], rtol=1e-12)


def test_transmission_error_is_the_closed_form():
    expected = -T / (2 * R) * (1 / KP + 1 / KR)  # Eq. 6
    assert static_transmission_error(mechanism(), T) == pytest.approx(expected, rel=1e-12)


def test_paper_eq9_magnitudes():
    # Eq. 9 of the paper: {1.115, 1.115, 0.88, 0.88} µm for T = 24 N m.
    x = np.abs(static_mesh_deflections(mechanism(), T))
    np.testing.assert_allclose(x * 1e6, [1.115, 1.115, 0.88, 0.88], rtol=0.01)


def test_paper_minimum_preload():
    # "the limitation for preserving tooth contact is 1.1 µm pertained to pinion-pinion teeth"
    assert static_min_preload(mechanism(), T) == pytest.approx(1.1e-6, rel=0.02)
    assert static_min_preload(mechanism(), T) == pytest.approx(T / (2 * R * KP), rel=1e-12)


def test_default_configuration_has_the_paper_means():
    # Whatever stiffness shape the defaults use, its mean reproduces Eq. 9.
    mech = Mechanism.from_config(load_config(None))
    np.testing.assert_allclose(np.abs(static_mesh_deflections(mech, T)) * 1e6,
                               [1.115, 1.115, 0.88, 0.88], rtol=0.01)


@pytest.mark.parametrize('torque', [0.5, 7.0, 24.0, 100.0])
def test_min_preload_is_linear_and_even_in_torque(torque):
    mech = mechanism()
    unit = static_min_preload(mech, 1.0)
    assert static_min_preload(mech, torque) == pytest.approx(torque * unit, rel=1e-12)
    assert static_min_preload(mech, -torque) == pytest.approx(torque * unit, rel=1e-12)


def test_no_torque_needs_no_preload():
    assert static_min_preload(mechanism(), 0.0) == 0.0


@pytest.mark.parametrize('balance', ['force', 'paper'])
@pytest.mark.parametrize('torque', [24.0, -10.0])
def test_min_preload_is_where_a_mesh_force_vanishes(balance, torque):
    # Independent of the closed form: at delta1 = static minimum the deflections
    # (load + preload) are a static equilibrium of the four bodies, satisfy the loop
    # compatibility (Eq. 1) and the least compressed mesh just touches.
    mech = mechanism(f'preload.balance={balance}')
    delta1 = static_min_preload(mech, torque)
    x = static_mesh_deflections(mech, torque, delta1)
    compression = mech.preloads(delta1) + x
    force = np.asarray(mech.mean_stiffness) * compression
    load = np.array([torque, 0.0, 0.0, -torque / R])  # constant-speed load (MODEL.md)
    np.testing.assert_allclose(mech.projection.T @ force, load, atol=1e-9 * abs(torque) / R)
    assert abs(np.sum(x)) < 1e-18
    assert np.min(compression) == pytest.approx(0.0, abs=1e-15)
    assert np.all(compression > -1e-15)


def test_force_balance_preload_does_not_deflect():
    mech = mechanism()
    np.testing.assert_allclose(static_mesh_deflections(mech, 0.0, 2e-6), 0.0, atol=1e-20)


def test_paper_ratio_min_preload_from_the_equalised_preload_force():
    # With the printed ratio delta2 = delta1 kr/kp the preload itself deflects the
    # meshes and equalises their forces at F0 = sum(delta) / sum(1/k).
    mech = mechanism('preload.balance=paper')
    ratio = KR / KP
    f0 = (2 + 2 * ratio) / (2 / KP + 2 / KR)
    assert static_min_preload(mech, T) == pytest.approx(T / (2 * R * f0), rel=1e-12)
