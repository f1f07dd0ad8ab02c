"""Writing bags atomically: a bag appears at its path complete, or not at all.

A bag is written into a hidden directory beside the target
(``.NAME.partial-PID/NAME``) and renamed into place when it is closed; on an
error the partial directory is removed. The QoS profile recorded for each topic
is the one the twin offers (reliable, volatile, keep last 10), in the rosbag2
version 9 metadata that ``ros2 bag play`` of Jazzy reads.
"""

from __future__ import annotations

import enum
import os
import shutil
from pathlib import Path
from typing import TYPE_CHECKING

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.messages import typestore

if TYPE_CHECKING:
    from types import TracebackType

    from rosbags.interfaces import Connection

    from antibacklash_ros.bag.topics import MsgType

BAG_VERSION = 9
"""rosbag2 metadata version written (Jazzy)."""

_INFINITE = QosTime(sec=9223372036, nsec=854775807)
"""RMW_DURATION_INFINITE as rosbag2 writes it."""

TWIN_QOS = Qos(
    history=QosHistory.KEEP_LAST,
    depth=10,
    reliability=QosReliability.RELIABLE,
    durability=QosDurability.VOLATILE,
    deadline=_INFINITE,
    lifespan=_INFINITE,
    liveliness=QosLiveliness.AUTOMATIC,
    liveliness_lease_duration=_INFINITE,
    avoid_ros_namespace_conventions=False,
)
"""The QoS the twin's publishers offer (rclpy's default profile, depth 10)."""


class Storage(str, enum.Enum):
    """rosbag2 storage formats."""

    SQLITE3 = 'sqlite3'
    MCAP = 'mcap'

    @property
    def plugin(self) -> StoragePlugin:
        """The rosbags storage plugin."""
        return StoragePlugin.SQLITE3 if self is Storage.SQLITE3 else StoragePlugin.MCAP


class BagWriter:
    """A rosbag2 writer that publishes its bag only when closed without error.

    Use as a context manager::

        with BagWriter(path, Storage.MCAP) as bag:
            conn = bag.add_topic('/dte', MsgType.FLOAT64)
            bag.write(conn, 0, data)

    Args:
        path: Target bag directory; must not exist.
        storage: Storage format.

    Raises:
        BagError: When the target exists or its directory is not writable.
    """

    def __init__(self, path: str | Path, storage: Storage = Storage.SQLITE3) -> None:
        self.path = Path(path)
        self.storage = Storage(storage)
        if self.path.exists():
            raise BagError(f'{self.path}: exists already, not overwriting')
        if not self.path.name or self.path.name in ('.', '..'):
            raise BagError(f'{self.path}: not a bag directory name')
        self._partial = self.path.parent / f'.{self.path.name}.partial-{os.getpid()}'
        self._writer: Writer | None = None
        self.message_count = 0

    def open(self) -> None:
        """Create the partial directory and open the storage."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._partial.mkdir()
        except OSError as err:
            raise BagError(f'{self.path}: cannot create bag ({err.strerror})') from None
        writer = Writer(self._partial / self.path.name, version=BAG_VERSION,
                        storage_plugin=self.storage.plugin)
        try:
            writer.open()
        except (WriterError, OSError) as err:
            self._remove_partial()
            raise BagError(f'{self.path}: cannot create bag ({err})') from None
        self._writer = writer

    def set_custom_data(self, key: str, value: str) -> None:
        """Store a string in the bag's metadata (``custom_data``)."""
        assert self._writer is not None
        self._writer.set_custom_data(key, value)

    def add_topic(self, topic: str, msgtype: MsgType) -> Connection:
        """Register a topic with its type definition and the twin's QoS."""
        assert self._writer is not None
        return self._writer.add_connection(topic, msgtype.value, typestore=typestore(),
                                           offered_qos_profiles=[TWIN_QOS])

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """Write one serialized message at a bag time [ns]."""
        assert self._writer is not None
        self._writer.write(connection, int(timestamp), data)
        self.message_count += 1

    def close(self) -> None:
        """Finish the bag and rename it into place."""
        writer, self._writer = self._writer, None
        if writer is None:
            return
        try:
            writer.close()
            if self.path.exists():
                raise BagError(f'{self.path}: appeared while writing, not overwriting')
            (self._partial / self.path.name).rename(self.path)
        except BaseException:
            self._remove_partial()
            raise
        self._remove_partial()

    def abort(self) -> None:
        """Drop everything written so far."""
        writer, self._writer = self._writer, None
        if writer is not None:
            try:
                writer.abort()
            except Exception:  # noqa: BLE001 - the partial bag is removed anyway
                pass
        self._remove_partial()

    def _remove_partial(self) -> None:
        shutil.rmtree(self._partial, ignore_errors=True)

    def __enter__(self) -> BagWriter:
        self.open()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
