"""Record the three-pinion outputs that test_mechanism_conventions.py holds the model to, bit for bit.

The first file was made from main at 5f3eb92 (before mechanism kinds existed), so that
adding the kinds is proven not to move the paper's results. It was regenerated for the
integrator's K-step blocks (the constant-speed cases moved by rounding: TE 7e-18 m). When a
change of the model is meant to move them (e.g. a new integrator), regenerate and commit the file:

    . ./env.sh && .venv/bin/python test/data/mechanisms/make_three_pinion_golden.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from antibacklash_ros.config import load_config
from antibacklash_ros.model.simulator import Simulator

CASES = {
    'default': [],
    'separation': ['preload.delta1=1e-6'],
    'external': ['load.mode=external', 'load.force=-1000', 'load.viscous=50', 'load.coulomb=20',
                 'load.coulomb_velocity=0.05', 'preload.delta1=4e-6', 'initial.speed=0'],
    'limits': ['load.mode=external', 'load.force=2000', 'travel.limits=true', 'travel.maximum=0.0005',
               'initial.speed=0'],
    'rk4': ['integrator.method=rk4', 'integrator.time_step=2e-6'],
}
"""Overrides of the default configuration per case: a 24 N m step for 5 ms."""

FIELDS = ('time', 'state', 'mesh', 'mesh_rate', 'force', 'te', 'effort')
SNAPSHOT = ('state', 'mesh', 'mesh_rate', 'force', 'contact', 'effort', 'te', 'applied_rack_force')


def record() -> dict[str, np.ndarray]:
    """Run every case; arrays by ``case.field``."""
    out = {}
    for name, overrides in CASES.items():
        sim = Simulator.from_config(load_config(overrides=overrides))
        traj = sim.run(0.005, 1e-4)
        for f in FIELDS:
            out[f'{name}.{f}'] = getattr(traj, f)
        snap = sim.snapshot()
        for f in SNAPSHOT:
            out[f'{name}.snapshot.{f}'] = np.asarray(getattr(snap, f))
        out[f'{name}.min_gap'] = sim.min_gap
    return out


if __name__ == '__main__':
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).with_name('three_pinion_golden.npz')
    np.savez_compressed(target, **record())
    print(f'wrote {target}')
