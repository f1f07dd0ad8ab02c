"""Comparing replayed outputs against the outputs recorded in a bag.

Both sides are put on one time axis, simulated time since the replay origin:

* recorded ``joint_states`` by their header stamps (shifted by the bag's clock
  offset when they are stamped with the twin's simulated time, see
  :attr:`~antibacklash_ros.bag.reader.BagContents.clock_offset`); the replayed
  positions are interpolated linearly at these times (exact when both sides
  sample the same grid, as the node and the replay do at ``node.publish_rate``);
* ``dte`` (Float64 has no header) by the header stamp of the joint state of the
  same tick (the one recorded last at or before it), else by its bag time; it
  is matched to the nearest replayed sample.

When both bags carry ``sim_time`` (the node's, and every replay's) counted from the same
zero (the replay took the node's timebase: ``--command-timing applied``), the time axis is
exact instead: each output is put on the simulated step its tick ended at (the
``time_ref`` of the ``sim_time`` with the same header stamp; a ``dte`` takes the first
``sim_time`` recorded at or after it: the node publishes it last in each tick) and samples
are matched by equal steps, with no interpolation.

For each signal the maximum and RMS absolute errors (the squares summed correctly rounded,
:func:`exact_sum`) are checked against tolerances, and the share of the recorded samples
that could be compared (the coverage) against ``min_coverage``. The comparison passes only
when every signal of the twin (each joint of the mechanism and ``dte``) is in the recorded
bag, within both tolerances and covered: a comparison of nothing, or of a small part, fails.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.replay import CLOCK_OFFSET_THRESHOLD
from antibacklash_ros.bag.topics import JOINT_NAMES, Role

COMPARED_ROLES = (Role.JOINT_STATES, Role.DTE, Role.SIM_TIME)
"""The topics a comparison reads (the others are not read at all)."""

DEFAULT_MIN_COVERAGE = 0.99
"""Share of the recorded samples of each signal that must be compared for a pass."""

if TYPE_CHECKING:
    from collections.abc import Iterable
    from pathlib import Path

    from antibacklash_ros.bag.reader import BagContents


def plain_json(value: object) -> object:
    """``value`` with each non-finite float as None: JSON has no NaN or Infinity (Python's json
    writes them, and strict readers refuse the report)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: plain_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain_json(v) for v in value]
    return value


@dataclass(frozen=True)
class Tolerance:
    """Allowed absolute error of one signal.

    Attributes:
        max: Largest error allowed at any sample.
        rms: Largest root-mean-square error allowed.
    """

    max: float
    rms: float


@dataclass(frozen=True)
class Tolerances:
    """Tolerances per kind of signal (SI units).

    The defaults pass a replay of a bag made by the same model and configuration
    (errors are zero or round-off) and fail for any change of the physics that
    moves the mesh deflections by more than about a nanometre.

    Attributes:
        angle: Pinion angles [rad].
        rack: Rack position [m].
        dte: Dynamic transmission error [m].
    """

    angle: Tolerance = field(default_factory=lambda: Tolerance(1e-7, 1e-8))
    rack: Tolerance = field(default_factory=lambda: Tolerance(1e-9, 1e-10))
    dte: Tolerance = field(default_factory=lambda: Tolerance(1e-9, 1e-10))


@dataclass(frozen=True)
class SignalError:
    """Errors of one signal.

    Attributes:
        name: Signal (joint name or ``dte``).
        unit: Its unit.
        samples: Samples compared.
        max_error: Largest absolute error.
        rms_error: Root-mean-square error.
        max_at: Time of the largest error [s since the origin].
        tolerance: What was allowed.
        passed: Both errors within the tolerance and the coverage reached.
        recorded_samples: Recorded samples of the signal, NaN ones too (:func:`recorded_count`).
        coverage: ``samples / recorded_samples`` (0 when nothing was recorded).
        note: Why a signal could not be compared (empty when it was).
    """

    name: str
    unit: str
    samples: int
    max_error: float
    rms_error: float
    max_at: float
    tolerance: Tolerance
    passed: bool
    recorded_samples: int = 0
    coverage: float = 1.0
    note: str = ''


@dataclass(frozen=True)
class Aligned:
    """Recorded and replayed samples of one signal at the same times.

    Attributes:
        name: Signal.
        unit: Its unit.
        time: Simulated time since the origin [s].
        recorded: Recorded values.
        replayed: Replayed values at the same times.
    """

    name: str
    unit: str
    time: np.ndarray
    recorded: np.ndarray
    replayed: np.ndarray


@dataclass(frozen=True)
class Comparison:
    """The result of a comparison.

    Attributes:
        recorded: Path of the bag with the recorded outputs.
        replayed: Path of the replayed bag (or a description).
        signals: Errors per signal.
        aligned: The samples compared, for plots (signals with samples only).
        min_coverage: Share of each signal's recorded samples that had to be compared.
        time_axis: ``'sim_time'`` (exact steps) or ``'stamps'`` (header stamps, interpolated).
    """

    recorded: str
    replayed: str
    signals: tuple[SignalError, ...]
    aligned: tuple[Aligned, ...]
    min_coverage: float = DEFAULT_MIN_COVERAGE
    time_axis: str = 'stamps'

    @property
    def passed(self) -> bool:
        """True when there are signals and every one is within its tolerances and covered."""
        return bool(self.signals) and all(s.passed for s in self.signals)

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready summary (no sample arrays)."""
        return {'recorded': self.recorded, 'replayed': self.replayed, 'passed': self.passed,
                'min_coverage': self.min_coverage, 'time_axis': self.time_axis,
                'signals': [asdict(s) for s in self.signals]}

    def to_json(self) -> str:
        """The summary as JSON text."""
        return json.dumps(plain_json(self.to_dict()), indent=2, allow_nan=False)

    def report(self) -> str:
        """A short text report, one line per signal and a verdict."""
        lines = [f'recorded: {self.recorded}', f'replayed: {self.replayed}',
                 f'time axis: {self.time_axis}; coverage required: {self.min_coverage:.4g} of the recorded '
                 'samples of each signal',
                 f'{"signal":<14} {"unit":<4} {"samples":>7} {"coverage":>8} {"max error":>11} {"(tol)":>9} '
                 f'{"rms error":>11} {"(tol)":>9} {"at [s]":>9}  result']
        for s in self.signals:
            if s.note:
                lines.append(f'{s.name:<14} {s.unit:<4} {s.samples:>7} {s.coverage:>8.4f}  FAIL: {s.note}')
                continue
            lines.append(
                f'{s.name:<14} {s.unit:<4} {s.samples:>7} {s.coverage:>8.4f} {s.max_error:>11.3e} '
                f'{s.tolerance.max:>9.1e} {s.rms_error:>11.3e} {s.tolerance.rms:>9.1e} {s.max_at:>9.4f}  '
                f'{"ok" if s.passed else "FAIL"}')
        if not self.signals:
            lines.append('nothing to compare')
        lines.append('PASS' if self.passed else 'FAIL')
        return '\n'.join(lines)


def _origin_of(bag: BagContents) -> int:
    text = bag.custom_data.get('antibacklash.origin_ns')
    try:
        return int(text) if text is not None else bag.start
    except ValueError:
        return bag.start


def _stamp_shift(bag: BagContents) -> int:
    offset = bag.clock_offset
    return offset if offset is not None and offset > CLOCK_OFFSET_THRESHOLD else 0


def _dte_times(bag: BagContents) -> np.ndarray:
    """Times of the DTE samples on the bag clock [s]: the stamp of their tick.

    Float64 has no header; the node publishes the joint states and the DTE of a
    tick together, joint states first, so a DTE sample takes the header stamp of
    the joint state recorded last at or before it (its bag time if there is none).
    """
    dte = bag.dte.times
    js = bag.joint_states
    if js is None or not len(js):
        return dte / 1e9
    i = np.searchsorted(js.times, dte, side='right') - 1
    stamps = js.stamps + _stamp_shift(bag)
    return np.where(i >= 0, stamps[np.maximum(i, 0)], dte) / 1e9


def exact_sum(values: Iterable[float]) -> float:
    """The sum of ``values``, correctly rounded (:func:`math.fsum`: it does not depend on their
    order or on how they are cut, so a sum taken a block at a time can give the same float);
    inf when it overflows."""
    try:
        return math.fsum(values)
    except OverflowError:  # finite terms whose sum is beyond the largest float
        return math.inf


def rms_of(sum_squares: float, samples: int) -> float:
    """Root-mean-square from the sum of the squares (:func:`exact_sum`) of ``samples`` values."""
    return math.sqrt(sum_squares / samples)


def _errors(name: str, unit: str, t: np.ndarray, rec: np.ndarray, rep: np.ndarray,
            tol: Tolerance, recorded_samples: int, min_coverage: float) -> tuple[SignalError, Aligned | None]:
    coverage = t.size / recorded_samples if recorded_samples else 0.0
    if not recorded_samples:
        return SignalError(name, unit, 0, math.nan, math.nan, math.nan, tol, False, 0, 0.0,
                           'not in the recorded bag (no such joint, or no finite value)'), None
    if not t.size:
        return SignalError(name, unit, 0, math.nan, math.nan, math.nan, tol, False, recorded_samples, 0.0,
                           'no recorded sample falls on the replay'), None
    err = np.abs(rec - rep)
    bad = ~np.isfinite(err)
    i = int(np.argmax(bad)) if bad.any() else int(np.argmax(err))
    max_error = math.inf if bad.any() else float(err[i])
    rms_error = math.inf if bad.any() else rms_of(exact_sum((err**2).tolist()), err.size)
    note = ''
    if coverage < min_coverage:
        note = (f'only {t.size} of {recorded_samples} recorded samples compared ({coverage:.4g} < '
                f'--min-coverage {min_coverage:g})')
    passed = bool(max_error <= tol.max and rms_error <= tol.rms and not note)
    return (SignalError(name, unit, int(t.size), max_error, rms_error, float(t[i]), tol, passed,
                        recorded_samples, coverage, note),
            Aligned(name, unit, t, rec, rep))


def _kind(joint: str, tol: Tolerances) -> tuple[Tolerance, str]:
    return (tol.rack, 'm') if joint == 'rack_joint' else (tol.angle, 'rad')


def _tick_steps(bag: BagContents, stamps: np.ndarray) -> np.ndarray:
    """``time_ref`` [ns] of the tick of each header stamp; -1 where no ``sim_time`` has it."""
    st = bag.sim_time
    j = np.clip(np.searchsorted(st.stamps, stamps), 0, st.stamps.size - 1)
    return np.where(st.stamps[j] == stamps, st.values[j], -1).astype(np.int64)


def _tick_after(bag: BagContents, times: np.ndarray) -> np.ndarray:
    """``time_ref`` [ns] of the tick of each message without header at bag ``times``.

    The node publishes a tick's ``dte`` before its ``sim_time``, so a ``dte`` belongs to the
    first ``sim_time`` recorded at or after it (-1 past the last one). Ticks received in a
    burst (a late node catching up) can arrive out of that order; samples that then claim
    the same tick are left out of the comparison (their coverage shows).
    """
    st = bag.sim_time
    j = np.searchsorted(st.times, times, side='left')
    ref = np.where(j < st.times.size, st.values[np.minimum(j, st.times.size - 1)], -1).astype(np.int64)
    _, first, counts = np.unique(ref, return_index=True, return_counts=True)
    dup = np.zeros(ref.size, dtype=bool)
    for value in _[counts > 1]:
        dup |= ref == value
    return np.where(dup, -1, ref)


def _same_timebase(recorded: BagContents, replayed: BagContents) -> bool:
    """Both bags have ``sim_time`` and count simulated time from the same zero: the ticks
    stamped alike in both have the same ``time_ref`` (a replay on the node's timebase, or
    two replays from one origin), and there are such ticks."""
    if any(b.sim_time is None or not len(b.sim_time) for b in (recorded, replayed)):
        return False
    a, b = recorded.sim_time, replayed.sim_time
    _, i, j = np.intersect1d(a.stamps, b.stamps, return_indices=True)
    return bool(i.size) and bool(np.array_equal(a.values[i], b.values[j]))


def _compare_ticks(recorded: BagContents, replayed: BagContents, tol: Tolerances, joints: tuple[str, ...],
                   min_coverage: float) -> tuple[list[SignalError], list[Aligned]]:
    signals: list[SignalError] = []
    aligned: list[Aligned] = []
    rec_js, rep_js = recorded.joint_states, replayed.joint_states
    rec_ref = _tick_steps(recorded, rec_js.stamps)
    rep_ref = _tick_steps(replayed, rep_js.stamps)
    rep_ok = rep_ref >= 0
    _, i_rec, i_rep = np.intersect1d(rec_ref, rep_ref[rep_ok], assume_unique=False, return_indices=True)
    i_rep = np.flatnonzero(rep_ok)[i_rep]
    keep = rec_ref[i_rec] >= 0
    i_rec, i_rep = i_rec[keep], i_rep[keep]
    t = rec_ref[i_rec] / 1e9
    for joint in joints:
        kind, unit = _kind(joint, tol)
        j, column = _recorded_column(recorded, joint)
        finite = np.isfinite(column)
        ok = finite[i_rec]
        s, a = _errors(joint, unit, t[ok], column[i_rec][ok], rep_js.values[i_rep[ok], j], kind,
                       recorded_count(int(finite.sum()), column.size), min_coverage)
        signals.append(s)
        if a is not None:
            aligned.append(a)
    s, a = _dte_ticks(recorded, replayed, tol, min_coverage)
    signals.append(s)
    if a is not None:
        aligned.append(a)
    return signals, aligned


def recorded_count(finite: int, total: int) -> int:
    """The recorded samples a signal's coverage counts: every one (a NaN sample is one that could
    not be compared: half a recording of NaN passed with coverage 1), or 0 when none is finite
    (nothing recorded: the signal fails as absent)."""
    return total if finite else 0


def _recorded_column(recorded: BagContents, joint: str) -> tuple[int, np.ndarray]:
    """Index of ``joint`` in the recorded joint states and its positions (NaN where it is absent)."""
    js = recorded.joint_states
    j = recorded.joint_names.index(joint) if joint in recorded.joint_names else -1
    return j, (js.values[:, j] if j >= 0 else np.full(len(js), np.nan))


def _dte_ticks(recorded: BagContents, replayed: BagContents, tol: Tolerances,
               min_coverage: float) -> tuple[SignalError, Aligned | None]:
    rec, rep = recorded.dte, replayed.dte
    n_rec = 0 if rec is None else recorded_count(int(np.isfinite(rec.values).sum()), rec.values.size)
    if not n_rec or rep is None or not len(rep):
        return _errors('dte', 'm', np.zeros(0), np.zeros(0), np.zeros(0), tol.dte, n_rec, min_coverage)
    rec_ref = _tick_after(recorded, rec.times)
    rep_ref = _tick_after(replayed, rep.times)
    _, i_rec, i_rep = np.intersect1d(rec_ref, rep_ref, return_indices=True)
    ok = np.isfinite(rec.values[i_rec]) & (rec_ref[i_rec] >= 0)
    return _errors('dte', 'm', rec_ref[i_rec][ok] / 1e9, rec.values[i_rec][ok], rep.values[i_rep][ok],
                   tol.dte, n_rec, min_coverage)


def _compare_stamps(recorded: BagContents, replayed: BagContents, origin: int, tol: Tolerances,
                    joints: tuple[str, ...], min_coverage: float) -> tuple[list[SignalError], list[Aligned]]:
    rep_js = replayed.joint_states
    rep_zero = _origin_of(replayed)
    t_rep = (rep_js.stamps - rep_zero) / 1e9
    rec_js = recorded.joint_states
    t_rec = (rec_js.stamps + _stamp_shift(recorded) - origin) / 1e9
    inside = (t_rec >= t_rep[0] - 1e-12) & (t_rec <= t_rep[-1] + 1e-12)
    if not inside.any():
        raise BagError(f'{recorded.path}: recorded joint states do not overlap the replay in time '
                       f'(recorded {t_rec[0]:.6g}..{t_rec[-1]:.6g} s, replayed {t_rep[0]:.6g}..'
                       f'{t_rep[-1]:.6g} s since the origin)')
    signals: list[SignalError] = []
    aligned: list[Aligned] = []
    for joint in joints:
        kind, unit = _kind(joint, tol)
        j, column = _recorded_column(recorded, joint)
        finite = np.isfinite(column)
        rec = column[inside]
        ok = finite[inside]
        rep = np.interp(t_rec[inside][ok], t_rep, rep_js.values[:, j]) if ok.any() else np.zeros(0)
        s, a = _errors(joint, unit, t_rec[inside][ok], rec[ok], rep, kind,
                       recorded_count(int(finite.sum()), column.size), min_coverage)
        signals.append(s)
        if a is not None:
            aligned.append(a)
    n_rec = 0 if recorded.dte is None else recorded_count(int(np.isfinite(recorded.dte.values).sum()),
                                                          recorded.dte.values.size)
    if n_rec and replayed.dte is not None and len(replayed.dte):
        td_rep = _dte_times(replayed) - rep_zero / 1e9
        td_rec = _dte_times(recorded) - origin / 1e9
        half = 0.5 * float(np.median(np.diff(td_rep))) if td_rep.size > 1 else 0.0
        keep = (td_rec >= td_rep[0] - half) & (td_rec <= td_rep[-1] + half) & np.isfinite(recorded.dte.values)
        idx = np.zeros(int(keep.sum()), dtype=int)
        if td_rep.size > 1 and keep.any():
            idx = np.clip(np.searchsorted(td_rep, td_rec[keep]), 1, td_rep.size - 1)
            left = td_rec[keep] - td_rep[idx - 1] <= td_rep[idx] - td_rec[keep]
            idx = np.where(left, idx - 1, idx)
        s, a = _errors('dte', 'm', td_rec[keep], recorded.dte.values[keep], replayed.dte.values[idx], tol.dte,
                       n_rec, min_coverage)
    else:
        s, a = _errors('dte', 'm', np.zeros(0), np.zeros(0), np.zeros(0), tol.dte, n_rec, min_coverage)
    signals.append(s)
    if a is not None:
        aligned.append(a)
    return signals, aligned


def compare(
    recorded: BagContents,
    replayed: BagContents,
    origin: int,
    tolerances: Tolerances | None = None,
    *,
    min_coverage: float = DEFAULT_MIN_COVERAGE,
    joints: tuple[str, ...] = JOINT_NAMES,
) -> Comparison:
    """Compare the joint positions and DTE of two bags.

    Args:
        recorded: The bag with the recorded outputs.
        replayed: The bag written by the replay of ``recorded``.
        origin: Bag time of the replay's simulated time zero on the recorded bag [ns]
            (not used when both bags have ``sim_time``).
        tolerances: Allowed errors; the defaults when None.
        min_coverage: Share of the recorded samples of each signal that must be compared, in [0, 1].
        joints: The joints to compare (the mechanism's).

    Returns:
        The errors per signal; it fails for a signal missing from the recorded bag, one not
        covered enough, or one out of tolerance.

    Raises:
        BagError: When a side lacks the joint states, the two were read for different joints
            (:attr:`BagContents.joint_names`), or (without ``sim_time``) the two do not
            overlap in time.
    """
    tol = tolerances or Tolerances()
    if not (0.0 <= min_coverage <= 1.0):
        raise BagError(f'min_coverage = {min_coverage!r}: must be in [0, 1]')
    for bag in (recorded, replayed):
        if bag.joint_states is None or not len(bag.joint_states):
            raise BagError(f'{bag.path}: no recorded joint states to compare')
    if recorded.joint_names != replayed.joint_names:
        raise BagError(f'{recorded.path} and {replayed.path}: read for different joints '
                       f'({", ".join(recorded.joint_names)} against {", ".join(replayed.joint_names)})')
    exact = _same_timebase(recorded, replayed)
    if exact:
        signals, aligned = _compare_ticks(recorded, replayed, tol, tuple(joints), min_coverage)
    else:
        signals, aligned = _compare_stamps(recorded, replayed, origin, tol, tuple(joints), min_coverage)
    return Comparison(str(recorded.path), str(replayed.path), tuple(signals), tuple(aligned), min_coverage,
                      'sim_time' if exact else 'stamps')


def plot(comparison: Comparison, path: str | Path) -> None:
    """Plot recorded against replayed values, and their difference, per signal.

    Args:
        comparison: The result of :func:`compare`.
        path: Image file to write (PNG).
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    rows = max(1, len(comparison.aligned))
    by_name = {s.name: s for s in comparison.signals}
    fig, axes = plt.subplots(rows, 2, figsize=(11, 2.2 * rows), squeeze=False, sharex=True)
    for (ax_v, ax_e), a in zip(axes, comparison.aligned, strict=False):
        s = by_name[a.name]
        ax_v.plot(a.time, a.recorded, label='recorded', lw=1.5)
        ax_v.plot(a.time, a.replayed, '--', label='replayed', lw=1.0)
        ax_v.set_ylabel(f'{a.name} [{a.unit}]')
        ax_e.plot(a.time, a.replayed - a.recorded, color='tab:red', lw=1.0)
        ax_e.set_ylabel(f'error [{a.unit}]')
        ax_e.set_title(f'max {s.max_error:.3g}, rms {s.rms_error:.3g} ({"ok" if s.passed else "FAIL"})',
                       fontsize=9)
    if comparison.aligned:
        axes[0][0].legend(loc='best', fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel('time since the replay origin [s]')
    fig.suptitle(f'{"PASS" if comparison.passed else "FAIL"}: recorded {comparison.recorded} '
                 f'against replayed', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
