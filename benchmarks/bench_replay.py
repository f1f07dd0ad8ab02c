"""Replay speed: recorded seconds replayed per wall second.

Writes a bag of one minute of torque commands at 1 kHz (a sine about zero, so
the torque reverses, sampled as a 1 kHz publisher would send it) into a
temporary directory, then replays it with ``antibacklash_ros.bag.run.replay_bag``
(outputs on the 1 kHz grid, sqlite3) and prints the figure. Run from the
repository root::

    . ./env.sh && .venv/bin/python benchmarks/bench_replay.py [--seconds 60] [--set FIELD=VALUE ...]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from antibacklash_ros.bag.messages import float64, serialize
from antibacklash_ros.bag.reader import CommandKind
from antibacklash_ros.bag.replay import SampleTimes
from antibacklash_ros.bag.run import replay_bag
from antibacklash_ros.bag.scenario import scenario_from_mapping
from antibacklash_ros.bag.topics import BagTopics, MsgType
from antibacklash_ros.bag.writer import BagWriter, Storage
from antibacklash_ros.config import load_config
from antibacklash_ros.model.simulator import Simulator


def main() -> int:
    """Run the benchmark and print recorded seconds per wall second."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=60.0, help='recorded duration [s] (default 60)')
    parser.add_argument('--rate', type=float, default=1000.0, help='command and output rate [Hz] (default 1000)')
    parser.add_argument('--set', dest='overrides', action='append', default=[], metavar='FIELD=VALUE')
    args = parser.parse_args()
    config = load_config(None, args.overrides)
    topics = BagTopics.from_config(config)
    scenario = scenario_from_mapping({'duration': args.seconds, 'rate': args.rate, 'torque': [
        {'type': 'sine', 'start': 0.0, 'end': args.seconds, 'amplitude': 24.0, 'frequency': 0.5}]})
    commands = [c for c in scenario.commands(config, topics) if c.kind is CommandKind.TORQUE]
    Simulator.from_config(config).advance(0.001)  # compile and build tables outside the timing
    with tempfile.TemporaryDirectory(prefix='bench-replay-') as tmp:
        source = Path(tmp) / 'commands'
        with BagWriter(source, Storage.SQLITE3) as bag:
            conn = bag.add_topic(topics.torque, MsgType.FLOAT64)
            for cmd in commands:
                bag.write(conn, 1_700_000_000_000_000_000 + cmd.timestamp,
                          serialize(float64(cmd.value), MsgType.FLOAT64))
        start = time.perf_counter()
        result = replay_bag(source, Path(tmp) / 'replayed', config, topics, samples=SampleTimes.GRID,
                            rate=args.rate)
        wall = time.perf_counter() - start
        size = sum(f.stat().st_size for f in result.path.iterdir())
    recorded = result.summary.simulated
    print(f'bench_replay: {len(commands)} commands over {recorded:.3f} s recorded, '
          f'{result.summary.samples} output samples ({size / 1e6:.1f} MB), '
          f'integrator {config.integrator.method} h = {config.integrator.time_step:g} s')
    print(f'bench_replay: {wall:.2f} s wall -> {recorded / wall:.2f} recorded seconds per wall second')
    return 0


if __name__ == '__main__':
    sys.exit(main())
