"""The fixed-step integrators against a tight scipy reference (DOP853, rtol 1e-10)."""

from __future__ import annotations

import numpy as np
import pytest

from antibacklash_ros.config import load_config
from antibacklash_ros.model.reference import reference_solution
from antibacklash_ros.model.simulator import Simulator

CASES = {
    'constant stiffness': ['stiffness.pinion_pinion.model=constant', 'stiffness.rack_pinion.model=constant'],
    'paper stiffness': [],
    'tooth separation': ['preload.delta1=1e-6'],
}


@pytest.mark.parametrize('case', list(CASES))
@pytest.mark.parametrize('method', ['exponential', 'rk4'])
def test_transmission_error_within_one_nanometre(case: str, method: str) -> None:
    """Default steps: |TE - TE_ref| < 1 nm over the 24 N m step response (4 mesh cycles)."""
    overrides = [*CASES[case], f'integrator.method={method}']
    if method == 'rk4':
        # RK4 drops to low order at the dead zone's kinks: it needs a finer step there.
        overrides.append('integrator.time_step=' + ('5e-7' if case == 'tooth separation' else '2e-6'))
    sim = Simulator.from_config(load_config(overrides=overrides))
    y0 = sim.y.copy()
    traj = sim.run(0.01, 1e-5)
    ref = reference_solution(sim.mechanism, y0, traj.time, torque=sim.torque, delta1=sim.delta1)
    if case == 'tooth separation':
        assert sim.min_gap.min() < 0  # the case does separate
    assert np.abs(traj.te - ref.te).max() < 1e-9
    assert np.abs(traj.mesh - ref.state[:, :4] @ sim.mechanism.projection.T).max() < 1e-9


def test_external_load_composition_within_one_nanometre() -> None:
    """External load (force and viscous friction): the composed exponential steps at 5 us."""
    overrides = ['load.mode=external', 'load.force=-1000', 'load.viscous=50', 'preload.delta1=4e-6',
                 'integrator.time_step=5e-6']
    sim = Simulator.from_config(load_config(overrides=overrides))
    y0 = sim.y.copy()
    traj = sim.run(0.01, 1e-5)
    ref = reference_solution(sim.mechanism, y0, traj.time, torque=sim.torque, rack_force=sim.rack_force,
                             delta1=sim.delta1)
    assert sim.step_counts[1] == 0  # all steps exponential: the composition is what is tested
    assert np.abs(traj.te - ref.te).max() < 1e-9
