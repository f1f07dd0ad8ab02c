"""Whole jobs: replay a bag into a new bag; write a scenario run as a bag.

These glue :mod:`reader`, :mod:`replay` and :mod:`writer` together; the command
line calls them, and so can scripts and tests.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from antibacklash_ros.bag.messages import float64, output_messages, serialize
from antibacklash_ros.bag.reader import CommandKind, read_bag
from antibacklash_ros.bag.replay import (
    CommandTiming,
    Origin,
    ReplaySummary,
    SampleTimes,
    grid,
    replay,
    resolve_origin,
    retime_commands,
    sample_times,
)
from antibacklash_ros.bag.topics import COMMAND_ROLES, OUTPUT_ROLES, MsgType, Role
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
        source: The bag read (None for a scenario).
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
    with BagWriter(out, storage) as bag:
        conns = {role: bag.add_topic(topics.name(role), role.msgtype) for role in OUTPUT_ROLES}
        if include_commands:
            kinds = sorted({c.kind for c in commands}, key=list(CommandKind).index)
            cmd_conns = {k: bag.add_topic(topics.name(_KIND_ROLE[k]), MsgType.FLOAT64) for k in kinds}
            for cmd in commands:
                bag.write(cmd_conns[cmd.kind], cmd.timestamp, serialize(float64(cmd.value), MsgType.FLOAT64))

        def sink(t_ns: int, snap: object) -> None:
            for role, data in output_messages(snap, t_ns).items():
                bag.write(conns[role], t_ns, data)

        summary = replay(commands, config, origin=origin, times=times, sink=sink,
                         progress=progress)
        bag.set_custom_data('antibacklash.origin_ns', str(summary.origin))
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
    timing: CommandTiming = CommandTiming.RECORDED,
    rate: float | None = None,
    tail: float = 0.0,
    progress: Callable[[float], None] | None = None,
) -> RunResult:
    """Read the commands of a bag, replay them and write the outputs to a new bag.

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
        BagError: For a bad source bag or target.
    """
    contents = read_bag(source, topics, COMMAND_ROLES + (Role.JOINT_STATES,),
                        require_any=COMMAND_ROLES)
    zero = resolve_origin(contents, origin)
    rate = config.node.publish_rate if rate is None else rate
    times = sample_times(contents, zero, SampleTimes(samples), rate, round(tail * 1e9))
    commands = retime_commands(contents, CommandTiming(timing))
    custom = {'antibacklash.samples': SampleTimes(samples).value,
              'antibacklash.command_timing': CommandTiming(timing).value}
    path, summary = write_outputs(out, storage, topics, commands, config, origin=zero, times=times,
                                  custom=custom, progress=progress)
    return RunResult(path, Storage(storage), summary, contents)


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
