"""A recorder for users without rosbag2: rclpy subscriptions written by rosbags.

Each topic is subscribed with ``raw=True``, so the recorder takes the CDR bytes as
they came over the wire and writes them unchanged (rclpy's ``serialize_message`` is
never used). No executor serves it: :meth:`BagRecorder.take` waits once for all the
topics and drains each, writing a round's messages in the order they were received.
Messages are stamped with their receive time (``received_timestamp`` of the
middleware, system clock), as
``ros2 bag record`` does. The bag is written beside its target and renamed
into place when recording stops (Ctrl-C, SIGTERM or ``--duration``; the signals
set a flag the loop reads between rounds, so a round is never cut in two), so a bag
at the target path is always complete; further Ctrl-C or SIGTERM while the bag is
being finished are noted and do not interrupt it (what was recorded is kept).

Each topic is subscribed with the QoS of the node's side of it
(:mod:`antibacklash_ros.node.qos`), deeper: the command topics best effort, as the node
subscribes them, so the recorder receives what the node receives (a reliable
subscription would not match a best-effort controller); ``applied_commands``
transient local, so the inputs in force when the recorder matched are recorded too;
the outputs reliable.
"""

from __future__ import annotations

import signal
import time
from dataclasses import dataclass
from importlib import import_module
from typing import TYPE_CHECKING, Any

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.topics import MsgType, Role
from antibacklash_ros.bag.writer import BagWriter, Storage

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable
    from pathlib import Path

    from rosbags.interfaces import Connection

    from antibacklash_ros.bag.topics import BagTopics

RECORDER_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
"""Reliable with a deep queue: matches the twin's reliable publishers and loses nothing at 1 kHz."""

COMMAND_RECORDER_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
"""The command topics as the node subscribes them (best effort, volatile), with a deep queue."""

APPLIED_RECORDER_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""``applied_commands`` as the node publishes it (reliable, transient local)."""


def recorder_qos(role: Role) -> QoSProfile:
    """The QoS the recorder subscribes a role with."""
    if role.is_command:
        return COMMAND_RECORDER_QOS
    if role is Role.APPLIED_COMMANDS:
        return APPLIED_RECORDER_QOS
    return RECORDER_QOS


def message_class(msgtype: MsgType) -> type:
    """Return the rclpy message class of a type (``std_msgs/msg/Float64`` -> ``std_msgs.msg.Float64``)."""
    package, _, name = msgtype.value.split('/')
    return getattr(import_module(f'{package}.msg'), name)


@dataclass(frozen=True)
class RecordResult:
    """What a recording wrote.

    Attributes:
        path: The bag.
        messages: Messages written.
        duration: Wall time recorded [s].
        counts: Messages per topic.
    """

    path: Path
    messages: int
    duration: float
    counts: dict[str, int]


def _received(info: object) -> int:
    """The middleware's receive time of a message [ns] (its info), else now."""
    stamp = info.get('received_timestamp') if isinstance(info, dict) else None
    return int(stamp) if stamp else time.time_ns()


class _Sink:
    """Writes the raw bytes of one topic with their receive time (the callback of its
    subscription, for an executor that serves the recorder)."""

    def __init__(self, recorder: BagRecorder, connection: Connection) -> None:
        self.recorder = recorder
        self.connection = connection

    def __call__(self, data: bytes, info: dict[str, Any]) -> None:
        self.recorder.write(self.connection, _received(info), data)


class BagRecorder(Node):
    """A node that writes the twin's topics to a bag.

    Args:
        bag: An open writer.
        topics: Names of the topics.
        roles: Which topics to record.
        **kwargs: Passed to :class:`rclpy.node.Node` (e.g. ``context``).
    """

    def __init__(self, bag: BagWriter, topics: BagTopics, roles: Iterable[Role] = tuple(Role),
                 **kwargs: Any) -> None:
        # No executor serves it (take() reads the topics): no parameter services to leave unanswered.
        kwargs.setdefault('start_parameter_services', False)
        super().__init__('antibacklash_bag_recorder', **kwargs)
        self._bag = bag
        self.log: Callable[[str], None] | None = None
        self.counts: dict[str, int] = {}
        self._wait_set = None
        self._taken: list[tuple[int, Connection, bytes]] = []  # taken from the topics, not yet written
        for role, name in topics.items(roles):
            conn = bag.add_topic(name, role.msgtype)
            self.counts[name] = 0
            self.create_subscription(message_class(role.msgtype), name, _Sink(self, conn), recorder_qos(role),
                                     raw=True)

    def write(self, connection: Connection, timestamp: int, data: bytes) -> None:
        """Write one message (called by the subscriptions); note the first of each topic."""
        self._bag.write(connection, timestamp, data)
        self._count(connection)

    def _count(self, connection: Connection) -> None:
        self.counts[connection.topic] += 1
        if self.counts[connection.topic] == 1 and self.log is not None:
            self.log(f'receiving {connection.topic}')

    def take(self, timeout: float) -> None:
        """Wait up to ``timeout`` [s] for messages, then write every message waiting on every
        topic, in the order they were received.

        The recorder's own loop instead of an executor's: one wait for all the topics, then each
        drained. An executor rebuilds its wait set for every callback (about 230 µs of CPU a
        message here, a whole core at the twin's 4800 messages/s); rclpy's EventsExecutor does
        not, but gives no message info to a callback, so no receive time (Jazzy's rclpy 7).
        """
        subscriptions = list(self.subscriptions)
        if self._wait_set is None:
            self._wait_set = _rclpy.WaitSet(len(subscriptions), 0, 0, 0, 0, 0, self.context.handle)
        wait_set = self._wait_set
        wait_set.clear_entities()
        for sub in subscriptions:
            wait_set.add_subscription(sub.handle)
        wait_set.wait(round(timeout * 1e9))
        ready = wait_set.get_ready_entities('subscription')
        taken = self._taken
        for sub in subscriptions:
            if sub.handle.pointer not in ready:
                continue
            connection = sub.callback.connection
            with sub.handle:
                while True:
                    got = sub.handle.take_message(sub.msg_type, sub.raw)
                    if got is None:
                        break
                    taken.append((_received(got[1]), connection, got[0]))
        self.write_taken()

    def write_taken(self) -> None:
        """Write what :meth:`take` took and has not written (a Ctrl-C may stop it in between:
        the recording's end writes the rest)."""
        entries = self._taken
        if not entries:
            return
        entries.sort(key=lambda entry: entry[0])
        try:
            self._bag.write_many([(connection, stamp, data) for stamp, connection, data in entries])
        except BagError:
            self._taken = []  # the bag is dropped: nothing more to write
            raise
        self._taken = []  # only once written: an exception before leaves them to the end's write
        for _, connection, _ in entries:
            self._count(connection)


def record(
    out: str | Path,
    topics: BagTopics,
    *,
    storage: Storage = Storage.SQLITE3,
    duration: float | None = None,
    roles: Iterable[Role] = tuple(Role),
    until: Callable[[], bool] | None = None,
    log: Callable[[str], None] | None = None,
    args: list[str] | None = None,
) -> RecordResult:
    """Record until Ctrl-C, SIGTERM, ``duration`` seconds or ``until()`` is true.

    Args:
        out: Bag to write (must not exist).
        topics: Names of the topics.
        storage: Storage format.
        duration: Wall time to record [s]; None for until stopped.
        roles: Which topics to record.
        until: Polled about every 50 ms; recording stops when it returns True.
        log: Called with one-line notes (start, stop).
        args: ROS arguments for ``rclpy.init``.

    Returns:
        What was written.

    Raises:
        BagError: When the bag cannot be created.
    """
    context = rclpy.context.Context()
    rclpy.init(args=args, context=context)
    previous = signal.getsignal(signal.SIGTERM)

    previous_int = signal.getsignal(signal.SIGINT)
    stopped: list[int] = []

    def on_stop(signum: int, frame: object) -> None:
        # A flag, not an exception: a KeyboardInterrupt raised wherever the loop happens to be
        # could cut a round's write in two (taken from DDS, not yet in the bag: lost).
        stopped.append(signum)

    def finishing(signum: int, frame: object) -> None:
        if log is not None:
            log('still finishing the bag: what was recorded is kept, please wait')

    started = time.monotonic()
    try:
        signal.signal(signal.SIGTERM, on_stop)
        signal.signal(signal.SIGINT, on_stop)
        with BagWriter(out, storage) as bag:
            node = BagRecorder(bag, topics, roles, context=context)
            node.log = log
            if log is not None:
                log(f'recording {", ".join(node.counts)} to {bag.path} (Ctrl-C stops)')
            deadline = None if duration is None else started + duration
            try:
                while context.ok() and not stopped:
                    if deadline is not None and time.monotonic() >= deadline:
                        break
                    if until is not None and until():
                        break
                    node.take(0.05)
            except (KeyboardInterrupt, ExternalShutdownException):
                pass
            finally:
                # From here on the bag is finished whatever signals come (a second Ctrl-C).
                signal.signal(signal.SIGINT, finishing)
                signal.signal(signal.SIGTERM, finishing)
                node.write_taken()
                node.destroy_node()
            counts = dict(node.counts)
            messages = bag.message_count
    finally:
        signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)
        signal.signal(signal.SIGINT, previous_int if previous_int is not None else signal.default_int_handler)
        rclpy.try_shutdown(context=context)
    elapsed = time.monotonic() - started
    if log is not None:
        log(f'stopped after {elapsed:.3f} s: {messages} messages')
    return RecordResult(bag.path, messages, elapsed, counts)
