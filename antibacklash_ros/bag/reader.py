"""Reading the twin's topics from a rosbag2 bag of either storage, with validation.

A bag is a directory with ``metadata.yaml`` (as ``ros2 bag record`` writes it)
or a bare ``.db3`` / ``.mcap`` file. Everything that can be wrong with a bag
is reported as a one-line :class:`~antibacklash_ros.bag.errors.BagError`: a
missing path, an unreadable or truncated database, none of the expected topics,
a topic of the wrong type, or header stamps that go back in time on one topic.

Commands are read as the node receives them; whether they are accepted is the node's
rule, applied by the replay (:mod:`antibacklash_ros.bag.replay`): a ``joint_commands``
message is taken whole or not at all (:func:`~antibacklash_ros.node.commands.parse_joint_command`),
so one that the node refuses for its form (names and efforts of different lengths, a name
given twice, no drivable joint, a non-finite effort) is kept aside as :class:`Rejected`,
and the commands of one message share their ``message`` index so that a bound violated
by one of them rejects all of them.

Joint states whose header stamps are all zero (drivers that do not stamp) are put on
the bag's receive times, and the bag says so (:attr:`BagContents.joint_stamps`).
"""

from __future__ import annotations

import enum
import functools
import math
from array import array
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from rosbags.rosbag2 import Reader

from antibacklash_ros.bag import decode
from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.messages import deserialize, ns_of
from antibacklash_ros.bag.topics import COMMAND_ROLES, JOINT_NAMES, OUTPUT_ROLES, TIMEBASE_ROLES, MsgType, Role
from antibacklash_ros.node.commands import (
    RESET_FRAME_ID,
    CommandError,
    CommandLimits,
    parse_joint_command,
)
from antibacklash_ros.node.layout import NodeLayout

MECHANISM_KEY = 'antibacklash.mechanism'
"""``custom_data`` key of the mechanism kind whose layouts a bag written by the bag tools holds
(bags without it are judged by the joint names of their ``joint_states``: :func:`check_mechanism`)."""

if TYPE_CHECKING:
    from antibacklash_ros.model.mechanisms.base import MechanismModel
    from collections.abc import Iterable, Iterator

    from antibacklash_ros.bag.topics import BagTopics


class CommandKind(str, enum.Enum):
    """The commands the twin accepts (SI units)."""

    TORQUE = 'torque'
    """Torque T on pinion 1 [N m]."""
    PRELOAD = 'preload'
    """The mechanism's preload channel, in its unit (delta1 [m], T_p or T_b [N m])."""
    RACK_FORCE = 'rack_force'
    """External force on the rack [N]."""


@dataclass(frozen=True, slots=True)
class Command:
    """One command as recorded.

    Attributes:
        timestamp: Bag time at which it was recorded [ns].
        kind: What it commands.
        value: The commanded value (SI).
        topic: Topic it came from.
        stamp: Its header stamp [ns]; 0 for none (Float64 commands, unstamped joint commands).
        message: Index of the bag message it came from (-1: unknown); the commands of one
            ``joint_commands`` message share it and are accepted or rejected together.
    """

    timestamp: int
    kind: CommandKind
    value: float
    topic: str
    stamp: int = 0
    message: int = -1


@dataclass(frozen=True)
class CommandRun:
    """Consecutive ``std_msgs/Float64`` commands of one topic, as columns (what
    :class:`BagScan` yields with ``runs``, for a replay that takes them at once). Each message is
    one command, unstamped (``stamp`` 0): :meth:`commands` gives them as :class:`Command`.

    Attributes:
        kind: What they command.
        topic: Topic they came from.
        timestamps: Bag times [ns] (int64).
        values: The commanded values (SI).
        messages: Index of each one's bag message.
    """

    kind: CommandKind
    topic: str
    timestamps: np.ndarray
    values: np.ndarray
    messages: np.ndarray

    def __len__(self) -> int:
        return int(self.timestamps.size)

    def commands(self) -> list[Command]:
        """The run as one :class:`Command` a message."""
        return [Command(int(t), self.kind, float(v), self.topic, 0, int(i))
                for t, v, i in zip(self.timestamps, self.values, self.messages, strict=True)]


@dataclass(frozen=True)
class Rejected:
    """A command message the node refuses for its form, whatever the bounds.

    Attributes:
        timestamp: Bag time [ns].
        topic: Topic.
        reason: The node's one-line reason.
    """

    timestamp: int
    topic: str
    reason: str


@dataclass(frozen=True)
class AppliedSeries:
    """What the node says it applied (``applied_commands``), one row per message.

    Attributes:
        times: Bag times [ns].
        stamps: Header stamps [ns]: the stamp of the tick that ran on these inputs.
        inputs: Torque [N m], rack force [N], preload (the kind's channel, its unit; 0 for a
            kind without one); shape (n, 3).
        reset: The tick started from a reset (``frame_id`` 'reset'); shape (n,).
    """

    times: np.ndarray
    stamps: np.ndarray
    inputs: np.ndarray
    reset: np.ndarray

    def __len__(self) -> int:
        """Number of messages."""
        return int(self.times.size)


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
        joint_states: Recorded ``joint_states`` positions (columns of :attr:`joint_names`), if any.
        dte: Recorded ``dte``, if any.
        counts: Messages read per topic.
        topics_found: All topics of the bag with their types.
        custom_data: The bag's ``custom_data`` metadata.
        rejected: Command messages the node refuses for their form.
        applied: The node's ``applied_commands``, if recorded.
        sim_time: The node's ``sim_time``: values are ``time_ref`` [ns], if recorded.
        joint_stamps: ``'header'``, or ``'receive'`` when the joint states were unstamped
            and their bag times stand for their stamps.
        joint_names: The mechanism's joints the bag was read for (columns of ``joint_states``).
        recorded_joints: The names of the first recorded ``joint_states`` message (None: none).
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
    rejected: tuple[Rejected, ...] = ()
    applied: AppliedSeries | None = None
    sim_time: Series | None = None
    joint_stamps: str = 'header'
    joint_names: tuple[str, ...] = JOINT_NAMES
    recorded_joints: tuple[str, ...] | None = None

    @property
    def mechanism_kind(self) -> str | None:
        """The mechanism kind the bag says it holds (:data:`MECHANISM_KEY`; None when it does not say)."""
        return self.custom_data.get(MECHANISM_KEY)

    @property
    def has_timebase(self) -> bool:
        """The bag says the simulated step of each output and of each applied input."""
        return (self.applied is not None and len(self.applied) > 0 and self.sim_time is not None
                and len(self.sim_time) > 0)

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


_UNBOUNDED = CommandLimits(math.inf, math.inf, math.inf)
"""Bounds that only the form of a command can fail (the configured ones apply in the replay)."""


@functools.lru_cache(maxsize=1)
def default_mechanism() -> MechanismModel:
    """The mechanism of a bag read without one: the three-pinion kind of the default configuration
    (what every bag without :data:`MECHANISM_KEY` holds)."""
    from antibacklash_ros.config import Config
    from antibacklash_ros.model.mechanism import Mechanism

    return Mechanism.from_config(Config())


def check_mechanism(contents: BagContents, kind: str) -> None:
    """Refuse a bag of another mechanism kind than the configured one (one line).

    A bag written by the bag tools says its kind (:data:`MECHANISM_KEY`); one that does not (the
    node's recordings, a machine's, bags of earlier versions) is refused when its recorded
    ``joint_states`` name the joints of another kind; one with other names (a machine's) is left to
    ``bag compare`` (which fails for joints not the twin's), one without joint states is taken
    (commands only: the node's rule then rejects joints of another kind).

    Raises:
        BagError: For a bag of another kind.
    """
    said = contents.mechanism_kind
    if said is not None:
        if said != kind:
            raise BagError(f'{contents.path}: a bag of mechanism.kind {said} ({MECHANISM_KEY} in its '
                           f'metadata), the configuration has mechanism.kind {kind}: their joints and meshes '
                           f'differ; use a configuration with mechanism.kind: {said}')
        return
    names = contents.recorded_joints
    if names is None or tuple(names) == tuple(contents.joint_names):
        return
    from antibacklash_ros.model.mechanisms.registry import KINDS

    for other, cls in KINDS.items():
        if other.value != kind and tuple(cls.joint_names) == tuple(names):
            raise BagError(f'{contents.path}: its joint_states name the joints of mechanism.kind {other.value} '
                           f'({", ".join(names)}), the configuration has mechanism.kind {kind} '
                           f'({", ".join(contents.joint_names)}); use a configuration with mechanism.kind: '
                           f'{other.value}')


def _decode_command(role: Role, msg: object, timestamp: int, topic: str,
                    index: int, mechanism: MechanismModel) -> list[Command] | Rejected:
    if role is Role.JOINT_COMMANDS:
        stamp = ns_of(msg.header.stamp)
        try:
            parsed = parse_joint_command(list(msg.name), [float(e) for e in msg.effort], _UNBOUNDED,
                                         mechanism)
        except CommandError as err:
            return Rejected(timestamp, topic, str(err))
        out = []
        for value, kind in ((parsed.torque, CommandKind.TORQUE), (parsed.rack_force, CommandKind.RACK_FORCE),
                            (parsed.preload, CommandKind.PRELOAD)):
            if value is not None:
                out.append(Command(timestamp, kind, value, topic, stamp, index))
        return out
    return [Command(timestamp, _KIND_OF_ROLE[role], float(msg.data), topic, 0, index)]


_KIND_OF_ROLE = {Role.TORQUE: CommandKind.TORQUE, Role.PRELOAD: CommandKind.PRELOAD,
                 Role.RACK_FORCE: CommandKind.RACK_FORCE}


class _Stamp:
    __slots__ = ('nanosec', 'sec')

    def __init__(self, ns: int) -> None:
        self.sec, self.nanosec = divmod(ns, 1_000_000_000)


class _Header:
    __slots__ = ('frame_id', 'stamp')

    def __init__(self, ns: int, frame_id: str) -> None:
        self.stamp = _Stamp(ns)
        self.frame_id = frame_id


class _Msg:
    """The fields of a message read by :mod:`~antibacklash_ros.bag.decode` (as rosbags names them)."""

    def __init__(self, **fields: object) -> None:
        for key, value in fields.items():
            setattr(self, key, value)


class _Float:
    __slots__ = ('data',)

    def __init__(self, data: float) -> None:
        self.data = data


def _sample(role: Role, data: bytes | memoryview, timestamp: int, joints: list[str]) -> tuple[int, object] | None:
    """(stamp, value) of an output sample read from its bytes, or None (the general path then).

    ``joint_states`` with the twin's names in the twin's order (the node's and every replay's),
    ``dte`` and ``sim_time``.
    """
    if role is Role.JOINT_STATES:
        got = decode.joint_state(data)
        if got is None or got[2] != joints or got[3].size != len(joints):
            return None
        return got[0], got[3]
    if role is Role.DTE:
        value = decode.float64(data)
        return None if value is None else (timestamp, value)
    if role is Role.SIM_TIME:
        return decode.time_reference(data)
    return None


def _fast(role: Role, data: bytes | memoryview) -> object | None:
    """The message read straight from its bytes, or None (then rosbags reads it)."""
    if role.msgtype is MsgType.FLOAT64:
        value = decode.float64(data)
        return None if value is None else _Float(value)
    if role.msgtype is MsgType.TIME_REFERENCE:
        got = decode.time_reference(data)
        return None if got is None else _Msg(header=_Header(got[0], ''), time_ref=_Stamp(got[1]))
    if role.msgtype is MsgType.JOINT_STATE:
        got = decode.joint_state(data)
        if got is None:
            return None
        stamp, frame, names, position, velocity, effort = got
        return _Msg(header=_Header(stamp, frame), name=names, position=position, velocity=velocity,
                    effort=effort)
    return None


def _applied_row(msg: object, applied_names: tuple[str, ...]) -> list[float]:
    """(torque, rack force, preload) of an ``applied_commands`` message by the kind's names
    (preload 0 for a kind without a preload channel); NaN where a name is missing."""
    names = list(msg.name)
    row = [math.nan] * len(applied_names) + [0.0] * (3 - len(applied_names))
    for j, name in enumerate(applied_names):
        if name in names and names.index(name) < len(msg.effort):
            row[j] = float(msg.effort[names.index(name)])
    return row


def _positions(msg: object, joints: tuple[str, ...]) -> np.ndarray:
    names = list(msg.name)
    row = np.full(len(joints), np.nan)
    for j, joint in enumerate(joints):
        if joint in names and names.index(joint) < len(msg.position):
            row[j] = msg.position[names.index(joint)]
    return row


def read_bag(
    path: str | Path,
    topics: BagTopics,
    roles: Iterable[Role] = COMMAND_ROLES + OUTPUT_ROLES + TIMEBASE_ROLES,
    *,
    require: Iterable[Role] = (),
    require_any: Iterable[Role] = (),
    mechanism: MechanismModel | None = None,
) -> BagContents:
    """Read the command topics and the recorded outputs of a bag.

    Args:
        path: Bag directory, or a ``.db3`` / ``.mcap`` file.
        topics: Names of the topics.
        roles: Which topics to read; others are ignored.
        require: Roles that must be present (e.g. the outputs for ``compare``).
        require_any: At least one of these must be present (e.g. the commands).
        mechanism: The configured mechanism (``build_mechanism(config)``): its joints name the
            columns of ``joint_states`` and ``applied_commands``, and ``joint_commands`` are taken
            by its rule, as the node of that kind takes them. None: the three-pinion kind.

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
        return _read(path, topics, wanted, tuple(require), tuple(require_any),
                     default_mechanism() if mechanism is None else mechanism)
    except BagError:
        raise
    except Exception as err:  # noqa: BLE001 - rosbags, sqlite and mcap raise many kinds
        text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise BagError(f'{path}: cannot read bag ({type(err).__name__}: {text})') from None


_SERIES_ROLES = (Role.JOINT_STATES, Role.DTE, Role.SIM_TIME, Role.APPLIED_COMMANDS)
"""The output and timebase roles kept as series (``mesh_states`` and ``contact`` are only counted)."""


def _accumulators() -> dict[Role, tuple[array, array, array]]:
    """Compact accumulators (8 bytes a number, not a Python object each) per series role:
    bag times, header stamps, values (``time_ref`` for ``sim_time``; a row per message)."""
    return {role: (array('q'), array('q'), array('q' if role is Role.SIM_TIME else 'd')) for role in _SERIES_ROLES}


def _stamps_back(path: Path, topic: str, index: int, stamp: int, before: int) -> BagError:
    """The error of a header stamp [ns] earlier than the one before it on the same topic."""
    return BagError(f'{path}: header stamps go back in time on {topic} (message {index}: {stamp} ns '
                    f'after {before} ns)')


@dataclass
class Block:
    """The messages of a stretch of a bag, decoded (what :class:`BagScan` yields).

    Attributes:
        series: Per series role: bag times [ns], header stamps [ns], values (rows of
            ``len(joint_names)`` numbers for ``joint_states``, of 3 for ``applied_commands``).
        resets: ``frame_id`` 'reset' of each ``applied_commands`` row.
        commands: Commands, in recorded order (with ``runs``, consecutive Float64 commands of a
            topic as one :class:`CommandRun`).
        rejected: Command messages refused for their form.
    """

    series: dict[Role, tuple[array, array, array]]
    resets: list[bool]
    commands: list[Command | CommandRun]
    rejected: list[Rejected]


class BagScan:
    """One pass over a bag's wanted topics, a bounded block of decoded messages at a time.

    Opens the bag and checks its topics on construction (the errors of :func:`read_bag`);
    :meth:`blocks` then reads the messages with every check of :func:`read_bag` (time order,
    header stamps) and yields a :class:`Block` per ``chunk`` messages kept. Once the blocks are
    exhausted, :attr:`counts`, :attr:`end`, :attr:`recorded_joints` and :attr:`rejected`
    hold what the whole bag gave. Use as a context manager.

    Raises:
        BagError: As :func:`read_bag` (all reading errors become one line).
    """

    def __init__(self, path: str | Path, topics: BagTopics,
                 roles: Iterable[Role] = COMMAND_ROLES + OUTPUT_ROLES + TIMEBASE_ROLES, *,
                 require: Iterable[Role] = (), require_any: Iterable[Role] = (),
                 mechanism: MechanismModel | None = None, chunk: int = 8192, runs: bool = False) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f'{self.path}: no such bag')
        self.topics = topics
        self.wanted = {topics.name(role): role for role in roles}
        self.mechanism = default_mechanism() if mechanism is None else mechanism
        self.layout = NodeLayout.of(self.mechanism)
        self.joint_names = self.layout.joint_names
        self.chunk = chunk
        self.runs = runs
        self.counts: dict[str, int] = {}
        self.rejected = 0
        self.recorded_joints: tuple[str, ...] | None = None
        self.last_time = -(2**63)
        self._reader: Reader | None = None
        self._guard(self._open, tuple(require), tuple(require_any))

    def _guard(self, call: object, *args: object) -> object:
        try:
            return call(*args)
        except BagError:
            self.close()
            raise
        except Exception as err:  # noqa: BLE001 - rosbags, sqlite and mcap raise many kinds
            self.close()
            text = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise BagError(f'{self.path}: cannot read bag ({type(err).__name__}: {text})') from None

    def _open(self, require: tuple[Role, ...], require_any: tuple[Role, ...]) -> None:
        path, topics, wanted = self.path, self.topics, self.wanted
        reader = Reader(path)
        reader.open()
        self._reader = reader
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
        self.found = found
        self.counts = dict.fromkeys(found, 0)
        self.start = int(reader.start_time) if reader.message_count else 0
        self.bag_end = int(reader.end_time) if reader.message_count else 0
        metadata = getattr(reader.storage, 'metadata', None)
        self.custom_data = dict(getattr(metadata, 'custom', None) or {})

    @property
    def end(self) -> int:
        """Time of the last message read [ns] (``start`` if none)."""
        return max(self.start, self.last_time)

    def contents(self) -> BagContents:
        """The bag as far as it is known without its commands and series (those stream):
        topics, metadata, start, the end and counts read so far, the first joint names."""
        return BagContents(path=self.path, storage=storage_of(self.path), start=self.start, end=self.end,
                           commands=(), joint_states=None, dte=None, counts=dict(self.counts),
                           topics_found=dict(self.found), custom_data=dict(self.custom_data),
                           joint_names=self.joint_names, recorded_joints=self.recorded_joints)

    def has(self, role: Role) -> bool:
        """The bag has the topic of a wanted role."""
        name = self.topics.name(role)
        return name in self.found and self.wanted.get(name) is role

    def close(self) -> None:
        """Close the bag."""
        reader, self._reader = self._reader, None
        if reader is not None:
            try:
                reader.close()
            except Exception:  # noqa: BLE001, S110 - closing after an error
                pass

    def __enter__(self) -> BagScan:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def blocks(self) -> Iterator[Block]:
        """The decoded messages, a block per ``chunk`` kept (see the class docstring).

        Raises:
            BagError: For a bag that cannot be read or breaks an order (one line).
        """
        gen = self._blocks()
        while True:
            got = self._guard(next, gen, None)
            if got is None:
                return
            yield got

    def _blocks(self) -> Iterator[Block]:  # noqa: C901 - one pass, the checks of every message
        path, wanted, mechanism = self.path, self.wanted, self.mechanism
        joint_names, layout = self.joint_names, self.layout
        joints = list(joint_names)
        reader = self._reader
        connections = [c for c in reader.connections if c.topic in wanted]
        chunk = self.chunk

        def fresh() -> Block:
            return Block(_accumulators(), [], [], [])

        block = fresh()
        series = block.series
        commands, rejected, resets = block.commands, block.rejected, block.resets
        kept = 0
        index = -1
        counts = self.counts
        last_stamp: dict[str, int] = {}
        last_time = -(2**63)
        # With runs: the Float64 commands of one topic read since the last other command, as columns.
        run_roles = frozenset(r for r in COMMAND_ROLES if r.msgtype is MsgType.FLOAT64) if self.runs else frozenset()
        run_topic: str | None = None
        run_t, run_i = array('q'), array('q')
        run_d: list[bytes | memoryview] = []  # the messages' bytes, decoded at once at the run's end

        def end_run() -> None:
            nonlocal run_topic, run_t, run_d, run_i
            if run_topic is not None:
                commands.append(CommandRun(_KIND_OF_ROLE[wanted[run_topic]], run_topic,
                                           np.frombuffer(run_t, dtype=np.int64), decode.float64_values(run_d),
                                           np.frombuffer(run_i, dtype=np.int64)))
                run_topic, run_t, run_d, run_i = None, array('q'), [], array('q')

        # The output series: after a message read straight from its bytes, the next ones of its
        # topic with its length wait in a batch, read at once where they match its layout.
        batches: dict[Role, _Batch] = {}

        def sample(role: Role, topic: str, timestamp: int, data: bytes | memoryview, count: int) -> bool:
            """Add an output sample read straight from its bytes; False if it is not one."""
            got = _sample(role, data, timestamp, joints)
            if got is None:
                return False
            stamp, value = got
            if role is Role.JOINT_STATES and self.recorded_joints is None:
                self.recorded_joints = joint_names
            if stamp < last_stamp.get(topic, -(2**63)):
                raise _stamps_back(path, topic, count, stamp, last_stamp[topic])
            if role is not Role.DTE:
                last_stamp[topic] = stamp
            times, stamps, values = series[role]
            times.append(timestamp)
            stamps.append(stamp)
            if role is Role.JOINT_STATES:
                values.extend(value)
            else:
                values.append(value)
            return True

        def end_batch(role: Role) -> None:
            batch = batches.pop(role, None)
            if batch is None or not batch.datas:
                return
            fixed, topic = batch.layout, batch.topic
            rows = fixed.matrix(batch.datas)
            times = np.frombuffer(batch.times, dtype=np.int64)
            if rows is not None:
                stamps = times if role is Role.DTE else fixed.stamps(rows)
                before = last_stamp.get(topic, -(2**63))
                if role is Role.DTE or (stamps[0] >= before and not np.any(np.diff(stamps) < 0)):
                    into_times, into_stamps, into_values = series[role]
                    into_times.extend(batch.times)
                    into_stamps.frombytes(stamps.tobytes())
                    values = fixed.times(rows) if role is Role.SIM_TIME else fixed.field(rows, 0)
                    into_values.frombytes(values.tobytes())
                    if role is not Role.DTE:
                        last_stamp[topic] = int(stamps[-1])
                    return
            for k, (timestamp, data) in enumerate(zip(times.tolist(), batch.datas, strict=True)):
                if not sample(role, topic, timestamp, data, batch.count + k):  # as each came (errors too)
                    general(role, topic, timestamp, data, batch.count + k, -1)

        def general(role: Role, topic: str, timestamp: int, data: bytes | memoryview, count: int,
                    index: int) -> None:
            """A message read by rosbags (or the few fields :func:`_fast` reads)."""
            msg = _fast(role, data) or deserialize(data, role.msgtype)
            stamp = timestamp
            if hasattr(msg, 'header'):
                stamp = ns_of(msg.header.stamp)
                if stamp < last_stamp.get(topic, -(2**63)):
                    raise _stamps_back(path, topic, count, stamp, last_stamp[topic])
                last_stamp[topic] = stamp
            if role in COMMAND_ROLES:
                end_run()
                decoded = _decode_command(role, msg, timestamp, topic, index, mechanism)
                if isinstance(decoded, Rejected):
                    rejected.append(decoded)
                    self.rejected += 1
                else:
                    commands.extend(decoded)
            elif role in series:
                times, stamps, values = series[role]
                times.append(timestamp)
                stamps.append(stamp)
                if role is Role.JOINT_STATES:
                    values.extend(_positions(msg, joint_names))
                    if self.recorded_joints is None:
                        self.recorded_joints = tuple(msg.name)
                elif role is Role.SIM_TIME:
                    values.append(ns_of(msg.time_ref))
                elif role is Role.APPLIED_COMMANDS:
                    values.extend(_applied_row(msg, layout.applied_names))
                    resets.append(msg.header.frame_id == RESET_FRAME_ID)
                else:
                    values.append(float(msg.data))

        for conn, timestamp, data in reader.messages(connections=connections):
            if timestamp < last_time:
                raise BagError(f'{path}: timestamps go back in time on {conn.topic} '
                               f'({timestamp} ns after {last_time} ns)')
            last_time = timestamp
            self.last_time = timestamp
            index += 1
            role = wanted[conn.topic]
            counts[conn.topic] += 1
            if role not in series and role not in COMMAND_ROLES:
                continue  # mesh_states, contact: counted, not needed
            if kept >= chunk:
                end_run()
                for batched in list(batches):
                    end_batch(batched)
                yield block
                block = fresh()
                series = block.series
                commands, rejected, resets = block.commands, block.rejected, block.resets
                kept = 0
            kept += 1
            if role in run_roles and len(data) >= 12 and bytes(data[:2]) == decode.LITTLE_ENDIAN:
                if conn.topic != run_topic:
                    end_run()
                    run_topic = conn.topic
                run_t.append(timestamp)
                run_d.append(data)
                run_i.append(index)
                continue
            batch = batches.get(role)
            if batch is not None:
                if len(data) == batch.size:
                    batch.times.append(timestamp)
                    batch.datas.append(data)
                    continue
                end_batch(role)
            if sample(role, conn.topic, timestamp, data, counts[conn.topic]):
                fixed = _LAYOUTS[role](data) if role in _LAYOUTS else None
                if fixed is not None:
                    batches[role] = _Batch(conn.topic, fixed, counts[conn.topic] + 1)
                continue
            general(role, conn.topic, timestamp, data, counts[conn.topic], index)
        end_run()
        for batched in list(batches):
            end_batch(batched)
        if kept:
            yield block


_LAYOUTS = {Role.JOINT_STATES: decode.joint_state_layout, Role.DTE: decode.float64_layout,
            Role.SIM_TIME: decode.time_reference_layout}
"""The series read in batches: a node's outputs, laid out alike message after message."""


class _Batch:
    """Messages of one topic waiting to be read at once in the layout of the one before them."""

    __slots__ = ('count', 'datas', 'layout', 'size', 'times', 'topic')

    def __init__(self, topic: str, layout: decode.FixedLayout, count: int) -> None:
        self.topic = topic
        self.layout = layout
        self.size = len(layout.template)
        self.count = count  # the topic's message number of the first (1-based, as counts)
        self.times = array('q')
        self.datas: list[bytes | memoryview] = []


def peek_bag(path: str | Path, topics: BagTopics, roles: Iterable[Role], *, require: Iterable[Role] = (),
             mechanism: MechanismModel | None = None) -> BagContents:
    """What a bag says of itself without its commands and series (:meth:`BagScan.contents`):
    read only up to its first joint state (for :func:`check_mechanism`).

    Raises:
        BagError: As :func:`read_bag` for what is read.
    """
    with BagScan(path, topics, roles, require=require, mechanism=mechanism, chunk=256) as scan:
        if scan.has(Role.JOINT_STATES):
            for _ in scan.blocks():
                if scan.recorded_joints is not None:
                    break
        return scan.contents()


def _read(path: Path, topics: BagTopics, wanted: dict[str, Role], require: tuple[Role, ...],
          require_any: tuple[Role, ...], mechanism: MechanismModel) -> BagContents:
    layout = NodeLayout.of(mechanism)
    joint_names = layout.joint_names
    commands: list[Command] = []
    rejected: list[Rejected] = []
    series = _accumulators()
    resets: list[bool] = []
    with BagScan(path, topics, tuple(wanted.values()), require=require, require_any=require_any,
                 mechanism=mechanism) as scan:
        for block in scan.blocks():
            for role, (times, stamps, values) in block.series.items():
                into = series[role]
                into[0].extend(times)
                into[1].extend(stamps)
                into[2].extend(values)
            resets.extend(block.resets)
            commands.extend(block.commands)
            rejected.extend(block.rejected)
        found, counts, custom = scan.found, scan.counts, scan.custom_data
        start, end, recorded_joints = scan.start, scan.end, scan.recorded_joints

    def make(role: Role, dtype: type = float) -> Series | None:
        times, stamps, values = series[role]
        if topics.name(role) not in found or role not in wanted.values():
            return None
        data = np.frombuffer(values, dtype=np.int64 if values.typecode == 'q' else float).astype(dtype)
        if role is Role.JOINT_STATES:
            data = data.reshape(-1, len(joint_names))
        return Series(np.frombuffer(times, dtype=np.int64).copy(), np.frombuffer(stamps, dtype=np.int64).copy(),
                      data)

    joint_states = make(Role.JOINT_STATES)
    joint_stamps = 'header'
    if joint_states is not None and len(joint_states):
        if len(joint_states) > 1 and not joint_states.stamps.any():
            # Unstamped (a driver that does not stamp): the receive times are all there is.
            # (A zero stamp among others is a time like any; going back to it is refused above.)
            joint_states = Series(joint_states.times, joint_states.times.copy(), joint_states.values)
            joint_stamps = 'receive'
    applied = None
    raw = make(Role.APPLIED_COMMANDS)
    if raw is not None:
        applied = AppliedSeries(raw.times, raw.stamps, raw.values.reshape(-1, 3),
                                np.array(resets, dtype=bool))

    contents = BagContents(
        path=path,
        storage=storage_of(path),
        start=int(start),
        end=int(end),
        commands=tuple(commands),
        joint_states=joint_states,
        dte=make(Role.DTE),
        counts=counts,
        topics_found=found,
        custom_data=custom,
        rejected=tuple(rejected),
        applied=applied,
        sim_time=make(Role.SIM_TIME, np.int64),
        joint_stamps=joint_stamps,
        joint_names=joint_names,
        recorded_joints=recorded_joints,
    )
    if applied is not None and len(applied) and not np.isfinite(applied.inputs).all():
        check_mechanism(contents, layout.kind.value)  # a bag of another kind: say that, not what it lacks
        raise BagError(f'{path}: {topics.name(Role.APPLIED_COMMANDS)} lacks one of '
                       f'{", ".join(layout.applied_names)} or holds a non-finite value')
    return contents
