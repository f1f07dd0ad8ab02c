"""Reading the twin's topics from a rosbag2 bag of either storage, with validation.

A bag is a directory with ``metadata.yaml`` (as ``ros2 bag record`` writes it)
or a bare ``.db3`` / ``.mcap`` file. Everything that can be wrong with a bag
is reported as a one-line :class:`~antibacklash_ros.bag.errors.BagError`: a
missing path, an unreadable or truncated database, none of the expected topics,
a topic of the wrong type, a non-finite value, or header stamps that go back in
time on one topic.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from rosbags.rosbag2 import Reader

from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.messages import deserialize, ns_of
from antibacklash_ros.bag.topics import COMMAND_ROLES, JOINT_NAMES, OUTPUT_ROLES, Role

if TYPE_CHECKING:
    from collections.abc import Iterable

    from antibacklash_ros.bag.topics import BagTopics


class CommandKind(str, enum.Enum):
    """The commands the twin accepts (SI units)."""

    TORQUE = 'torque'
    """Torque T on pinion 1 [N m]."""
    PRELOAD = 'preload'
    """Preload delta1 [m]."""
    RACK_FORCE = 'rack_force'
    """External force on the rack [N]."""


@dataclass(frozen=True)
class Command:
    """One command as recorded.

    Attributes:
        timestamp: Bag time at which it was recorded [ns].
        kind: What it commands.
        value: The commanded value (SI).
        topic: Topic it came from.
    """

    timestamp: int
    kind: CommandKind
    value: float
    topic: str


@dataclass(frozen=True)
class Series:
    """Recorded samples of one output topic.

    Attributes:
        times: Bag times [ns], shape (n,), non-decreasing.
        stamps: Header stamps [ns] (the bag times for messages without header), shape (n,).
        values: Samples, shape (n,) or (n, k).
    """

    times: np.ndarray
    stamps: np.ndarray
    values: np.ndarray

    def __len__(self) -> int:
        """Number of samples."""
        return int(self.times.size)


@dataclass(frozen=True)
class BagContents:
    """What a bag holds of the twin's topics.

    Attributes:
        path: The bag.
        storage: ``sqlite3`` or ``mcap``.
        start: Time of the first message in the bag, any topic [ns].
        end: Time of the last message read [ns] (``start`` if none).
        commands: Commands in recorded order (ties keep the bag's order).
        joint_states: Recorded ``joint_states`` positions (columns of :data:`JOINT_NAMES`), if any.
        dte: Recorded ``dte``, if any.
        counts: Messages read per topic.
        topics_found: All topics of the bag with their types.
        custom_data: The bag's ``custom_data`` metadata.
    """

    path: Path
    storage: str
    start: int
    end: int
    commands: tuple[Command, ...]
    joint_states: Series | None
    dte: Series | None
    counts: dict[str, int] = field(default_factory=dict)
    topics_found: dict[str, str] = field(default_factory=dict)
    custom_data: dict[str, str] = field(default_factory=dict)

    @property
    def clock_offset(self) -> int | None:
        """Bag time at which the recorded ``joint_states`` header stamps were zero [ns].

        The smallest ``bag time - header stamp`` over the recorded joint states,
        i.e. the offset between the publisher's clock and the recorder's, plus
        the shortest transport delay. None without recorded joint states.
        """
        if self.joint_states is None or not len(self.joint_states):
            return None
        return int(np.min(self.joint_states.times - self.joint_states.stamps))


def storage_of(path: Path) -> str:
    """Return the storage of a bag path from its files (``sqlite3`` or ``mcap``)."""
    files = [path] if path.is_file() else sorted(path.iterdir())
    for item in files:
        if item.suffix == '.mcap':
            return 'mcap'
        if item.suffix == '.db3':
            return 'sqlite3'
    return 'unknown'


def _effort(msg: object, joint: str) -> float | None:
    names = list(msg.name)
    if joint not in names:
        return None
    i = names.index(joint)
    return float(msg.effort[i]) if i < len(msg.effort) else None


def _decode_command(role: Role, msg: object, timestamp: int, topic: str) -> list[Command]:
    if role is Role.JOINT_COMMANDS:
        out = []
        for joint, kind in ((JOINT_NAMES[0], CommandKind.TORQUE), (JOINT_NAMES[3], CommandKind.RACK_FORCE)):
            value = _effort(msg, joint)
            if value is not None:
                out.append(Command(timestamp, kind, value, topic))
        return out
    return [Command(timestamp, CommandKind(role.value), float(msg.data), topic)]


def _positions(msg: object) -> np.ndarray:
    names = list(msg.name)
    row = np.full(len(JOINT_NAMES), np.nan)
    for j, joint in enumerate(JOINT_NAMES):
        if joint in names and names.index(joint) < len(msg.position):
            row[j] = msg.position[names.index(joint)]
    return row


def read_bag(
    path: str | Path,
    topics: BagTopics,
    roles: Iterable[Role] = COMMAND_ROLES + OUTPUT_ROLES,
    *,
    require: Iterable[Role] = (),
    require_any: Iterable[Role] = (),
) -> BagContents:
    """Read the command topics and the recorded outputs of a bag.

    Args:
        path: Bag directory, or a ``.db3`` / ``.mcap`` file.
        topics: Names of the topics.
        roles: Which topics to read; others are ignored.
        require: Roles that must be present (e.g. the outputs for ``compare``).
        require_any: At least one of these must be present (e.g. the commands).

    Returns:
        The commands, in recorded order, and the recorded outputs.

    Raises:
        BagError: For a missing, unreadable or corrupt bag, missing topics, wrong
            types, non-finite values or header stamps going back in time.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    wanted = {topics.name(role): role for role in roles}
    try:
        return _read(path, topics, wanted, tuple(require), tuple(require_any))
    except BagError:
        raise
    except Exception as err:  # noqa: BLE001 - rosbags, sqlite and mcap raise many kinds
        text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise BagError(f'{path}: cannot read bag ({type(err).__name__}: {text})') from None


def _read(path: Path, topics: BagTopics, wanted: dict[str, Role], require: tuple[Role, ...],
          require_any: tuple[Role, ...]) -> BagContents:
    with Reader(path) as reader:
        found = {conn.topic: conn.msgtype for conn in reader.connections}
        for topic, msgtype in found.items():
            role = wanted.get(topic)
            if role is not None and msgtype != role.msgtype.value:
                raise BagError(f'{path}: topic {topic} has type {msgtype}, expected {role.msgtype.value}')
        listing = ', '.join(sorted(found)) or 'none'
        missing = [topics.name(r) for r in require if topics.name(r) not in found]
        if missing:
            raise BagError(f'{path}: no topic {", ".join(missing)} (topics in the bag: {listing})')
        if require_any and not any(topics.name(r) in found for r in require_any):
            names = ', '.join(topics.name(r) for r in require_any)
            raise BagError(f'{path}: none of the topics {names} (topics in the bag: {listing}); '
                           'use --namespace or --topic ROLE=NAME for other names')
        connections = [c for c in reader.connections if c.topic in wanted]
        commands: list[Command] = []
        series: dict[Role, tuple[list[int], list[int], list[object]]] = {
            Role.JOINT_STATES: ([], [], []), Role.DTE: ([], [], [])}
        counts = dict.fromkeys(found, 0)
        last_stamp: dict[str, int] = {}
        last_time = -(2**63)
        for conn, timestamp, data in reader.messages(connections=connections):
            if timestamp < last_time:
                raise BagError(f'{path}: timestamps go back in time on {conn.topic} '
                               f'({timestamp} ns after {last_time} ns)')
            last_time = timestamp
            role = wanted[conn.topic]
            msg = deserialize(data, role.msgtype)
            counts[conn.topic] += 1
            stamp = timestamp
            if hasattr(msg, 'header'):
                stamp = ns_of(msg.header.stamp)
                if stamp < last_stamp.get(conn.topic, -(2**63)):
                    raise BagError(
                        f'{path}: header stamps go back in time on {conn.topic} (message '
                        f'{counts[conn.topic]}: {stamp} ns after {last_stamp[conn.topic]} ns)')
                last_stamp[conn.topic] = stamp
            if role in COMMAND_ROLES:
                for command in _decode_command(role, msg, timestamp, conn.topic):
                    if not math.isfinite(command.value):
                        raise BagError(f'{path}: non-finite {command.kind.value} command on '
                                       f'{conn.topic} at {timestamp} ns')
                    commands.append(command)
            elif role in series:
                times, stamps, values = series[role]
                times.append(timestamp)
                stamps.append(stamp)
                values.append(_positions(msg) if role is Role.JOINT_STATES else float(msg.data))
        start = reader.start_time if reader.message_count else 0
        end = max(start, last_time)
        metadata = getattr(reader.storage, 'metadata', None)
        custom = dict(getattr(metadata, 'custom', None) or {})

    def make(role: Role) -> Series | None:
        times, stamps, values = series[role]
        if topics.name(role) not in found:
            return None
        return Series(np.array(times, dtype=np.int64), np.array(stamps, dtype=np.int64),
                      np.array(values, dtype=float))

    return BagContents(
        path=path,
        storage=storage_of(path),
        start=int(start),
        end=int(end),
        commands=tuple(commands),
        joint_states=make(Role.JOINT_STATES),
        dte=make(Role.DTE),
        counts=counts,
        topics_found=found,
        custom_data=custom,
    )
