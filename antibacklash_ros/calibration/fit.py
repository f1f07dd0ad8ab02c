"""Fitting configuration fields to a recorded bag by least squares over replay residuals.

The residuals are those of ``bag compare`` (:func:`antibacklash_ros.bag.compare.compare`): the
recorded joint positions against the twin's at the same times, the twin replaying the bag's
commands through the bag layer's public replay (:func:`antibacklash_ros.bag.replay.replay`).
The twin's side is the *expected* measurement: the sensor model's delay and the DTE from the
encoders, but no quantisation and no noise (model/sensor.py, ``ideal``); the recording's
quantisation and noise are the measurement error, and each channel's residual is divided by
that error's standard deviation sqrt(D^2/12 + sigma^2) (the compare's RMS tolerance when the
sensor model is off). The DTE is left out of the fitted residuals (it is x_m - R1 theta1_m of
the same encoders: counting it beside them would count their information twice); it is in the
before/after report.

Parameters are fitted as ratios to their starting values (scipy.optimize.least_squares,
trust-region reflective, within the schema's ranges); the Jacobian is by forward differences
of relative step :data:`DIFF_STEP`. At the solution the covariance is s^2 (J^T J)^-1 with the
reduced chi-square s^2 = sum r^2 / (m - p), which gives the standard errors and correlations.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import least_squares

from antibacklash_ros.bag.compare import Tolerances, compare
from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.reader import BagContents, Series, read_bag
from antibacklash_ros.bag.replay import (
    CommandTiming,
    Origin,
    SampleTimes,
    check_span,
    replay,
    resolve_origin,
    retime_commands,
    sample_times,
    stamp_shift,
)
from antibacklash_ros.bag.topics import COMMAND_ROLES, JOINT_NAMES, OUTPUT_ROLES, Role
from antibacklash_ros.config import ConfigError, field_info, replace_fields
from antibacklash_ros.model.mechanism import Mechanism
from antibacklash_ros.model.sensor import Channels, measure_series
from antibacklash_ros.model.simulator import DivergedError

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence
    from pathlib import Path

    from antibacklash_ros.bag.reader import Command
    from antibacklash_ros.bag.topics import BagTopics
    from antibacklash_ros.config import Config

DIFF_STEP = 1e-3
"""Relative step of the forward differences of the Jacobian. Not smaller: where the teeth
separate and meet again, the contact events move the samples near them by steps (at 1e-6 the
difference quotient is dominated by them); 1e-3 averages over them."""

NO_EFFECT = 1e-6
"""A parameter whose 1 % change moves the normalised residual norm by less than this has no
effect on the bag (an exact zero when the code path that reads it never runs)."""

COARSE_SAMPLES = 15000
"""Above this many samples the fit runs first on the first :data:`COARSE_SAMPLES` of them, then
from that solution on all of them: the replay's cost is per sample, and the second stage starts
near the minimum. (Decimating instead, one sample in 8 or 31 of a minute at 1 kHz, stalled in a
local minimum at 7.5 times the noise where 12 and 24 s of the same excitation converge.)"""

COV_STEP = 1e-2
"""Relative step of the central differences of the Jacobian that gives the covariance. On a minute
of 1 kHz data the fit's 1e-3 forward differences made the damping ratio's standard error 6 times
too small (the cost rose by 1.0, not 40, over 9 of those standard errors)."""

COARSE_FTOL = 1e-4
"""ftol of the first stage: it only has to bring the second one near the minimum."""

XTOL = 1e-6
"""Stop when the parameters move by less than this fraction (standard errors are ~1e-4 and up)."""

FTOL = 1e-6
"""Stop when the sum of squares falls by less than this fraction in an iteration."""

POOR = 0.5
"""A parameter whose standard error exceeds this fraction of its value is not identifiable."""

_NOT_FITTABLE = ('node.', 'topics.', 'input.', 'simulation.', 'integrator.', 'sensor.', 'mechanism.kind')


class CalibrationError(ValueError):
    """A calibration that cannot run or is ill-posed; one line naming the cause."""


_HINTS = (
    ('backlash.', 'the teeth never reach a back flank in this bag: record reversals with the preload '
     'below the torque (preload 0) so that a mesh crosses its backlash, |TE| > b + delta1 + delta2 '
     '(scenarios/identification_backlash.yaml)'),
    ('stiffness.', 'record torque steps and reversals under load (the DTE shifts by T/(2R)(1/k_p + 1/k_r)) '
     'and steady running at speed (the mesh cycle shows its shape)'),
    ('damping.', 'record steps (free decay of the mesh modes, 10-19 kHz) and a chirp'),
    ('pinion.', 'record accelerations: steps and a chirp of torque (load.mode external), so the '
     'inertias carry load'),
    ('rack.', 'record accelerations of the rack: steps and a chirp of torque with load.mode external'),
    ('preload.', 'record with the preload varied (steps of the preload command) and under load'),
    ('load.', 'record accelerations and reversals with load.mode external (friction and viscous force '
     'act on the rack speed)'),
)


def excitation_hint(name: str) -> str:
    """What to record so that the field ``name`` becomes identifiable."""
    for prefix, hint in _HINTS:
        if name.startswith(prefix):
            return hint
    return 'record steps, reversals and a chirp of torque (scenarios/identification.yaml)'


@dataclass(frozen=True)
class FitParameter:
    """One fitted field.

    Attributes:
        name: Dotted field name.
        unit: Its SI unit.
        start: Starting value (SI).
        low: Smallest allowed value.
        high: Largest allowed value.
    """

    name: str
    unit: str
    start: float
    low: float
    high: float


def fit_parameters(config: Config, names: Sequence[str]) -> list[FitParameter]:
    """Resolve ``--fit`` names to fitted fields with their start values and bounds.

    Raises:
        CalibrationError: For nothing to fit, an unknown, repeated, non-numeric or runtime field,
            or a start at 0 (a ratio to it cannot move).
    """
    names = [n.strip() for n in names if n.strip()]
    if not names:
        raise CalibrationError('nothing to fit: give --fit FIELD[,FIELD...], e.g. '
                               '--fit stiffness.pinion_pinion.mean,damping.pinion_pinion_ratio')
    out: list[FitParameter] = []
    for name in names:
        if name in [p.name for p in out]:
            raise CalibrationError(f'--fit {name}: given twice')
        try:
            info = field_info(name)
        except ConfigError as err:
            raise CalibrationError(f'--fit {err}') from None
        if info.kind is not float:
            raise CalibrationError(f'--fit {name}: not a real-valued field ({info.spec.unit or "a number"} '
                                   f'{info.kind.__name__}); only real-valued fields can be fitted')
        if info.spec.runtime or name.startswith(_NOT_FITTABLE):
            raise CalibrationError(f'--fit {name}: a command, sensor or run setting, not a parameter of '
                                   'the mechanism')
        value = _get(config, name)
        if name == 'pinion.inertia' and value == 0.0:
            value = Mechanism.from_config(config).inertias[0]  # 0 = the derived disc: start there
        if value == 0.0:
            raise CalibrationError(f'--fit {name}: starts at 0; set a non-zero starting value with '
                                   f'--set {name}=VALUE')
        eps = 1e-9 * abs(value)
        low = -math.inf if info.spec.low is None else info.spec.low + (eps if info.spec.low_open else 0.0)
        high = math.inf if info.spec.high is None else info.spec.high - (eps if info.spec.high_open else 0.0)
        out.append(FitParameter(name, info.spec.unit, float(value), low, high))
    return out


def _get(config: Config, name: str) -> float:
    obj: object = config
    for part in name.split('.'):
        obj = getattr(obj, part)
    return float(obj)  # type: ignore[arg-type]


@dataclass(frozen=True)
class Recording:
    """A bag prepared for repeated replays.

    Attributes:
        contents: The bag's commands and recorded outputs.
        commands: Commands with the times the replay applies them.
        origin: Bag time of simulated time zero [ns].
        times: Bag times of the replay's samples [ns] (the recorded joint-state stamps).
    """

    contents: BagContents
    commands: tuple[Command, ...]
    origin: int
    times: np.ndarray

    def window(self, samples: int) -> Recording:
        """The same recording up to its ``samples``-th joint state (no DTE: it is not fitted)."""
        js = self.contents.joint_states
        assert js is not None
        end = int(self.times[min(samples, self.times.size) - 1])
        keep = js.stamps + stamp_shift(self.contents) <= end  # the stamps on the replay's clock
        contents = dataclasses.replace(self.contents, joint_states=Series(js.times[keep], js.stamps[keep],
                                                                           js.values[keep]), dte=None)
        return Recording(contents, self.commands, self.origin, self.times[self.times <= end])


def load_recording(path: str | Path, topics: BagTopics, *, origin: Origin | int = Origin.AUTO,
                   timing: CommandTiming = CommandTiming.RECORDED) -> Recording:
    """Read a bag with commands and recorded joint states, as ``bag compare`` reads it.

    Raises:
        BagError: For a bad bag (no commands, no joint states, ...).
    """
    contents = read_bag(path, topics, COMMAND_ROLES + OUTPUT_ROLES, require=(Role.JOINT_STATES,),
                        require_any=COMMAND_ROLES)
    zero = resolve_origin(contents, origin)
    check_span(contents.path, zero, max(contents.end, zero))
    times = sample_times(contents, zero, SampleTimes.RECORDED, 1.0)
    if times.size < 3:
        raise BagError(f'{contents.path}: {times.size} recorded joint states after the origin: too few '
                       'to fit anything')
    commands = tuple(retime_commands(contents, CommandTiming(timing)))
    return Recording(contents, commands, zero, times)


def simulate(recording: Recording, config: Config) -> BagContents:
    """Replay the recording's commands with ``config``: the twin's expected measurement, in memory.

    Raises:
        DivergedError: When the simulation diverges.
    """
    raw = dataclasses.replace(config, sensor=dataclasses.replace(config.sensor, enabled=False))
    n = recording.times.size
    sim_ns = np.empty(n, dtype=np.int64)
    states: list[np.ndarray] = []

    def sink(t_ns: int, snap: object) -> None:
        sim_ns[len(states)] = round(snap.time * 1e9)  # type: ignore[attr-defined]
        states.append(snap.state)  # type: ignore[attr-defined]

    replay(recording.commands, raw, origin=recording.origin, times=recording.times, sink=sink)
    y = np.array(states)
    joints = y.shape[1] // 2
    if config.sensor.enabled:
        channels = Channels.from_sensor(config.sensor, joints, config.pinion.pitch_radius)
        m = measure_series(config.sensor, channels, sim_ns, y[:, :joints], y[:, joints:], ideal=True)
        pos, te = m.position, m.te
    else:
        pos = y[:, :joints]
        te = pos[:, -1] - config.pinion.pitch_radius * pos[:, 0]
    t = recording.times
    return BagContents(
        path=recording.contents.path.with_name('(twin)'), storage='memory', start=int(t[0]), end=int(t[-1]),
        commands=(), joint_states=Series(t, t, pos), dte=Series(t, t, te),
        custom_data={'antibacklash.origin_ns': str(recording.origin)})


def residual_scales(config: Config, joints: int = 4) -> tuple[np.ndarray, float]:
    """Standard deviation of one recorded sample's error, per joint and for the DTE [rad, m].

    The sensor model's sqrt(D^2/12 + sigma^2) where it has a resolution or noise, else the RMS
    tolerance of ``bag compare`` (an ideal sensor: the twin's own round-off).
    """
    tol = Tolerances()
    channels = Channels.from_sensor(config.sensor, joints, config.pinion.pitch_radius)
    sigma = channels.sigma() if config.sensor.enabled else np.zeros(joints)
    default = np.array([tol.angle.rms] * (joints - 1) + [tol.rack.rms])
    scales = np.where(sigma > 0, sigma, default)
    dte = channels.dte_sigma() if config.sensor.enabled else 0.0
    return scales, (dte if dte > 0 else tol.dte.rms)


@dataclass(frozen=True)
class Residuals:
    """Residuals of one replay against the recording.

    Attributes:
        vector: Normalised residuals of the fitted signals (joint positions), concatenated.
        signals: Per compared signal (the compare's, DTE included): name, RMS error (SI) and
            RMS normalised by its scale.
    """

    vector: np.ndarray
    signals: tuple[tuple[str, float, float], ...]

    @property
    def cost(self) -> float:
        """Half the sum of squares of ``vector``."""
        return 0.5 * float(self.vector @ self.vector)

    @property
    def rms(self) -> float:
        """RMS of the normalised residuals: 1 at the noise level."""
        return float(math.sqrt(np.mean(self.vector**2))) if self.vector.size else 0.0


def residuals(recording: Recording, config: Config) -> Residuals:
    """The compare's residuals of a replay with ``config``, normalised by the measurement error."""
    twin = simulate(recording, config)
    result = compare(recording.contents, twin, recording.origin)
    scales, dte_scale = residual_scales(config)
    names = list(JOINT_NAMES)
    parts: list[np.ndarray] = []
    signals = []
    for a in result.aligned:
        err = a.replayed - a.recorded
        if a.name == 'dte':
            scale = dte_scale
        else:
            j = names.index(a.name) if a.name in names else (len(scales) - 1 if a.unit == 'm' else 0)
            scale = float(scales[j])
            parts.append(err / scale)
        rms = float(np.sqrt(np.mean(err**2)))
        signals.append((a.name, rms, rms / scale))
    return Residuals(np.concatenate(parts) if parts else np.zeros(0), tuple(signals))


@dataclass(frozen=True)
class Estimate:
    """One fitted parameter.

    Attributes:
        name: Dotted field name.
        unit: SI unit.
        start: Starting value.
        value: Estimate.
        stderr: Standard error (same unit); inf when not identifiable.
        sensitivity: Norm of the Jacobian column per unit relative change (normalised residuals).
        identifiable: False when the bag cannot determine it.
        reason: Why not ('' when identifiable).
        hint: What excitation would make it identifiable ('' when identifiable).
    """

    name: str
    unit: str
    start: float
    value: float
    stderr: float
    sensitivity: float
    identifiable: bool
    reason: str = ''
    hint: str = ''


@dataclass(frozen=True)
class Calibration:
    """The result of :func:`calibrate`.

    Attributes:
        config: The calibrated configuration (estimates of the identifiable parameters).
        estimates: Per parameter.
        correlation: Correlation matrix of the estimates (order of ``estimates``).
        before: Residuals at the start.
        after: Residuals at the estimates.
        evaluations: Replays run.
        samples: Residuals per replay.
        cpu_time: CPU time of the fit [s].
        status: least_squares' message.
    """

    config: Config
    estimates: tuple[Estimate, ...]
    correlation: np.ndarray
    before: Residuals
    after: Residuals
    evaluations: int
    samples: int
    cpu_time: float
    status: str

    def report(self) -> str:
        """A text report: estimates, correlations, identifiability, residual before and after."""
        lines = [f'{"parameter":<34} {"start":>12} {"estimate":>12} {"std error":>10} {"rel":>8}  unit']
        for e in self.estimates:
            rel = e.stderr / abs(e.value) if e.value else math.inf
            lines.append(f'{e.name:<34} {e.start:>12.5g} {e.value:>12.5g} {e.stderr:>10.3g} {rel:>8.2%}  '
                         f'{e.unit}' + ('' if e.identifiable else '  NOT IDENTIFIABLE: the start is kept'))
        if len(self.estimates) > 1:
            lines.append('correlation:')
            for i, e in enumerate(self.estimates):
                row = ' '.join(f'{c:>6.3f}' for c in self.correlation[i])
                lines.append(f'  {e.name:<34} {row}')
        bad = [e for e in self.estimates if not e.identifiable]
        for e in bad:
            lines.append(f'not identifiable: {e.name}: {e.reason}; {e.hint}')
        lines.append(f'{"residual":<10} {"signal":<14} {"rms before":>12} {"rms after":>12}   (÷ noise: before, after)')
        for (name, rb, nb), (_, ra, na) in zip(self.before.signals, self.after.signals, strict=True):
            lines.append(f'{"":<10} {name:<14} {rb:>12.4e} {ra:>12.4e}   {nb:>9.3g} {na:>9.3g}')
        lines.append(f'normalised RMS of the fitted residuals: {self.before.rms:.4g} -> {self.after.rms:.4g} '
                     f'(1 = the noise level); {self.evaluations} replays of {self.samples} residuals, '
                     f'{self.cpu_time:.1f} s CPU; {self.status}')
        return '\n'.join(lines)


def _with_values(config: Config, params: Sequence[FitParameter], x: np.ndarray) -> Config:
    return replace_fields(config, {p.name: float(p.start * xi) for p, xi in zip(params, x, strict=True)})


def calibrate(
    recording: Recording,
    config: Config,
    names: Sequence[str],
    *,
    skip_unidentifiable: bool = False,
    max_evaluations: int = 40,
    progress: Callable[[str], None] | None = None,
) -> Calibration:
    """Fit configuration fields to a recording.

    Args:
        recording: The bag (:func:`load_recording`).
        config: Starting configuration (also the sensor model of the recording).
        names: Dotted fields to fit.
        skip_unidentifiable: Fit the others when some have no effect on the bag (else raise).
        max_evaluations: Most least-squares iterations (each p + 1 replays).
        progress: Called with one line per replay.

    Returns:
        The calibration.

    Raises:
        CalibrationError: Nothing to fit, a field that cannot be fitted, or fields without effect
            on this bag (naming what to record).
        BagError, DivergedError: From the replay.
    """
    cpu0 = time.process_time()
    params = fit_parameters(config, names)
    count = [0]
    cache: dict[tuple[int, bytes], Residuals] = {}
    stages = [recording]
    if recording.times.size > COARSE_SAMPLES:  # first on every n-th sample, then on all of them
        stages.insert(0, recording.window(COARSE_SAMPLES))
    current = [stages[0]]

    def evaluate(x: np.ndarray, rec: Recording | None = None) -> Residuals:
        rec = current[0] if rec is None else rec
        key = (id(rec), np.asarray(x, dtype=np.float64).tobytes())
        if key not in cache:
            count[0] += 1
            try:
                trial = _with_values(config, params, x)
            except ConfigError as err:
                raise CalibrationError(f'a trial point left the schema: {err}') from None
            try:
                cache[key] = residuals(rec, trial)
            except DivergedError as err:
                raise CalibrationError(f'the replay diverged at {_describe(params, x)}: {err}') from None
            if progress is not None:
                where = '' if rec is recording else f' (first {rec.times.size} samples)'
                progress(f'replay {count[0]}{where}: normalised rms {cache[key].rms:.5g} at {_describe(params, x)}')
        return cache[key]

    def jacobian(x: np.ndarray, active: Sequence[int]) -> np.ndarray:
        r0 = evaluate(x).vector
        cols = []
        for i in active:
            xi = np.array(x, dtype=np.float64)
            h = DIFF_STEP * max(1.0, abs(xi[i]))
            if not params[i].low <= params[i].start * (xi[i] + h) <= params[i].high:
                h = -h  # at a bound: the backward difference
            xi[i] += h
            cols.append((evaluate(xi).vector - r0) / h)
        return np.column_stack(cols) if cols else np.zeros((r0.size, 0))

    def central_jacobian(x: np.ndarray, active: Sequence[int]) -> np.ndarray:
        # for the covariance: central differences of step COV_STEP, above the residual's small-scale
        # roughness in the parameters (the fit's forward differences of 1e-3 overstate some columns)
        cols = []
        for i in active:
            h = COV_STEP * max(1.0, abs(x[i]))
            lo_x, hi_x = np.array(x, dtype=np.float64), np.array(x, dtype=np.float64)
            lo_x[i] -= h
            hi_x[i] += h
            inside = [params[i].low <= params[i].start * v[i] <= params[i].high for v in (lo_x, hi_x)]
            lo_x, hi_x = (lo_x if inside[0] else np.array(x)), (hi_x if inside[1] else np.array(x))
            cols.append((evaluate(hi_x).vector - evaluate(lo_x).vector) / (h * sum(inside)))
        return np.column_stack(cols)

    x0 = np.ones(len(params))
    before = evaluate(x0, recording)
    if before.vector.size <= len(params):
        raise CalibrationError(f'{before.vector.size} residuals for {len(params)} parameters: too few samples')
    j0 = jacobian(x0, range(len(params)))
    sens0 = np.linalg.norm(j0, axis=0)
    blind = [i for i in range(len(params)) if sens0[i] * 0.01 < NO_EFFECT]
    if blind and not skip_unidentifiable:
        first = params[blind[0]].name
        others = ''.join(f', {params[i].name}' for i in blind[1:])
        raise CalibrationError(f'{first}{others}: no effect on this bag, cannot be identified from it '
                               f'({excitation_hint(first)}); drop it from --fit or pass --skip-unidentifiable')
    active = [i for i in range(len(params)) if i not in blind]
    if not active:
        raise CalibrationError('none of the --fit parameters has an effect on this bag: nothing to fit')

    def fun(z: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[active] = z
        return evaluate(x).vector

    def jac(z: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[active] = z
        return jacobian(x, active)

    ends = [sorted((params[i].low / params[i].start, params[i].high / params[i].start)) for i in active]
    lo, hi = np.array([e[0] for e in ends]), np.array([e[1] for e in ends])
    z = np.clip(np.ones(len(active)), lo + 1e-12, hi - 1e-12)
    for stage in stages:
        current[0] = stage
        sol = least_squares(fun, z, jac=jac, bounds=(lo, hi), method='trf', x_scale=1.0,
                            max_nfev=max_evaluations, xtol=XTOL,
                            ftol=FTOL if stage is recording else COARSE_FTOL, gtol=1e-8)
        z = sol.x
    x = x0.copy()
    x[active] = sol.x
    after = evaluate(x)
    jf = central_jacobian(x, active)
    m, p = after.vector.size, len(active)
    s2 = 2.0 * after.cost / max(1, m - p)
    cov = s2 * np.linalg.pinv(jf.T @ jf)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    with np.errstate(invalid='ignore', divide='ignore'):
        corr_a = cov / np.outer(se, se)
    corr = np.full((len(params), len(params)), np.nan)
    corr[np.ix_(active, active)] = corr_a
    np.fill_diagonal(corr, 1.0)
    sens = np.zeros(len(params))
    sens[active] = np.linalg.norm(jf, axis=0)
    estimates = []
    for i, prm in enumerate(params):
        value = prm.start * x[i]
        if i in blind:
            estimates.append(Estimate(prm.name, prm.unit, prm.start, prm.start, math.inf, float(sens0[i]), False,
                                      'no effect on this bag', excitation_hint(prm.name)))
            continue
        k = active.index(i)
        stderr = float(se[k] * abs(prm.start))
        ok = stderr <= POOR * abs(value)
        reason = ''
        if not ok:
            partner = max((j for j in range(p) if j != k), key=lambda j: abs(corr_a[k, j]), default=None)
            reason = f'standard error {stderr / abs(value):.0%} of the value'
            if partner is not None and abs(corr_a[k, partner]) > 0.95:
                reason += (f' (correlation {corr_a[k, partner]:+.3f} with {params[active[partner]].name}: '
                           'the bag sees only a combination of the two)')
        estimates.append(Estimate(prm.name, prm.unit, prm.start, value, stderr, float(sens[i]), ok, reason,
                                  '' if ok else excitation_hint(prm.name)))
    calibrated = replace_fields(config, {e.name: e.value for e in estimates if e.identifiable})
    return Calibration(calibrated, tuple(estimates), corr, before, after, count[0], m,
                       time.process_time() - cpu0, sol.message)


def _describe(params: Sequence[FitParameter], x: np.ndarray) -> str:
    return ', '.join(f'{p.name}={p.start * xi:.6g}' for p, xi in zip(params, x, strict=True))
