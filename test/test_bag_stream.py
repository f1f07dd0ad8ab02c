"""Replay and compare a block at a time (issue 10): the same bags and reports as the
whole-array path, with memory flat in the bag's length.

The streamed replay (:mod:`antibacklash_ros.bag.stream_replay`) must write the bytes the
whole-bag replay (:func:`~antibacklash_ros.bag.run.write_outputs` of :func:`read_bag`'s
commands) writes, message for message; the streamed comparison
(:func:`~antibacklash_ros.bag.stream_compare.compare_bags`) must report the numbers of
:func:`~antibacklash_ros.bag.compare.compare` of the whole bags.
"""

from __future__ import annotations

import math
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from antibacklash_ros.bag.messages import float64, serialize
from antibacklash_ros.bag.reader import read_bag
from antibacklash_ros.bag.replay import SampleTimes
from antibacklash_ros.bag.run import replay_bag, write_outputs
from antibacklash_ros.bag.topics import COMMAND_ROLES, TIMEBASE_ROLES, BagTopics, MsgType, Role
from antibacklash_ros.bag.writer import BagWriter, Storage
from antibacklash_ros.config import load_config, replace_fields

T0 = 1_700_000_000_000_000_000


def torque_bag(path: Path, seconds: float, rate: float = 1000.0, *, jitter: int = 0,
               extra: tuple[tuple[int, float], ...] = ()) -> Path:
    """A bag of torque commands: a sine of 24 N m at 0.5 Hz every ``1 / rate`` (each
    ``jitter`` ns late, by a fixed pattern), plus ``extra`` (offset [ns], value) commands."""
    topics = BagTopics.from_config(load_config(None))
    n = round(seconds * rate)
    period = round(1e9 / rate)
    rows = [(T0 + i * period + (i * 7919) % (jitter + 1), 24.0 * math.sin(math.pi * i / rate))
            for i in range(n)]
    rows += [(T0 + t, v) for t, v in extra]
    rows.sort(key=lambda r: r[0])
    with BagWriter(path, Storage.SQLITE3) as bag:
        conn = bag.add_topic(topics.torque, MsgType.FLOAT64)
        for t, v in rows:
            bag.write(conn, t, serialize(float64(v), MsgType.FLOAT64))
    return path


def messages(path: Path) -> list[tuple[str, int, bytes]]:
    """Every message of a sqlite3 bag: (topic, bag time, bytes), in the bag's order."""
    db = next(path.glob('*.db3'))
    with sqlite3.connect(db) as con:
        return con.execute('SELECT topics.name, messages.timestamp, messages.data FROM messages JOIN topics '
                           'ON topics.id = messages.topic_id ORDER BY messages.timestamp, messages.id').fetchall()


def whole_replay(source: Path, out: Path, config, topics, tail: float = 0.0):
    """The replay of the whole bag at once, as ``replay_bag`` did before it streamed."""
    contents = read_bag(source, topics, COMMAND_ROLES + (Role.JOINT_STATES,) + TIMEBASE_ROLES)
    from antibacklash_ros.bag.replay import sample_times

    times = sample_times(contents, contents.start, SampleTimes.GRID, config.node.publish_rate, round(tail * 1e9))
    custom = {'antibacklash.samples': 'auto', 'antibacklash.joint_stamps': 'header',
              'antibacklash.command_timing': 'recorded'}
    return write_outputs(out, Storage.SQLITE3, topics, list(contents.commands), config, origin=contents.start,
                         times=times, custom=custom)


CASES = {
    'grid': ({}, {}, 0.0),
    # commands between samples, a rejected one (out of bounds) and a tail after the last message
    'jitter, rejected, tail': ({}, {'jitter': 400_000, 'extra': ((1_234_567, 1e9),)}, 0.0123),
    # a command timeout that expires (a gap in the commands) and after the last command
    'timeout': ({'input.command_timeout': 0.05}, {'extra': ()}, 0.2),
}


@pytest.mark.parametrize('case', list(CASES))
def test_streamed_replay_writes_the_bytes_of_the_whole_replay(case, tmp_path, monkeypatch):
    """Across several chunks of compiled calls and blocks of commands (small blocks here): the
    same messages, byte for byte, and the same summary."""
    import antibacklash_ros.bag.reader as reader

    fields, bag_args, tail = CASES[case]
    config = replace_fields(load_config(None), fields) if fields else load_config(None)
    topics = BagTopics.from_config(config)
    seconds = 3.3
    source = torque_bag(tmp_path / 'src', seconds, **bag_args)
    if case == 'timeout':  # a gap of 0.3 s without commands from 1 s on
        kept = [(t, d) for _, t, d in messages(source) if not T0 + 1e9 <= t < T0 + 1.3e9]
        source = tmp_path / 'gap'
        with BagWriter(source, Storage.SQLITE3) as bag:
            conn = bag.add_topic(topics.torque, MsgType.FLOAT64)
            for t, d in kept:
                bag.write(conn, t, d)
    original = reader.BagScan.__init__

    def small_blocks(self, *args, **kwargs):
        kwargs['chunk'] = 333
        original(self, *args, **kwargs)

    monkeypatch.setattr(reader.BagScan, '__init__', small_blocks)
    fractions = []
    streamed = replay_bag(source, tmp_path / 'streamed', config, topics, tail=tail, progress=fractions.append)
    monkeypatch.undo()
    path, summary = whole_replay(source, tmp_path / 'whole', config, topics, tail)
    assert streamed.source.commands == ()  # it did stream (the whole path keeps the commands)
    assert messages(streamed.path) == messages(path)
    assert streamed.summary == summary
    if case == 'timeout':
        assert summary.timeouts == 2
    if case.startswith('jitter'):
        assert summary.rejected == 1
    assert fractions and fractions[-1] == 1.0 and fractions == sorted(fractions)


# -- the comparison --------------------------------------------------------------------------

DATA = Path(__file__).resolve().parent / 'data' / 'bags'
GOLDEN_CONFIG = DATA / 'golden_config.yaml'


def same_report(streamed, whole) -> None:
    """The numbers of two comparisons, bit for bit: counts, maxima, times, RMS and verdicts (both
    sum the squares correctly rounded, so how the samples were cut into blocks does not show)."""
    assert len(streamed.signals) == len(whole.signals)
    for s, w in zip(streamed.signals, whole.signals, strict=True):
        assert (s.name, s.unit, s.samples, s.recorded_samples, s.coverage, s.note, s.passed, s.tolerance) == \
            (w.name, w.unit, w.samples, w.recorded_samples, w.coverage, w.note, w.passed, w.tolerance)
        for a, b in ((s.max_error, w.max_error), (s.max_at, w.max_at), (s.rms_error, w.rms_error)):
            assert a == b or (math.isnan(a) and math.isnan(b)), (s.name, a, b)


def test_exact_sum_does_not_depend_on_the_blocks():
    """Terms over 600 binades, with sums that cancel, cut into blocks at random: the sum of the
    blocks is the correctly rounded sum of all the terms (math.fsum at once), where a running
    float sum is off; an infinite term or an overflow gives inf, as ``exact_sum`` does."""
    from antibacklash_ros.bag.stream_compare import ExactSum

    rng = np.random.default_rng(10)
    terms = (rng.standard_normal(20_000) * 10.0 ** rng.uniform(-300, 300, 20_000)).tolist()
    terms += [1e300, 1.0, -1e300, 2.0**-1074, 3.0 * 2.0**-1074]
    order = rng.permutation(len(terms))
    terms = [terms[i] for i in order]
    want = math.fsum(terms)
    for _ in range(5):
        cuts = np.sort(rng.choice(len(terms), 40, replace=False)).tolist()
        total = ExactSum()
        for a, b in zip([0, *cuts], [*cuts, len(terms)]):
            total.add(terms[a:b])
        assert total.value() == want
    running = 0.0
    for t in terms:
        running += t
    assert running != want  # the case is one a float accumulator gets wrong
    # A tie broken by a term 57 bits down: a rounded sum plus a rounded rest gives 1.0 here.
    ties = [1.0, 2.0**-53, 2.0**-110]
    for blocks in ([ties], [ties[:1], ties[1:]], [[t] for t in ties]):
        total = ExactSum()
        for block in blocks:
            total.add(list(block))
        assert total.value() == math.fsum(ties) == 1.0 + 2.0**-52
    total = ExactSum()
    total.add([math.inf])
    total.add([1.0])
    assert total.value() == math.inf
    total = ExactSum()
    total.add([1.7e308])
    total.add([1.7e308])  # overflows: inf, as exact_sum of both at once
    assert total.value() == math.inf


@pytest.mark.parametrize('name', ['live_sqlite3', 'offline_sqlite3', 'offline_mcap', 'live_simtime_sqlite3'])
@pytest.mark.parametrize('changed', [False, True])
def test_streamed_compare_reports_the_numbers_of_compare(name, changed, tmp_path):
    """Each golden bag against its replay (the node's own, and one off by a stiffer mesh so that
    the errors are not zero), in blocks of 97 messages: the report of ``compare`` of the whole
    bags; on the node's timebase it streamed (no aligned arrays kept)."""
    from antibacklash_ros.bag.compare import COMPARED_ROLES, compare
    from antibacklash_ros.bag.replay import resolve_origin
    from antibacklash_ros.bag.stream_compare import compare_bags

    config = load_config(GOLDEN_CONFIG)
    if changed:
        config = replace_fields(config, {'stiffness.pinion_pinion.mean': 4.5e8})
    topics = BagTopics.from_config(config)
    result = replay_bag(DATA / name, tmp_path / 'out', config, topics)
    recorded = read_bag(DATA / name, topics, COMPARED_ROLES)
    replayed = read_bag(result.path, topics, COMPARED_ROLES)
    whole = compare(recorded, replayed, resolve_origin(recorded, 'auto'))
    streamed = compare_bags(DATA / name, result.path, topics, lambda rec, rep: resolve_origin(rec, 'auto'),
                            chunk=97)
    assert streamed.time_axis == whole.time_axis
    if whole.time_axis == 'sim_time':
        assert streamed.aligned == ()
    same_report(streamed, whole)
    if changed:
        assert any(s.max_error > 0 for s in whole.signals if s.samples)


# -- memory flat in the bag's length ----------------------------------------------------------

def _peak(call) -> int:
    """Peak of the memory Python and numpy allocate during ``call()`` [bytes] (tracemalloc: no
    wall clock, no other process in it)."""
    import gc
    import tracemalloc

    gc.collect()
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        call()
        return tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()


def test_replay_and_compare_memory_is_flat_in_the_bag_length(tmp_path, capsys):
    """Replay and compare (``bag compare REPLAYED1 REPLAYED2``) of a torque bag of 10 s and of one
    4 times as long at 1 kHz: the peak of each grows by less than 2 MB. Both bags are longer than a
    block of :class:`~antibacklash_ros.bag.reader.BagScan` (8192 messages), so the read-ahead is
    the same; holding the whole bag would add 30 000 commands (a Python object each, hundreds of
    bytes) and 2 x 30 000 ticks of outputs (96 bytes each at least): more than 10 MB for either
    (the whole-array path grows by about 16 MB in replay and 13 MB in compare here)."""
    from antibacklash_ros.cli.main import main

    config = load_config(None)
    topics = BagTopics.from_config(config)
    replay_bag(torque_bag(tmp_path / 'warm', 0.01), tmp_path / 'warm_out', config, topics, rate=1000.0)
    peaks = {}
    for seconds in (10.0, 40.0):
        source = torque_bag(tmp_path / f'src{seconds:g}', seconds)
        outs = [tmp_path / f'out{seconds:g}_{i}' for i in (1, 2)]
        # Replayed once before the measure: the integrator's step tables (built per contact state and
        # speed first met, and kept) are then built outside it; they grow with the run, not the bag.
        replay_bag(source, outs[1], config, topics, rate=1000.0)
        replay_peak = _peak(lambda s=source, o=outs[0]: replay_bag(s, o, config, topics, rate=1000.0))
        compare_peak = _peak(lambda o=outs: main(['bag', 'compare', str(o[0]), str(o[1])]))
        out = capsys.readouterr().out
        assert 'PASS' in out and 'time axis: sim_time' in out
        assert f' {round(seconds * 1000):>7}   1.0000' in out  # every tick (one per command) compared
        peaks[seconds] = replay_peak, compare_peak
    (replay_short, compare_short), (replay_long, compare_long) = peaks[10.0], peaks[40.0]
    assert replay_long - replay_short < 2e6, peaks
    assert compare_long - compare_short < 2e6, peaks


# -- the node's rule over a run of commands at once -------------------------------------------

@pytest.mark.parametrize('timeout', [0.0, 0.004])
@pytest.mark.parametrize('seed', range(6))
def test_a_run_of_commands_makes_the_events_of_one_command_at_a_time(timeout, seed):
    """``_Events._take_run`` (a run of Float64 torques at once, numpy) against ``_take`` (one
    message at a time, the node's rule as replay() applies it) on the same stream, cut into runs at
    random: rejected values (NaN, inf, beyond input.max_torque, its edge), gaps shorter and longer
    than the timeout, runs that begin timed out, all rejected or empty. The same events, counters
    and clock after every run."""
    from antibacklash_ros.bag.reader import Command, CommandKind, CommandRun
    from antibacklash_ros.bag.stream_replay import _Events

    config = replace_fields(load_config(None), {'input.command_timeout': timeout, 'input.max_torque': 100.0})
    rng = np.random.default_rng(seed)
    n = 400
    gaps = rng.choice([1_000_000, 2_500_000, 3_999_999, 4_000_000, 4_000_001, 9_000_000, 0], size=n,
                      p=[0.5, 0.15, 0.05, 0.05, 0.05, 0.15, 0.05])
    t = T0 + 123_456 + np.cumsum(gaps)
    values = rng.uniform(-120.0, 120.0, size=n)
    odd = rng.random(n)
    values[odd < 0.05] = np.nan
    values[(odd >= 0.05) & (odd < 0.08)] = np.inf
    values[(odd >= 0.08) & (odd < 0.11)] = 100.0
    values[(odd >= 0.11) & (odd < 0.13)] = -np.nextafter(100.0, 200.0)
    values[150:190] = np.nan  # a long stretch of rejected commands: timed out within it
    cuts = np.sort(rng.choice(np.arange(1, n), size=25, replace=False))
    cuts = np.concatenate([[0], cuts, cuts[:3], [n]])  # (empty runs too)
    cuts.sort()
    one, runs = _Events(config, T0, iter(())), _Events(config, T0, iter(()))
    topic = '/torque'
    for a, b in zip(cuts[:-1], cuts[1:]):
        for i in range(a, b):
            one._take([Command(int(t[i]), CommandKind.TORQUE, float(values[i]), topic, 0, i)])
        if b > a:
            runs._take_run(CommandRun(CommandKind.TORQUE, topic, t[a:b].copy(), values[a:b].copy(),
                                      np.arange(a, b)))
        for name in ('steps', 'torques', 'accepted_steps', 'accepted', 'rejected', 'timeouts', 'last_drive',
                     'timed_out'):
            got, want = getattr(runs, name), getattr(one, name)
            assert got == want or (isinstance(want, list) and np.array_equal(got, want, equal_nan=True)), name
    assert one.rejected > 40 and one.accepted > 200
    if timeout:
        assert one.timeouts > 10  # the gaps above the timeout, the rejected stretch
    else:
        assert one.timeouts == 0


def test_float64_commands_read_at_once_are_the_values_read_one_by_one():
    """A run of Float64 commands is decoded in one numpy read where every message is 12 bytes,
    one by one otherwise (a writer that pads), to the values of decode.float64 either way."""
    import struct

    from antibacklash_ros.bag import decode

    values = [0.0, -24.0, 1e-300, math.pi, -0.0, 1e6, float('inf')]
    plain = [b'\x00\x01\x00\x00' + struct.pack('<d', v) for v in values]
    padded = [*plain[:3], plain[3] + b'\x00' * 4, *plain[4:]]  # one of 16 bytes
    for datas in (plain, padded, [memoryview(d) for d in plain]):
        got = decode.float64_values(datas)
        assert got.dtype == np.float64 and got.flags.writeable
        np.testing.assert_array_equal(got, [decode.float64(d) for d in datas])
        assert [math.copysign(1, v) for v in got] == [math.copysign(1, v) for v in values]
    assert decode.float64_values([]).size == 0
