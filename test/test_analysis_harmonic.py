"""Harmonic approximation (Eq. 7-8) and full harmonic balance of the full-contact response."""

from __future__ import annotations

import math

import numpy as np
import pytest

from antibacklash_ros.config import load_config
from antibacklash_ros.model.analysis import (
    HarmonicMethod,
    harmonic_balance,
    simulator_for,
    static_min_preload,
)
from antibacklash_ros.model.mechanism import Mechanism

CONSTANT = ['stiffness.pinion_pinion.model=constant', 'stiffness.rack_pinion.model=constant']
RK4 = ['integrator.method=rk4', 'integrator.time_step=2e-6']
R = 0.024  # [m]
T = 24.0  # [N m]
SPEED = 1000 * 2 * math.pi / 60  # 1000 rpm [rad/s]


def smooth_wave(contact_ratio: float = 1.5, ratio: float = 1.6, transition: float = 0.1) -> list[str]:
    """Overrides for a wave stiffness of the same shape on both kinds of mesh."""
    out = []
    for kind in ('pinion_pinion', 'rack_pinion'):
        out += [f'stiffness.{kind}.model=wave', f'stiffness.{kind}.contact_ratio={contact_ratio}',
                f'stiffness.{kind}.ratio={ratio}', f'stiffness.{kind}.transition={transition}']
    return out


@pytest.mark.parametrize('method', list(HarmonicMethod))
@pytest.mark.parametrize('harmonics', [0, 2, 5])
def test_constant_stiffness_is_the_static_solution(method, harmonics):
    mech = Mechanism.from_config(load_config(None, CONSTANT))
    kp, kr = mech.mean_stiffness[0], mech.mean_stiffness[2]
    res = harmonic_balance(mech, T, SPEED, harmonics, method)
    half = T / (2 * R)
    np.testing.assert_allclose(res.x0, [-half / kp, half / kp, -half / kr, half / kr], rtol=1e-9)
    np.testing.assert_allclose(res.xa, 0.0, atol=1e-18)
    np.testing.assert_allclose(res.xb, 0.0, atol=1e-18)
    np.testing.assert_allclose(res.amplitude, np.abs(res.x0), rtol=1e-9)
    assert res.min_preload == pytest.approx(half / kp, rel=1e-9)
    assert res.xa.shape == res.xb.shape == (harmonics, 4)


def test_constant_stiffness_paper_ratio_full_balance_is_static():
    # The printed preload ratio deflects the meshes; the full balance keeps the
    # preload term, so its minimum is the static one of that ratio.
    mech = Mechanism.from_config(load_config(None, [*CONSTANT, 'preload.balance=paper']))
    res = harmonic_balance(mech, T, SPEED, 3, 'full')
    assert res.min_preload == pytest.approx(static_min_preload(mech, T), rel=1e-9)


def test_full_balance_matches_a_long_nonlinear_run_in_full_contact():
    """Steady state of the simulator (RK4, 2 µs) at delta1 = 10 µm against m = 128.

    In full contact the model is exactly linear time-periodic (the stiffness rolls
    with the rigid-body coordinate, which the constant-speed load does not
    accelerate), so the only differences are the truncation at m harmonics, the
    RK4 error and what is left of the transient after 15 ms (decay time ~0.3 ms).
    Tolerance: 0.5 % of the amplitude, far above those, far below the size of
    the stiffness-induced ripple (tens of %) it checks.
    """
    config = load_config(None, RK4)
    sim = simulator_for(config, SPEED)
    sim.torque, sim.delta1 = T, 10e-6
    sim.advance(0.015)
    sim.reset_min_gap()
    run = sim.run(0.005, sim.time_step)  # the last two mesh cycles (400 Hz)
    assert np.all(sim.min_gap > 0)  # full contact throughout
    mech = sim.mechanism
    res = harmonic_balance(mech, T, SPEED, 128, 'full', delta1=10e-6)
    hb = res.waveform(mech.mesh_fraction(run.state[:, :4]))
    amp = np.abs(run.mesh).max(axis=0)
    assert np.all(np.abs(hb - run.mesh).max(axis=0) < 5e-3 * amp)
    np.testing.assert_allclose(res.amplitude, amp, rtol=5e-3)
    # The ripple is real: the amplitude is well above the static deflection.
    assert np.all(amp > 1.1 * np.abs(res.x0))


def test_waveform_at_superposes_the_preload():
    mech = Mechanism.from_config(load_config(None, ['preload.balance=paper', *smooth_wave()]))
    s = np.linspace(0.0, 1.0, 7)
    a = harmonic_balance(mech, T, SPEED, 4, 'full', delta1=0.0)
    b = harmonic_balance(mech, T, SPEED, 4, 'full', delta1=3e-6)
    np.testing.assert_allclose(a.waveform_at(s, 3e-6), b.waveform(s), rtol=1e-9, atol=1e-18)


def test_full_balance_quasi_static_limit_with_proportional_stiffness():
    """At low speed and equal stiffness shapes s(t) (k = k̄ s), all four forces share
    Lambda = k̄p delta1 s(t) and mesh 12 compresses by delta1 - T / (2 R k̄p s(t)):
    delta1_min = static / s_min, with s_min = k_single / k̄ = 1 / ((2 - eps) + ratio (eps - 1))
    for the wave model = 1 / 1.3 here. Tolerance 0.5 %: the spline of the smoothed
    wave undershoots its plateau by ~0.15 %, m = 64 truncates by < 0.1 %.
    """
    mech = Mechanism.from_config(load_config(None, smooth_wave()))
    res = harmonic_balance(mech, T, 1 * 2 * math.pi / 60, 64, 'full')
    static = static_min_preload(mech, T)
    assert res.min_preload == pytest.approx(1.3 * static, rel=5e-3)
    assert res.critical_phase > 0.5  # in the single-contact zone, u in [0.5, 1)


def test_paper_method_is_first_order_in_the_stiffness_variation():
    """Eq. 8 as printed: x_an = -K0^-1 K_an x0; with proportional shapes that is
    x(t) = x0 (2 - s(t)), so delta1_min = static (2 - s_min) = static (2 - 1/1.3)."""
    mech = Mechanism.from_config(load_config(None, smooth_wave()))
    res = harmonic_balance(mech, T, SPEED, 64, 'paper')
    static = static_min_preload(mech, T)
    assert res.min_preload == pytest.approx((2 - 1 / 1.3) * static, rel=5e-3)


@pytest.mark.parametrize('harmonics', [1, 2, 8, 32])
def test_paper_method_is_never_below_static(harmonics):
    # Its x0 is the static solution and the harmonics have zero mean over a cycle,
    # so the worst instant is at least as bad as the mean.
    mech = Mechanism.from_config(load_config(None))
    res = harmonic_balance(mech, T, SPEED, harmonics, 'paper')
    assert res.min_preload >= static_min_preload(mech, T) * (1 - 1e-12)


def test_full_balance_converges_in_m():
    mech = Mechanism.from_config(load_config(None))
    values = [harmonic_balance(mech, T, SPEED, m, 'full').min_preload for m in (16, 32, 64, 128)]
    steps = np.abs(np.diff(values))
    assert steps[-1] < steps[0]
    assert steps[-1] < 2e-3 * values[-1]


def test_result_fields():
    mech = Mechanism.from_config(load_config(None))
    res = harmonic_balance(mech, T, SPEED, 2, 'full')
    assert res.mesh_frequency == pytest.approx(24 * SPEED)
    assert res.method is HarmonicMethod.FULL and res.harmonics == 2
    # Elastic modes of MODEL.md: near 10, 15 and 19 kHz.
    np.testing.assert_allclose(res.natural_frequencies / (2 * math.pi), [10e3, 15e3, 19e3], rtol=0.1)
    assert 0 <= res.critical_mesh < 4 and 0 <= res.critical_phase < 1


def test_harmonic_balance_rejects_an_external_load():
    mech = Mechanism.from_config(load_config(None, ['load.mode=external']))
    with pytest.raises(ValueError, match='constant_speed'):
        harmonic_balance(mech, T, SPEED)
