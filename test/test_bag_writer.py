"""The writer's batched paths put every message in the bag as given, read back by rosbags itself."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from antibacklash_ros.bag.topics import MsgType
from antibacklash_ros.bag.writer import ROWS_PER_INSERT, BagWriter, Storage


def _read(path):
    """(topic, bag time, data) of every message in storage order, the metadata's counts and range."""
    with Reader(path) as reader:
        got = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
        counts = {c.topic: c.msgcount for c in reader.connections}
        return got, counts, (reader.start_time, reader.end_time)


def _rows_in_insertion_order(path):
    """(topic, bag time, data) of a sqlite3 bag's messages in the order they were inserted."""
    (db,) = path.glob('*.db3')
    with sqlite3.connect(db) as conn:
        query = ('SELECT topics.name, timestamp, data FROM messages JOIN topics ON topics.id = topic_id '
                 'ORDER BY messages.id')
        return [(topic, t, bytes(d)) for topic, t, d in conn.execute(query)]


@pytest.mark.parametrize('storage', [Storage.SQLITE3, Storage.MCAP])
@pytest.mark.parametrize('times', [1, ROWS_PER_INSERT - 1, ROWS_PER_INSERT // 2, 2 * ROWS_PER_INSERT + 1])
def test_columns_written_are_read_back_message_by_message(tmp_path, storage, times):
    """Three topics of fixed sizes (one message ending in zero bytes on every row), written in
    two calls: each message is in the bag once, at its time, byte for byte, topics in the given
    order within a time; counts and the time range in the metadata are those of what was written
    (a miscounted statement, a dropped tail row or stripped zero bytes would show here)."""
    rng = np.random.default_rng(times)
    sizes = (24, 7, 16)
    stamps = 1_000_000_000 + np.arange(2 * times, dtype=np.int64) * 1_000_000
    rows = [rng.integers(0, 256, (2 * times, s), dtype=np.uint8) for s in sizes]
    rows[2][:, -5:] = 0
    with BagWriter(tmp_path / 'out', storage) as bag:
        conns = [bag.add_topic(f'/t{j}', MsgType.FLOAT64) for j in range(3)]
        bag.write_columns(conns, stamps[:times], [r[:times] for r in rows])
        bag.write_columns(conns, stamps[times:], [r[times:] for r in rows])
        bag.write_columns(conns, stamps[:0], [r[:0] for r in rows])
    got, counts, span = _read(tmp_path / 'out')
    expected = [(f'/t{j}', int(t), rows[j][i].tobytes()) for i, t in enumerate(stamps) for j in range(3)]
    assert sorted(got) == sorted(expected)
    if storage is Storage.SQLITE3:
        assert _rows_in_insertion_order(tmp_path / 'out') == expected
    assert counts == {f'/t{j}': 2 * times for j in range(3)}
    assert span == (int(stamps[0]), int(stamps[-1]) + 1)


@pytest.mark.parametrize('storage', [Storage.SQLITE3, Storage.MCAP])
def test_many_messages_are_written_in_their_order(tmp_path, storage):
    """write_many of a receive-ordered list (times not sorted, topics mixed, lengths varying,
    more than one statement's worth) leaves each message once with its own time and bytes."""
    rng = np.random.default_rng(7)
    count = 2 * ROWS_PER_INSERT + 17
    with BagWriter(tmp_path / 'out', storage) as bag:
        conns = [bag.add_topic(f'/t{j}', MsgType.FLOAT64) for j in range(2)]
        entries = [(conns[int(rng.integers(2))], int(rng.integers(10, 10**12)),
                    bytes(rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8)) + b'\0')
                   for _ in range(count)]
        bag.write_many(entries[:5])
        bag.write_many([])
        bag.write_many(entries[5:6])
        bag.write_many(entries[6:ROWS_PER_INSERT + 7])
        bag.write_many(entries[ROWS_PER_INSERT + 7:])
    got, counts, span = _read(tmp_path / 'out')
    expected = [(c.topic, t, d) for c, t, d in entries]
    assert sorted(got) == sorted(expected)
    if storage is Storage.SQLITE3:
        assert _rows_in_insertion_order(tmp_path / 'out') == expected
    assert counts == {c.topic: sum(1 for e in entries if e[0] is c) for c in conns}
    times = [t for _, t, _ in entries]
    assert span == (min(times), max(times) + 1)


def test_a_round_of_many_messages_goes_to_sqlite3_in_one_call(tmp_path):
    """The recorder's rounds go in one ``executemany`` call: Python raises a Ctrl-C only between
    calls, so a round is in the bag whole or not at all (two statements would let a signal leave
    half a round written after the recorder had dropped it from what it still has to write)."""
    calls = []

    class Counting:
        def __init__(self, cursor):
            self._cursor = cursor

        def execute(self, *args):
            if args and 'INSERT INTO messages' in args[0]:
                calls.append('execute')
            return self._cursor.execute(*args)

        def executemany(self, *args):
            calls.append('executemany')
            return self._cursor.executemany(*args)

        def __getattr__(self, name):
            return getattr(self._cursor, name)

    with BagWriter(tmp_path / 'out', Storage.SQLITE3) as bag:
        conn = bag.add_topic('/dte', MsgType.FLOAT64)
        bag._writer.storage.cursor = Counting(bag._writer.storage.cursor)  # noqa: SLF001 - the storage's calls
        bag.write_many([(conn, 1000 + k, bytes([k % 256]) * 16) for k in range(3 * ROWS_PER_INSERT + 1)])
        assert calls == ['executemany']
    got, counts, _ = _read(tmp_path / 'out')
    assert [t for _, t, _ in got] == [1000 + k for k in range(3 * ROWS_PER_INSERT + 1)]
