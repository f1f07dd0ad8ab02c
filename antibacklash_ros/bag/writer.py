"""Writing bags atomically: a bag appears at its path complete, or not at all.

A bag is written into a hidden directory beside the target
(``.NAME.partial-PID/NAME``) and renamed into place when it is closed; on an
error (a full disk included: one line naming the bag) the partial directory is removed,
MCAP chunks get the CRC of their contents (rosbags writes none; its reader and
``ros2 bag`` verify it, so a payload changed afterwards is refused),
and partial directories left by processes that no longer run (SIGKILL, a crash) are
removed when the next bag is written beside them. The QoS profile recorded for each topic
is the one the twin offers (reliable, volatile, keep last 10), in the rosbag2
version 9 metadata that ``ros2 bag play`` of Jazzy reads.
"""

from __future__ import annotations

import enum
import os
import re
import shutil
import sqlite3
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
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
        if not str(path).strip():
            raise BagError(f'{str(path)!r}: not a bag directory name')
        if self.path.is_symlink():
            state = 'a broken symbolic link' if not self.path.exists() else 'a symbolic link'
            raise BagError(f'{self.path}: is {state}, not overwriting')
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
            remove_stale_partials(self.path.parent)
            self._partial.mkdir()
        except OSError as err:
            raise BagError(f'{self.path}: cannot create bag ({err.strerror})') from None
        writer = Writer(self._partial / self.path.name, version=BAG_VERSION,
                        storage_plugin=self.storage.plugin)
        try:
            writer.open()
        except (WriterError, OSError, sqlite3.Error) as err:
            self._remove_partial()
            raise BagError(f'{self.path}: cannot create bag ({_reason(err)})') from None
        except BaseException:  # Ctrl-C or SIGTERM while opening: leave nothing
            self._remove_partial()
            raise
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
        """Write one serialized message at a bag time [ns].

        Raises:
            BagError: When the storage cannot be written (e.g. a full disk); the partial bag
                is removed.
        """
        assert self._writer is not None
        try:
            self._writer.write(connection, int(timestamp), data)
        except (OSError, sqlite3.Error, WriterError) as err:
            self.abort()
            raise BagError(f'{self.path}: cannot write bag ({_reason(err)})') from None
        self.message_count += 1

    def write_many(self, entries: list[tuple[Connection, int, bytes]]) -> None:
        """Write many serialized messages ``(connection, bag time [ns], data)`` in order.

        sqlite3 takes them in one ``executemany``: one call, which a signal cannot cut in two
        (the recorder's rounds: a Ctrl-C raised between two statements would leave a round half
        written); other storages one by one.

        Raises:
            BagError: As :meth:`write`.
        """
        if not entries:
            return
        if self.storage is not Storage.SQLITE3 or not self._plain_sqlite():
            for connection, timestamp, data in entries:
                self.write(connection, timestamp, data)
            return
        writer = self._writer
        try:
            writer.storage.cursor.executemany('INSERT INTO messages (topic_id, timestamp, data) VALUES(?, ?, ?)',
                                              [(c.id, int(t), d) for c, t, d in entries])
        except (OSError, sqlite3.Error) as err:
            self.abort()
            raise BagError(f'{self.path}: cannot write bag ({_reason(err)})') from None
        counts = writer.counts
        for connection, _, _ in entries:
            counts[connection.id] += 1
        times = [t for _, t, _ in entries]
        writer.min_timestamp = min(min(times), writer.min_timestamp)
        writer.max_timestamp = max(max(times), writer.max_timestamp)
        self.message_count += len(entries)

    def write_columns(self, connections: list[Connection], times: np.ndarray, rows: list[np.ndarray]) -> None:
        """Write one message per connection at each bag time, in connection order within a time.

        ``times``: (k,) bag times [ns]; ``rows[j]``: (k, size_j) uint8, the serialized messages
        of ``connections[j]`` (fixed-length layouts), one per time.

        sqlite3 takes them in INSERTs of :data:`ROWS_PER_INSERT` rows (a replay's outputs: an
        interrupted replay drops its bag whole).

        Raises:
            BagError: As :meth:`write`.
        """
        n = len(times)
        if n == 0:
            return
        # a (k, size) byte array as k bytes objects, trailing zero bytes kept (void, not 'S')
        blobs = [np.ascontiguousarray(r, dtype=np.uint8).view(f'V{r.shape[1]}').ravel().tolist() for r in rows]
        stamps = np.asarray(times, dtype=np.int64).tolist()
        if self.storage is not Storage.SQLITE3 or not self._plain_sqlite():
            for i, t in enumerate(stamps):
                for c, messages in zip(connections, blobs, strict=True):
                    self.write(c, t, messages[i])
            return
        width = len(connections)
        flat: list[object] = [None] * (3 * n * width)
        flat[0::3] = [c.id for c in connections] * n
        flat[1::3] = np.repeat(np.asarray(times, dtype=np.int64), width).tolist()  # each time per topic
        for j, messages in enumerate(blobs):
            flat[2 + 3 * j::3 * width] = messages
        self._insert(flat, stamps)
        counts = self._writer.counts
        for c in connections:
            counts[c.id] += n

    def _insert(self, flat: list[object], times: list[int]) -> None:
        """INSERT the messages whose (topic id, bag time, data) follow each other in ``flat``;
        ``times`` their bag times, for the bag's time range."""
        writer = self._writer
        try:
            _insert_rows(writer.storage.cursor, flat)
        except (OSError, sqlite3.Error) as err:
            self.abort()
            raise BagError(f'{self.path}: cannot write bag ({_reason(err)})') from None
        writer.min_timestamp = min(min(times), writer.min_timestamp)
        writer.max_timestamp = max(max(times), writer.max_timestamp)
        self.message_count += len(flat) // 3

    def _plain_sqlite(self) -> bool:
        writer = self._writer
        storage = getattr(writer, 'storage', None)
        return getattr(storage, 'cursor', None) is not None and getattr(
            getattr(writer, 'compression_mode', None), 'name', '') == 'NONE'

    def close(self) -> None:
        """Finish the bag and rename it into place.

        Raises:
            BagError: When the storage cannot be finished (e.g. a full disk) or the target
                appeared meanwhile; nothing is left behind.
        """
        writer, self._writer = self._writer, None
        if writer is None:
            return
        try:
            writer.close()
            if self.storage is Storage.MCAP:
                for item in (self._partial / self.path.name).glob('*.mcap'):
                    add_mcap_chunk_crcs(item)
            if self.path.exists() or self.path.is_symlink():
                raise BagError(f'{self.path}: appeared while writing, not overwriting')
            (self._partial / self.path.name).rename(self.path)
        except (OSError, sqlite3.Error, WriterError) as err:
            self._remove_partial()
            raise BagError(f'{self.path}: cannot write bag ({_reason(err)})') from None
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


_PARTIAL = re.compile(r'^\..+\.partial-(\d+)$')


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's process
    return True


def remove_stale_partials(directory: str | Path) -> list[Path]:
    """Remove the ``.NAME.partial-PID`` directories of processes that no longer run.

    Args:
        directory: Where bags are written.

    Returns:
        The directories removed.
    """
    removed = []
    try:
        entries = list(Path(directory).iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = _PARTIAL.match(entry.name)
        if match and entry.is_dir() and not entry.is_symlink():
            pid = int(match.group(1))
            if pid != os.getpid() and not _alive(pid):
                shutil.rmtree(entry, ignore_errors=True)
                removed.append(entry)
    return removed


def _reason(err: BaseException) -> str:
    """One line for a storage error: the errno text (ENOSPC: 'No space left on device')."""
    if isinstance(err, OSError) and err.strerror:
        return err.strerror
    cause = err.__cause__ or err.__context__
    if isinstance(cause, OSError) and cause.strerror:
        return cause.strerror
    text = ' '.join(str(err).split())
    return text or type(err).__name__


_MCAP_MAGIC = b'\x89MCAP0\r\n'
_OP_CHUNK = 0x06
_OP_FOOTER = 0x02


def add_mcap_chunk_crcs(path: str | Path) -> int:
    """Fill in the ``uncompressed_crc`` of every uncompressed chunk of an MCAP file, in place.

    Reads one chunk at a time (memory flat in the file's size).

    Args:
        path: The ``.mcap`` file.

    Returns:
        The chunks given a CRC.

    Raises:
        OSError: When the file cannot be read or written.
    """
    import binascii
    import struct

    done = 0
    with open(path, 'r+b') as f:
        if f.read(8) != _MCAP_MAGIC:
            return 0
        while True:
            head = f.read(9)
            if len(head) < 9:
                break
            op, length = head[0], struct.unpack('<Q', head[1:])[0]
            start = f.tell()
            if op == _OP_CHUNK:
                _, _, size, crc = struct.unpack('<QQQI', f.read(28))
                (n,) = struct.unpack('<I', f.read(4))
                compression = f.read(n)
                (csize,) = struct.unpack('<Q', f.read(8))
                if not compression and crc == 0:
                    data = f.read(csize)
                    f.seek(start + 24)
                    f.write(struct.pack('<I', binascii.crc32(data)))
                    done += 1
            elif op == _OP_FOOTER:
                break
            f.seek(start + length)
    return done


ROWS_PER_INSERT = 300
"""Messages in one INSERT statement (3 parameters each: under the 999 variables that sqlite
builds before 3.32 allow). 100 000 rows of a replay's sizes take 0.15 s this way against 0.43 s
for ``executemany``'s statement per row (2026-12-25, one-off script; the replay as a whole:
``benchmarks/bench_replay.py``)."""

_INSERT = 'INSERT INTO messages (topic_id, timestamp, data) VALUES '


def _insert_rows(cursor: sqlite3.Cursor, flat: list[object]) -> None:
    """INSERT into a rosbag2 sqlite3 ``messages`` table the rows whose (topic_id, timestamp,
    data) follow each other in ``flat``, in order, :data:`ROWS_PER_INSERT` per statement."""
    rows = len(flat) // 3
    whole = rows - rows % ROWS_PER_INSERT
    if whole:
        query = _INSERT + ','.join(['(?,?,?)'] * ROWS_PER_INSERT)
        width = 3 * ROWS_PER_INSERT
        for a in range(0, 3 * whole, width):
            cursor.execute(query, flat[a:a + width])
    if rows > whole:
        cursor.execute(_INSERT + ','.join(['(?,?,?)'] * (rows - whole)), flat[3 * whole:])
