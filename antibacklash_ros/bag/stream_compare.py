"""Comparing two bags on the node's ticks as they are read: memory flat in the bags' length.

:func:`~antibacklash_ros.bag.compare.compare` takes two whole bags. When both carry
``sim_time`` counted from one zero (the exact time axis), every output of a bag sits on the
simulated step of its tick, and those steps grow with the bag (a node that is never reset).
:func:`compare_bags` then reads both bags a block at a time and merge-joins them:

* in each bag, a joint state takes the ``time_ref`` of the first ``sim_time`` stamped at or
  after it (its own tick when the stamps are equal, else none), a ``dte`` that of the first
  ``sim_time`` recorded at or after it (none past the last; ticks claimed by two are left
  out), as :func:`~antibacklash_ros.bag.compare._tick_steps` and ``_tick_after`` do;
* the first sample of each tick of one bag meets the first of the same tick of the other
  (what :func:`numpy.intersect1d` keeps), once neither bag can still bring that tick;
* per signal the samples compared, the largest error (the first of equals, in tick order)
  and the sum of the squared errors (kept exactly, :class:`ExactSum`) are kept, and the
  recorded samples counted (:func:`~antibacklash_ros.bag.compare.recorded_count`); the
  same-timebase test of ``compare`` (ticks stamped
  alike have one ``time_ref``) runs on the ``sim_time`` of both as they pass.

Only the rows not yet joined are held: a few blocks. The report is that of ``compare``, bit
for bit: the same counts, maxima and times, and the RMS of the same correctly rounded sum of
the squares (:func:`~antibacklash_ros.bag.compare.exact_sum`, test_bag_stream).

Bags this cannot take (no ``sim_time`` in one, ticks whose ``time_ref`` goes back: a reset
of the node, another timebase, a plot asked for) are compared whole by ``compare``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.bag.compare import (
    COMPARED_ROLES,
    DEFAULT_MIN_COVERAGE,
    Comparison,
    SignalError,
    Tolerance,
    Tolerances,
    _kind,
    compare,
    exact_sum,
    recorded_count,
    rms_of,
)
from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.reader import MECHANISM_KEY, BagScan, read_bag
from antibacklash_ros.bag.topics import JOINT_NAMES, Role

if TYPE_CHECKING:
    from collections.abc import Callable
    from pathlib import Path

    from antibacklash_ros.bag.reader import BagContents, Block
    from antibacklash_ros.bag.topics import BagTopics
    from antibacklash_ros.model.mechanisms.base import MechanismModel

_LOW = -(2**63)
_HIGH = 2**63 - 1


class NotStreamable(Exception):  # noqa: N818 - a signal to compare_bags, not an error
    """The bags cannot be compared on the exact time axis as they are read."""


class _Keyed:
    """Rows of a non-decreasing key, the first of each key kept, waiting to be joined."""

    def __init__(self, width: int) -> None:
        self.keys = np.zeros(0, dtype=np.int64)
        self.values = np.zeros((0, width))
        self.last = _LOW  # largest key pushed
        self.ended = False

    @property
    def frontier(self) -> int:
        """No row of a key below this can still come (all keys up to it are known)."""
        return _HIGH if self.ended else self.last

    def push(self, keys: np.ndarray, values: np.ndarray) -> None:
        if not keys.size:
            return
        if keys[0] < self.last or np.any(keys[1:] < keys[:-1]):
            raise NotStreamable('ticks go back in time_ref (a reset of the node)')
        first = np.ones(keys.size, dtype=bool)
        first[0] = keys[0] != self.last
        first[1:] = keys[1:] != keys[:-1]
        self.keys = np.concatenate([self.keys, keys[first]])
        self.values = np.concatenate([self.values, values[first]])
        self.last = int(keys[-1])


def _join(a: _Keyed, b: _Keyed) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rows of keys both have, up to where neither can bring one more: keys, a's, b's."""
    limit = min(a.frontier, b.frontier)
    ia = int(np.searchsorted(a.keys, limit, side='right'))
    ib = int(np.searchsorted(b.keys, limit, side='right'))
    keys, i, j = np.intersect1d(a.keys[:ia], b.keys[:ib], assume_unique=True, return_indices=True)
    out = keys, a.values[i], b.values[j]
    a.keys, a.values = a.keys[ia:], a.values[ia:]
    b.keys, b.values = b.keys[ib:], b.values[ib:]
    return out


class _Single:
    """Drops the rows of a key that occurs more than once (``_tick_after``'s ticks claimed twice)
    and those of key -1 (no tick); the keys that are not -1 must not decrease."""

    def __init__(self, into: _Keyed) -> None:
        self.into = into
        self.top = _LOW  # the largest key not -1 so far
        self.key = _LOW  # the run held back (it may go on): its key, its first row, its length
        self.row = np.zeros(0)
        self.count = 0

    def push(self, keys: np.ndarray, values: np.ndarray) -> None:
        if not keys.size:
            return
        ticks = keys[keys >= 0]
        if ticks.size and (ticks[0] < self.top or np.any(ticks[1:] < ticks[:-1])):
            raise NotStreamable('ticks go back in time_ref (a reset of the node)')
        if ticks.size:
            self.top = int(ticks[-1])
        if self.count:
            keys = np.concatenate([np.array([self.key], dtype=np.int64), keys])
            values = np.concatenate([self.row[None, :], values])
        starts = np.flatnonzero(np.concatenate([[True], keys[1:] != keys[:-1]]))
        lengths = np.diff(np.concatenate([starts, [keys.size]]))
        if self.count:
            lengths[0] += self.count - 1
        idx = starts[:-1][lengths[:-1] == 1]
        idx = idx[keys[idx] >= 0]
        self.into.push(keys[idx], values[idx])
        self.key, self.row, self.count = int(keys[starts[-1]]), values[starts[-1]].copy(), int(lengths[-1])

    def end(self) -> None:
        if self.count == 1 and self.key >= 0:
            self.into.push(np.array([self.key], dtype=np.int64), self.row[None, :])
        self.count = 0
        self.into.ended = True


class _Side:
    """One bag read a block at a time, its outputs put on their ticks."""

    def __init__(self, scan: BagScan, columns: int, check: Callable[[BagContents], None] | None = None) -> None:
        self.scan = scan
        self.check = check
        self.blocks = scan.blocks()
        self.columns = columns
        self.ended = False
        self.has_dte = scan.has(Role.DTE)
        # sim_time still needed: stamps, bag times, time_ref
        self.st = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))
        self.js = (np.zeros(0, dtype=np.int64), np.zeros((0, columns)))  # waiting for their tick
        self.dte = (np.zeros(0, dtype=np.int64), np.zeros(0))
        self.last_js_stamp = _LOW
        self.last_dte_time = _LOW
        self.joints = _Keyed(columns)  # tick -> positions
        self.dte_ticks = _Keyed(1)  # tick -> dte
        self.single = _Single(self.dte_ticks)
        self.ticks = _Keyed(1)  # sim_time stamp -> time_ref (the same-timebase test)
        self.js_rows = 0
        self.stamped = False  # a joint state stamped other than 0 was read
        self.js_finite = np.zeros(columns, dtype=np.int64)
        self.dte_rows = 0
        self.dte_finite = 0
        self._check()

    def _check(self) -> None:
        """``check`` what the bag says of itself once it is known: its kind in its metadata, else
        the names of its first joint state (or that it has none)."""
        scan = self.scan
        if self.check is not None and (self.ended or scan.recorded_joints is not None
                                       or scan.custom_data.get(MECHANISM_KEY) is not None):
            check, self.check = self.check, None
            check(scan.contents())

    def read(self) -> None:
        block = next(self.blocks, None)
        if block is None:
            self.ended = True
            self._check()
            if not self.stamped and self.js_rows > 1:
                # unstamped joint states: read_bag puts them on their bag times
                raise NotStreamable('joint states all stamped 0')
        else:
            self._take(block)
            self._check()
        self._resolve()
        if self.ended:
            self.joints.ended = True
            self.single.end()
            self.ticks.ended = True

    def _take(self, block: Block) -> None:
        times, stamps, values = block.series[Role.SIM_TIME]
        if len(times):
            st_stamps = np.frombuffer(stamps, dtype=np.int64)
            st_refs = np.frombuffer(values, dtype=np.int64)
            self.st = tuple(np.concatenate([a, b]) for a, b in zip(
                self.st, (st_stamps, np.frombuffer(times, dtype=np.int64), st_refs), strict=True))
            self.ticks.push(st_stamps, st_refs[:, None].astype(float))
        times, stamps, values = block.series[Role.JOINT_STATES]
        if len(times):
            js_stamps = np.frombuffer(stamps, dtype=np.int64)
            rows = np.frombuffer(values, dtype=float).reshape(-1, self.columns)
            self.js = (np.concatenate([self.js[0], js_stamps]), np.concatenate([self.js[1], rows]))
            self.js_rows += rows.shape[0]
            self.js_finite += np.isfinite(rows).sum(axis=0)
            self.stamped = self.stamped or bool(js_stamps.any())
            self.last_js_stamp = int(js_stamps[-1])
        times, _, values = block.series[Role.DTE]
        if len(times):
            dte_times = np.frombuffer(times, dtype=np.int64)
            dte = np.frombuffer(values, dtype=float)
            self.dte = (np.concatenate([self.dte[0], dte_times]), np.concatenate([self.dte[1], dte]))
            self.dte_rows += dte.size
            self.dte_finite += int(np.isfinite(dte).sum())
            self.last_dte_time = int(dte_times[-1])

    def _resolve(self) -> None:
        st_stamps, st_times, st_refs = self.st
        n = st_stamps.size
        top_stamp = _HIGH if self.ended else (int(st_stamps[-1]) if n else _LOW)
        top_time = _HIGH if self.ended else (int(st_times[-1]) if n else _LOW)
        # joint states: the sim_time of the same stamp (the first at or after it)
        stamps, rows = self.js
        # (stamps that are all 0 so far may yet turn out to be none: wait for one that is not)
        ready = int(np.searchsorted(stamps, top_stamp, side='right')) if self.stamped or self.ended else 0
        if ready:
            s = stamps[:ready]
            if n:
                j = np.clip(np.searchsorted(st_stamps, s), 0, n - 1)
                ref = np.where(st_stamps[j] == s, st_refs[j], -1)
            else:
                ref = np.full(ready, -1, dtype=np.int64)
            ok = ref >= 0
            self.joints.push(ref[ok], rows[:ready][ok])
            self.js = (stamps[ready:], rows[ready:])
        # dte: the first sim_time recorded at or after it
        times, dte = self.dte
        ready = int(np.searchsorted(times, top_time, side='right'))
        if ready:
            j = np.searchsorted(st_times, times[:ready], side='left')
            ref = np.where(j < n, st_refs[np.minimum(j, max(n - 1, 0))] if n else -1, -1).astype(np.int64)
            self.single.push(ref, dte[:ready, None])
            self.dte = (times[ready:], dte[ready:])
        # forget the sim_time no joint state or dte still to come can take
        keep_js = self.js[0][0] if self.js[0].size else self.last_js_stamp
        cut = int(np.searchsorted(st_stamps, keep_js, side='left'))
        if self.has_dte:
            keep_dte = self.dte[0][0] if self.dte[0].size else self.last_dte_time
            cut = min(cut, int(np.searchsorted(st_times, keep_dte, side='left')))
        if cut:
            self.st = (st_stamps[cut:], st_times[cut:], st_refs[cut:])

    @property
    def progress(self) -> int:
        """The last tick stamp read."""
        return _HIGH if self.ended else self.ticks.last


class ExactSum:
    """A sum of floats kept exactly, a block of terms at a time, in a few floats.

    :attr:`partials` are floats whose exact sum is the exact sum of every term added (each the
    correctly rounded rest of the one before, so at most about 40 for any doubles, a few in
    practice); :meth:`value` is then :func:`~antibacklash_ros.bag.compare.exact_sum` of all the
    terms at once, the same float however the terms were cut into blocks.
    """

    def __init__(self) -> None:
        self.partials: list[float] = []

    def add(self, terms: list[float]) -> None:
        """Add terms (finite or +inf; the squares of errors)."""
        terms = self.partials + terms
        partials: list[float] = []
        while True:
            rest = exact_sum(terms)
            if not math.isfinite(rest):  # an infinite term or an overflow: the sum stays inf
                self.partials = [math.inf]
                return
            if rest == 0.0:
                break
            partials.append(rest)
            terms.append(-rest)
        self.partials = partials

    def value(self) -> float:
        """The sum, correctly rounded."""
        return exact_sum(self.partials)


class _Stat:
    """The errors of one signal, a chunk of matched samples at a time."""

    def __init__(self) -> None:
        self.samples = 0
        self.max_error = -1.0
        self.max_at = math.nan
        self.bad_at: float | None = None
        self.squares = ExactSum()  # of the errors

    def add(self, t: np.ndarray, rec: np.ndarray, rep: np.ndarray) -> None:
        if not t.size:
            return
        self.samples += t.size
        err = np.abs(rec - rep)
        bad = ~np.isfinite(err)
        if self.bad_at is not None:
            return
        if bad.any():
            self.bad_at = float(t[int(np.argmax(bad))])
            return
        i = int(np.argmax(err))
        if err[i] > self.max_error:
            self.max_error, self.max_at = float(err[i]), float(t[i])
        self.squares.add((err**2).tolist())

    def result(self, name: str, unit: str, tol: Tolerance, recorded_samples: int,
               min_coverage: float) -> SignalError:
        """As ``compare._errors`` of the same samples."""
        n = self.samples
        coverage = n / recorded_samples if recorded_samples else 0.0
        if not recorded_samples:
            return SignalError(name, unit, 0, math.nan, math.nan, math.nan, tol, False, 0, 0.0,
                               'not in the recorded bag (no such joint, or no finite value)')
        if not n:
            return SignalError(name, unit, 0, math.nan, math.nan, math.nan, tol, False, recorded_samples, 0.0,
                               'no recorded sample falls on the replay')
        if self.bad_at is not None:
            max_error = rms_error = math.inf
            at = self.bad_at
        else:
            max_error, at = self.max_error, self.max_at
            rms_error = rms_of(self.squares.value(), n)
        note = ''
        if coverage < min_coverage:
            note = (f'only {n} of {recorded_samples} recorded samples compared ({coverage:.4g} < '
                    f'--min-coverage {min_coverage:g})')
        passed = bool(max_error <= tol.max and rms_error <= tol.rms and not note)
        return SignalError(name, unit, n, max_error, rms_error, at, tol, passed, recorded_samples, coverage, note)


def _stream_ticks(rec_scan: BagScan, rep_scan: BagScan, tol: Tolerances, joints: tuple[str, ...],
                  min_coverage: float, replayed_name: str,
                  check: Callable[[BagContents], None] | None) -> Comparison:
    names = rec_scan.joint_names
    columns = len(names)
    rec, rep = _Side(rec_scan, columns, check), _Side(rep_scan, columns, check)
    index = [names.index(joint) if joint in names else -1 for joint in joints]
    stats = [_Stat() for _ in joints]
    dte = _Stat()
    same = 0
    while not (rec.ended and rep.ended):
        side = rec if not rec.ended and (rep.ended or rec.progress <= rep.progress) else rep
        side.read()
        stamps, a, b = _join(rec.ticks, rep.ticks)
        if not np.array_equal(a, b):
            raise NotStreamable('ticks stamped alike with another time_ref: another timebase')
        same += stamps.size
        ticks, a, b = _join(rec.joints, rep.joints)
        if ticks.size:
            t = ticks / 1e9
            for stat, j in zip(stats, index, strict=True):
                if j >= 0:
                    ok = np.isfinite(a[:, j])
                    stat.add(t[ok], a[ok, j], b[ok, j])
        ticks, a, b = _join(rec.dte_ticks, rep.dte_ticks)
        if ticks.size:
            ok = np.isfinite(a[:, 0])
            dte.add(ticks[ok] / 1e9, a[ok, 0], b[ok, 0])
    if not same:
        raise NotStreamable('no tick stamped alike in both')
    for scan, side in ((rec_scan, rec), (rep_scan, rep)):
        if not side.js_rows:
            raise BagError(f'{scan.path}: no recorded joint states to compare')
    signals = []
    for joint, stat, j in zip(joints, stats, index, strict=True):
        kind, unit = _kind(joint, tol)
        count = recorded_count(int(rec.js_finite[j]), rec.js_rows) if j >= 0 else 0
        signals.append(stat.result(joint, unit, kind, count, min_coverage))
    dte_count = recorded_count(rec.dte_finite, rec.dte_rows)
    if not dte_count or not rep.dte_rows:
        signals.append(_Stat().result('dte', 'm', tol.dte, dte_count, min_coverage))
    else:
        signals.append(dte.result('dte', 'm', tol.dte, dte_count, min_coverage))
    return Comparison(str(rec_scan.path), replayed_name, tuple(signals), (), min_coverage, 'sim_time')


def compare_bags(
    recorded: str | Path,
    replayed: str | Path,
    topics: BagTopics,
    origin_of: Callable[[BagContents, BagContents], int],
    tolerances: Tolerances | None = None,
    *,
    min_coverage: float = DEFAULT_MIN_COVERAGE,
    joints: tuple[str, ...] = JOINT_NAMES,
    mechanism: MechanismModel | None = None,
    replayed_name: str | None = None,
    chunk: int = 8192,
    check: Callable[[BagContents], None] | None = None,
) -> Comparison:
    """:func:`~antibacklash_ros.bag.compare.compare` of two bags read from their paths, a block at a
    time on the exact time axis (see the module docstring), else whole.

    Args:
        recorded: The bag with the recorded outputs.
        replayed: The bag written by the replay of ``recorded``.
        topics: Names of the topics.
        origin_of: The replay's simulated time zero on the recorded bag [ns] from the two whole
            bags (asked only when they are compared whole: the exact axis needs none).
        tolerances: Allowed errors; the defaults when None.
        min_coverage: Share of the recorded samples of each signal that must be compared, in [0, 1].
        joints: The joints to compare (the mechanism's).
        mechanism: The configured mechanism (the joints' columns; None: the three-pinion kind).
        replayed_name: What to call the replayed bag in the report (its path when None).
        chunk: Messages per block read.
        check: Called with what each bag says of itself (its metadata, the names of its first
            joint state: ``BagContents`` without series) as soon as that is read, before its
            outputs are compared; it raises to refuse the bag (e.g. ``check_mechanism``).

    Raises:
        BagError: As ``compare`` and :func:`~antibacklash_ros.bag.reader.read_bag`.
    """
    tol = tolerances or Tolerances()
    if not (0.0 <= min_coverage <= 1.0):
        raise BagError(f'min_coverage = {min_coverage!r}: must be in [0, 1]')
    name = str(replayed) if replayed_name is None else replayed_name
    scans = []
    try:
        for path in (recorded, replayed):
            scans.append(BagScan(path, topics, COMPARED_ROLES, require=(Role.JOINT_STATES,),
                                 mechanism=mechanism, chunk=chunk))
        if all(scan.has(Role.SIM_TIME) for scan in scans):
            try:
                return _stream_ticks(scans[0], scans[1], tol, tuple(joints), min_coverage, name, check)
            except NotStreamable:
                pass
    finally:
        for scan in scans:
            scan.close()
    rec = read_bag(recorded, topics, COMPARED_ROLES, require=(Role.JOINT_STATES,), mechanism=mechanism)
    if check is not None:
        check(rec)
    rep = read_bag(replayed, topics, COMPARED_ROLES, require=(Role.JOINT_STATES,), mechanism=mechanism)
    if check is not None:
        check(rep)
    result = compare(rec, rep, origin_of(rec, rep), tol, min_coverage=min_coverage, joints=tuple(joints))
    return Comparison(result.recorded, name, result.signals, result.aligned, result.min_coverage,
                      result.time_axis)
