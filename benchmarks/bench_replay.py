"""Replay and compare speed and peak memory: recorded seconds per CPU second, against bag length.

Writes a bag of torque commands at 1 kHz (a 0.5 Hz sine of 24 N m about ``--offset``, default
0: about zero, so the torque reverses and the default preload keeps every mesh in contact;
``--offset 24`` goes from 0 to 48 N m, where the teeth separate at the peaks), sampled as a
1 kHz publisher would send it, into a temporary directory, replays it
twice with ``antibacklash bag replay BAG --samples grid --rate 1000`` (outputs on the
1 kHz grid, sqlite3) and compares the two replays with ``antibacklash bag compare
REPLAYED1 REPLAYED2`` (no plot: the bags are read a block at a time). Every step runs
in a child process of its own (the command line's ``main`` called in it), so that the
peak RSS of a replay or a compare is its own and not that of writing the bag. Times are
CPU time (``time.process_time``: the machine may be shared; wall time is given too), and
the integrator's own time for the same simulated span and torque profile is given for
reference. Run from the repository root::

    . ./env.sh && .venv/bin/python benchmarks/bench_replay.py [--seconds 60 600] [--offset 24] [--set FIELD=VALUE ...]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

T0 = 1_700_000_000_000_000_000
"""Bag time of the first command [ns]."""


def _peak_rss_mb() -> float:
    """Peak resident set size of this process [MB] (``ru_maxrss`` is in KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _make(bag: Path, seconds: float, rate: float, offset: float, overrides: list[str]) -> dict[str, float]:
    """Write the bag of torque commands; time the integrator alone over the same span [s CPU] and
    say its regime (events located, smallest gap)."""
    import numpy as np

    from antibacklash_ros.bag.messages import float64, serialize
    from antibacklash_ros.bag.reader import CommandKind
    from antibacklash_ros.bag.scenario import scenario_from_mapping
    from antibacklash_ros.bag.topics import BagTopics, MsgType
    from antibacklash_ros.bag.writer import BagWriter, Storage
    from antibacklash_ros.config import load_config
    from antibacklash_ros.model.simulator import Simulator

    config = load_config(None, overrides)
    topics = BagTopics.from_config(config)
    # the offset is given: a sine's offset defaults to the torque held at its start, input.torque
    # (24 N m), which made the benchmark's 'sine about zero' one from 0 to 48 N m until 2026-12-25
    scenario = scenario_from_mapping({'duration': seconds, 'rate': rate, 'torque': [
        {'type': 'sine', 'start': 0.0, 'end': seconds, 'amplitude': 24.0, 'frequency': 0.5, 'offset': offset}]})
    commands = [c for c in scenario.commands(config, topics) if c.kind is CommandKind.TORQUE]
    sim = Simulator.from_config(config)
    sim.advance(0.001)  # compile and build tables outside the timing
    # The integrator alone over the same span with the same torque per step.
    step_ns = config.integrator.time_step_ns
    times = np.array([c.timestamp for c in commands], dtype=np.int64)
    values = np.array([c.value for c in commands])
    sim = Simulator.from_config(config)
    start = time.process_time()
    chunk = 200_000
    total = round(seconds * 1e9 / step_ns)
    for a in range(0, total, chunk):
        steps = np.arange(a, min(total, a + chunk), dtype=np.int64) * step_ns
        i = np.searchsorted(times, steps, side='right') - 1
        sim.advance_steps(steps.size, round(1e9 / rate / step_ns), np.where(i >= 0, values[np.maximum(i, 0)], 0.0))
    integrator = time.process_time() - start
    counters, gap = sim.counters, float(sim.min_gap.min())
    with BagWriter(bag, Storage.SQLITE3) as out:
        conn = out.add_topic(topics.torque, MsgType.FLOAT64)
        for cmd in commands:
            out.write(conn, T0 + cmd.timestamp, serialize(float64(cmd.value), MsgType.FLOAT64))
    return {'integrator_cpu': integrator, 'time_step': config.integrator.time_step,
            'method': config.integrator.method, 'events': counters['events'], 'walked': counters['walked'],
            'min_gap': gap}


def _cli(argv: list[str], overrides: list[str]) -> tuple[int, str, float, float, float]:
    """Run the command line in this process: exit code, its output, CPU [s], wall [s], peak RSS [MB].

    The compiled integrator is loaded before the timing (as the integrator's own time is taken);
    the step tables that loading built are dropped, so that the command builds its own, as it
    does when run by itself.
    """
    from antibacklash_ros.cli.main import main
    from antibacklash_ros.config import load_config
    from antibacklash_ros.model import simulator

    simulator.Simulator.from_config(load_config(None, overrides)).advance(0.001)
    simulator._TABLE_CACHE.clear()  # noqa: SLF001
    sets = [item for value in overrides for item in ('--set', value)]
    text = io.StringIO()
    cpu, wall = time.process_time(), time.perf_counter()
    with contextlib.redirect_stdout(text):
        code = main([*argv, *sets])
    return code, text.getvalue(), time.process_time() - cpu, time.perf_counter() - wall, _peak_rss_mb()


def _replay(bag: Path, out: Path, rate: float, overrides: list[str]) -> dict[str, float]:
    """``bag replay`` of the commands onto the grid."""
    code, text, cpu, wall, rss = _cli(['bag', 'replay', str(bag), '--out', str(out), '--samples', 'grid',
                                       '--rate', f'{rate:g}'], overrides)
    line = text.strip().splitlines()[-1]
    size = sum(f.stat().st_size for f in out.iterdir())
    return {'code': code, 'cpu': cpu, 'wall': wall, 'peak_rss_mb': rss, 'size_mb': size / 1e6,
            'samples': int(re.search(r': (\d+) samples', line).group(1)), 'line': line,
            'tables_mb': _tables_mb()}


def _tables_mb() -> float:
    """Memory of the integrator's step tables [MB]: built per contact state and speed first met,
    and kept (``simulator._TABLE_CACHE``, at most ``_TABLE_CACHE_SIZE`` sets), so they grow
    with what a run visits, not with the bag."""
    from antibacklash_ros.model import simulator

    return sum(t._full.nbytes + t._fine.nbytes + t._gen.nbytes  # noqa: SLF001 - a measure only
               for t in simulator._TABLE_CACHE.values()) / 1e6  # noqa: SLF001


def _compare(first: Path, second: Path, overrides: list[str]) -> dict[str, float]:
    """``bag compare`` of the two replays (JSON report)."""
    code, text, cpu, wall, rss = _cli(['bag', 'compare', str(first), str(second), '--json'], overrides)
    report = json.loads(text)
    return {'code': code, 'cpu': cpu, 'wall': wall, 'peak_rss_mb': rss, 'passed': report['passed'],
            'time_axis': report['time_axis'], 'samples': min(s['samples'] for s in report['signals'])}


def _child(args: argparse.Namespace) -> dict[str, float]:
    paths = [Path(p) for p in args.paths]
    if args.child == 'make':
        return _make(paths[0], args.seconds[0], args.rate, args.offset, args.overrides)
    if args.child == 'replay':
        return _replay(paths[0], paths[1], args.rate, args.overrides)
    return _compare(paths[0], paths[1], args.overrides)


def _run(step: str, paths: list[Path], seconds: float, rate: float, offset: float,
         overrides: list[str]) -> dict[str, float]:
    cmd = [sys.executable, __file__, '--child', step, '--seconds', str(seconds), '--rate', str(rate),
           '--offset', str(offset), *[str(p) for p in paths]]
    for item in overrides:
        cmd += ['--set', item]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> int:
    """Run the benchmark for each length and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, nargs='+', default=[60.0, 600.0],
                        help='recorded durations [s], each in its own processes (default 60 600)')
    parser.add_argument('--rate', type=float, default=1000.0, help='command and output rate [Hz] (default 1000)')
    parser.add_argument('--offset', type=float, default=0.0, metavar='NM',
                        help='torque the 24 N m sine is about [N m] (default 0: the torque reverses)')
    parser.add_argument('--set', dest='overrides', action='append', default=[], metavar='FIELD=VALUE')
    parser.add_argument('--child', choices=['make', 'replay', 'compare'], help=argparse.SUPPRESS)
    parser.add_argument('paths', nargs='*', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(_child(args)))
        return 0
    rows = []
    for seconds in args.seconds:
        with tempfile.TemporaryDirectory(prefix='bench-replay-') as tmp:
            bag, first, second = (Path(tmp) / name for name in ('commands', 'replayed', 'replayed2'))
            made = _run('make', [bag], seconds, args.rate, args.offset, args.overrides)
            replay = _run('replay', [bag, first], seconds, args.rate, args.offset, args.overrides)
            _run('replay', [bag, second], seconds, args.rate, args.offset, args.overrides)
            compared = _run('compare', [first, second], seconds, args.rate, args.offset, args.overrides)
        r = {'seconds': seconds, **made, 'replay': replay, 'compare': compared}
        rows.append(r)
        regime = (f'teeth separate: {r["events"]} events, smallest gap {r["min_gap"] * 1e6:.3f} um' if r['events']
                  else f'full contact: smallest gap {r["min_gap"] * 1e6:.3f} um')
        print(f'bench_replay: {seconds:.0f} s recorded at {args.rate:g} Hz, torque {args.offset:g} + 24 sin '
              f'(pi t) N m ({regime}; {replay["samples"]} samples, '
              f'{replay["size_mb"]:.1f} MB), {r["method"]} h = {r["time_step"]:g} s: '
              f'replay {seconds / replay["cpu"]:.1f} recorded s per CPU s ({replay["cpu"]:.2f} s CPU, '
              f'{replay["wall"]:.2f} s wall, {replay["cpu"] / r["integrator_cpu"]:.2f} x the integrator alone, '
              f'{r["integrator_cpu"]:.2f} s), peak RSS {replay["peak_rss_mb"]:.0f} MB (step tables '
              f'{replay["tables_mb"]:.1f} MB); '
              f'compare {seconds / compared["cpu"]:.1f} recorded s per CPU s ({compared["cpu"]:.2f} s CPU, '
              f'{compared["wall"]:.2f} s wall, {compared["samples"]} samples on {compared["time_axis"]}, '
              f'{"pass" if compared["passed"] else "FAIL"}), peak RSS {compared["peak_rss_mb"]:.0f} MB')
    if len(rows) > 1:
        first, last = rows[0], rows[-1]
        grown = last["replay"]["peak_rss_mb"] - first["replay"]["peak_rss_mb"]
        tables = last["replay"]["tables_mb"] - first["replay"]["tables_mb"]
        print(f'bench_replay: peak RSS from {first["seconds"]:.0f} s to {last["seconds"]:.0f} s: replay '
              f'{grown:+.1f} MB (step tables {tables:+.1f} MB, the rest {grown - tables:+.1f} MB), compare '
              f'{last["compare"]["peak_rss_mb"] - first["compare"]["peak_rss_mb"]:+.1f} MB')
    return 0


if __name__ == '__main__':
    sys.exit(main())
