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

For each signal the maximum and RMS absolute errors are checked against
tolerances; the comparison passes when every signal is within both.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.replay import CLOCK_OFFSET_THRESHOLD
from antibacklash_ros.bag.topics import JOINT_NAMES

if TYPE_CHECKING:
    from pathlib import Path

    from antibacklash_ros.bag.reader import BagContents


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
        passed: Both errors within the tolerance.
    """

    name: str
    unit: str
    samples: int
    max_error: float
    rms_error: float
    max_at: float
    tolerance: Tolerance
    passed: bool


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
        aligned: The samples compared, for plots.
    """

    recorded: str
    replayed: str
    signals: tuple[SignalError, ...]
    aligned: tuple[Aligned, ...]

    @property
    def passed(self) -> bool:
        """True when every signal is within its tolerances."""
        return all(s.passed for s in self.signals)

    def to_dict(self) -> dict[str, object]:
        """A JSON-ready summary (no sample arrays)."""
        return {'recorded': self.recorded, 'replayed': self.replayed, 'passed': self.passed,
                'signals': [asdict(s) for s in self.signals]}

    def to_json(self) -> str:
        """The summary as JSON text."""
        return json.dumps(self.to_dict(), indent=2)

    def report(self) -> str:
        """A short text report, one line per signal and a verdict."""
        lines = [f'recorded: {self.recorded}', f'replayed: {self.replayed}',
                 f'{"signal":<14} {"unit":<4} {"samples":>7} {"max error":>11} {"(tol)":>9} '
                 f'{"rms error":>11} {"(tol)":>9} {"at [s]":>9}  result']
        for s in self.signals:
            lines.append(
                f'{s.name:<14} {s.unit:<4} {s.samples:>7} {s.max_error:>11.3e} {s.tolerance.max:>9.1e} '
                f'{s.rms_error:>11.3e} {s.tolerance.rms:>9.1e} {s.max_at:>9.4f}  '
                f'{"ok" if s.passed else "FAIL"}')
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


def _errors(name: str, unit: str, t: np.ndarray, rec: np.ndarray, rep: np.ndarray,
            tol: Tolerance) -> tuple[SignalError, Aligned]:
    err = np.abs(rec - rep)
    i = int(np.argmax(err))
    max_error = float(err[i])
    rms_error = float(np.sqrt(np.mean(err**2)))
    passed = bool(max_error <= tol.max and rms_error <= tol.rms)
    return (SignalError(name, unit, int(t.size), max_error, rms_error, float(t[i]), tol, passed),
            Aligned(name, unit, t, rec, rep))


def compare(
    recorded: BagContents,
    replayed: BagContents,
    origin: int,
    tolerances: Tolerances | None = None,
) -> Comparison:
    """Compare the joint positions and DTE of two bags.

    Args:
        recorded: The bag with the recorded outputs.
        replayed: The bag written by the replay of ``recorded``.
        origin: Bag time of the replay's simulated time zero on the recorded bag [ns].
        tolerances: Allowed errors; the defaults when None.

    Returns:
        The errors per signal.

    Raises:
        BagError: When a side lacks the outputs or the two do not overlap in time.
    """
    tol = tolerances or Tolerances()
    for bag in (recorded, replayed):
        if bag.joint_states is None or not len(bag.joint_states):
            raise BagError(f'{bag.path}: no recorded joint states to compare')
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
    for j, joint in enumerate(JOINT_NAMES):
        rec = rec_js.values[inside, j]
        if np.isnan(rec).all():
            continue
        ok = ~np.isnan(rec)
        rep = np.interp(t_rec[inside][ok], t_rep, rep_js.values[:, j])
        kind, unit = (tol.rack, 'm') if joint == 'rack_joint' else (tol.angle, 'rad')
        s, a = _errors(joint, unit, t_rec[inside][ok], rec[ok], rep, kind)
        signals.append(s)
        aligned.append(a)
    if recorded.dte is not None and len(recorded.dte) and replayed.dte is not None and len(replayed.dte):
        td_rep = _dte_times(replayed) - rep_zero / 1e9
        td_rec = _dte_times(recorded) - origin / 1e9
        half = 0.5 * float(np.median(np.diff(td_rep))) if td_rep.size > 1 else 0.0
        keep = (td_rec >= td_rep[0] - half) & (td_rec <= td_rep[-1] + half)
        if keep.any():
            idx = np.zeros(int(keep.sum()), dtype=int)
            if td_rep.size > 1:
                idx = np.clip(np.searchsorted(td_rep, td_rec[keep]), 1, td_rep.size - 1)
                left = td_rec[keep] - td_rep[idx - 1] <= td_rep[idx] - td_rec[keep]
                idx = np.where(left, idx - 1, idx)
            s, a = _errors('dte', 'm', td_rec[keep], recorded.dte.values[keep],
                           replayed.dte.values[idx], tol.dte)
            signals.append(s)
            aligned.append(a)
    return Comparison(str(recorded.path), str(replayed.path), tuple(signals), tuple(aligned))


def plot(comparison: Comparison, path: str | Path) -> None:
    """Plot recorded against replayed values, and their difference, per signal.

    Args:
        comparison: The result of :func:`compare`.
        path: Image file to write (PNG).
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    rows = len(comparison.aligned)
    fig, axes = plt.subplots(rows, 2, figsize=(11, 2.2 * rows), squeeze=False, sharex=True)
    for (ax_v, ax_e), a, s in zip(axes, comparison.aligned, comparison.signals, strict=True):
        ax_v.plot(a.time, a.recorded, label='recorded', lw=1.5)
        ax_v.plot(a.time, a.replayed, '--', label='replayed', lw=1.0)
        ax_v.set_ylabel(f'{a.name} [{a.unit}]')
        ax_e.plot(a.time, a.replayed - a.recorded, color='tab:red', lw=1.0)
        ax_e.set_ylabel(f'error [{a.unit}]')
        ax_e.set_title(f'max {s.max_error:.3g}, rms {s.rms_error:.3g} ({"ok" if s.passed else "FAIL"})',
                       fontsize=9)
    axes[0][0].legend(loc='best', fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel('time since the replay origin [s]')
    fig.suptitle(f'{"PASS" if comparison.passed else "FAIL"}: recorded {comparison.recorded} '
                 f'against replayed', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
