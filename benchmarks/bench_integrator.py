"""Integrator benchmark: real-time factor and accuracy on the paper's case; speedup over RK45.

Paper case (config/antibacklash.yaml defaults): 24 N m torque step at 1000 rpm,
delta1 = 2 um. Accuracy is the largest |TE - TE_ref| over the first
``--accuracy-duration`` seconds against scipy DOP853 at rtol 1e-10; speed is the
simulated seconds per wall second (real-time factor) over ``--speed-duration``
seconds without output, best of three, on one core (the loop is single-threaded).
The speedup compares with scipy ``solve_ivp`` RK45 (MATLAB ode45's method, the
paper's solver) at the loosest rtol that is at least as accurate.

Run: ``.venv/bin/python benchmarks/bench_integrator.py``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from antibacklash_ros.config import load_config
from antibacklash_ros.model.reference import reference_solution
from antibacklash_ros.model.simulator import Simulator

SETTINGS = [
    ('exponential', 2.5e-6),
    ('exponential', 5e-6),
    ('exponential', 1e-5),
    ('rk4', 1e-6),
    ('rk4', 2e-6),
]


def make(method: str, step: float, extra: list[str]) -> Simulator:
    """A simulator of the paper's case with the given integrator."""
    return Simulator.from_config(load_config(overrides=[*extra, f'integrator.method={method}',
                                                        f'integrator.time_step={step}']))


def real_time_factor(sim: Simulator, duration: float) -> float:
    """Best of three: simulated seconds per wall second."""
    sim.advance(1e-3)  # compile / load the cache
    best = np.inf
    for _ in range(3):
        sim.reset()
        start = time.perf_counter()
        sim.advance(duration)
        best = min(best, time.perf_counter() - start)
    return duration / best


def main() -> None:
    """Print the benchmark table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--accuracy-duration', type=float, default=0.02, help='[s]')
    parser.add_argument('--speed-duration', type=float, default=1.0, help='[s]')
    parser.add_argument('--set', action='append', default=[], help='configuration override')
    args = parser.parse_args()

    base = make('exponential', 5e-6, args.set)
    times = np.arange(0.0, args.accuracy_duration + 1e-12, 1e-5)
    start = time.perf_counter()
    ref = reference_solution(base.mechanism, base.y.copy(), times, torque=base.torque, delta1=base.delta1)
    print(f'reference DOP853 rtol 1e-10: {ref.evaluations} evaluations, '
          f'{time.perf_counter() - start:.1f} s for {args.accuracy_duration} s simulated')

    print(f'{"method":12s} {"step [us]":>9s} {"max |dTE| [nm]":>15s} {"RTF":>8s}')
    ours = {}
    for method, step in SETTINGS:
        sim = make(method, step, args.set)
        traj = sim.run(args.accuracy_duration, 1e-5)
        err = float(np.abs(np.interp(ref.time, traj.time, traj.te) - ref.te).max())
        rtf = real_time_factor(sim, args.speed_duration)
        ours[(method, step)] = (err, rtf)
        print(f'{method:12s} {step * 1e6:9.2f} {err * 1e9:15.3f} {rtf:8.1f}')

    default = load_config(overrides=args.set).integrator
    err_default, rtf_default = ours[(default.method, default.time_step)]
    print('\nsolve_ivp RK45 (ode45) at equal accuracy:')
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        start = time.perf_counter()
        rk45 = reference_solution(base.mechanism, base.y.copy(), times, torque=base.torque,
                                  delta1=base.delta1, method='RK45', rtol=rtol, atol=1e-16)
        wall = time.perf_counter() - start
        err = float(np.abs(rk45.te - ref.te).max())
        rtf = args.accuracy_duration / wall
        print(f'  rtol {rtol:.0e}: max |dTE| {err * 1e9:9.3f} nm, RTF {rtf:8.4f}, {rk45.evaluations} evaluations')
        if err <= max(err_default, 1e-12):
            print(f'  speedup of the default ({default.method}, {default.time_step * 1e6:g} us) over RK45 at '
                  f'equal accuracy: '
                  f'{rtf_default / rtf:,.0f} x')
            break
    else:
        print('  RK45 did not reach the accuracy of the default within rtol 1e-10')


if __name__ == '__main__':
    main()
