"""Whole jobs: replay a bag into a new bag; write a scenario run as a bag.

These glue :mod:`reader`, :mod:`replay` and :mod:`writer` together; the command
line calls them, and so can scripts and tests.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import dataclasses

from antibacklash_ros.bag.encode import OutputBatch, SnapshotBuffer
from antibacklash_ros.bag.messages import float64, serialize
from antibacklash_ros.bag.reader import MECHANISM_KEY, BagScan, CommandKind, check_mechanism, read_bag
from antibacklash_ros.bag.replay import (
    CommandTiming,
    Origin,
    ReplaySummary,
    SampleTimes,
    check_span,
    grid,
    replay,
    replay_timebase,
    resolve_origin,
    resolve_timing,
    retime_commands,
    sample_times,
    timebase_of,
)
from antibacklash_ros.bag.topics import COMMAND_ROLES, TIMEBASE_ROLES, MsgType, Role
from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.writer import BagWriter, Storage

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence
    from pathlib import Path

    import numpy as np

    from antibacklash_ros.bag.reader import BagContents, Command
    from antibacklash_ros.bag.scenario import Scenario
    from antibacklash_ros.bag.topics import BagTopics
    from antibacklash_ros.config import Config

_KIND_ROLE = {CommandKind.TORQUE: Role.TORQUE, CommandKind.PRELOAD: Role.PRELOAD,
              CommandKind.RACK_FORCE: Role.RACK_FORCE}


@dataclass(frozen=True)
class RunResult:
    """A bag written by a replay or a simulation.

    Attributes:
        path: The bag written.
        storage: Its storage.
        summary: What the replay did.
        source: The bag read (None for a scenario); for a replay that streamed (torque commands
            only, see :func:`replay_bag`) what the bag says of itself without its commands and
            series (:meth:`~antibacklash_ros.bag.reader.BagScan.contents`).
    """

    path: Path
    storage: Storage
    summary: ReplaySummary
    source: BagContents | None = None


def write_outputs(
    out: str | Path,
    storage: Storage,
    topics: BagTopics,
    commands: Sequence[Command],
    config: Config,
    *,
    origin: int,
    times: np.ndarray,
    include_commands: bool = False,
    custom: dict[str, str] | None = None,
    progress: Callable[[float], None] | None = None,
) -> tuple[Path, ReplaySummary]:
    """Replay commands and write the twin's outputs to a new bag.

    Bag times and header stamps of the outputs are the grid times of the replay.

    Args:
        out: Target bag directory (must not exist; written atomically).
        storage: Storage format.
        topics: Names of the output (and command) topics.
        commands: Commands to apply.
        config: Model configuration.
        origin: Bag time of simulated time zero [ns].
        times: Bag times of the output samples [ns].
        include_commands: Also write the commands as Float64 on the command
            topics (so that the bag can be replayed itself).
        custom: Extra ``custom_data`` for the metadata.
        progress: Called with the fraction done.

    Returns:
        The bag path and the replay summary.
    """
    return _write(out, storage, topics, config, commands if include_commands else (), custom,
                  lambda sink: replay(commands, config, origin=origin, times=times, sink=sink,
                                      progress=progress))


_WRITE_ORDER = (Role.JOINT_STATES, Role.MESH_STATES, Role.CONTACT, Role.DTE, Role.SIM_TIME)
"""The node's order of publication within a tick (``sim_time`` last)."""


def _write(out: str | Path, storage: Storage, topics: BagTopics, config: Config,
           commands: Sequence[Command], custom: dict[str, str] | None,
           run: Callable[[Callable[..., None]], ReplaySummary]) -> tuple[Path, ReplaySummary]:
    from antibacklash_ros.model.mechanisms.registry import build_mechanism

    mechanism = build_mechanism(config)
    with BagWriter(out, storage) as bag:
        conns = {role: bag.add_topic(topics.name(role), role.msgtype) for role in _WRITE_ORDER}
        if commands:
            kinds = sorted({c.kind for c in commands}, key=list(CommandKind).index)
            cmd_conns = {k: bag.add_topic(topics.name(_KIND_ROLE[k]), MsgType.FLOAT64) for k in kinds}
            for cmd in commands:
                bag.write(cmd_conns[cmd.kind], cmd.timestamp, serialize(float64(cmd.value), MsgType.FLOAT64))
        ordered = [conns[role] for role in _WRITE_ORDER]

        def write(times: np.ndarray, messages: dict[Role, np.ndarray]) -> None:
            bag.write_columns(ordered, times, [messages[role] for role in _WRITE_ORDER])

        buffer = SnapshotBuffer(OutputBatch(mechanism.joint_names, mechanism.mesh_names), write,
                                config.integrator.time_step_ns)
        summary = run(buffer)
        buffer.flush()
        bag.set_custom_data('antibacklash.origin_ns', str(summary.origin))
        bag.set_custom_data(MECHANISM_KEY, mechanism.kind.value)
        bag.set_custom_data('antibacklash.command_timing', summary.timing)
        for key, value in (custom or {}).items():
            bag.set_custom_data(key, value)
    return bag.path, summary


def replay_bag(
    source: str | Path,
    out: str | Path,
    config: Config,
    topics: BagTopics,
    *,
    storage: Storage = Storage.SQLITE3,
    origin: Origin | int = Origin.AUTO,
    samples: SampleTimes = SampleTimes.AUTO,
    timing: CommandTiming = CommandTiming.AUTO,
    rate: float | None = None,
    tail: float = 0.0,
    progress: Callable[[float], None] | None = None,
) -> RunResult:
    """Read the commands of a bag, replay them and write the outputs to a new bag.

    A bag of torque commands only (no joint states or timebase of the node), replayed on the
    grid with the recorded command timing by the three-pinion mechanism without sensor model
    (:func:`~antibacklash_ros.bag.stream_replay.streamable`), is read and replayed a block at a
    time: memory flat in its length, the same bytes written. The others are read whole.

    Args:
        source: Bag to read (directory, ``.db3`` or ``.mcap``).
        out: Bag to write.
        config: Model configuration.
        topics: Names of the topics to read and write.
        storage: Storage of the new bag.
        origin: Simulated time zero (see :class:`Origin`).
        samples: When to take the outputs (see :class:`SampleTimes`).
        timing: When to apply the commands (see :class:`CommandTiming`).
        rate: Output rate of a grid [Hz]; ``node.publish_rate`` when None.
        tail: Simulated time to go on after the last message [s], on the grid.
        progress: Called with the fraction done.

    Raises:
        BagError: For a bad source bag or target, or a bag of another mechanism kind than the
            configured one (``antibacklash.mechanism`` in its metadata).
    """
    from antibacklash_ros.model.mechanisms.registry import build_mechanism

    mechanism = build_mechanism(config)
    streamed = _replay_streamed(source, out, config, topics, mechanism, storage=storage, origin=origin,
                                samples=samples, timing=timing, rate=rate, tail=tail, progress=progress)
    if streamed is not None:
        return streamed
    contents = read_bag(source, topics, COMMAND_ROLES + (Role.JOINT_STATES,) + TIMEBASE_ROLES,
                        require_any=COMMAND_ROLES + (Role.APPLIED_COMMANDS,), mechanism=mechanism)
    check_mechanism(contents, mechanism.kind.value)
    timing = resolve_timing(contents, timing)
    samples = SampleTimes(samples)
    if timing is CommandTiming.APPLIED:
        if samples is SampleTimes.GRID or tail or rate is not None:
            raise BagError(f'{contents.path}: --command-timing applied takes the outputs at the node\'s '
                           'ticks; --samples grid, --rate and --tail need --command-timing recorded or ticks')
        timebase = timebase_of(contents, config)
        custom = {'antibacklash.samples': 'ticks', 'antibacklash.unmatched_applied': str(timebase.unmatched)}
        path, summary = _write(out, storage, topics, config, (), custom,
                               lambda sink: replay_timebase(timebase, config, sink=sink, progress=progress))
        return RunResult(path, Storage(storage), summary, contents)
    js = contents.joint_states
    if rate is not None and not tail and (samples is SampleTimes.RECORDED or (
            samples is SampleTimes.AUTO and js is not None and len(js))):
        # it was ignored without a word: the recorded stamps are the sample times
        raise BagError(f'{contents.path}: --rate {rate:g} sets a grid, but the samples are the recorded joint '
                       f'states (--samples {samples.value}): give --samples grid (or --tail, on a grid after them)')
    zero = resolve_origin(contents, origin)
    rate = config.node.publish_rate if rate is None else rate
    check_span(contents.path, zero, max(contents.end, zero) + round(tail * 1e9))
    times = sample_times(contents, zero, samples, rate, round(tail * 1e9))
    commands = retime_commands(contents, timing)
    custom = {'antibacklash.samples': samples.value, 'antibacklash.joint_stamps': contents.joint_stamps,
              'antibacklash.command_timing': timing.value}
    path, summary = write_outputs(out, storage, topics, commands, config, origin=zero, times=times,
                                  custom=custom, progress=progress)
    summary = dataclasses.replace(summary, rejected=summary.rejected + len(contents.rejected),
                                  timing=timing.value)
    return RunResult(path, Storage(storage), summary, contents)


def _replay_streamed(source: str | Path, out: str | Path, config: Config, topics: BagTopics,
                     mechanism: object, *, storage: Storage, origin: Origin | int, samples: SampleTimes,
                     timing: CommandTiming, rate: float | None, tail: float,
                     progress: Callable[[float], None] | None) -> RunResult | None:
    """:func:`replay_bag` reading and replaying the commands a block at a time, for the bags that
    allow it (:func:`~antibacklash_ros.bag.stream_replay.streamable`: torque commands only, no
    joint states or timebase of the node, outputs on the grid); None for the others (and for
    options that need the whole bag, which :func:`replay_bag` then takes or refuses as ever)."""
    from antibacklash_ros.bag.stream_replay import NotStreamable, replay_grid_stream, streamable

    if SampleTimes(samples) is SampleTimes.RECORDED or CommandTiming(timing) not in (
            CommandTiming.AUTO, CommandTiming.RECORDED) or not (
            isinstance(origin, int) and not isinstance(origin, Origin) or Origin(origin) is not Origin.STAMPS):
        return None
    with BagScan(source, topics, COMMAND_ROLES + (Role.JOINT_STATES,) + TIMEBASE_ROLES,
                 require_any=COMMAND_ROLES + (Role.APPLIED_COMMANDS,), mechanism=mechanism, runs=True) as scan:
        if any(scan.has(role) for role in (Role.JOINT_STATES, Role.JOINT_COMMANDS) + TIMEBASE_ROLES):
            return None
        if not streamable(config, [_ROLE_KIND[role] for role in _KIND_ROLE.values() if scan.has(role)],
                          _BATCH_SINK):
            return None
        contents = scan.contents()
        check_mechanism(contents, mechanism.kind.value)
        zero = resolve_origin(contents, origin)
        rate = config.node.publish_rate if rate is None else rate
        check_span(contents.path, zero, max(scan.bag_end, zero) + round(tail * 1e9))
        custom = {'antibacklash.samples': SampleTimes(samples).value, 'antibacklash.joint_stamps': 'header',
                  'antibacklash.command_timing': CommandTiming.RECORDED.value}
        tail_ns = round(tail * 1e9)
        try:
            path, summary = _write(out, storage, topics, config, (), custom, lambda sink: replay_grid_stream(
                (block.commands for block in scan.blocks()), config, origin=zero, rate=rate,
                end_of=lambda: scan.end, tail=tail_ns, expected_end=scan.bag_end, sink=sink, progress=progress))
        except NotStreamable:
            return None
        summary = dataclasses.replace(summary, rejected=summary.rejected + scan.rejected,
                                      timing=CommandTiming.RECORDED.value)
        return RunResult(path, Storage(storage), summary, scan.contents())


_ROLE_KIND = {role: kind for kind, role in _KIND_ROLE.items()}


class _BatchSink:
    def add_batch(self) -> None:
        """What :func:`~antibacklash_ros.bag.stream_replay.streamable` asks of the sink of :func:`_write`."""


_BATCH_SINK = _BatchSink()


def simulate_to_bag(
    scenario: Scenario,
    out: str | Path,
    config: Config,
    topics: BagTopics,
    *,
    storage: Storage = Storage.SQLITE3,
    progress: Callable[[float], None] | None = None,
) -> RunResult:
    """Run a scenario and write its commands and the twin's outputs to a new bag.

    The bag replays to the same outputs: its commands are what drove the run.

    Raises:
        ScenarioError: When the profiles leave the configured bounds.
        BagError: When the target cannot be written.
    """
    commands = scenario.commands(config, topics)
    times = grid(scenario.start, scenario.end, scenario.output_rate(config))
    path, summary = write_outputs(out, storage, topics, commands, config, origin=scenario.start,
                                  times=times, include_commands=True, progress=progress)
    return RunResult(path, Storage(storage), summary, None)
