"""Integrator benchmark: sustained real-time factor and accuracy in every regime; speedup over RK45.

For each regime (the same as test/test_model_regimes.py, the paper's case first):

* speed: simulated seconds per second of CPU time (``time.process_time``, one core: the loop
  is single-threaded) over ``--speed-duration`` simulated seconds (default 10), advanced in
  0.1 s chunks, tables built before the clock starts;
* accuracy: max |TE - TE_ref| over ``--accuracy-duration`` (default 20 ms) against scipy DOP853
  at rtol 1e-10 with events (model/reference.py), and the worst contact-event time error for
  crossings faster than 1e-4 m/s.

Then scipy ``solve_ivp`` RK45 (ode45, the paper's solver) on the paper's case at the loosest
rtol at least as accurate as the default integrator, for the speedup.

Run: ``. ./env.sh && .venv/bin/python benchmarks/bench_integrator.py`` (``--quick`` for 1 s).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))

from test_model_regimes import REGIMES, _profile  # noqa: E402

from antibacklash_ros.config import load_config  # noqa: E402
from antibacklash_ros.model.reference import reference_solution  # noqa: E402
from antibacklash_ros.model.simulator import Simulator  # noqa: E402


RESTING = {
    'resting on the flanks, T 0, delta1 0': (['input.torque=0', 'preload.delta1=0'], None),
    'resting on the flanks, T 0, delta1 1 nm': (['input.torque=0', 'preload.delta1=1e-9'], None),
}
"""Regimes a user reaches idle (no torque: a start, a command timeout) that change no contact,
so the accuracy tests' regimes leave them out: every gap rests on its boundary to rounding, where
the DOP853 reference chatters without end; their error is against the rest they stay in (TE 0)."""


def make(overrides: list[str]) -> Simulator:
    """A simulator of a regime."""
    return Simulator.from_config(load_config(overrides=overrides))


def speed(overrides: list[str], kind: str | None, duration: float) -> tuple[float, dict[str, int]]:
    """Sustained real-time factor (CPU time) and the step counters."""
    sim = make(overrides)
    h = sim.time_step
    steps = round(duration / h)
    prof = _profile(kind, steps, h)
    chunk = round(0.1 / h)
    # build the tables of every contact state the run visits (not timed), then start again
    for i in range(0, steps, chunk):
        sim.advance_steps(min(chunk, steps - i), torque=None if prof is None else prof[i:i + chunk])
    sim.reset()
    sim.reset_min_gap()
    start = time.process_time()
    for i in range(0, steps, chunk):
        sim.advance_steps(min(chunk, steps - i), torque=None if prof is None else prof[i:i + chunk])
    return duration / (time.process_time() - start), sim.counters


def accuracy(overrides: list[str], kind: str | None, duration: float) -> tuple[float, float, int]:
    """Max |dTE| [m], worst event time error [s] (rates >= 1e-4 m/s), events of the reference."""
    sim = make(overrides)
    sim.clear_events(1_000_000)
    y0 = sim.y.copy()
    steps = round(duration / sim.time_step)
    prof = _profile(kind, steps, sim.time_step)
    traj = sim.run(duration, sim.time_step, torque_profile=None if prof is None else (lambda t: prof[: t.size]))
    if prof is not None:
        switch = np.flatnonzero(np.diff(np.r_[np.nan, prof]) != 0)
        torque: object = (list(switch * sim.time_step), list(prof[switch]))
    else:
        torque = sim.torque
    ref = reference_solution(sim.mechanism, y0, traj.time, torque=torque, rack_force=sim.rack_force,
                             delta1=sim.delta1)
    ours = sim.events
    ours = ours[ours[:, 1] >= 0]
    worst = 0.0
    for event in ref.events:
        mine = ours[ours[:, 1] == event.element]
        if mine.size and abs(event.rate) >= 1e-4 and event.time > 1e-12:
            worst = max(worst, float(np.abs(mine[:, 0] - event.time).min()))
    return float(np.abs(traj.te - ref.te).max()), worst, len(ref.events)


def resting_error(overrides: list[str], duration: float) -> tuple[float, float, int]:
    """Max |TE| [m] of a regime at rest on its boundaries (exact: 0), no event time, no event."""
    sim = make(overrides)
    return float(np.abs(sim.run(duration, sim.time_step).te).max()), 0.0, 0


def rk45_speedup(rtf_default: float, err_default: float, duration: float) -> str:
    """RK45 on the paper's case at the loosest rtol at least as accurate as the default."""
    sim = make([])
    times = np.arange(0.0, duration + 1e-12, sim.time_step)
    ref = reference_solution(sim.mechanism, sim.y.copy(), times, torque=sim.torque, delta1=sim.delta1)
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        start = time.process_time()
        rk45 = reference_solution(sim.mechanism, sim.y.copy(), times, torque=sim.torque, delta1=sim.delta1,
                                  method='RK45', rtol=rtol, events=False)
        cpu = time.process_time() - start
        err = float(np.abs(rk45.te - ref.te).max())
        if err <= max(err_default, 1e-13):
            rtf = duration / cpu
            return (f'RK45 rtol {rtol:.0e}: max |dTE| {err * 1e9:.4f} nm, RTF {rtf:.4f}: '
                    f'the default is {rtf_default / rtf:,.0f} times faster at equal accuracy')
    return 'RK45 did not reach the default accuracy within rtol 1e-10'


def main() -> None:
    """Print the benchmark table (markdown)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--speed-duration', type=float, default=10.0, help='[s] simulated for the speed')
    parser.add_argument('--accuracy-duration', type=float, default=0.02, help='[s] against the reference')
    parser.add_argument('--quick', action='store_true', help='1 s for the speed')
    parser.add_argument('--regime', action='append', help='only these regimes')
    args = parser.parse_args()
    duration = 1.0 if args.quick else args.speed_duration
    print(f'| regime | RTF (CPU, {duration:g} s) | fast / walked / band steps, events | max dTE [nm] | '
          'worst event dt [ns] |')
    print('|---|---|---|---|---|')
    first = None
    for name, (overrides, kind) in {**REGIMES, **RESTING}.items():
        if args.regime and name not in args.regime:
            continue
        rtf, c = speed(overrides, kind, duration)
        if name in RESTING:  # against the rest it stays in (TE 0): the reference chatters on the boundaries
            err, worst, n_ref = resting_error(overrides, args.accuracy_duration)
        else:
            err, worst, n_ref = accuracy(overrides, kind, args.accuracy_duration)
        if name == 'paper, step transient':
            first = (rtf, err)
        steps = f"{c['fast']} / {c['walked']} / {c['band']}, {c['events']}"
        print(f'| {name} | {rtf:.1f} | {steps} | {err * 1e9:.4f} | {worst * 1e9:.2f} ({n_ref} events) |',
              flush=True)
    if first is not None:
        print()
        print(rk45_speedup(first[0], first[1], args.accuracy_duration))


if __name__ == '__main__':
    main()
