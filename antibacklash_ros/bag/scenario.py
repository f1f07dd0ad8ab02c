"""Scenario files: torque, preload and rack-force profiles against time.

A scenario is YAML in SI units (s, N m, m, N)::

    duration: 0.5          # simulated time [s]
    rate: 1000             # optional: commands and outputs per second [Hz]
    start: 0               # optional: bag time of t = 0 [ns]
    torque:                # [N m]
      initial: 0.0         # optional: the configuration's value otherwise
      segments:
        - {type: step, time: 0.05, value: 24}
        - {type: ramp, start: 0.15, end: 0.25, to: -24}      # from the value held at start
        - {type: sine, start: 0.3, end: 0.5, amplitude: 24, frequency: 20}
    preload:               # [m], same form; a bare list of segments is also accepted
      - {type: step, time: 0.4, value: 1.0e-6}

Each profile holds its value between segments; a ramp goes linearly to ``to``
(from ``from``, default the value held at its start) and holds ``to`` after its
end; a sine is ``offset + amplitude sin(2 pi frequency (t - start) + phase)``
(offset defaults to the value held at its start, so a sine about zero reverses
the direction of the torque) and holds its last value after its end. Segments of
one profile come in time order and do not overlap.

The profiles are sampled into commands at ``rate`` (default ``node.publish_rate``)
as a publisher at that rate would send them: one command at t = 0 and one at
each sample where the value changes. The model sees these commands, so a bag of
the run holds exactly what drove it.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from antibacklash_ros.bag.reader import Command, CommandKind
from antibacklash_ros.bag.replay import accepts, layout_of
from antibacklash_ros.bag.topics import Role
from antibacklash_ros.config import safe_load_yaml

if TYPE_CHECKING:
    from collections.abc import Mapping

    from antibacklash_ros.bag.topics import BagTopics
    from antibacklash_ros.config import Config


class ScenarioError(ValueError):
    """A scenario file is missing or invalid; the message names the field."""


class SegmentType(str, enum.Enum):
    """Shapes of a profile segment."""

    STEP = 'step'
    RAMP = 'ramp'
    SINE = 'sine'


@dataclass(frozen=True)
class Segment:
    """One piece of a profile (SI units).

    Attributes:
        kind: Shape.
        start: Start time [s] (a step's ``time``).
        end: End time [s] (equal to ``start`` for a step).
        value: Step value or ramp target.
        origin: Ramp start value or sine offset; None for the value held at ``start``.
        amplitude: Sine amplitude.
        frequency: Sine frequency [Hz].
        phase: Sine phase [rad].
    """

    kind: SegmentType
    start: float
    end: float
    value: float = 0.0
    origin: float | None = None
    amplitude: float = 0.0
    frequency: float = 0.0
    phase: float = 0.0

    def evaluate(self, t: np.ndarray, held: float) -> np.ndarray:
        """Value at times ``t >= start`` given the value ``held`` before the segment."""
        base = held if self.origin is None else self.origin
        if self.kind is SegmentType.STEP:
            return np.full_like(t, self.value)
        tau = np.minimum(t, self.end) - self.start
        if self.kind is SegmentType.RAMP:
            return base + (self.value - base) * tau / (self.end - self.start)
        return base + self.amplitude * np.sin(2.0 * math.pi * self.frequency * tau + self.phase)


@dataclass(frozen=True)
class Profile:
    """A command against time: an initial value and segments in time order."""

    initial: float | None
    segments: tuple[Segment, ...]

    def evaluate(self, t: np.ndarray, default: float) -> np.ndarray:
        """Values at times ``t`` [s]; ``default`` when there is no initial value."""
        held = default if self.initial is None else self.initial
        out = np.full_like(t, held, dtype=float)
        for seg in self.segments:
            mask = t >= seg.start
            if not mask.any():
                break
            out[mask] = seg.evaluate(t[mask], held)
            held = float(seg.evaluate(np.array([seg.end]), held)[0])
        return out


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes:
        duration: Simulated time [s].
        rate: Samples per second [Hz]; None for ``node.publish_rate``.
        start: Bag time of t = 0 [ns].
        profiles: Profile per command kind.
    """

    duration: float
    rate: float | None
    start: int
    profiles: dict[CommandKind, Profile]

    def commands(self, config: Config, topics: BagTopics) -> list[Command]:
        """Sample the profiles into commands.

        Raises:
            ScenarioError: When a sampled value is out of the configured bounds.
        """
        rate = self.output_rate(config)
        for kind, profile in self.profiles.items():
            for i, seg in enumerate(profile.segments):
                if seg.kind is SegmentType.SINE and seg.frequency > 0.5 * rate:
                    # sampled at the rate it aliases: 100 Hz at 50 Hz became commands of 1e-14
                    raise ScenarioError(f'{kind.value}.segments[{i}]: a sine of {seg.frequency:g} Hz sampled at '
                                        f'{rate:g} Hz (rate) is aliased: keep it at or below half the rate, '
                                        f'{0.5 * rate:g} Hz')
        n = math.floor(self.duration * rate + 1e-9) + 1
        period = round(1e9 / rate)
        ticks = np.arange(n, dtype=np.int64) * period
        t = ticks / 1e9
        defaults = {CommandKind.TORQUE: config.input.torque, CommandKind.PRELOAD: _preload_default(config),
                    CommandKind.RACK_FORCE: config.load.force}
        out: list[Command] = []
        layout = layout_of(config)
        for kind, profile in self.profiles.items():
            values = profile.evaluate(t, defaults[kind])
            changed = np.flatnonzero(np.r_[True, values[1:] != values[:-1]])
            topic = topics.name(_ROLE_OF[kind])
            for i in changed:
                value = float(values[i])
                if not accepts(config, kind, value, layout):
                    raise ScenarioError(f'{kind.value} = {value:g} at t = {t[i]:g} s: out of the '
                                        f'configured bounds (input.max_*, preload >= 0)'
                                        + _no_preload(config, kind))
                out.append(Command(self.start + int(ticks[i]), kind, value, topic))
        out.sort(key=lambda c: c.timestamp)
        return out

    def output_rate(self, config: Config) -> float:
        """Rate of commands and outputs [Hz]."""
        return config.node.publish_rate if self.rate is None else self.rate

    @property
    def end(self) -> int:
        """Bag time of the end [ns]."""
        return self.start + round(self.duration * 1e9)


def _preload_default(config: Config) -> float:
    """The configured value of the mechanism's preload channel, in its unit (0 without one)."""
    from antibacklash_ros.node.layout import config_value

    channel = layout_of(config).preload
    return 0.0 if channel is None else config_value(config, channel.config_field)


def _no_preload(config: Config, kind: CommandKind) -> str:
    """'; mechanism.kind ... has no preload channel' when that is why a preload is refused."""

    layout = layout_of(config)
    return f'; {layout.no_preload_reason()}' if kind is CommandKind.PRELOAD and layout.preload is None else ''


_ROLE_OF = {CommandKind.TORQUE: Role.TORQUE, CommandKind.PRELOAD: Role.PRELOAD,
            CommandKind.RACK_FORCE: Role.RACK_FORCE}

_SEGMENT_KEYS = {
    SegmentType.STEP: ({'time', 'value'}, set()),
    SegmentType.RAMP: ({'start', 'end', 'to'}, {'from'}),
    SegmentType.SINE: ({'start', 'end', 'amplitude', 'frequency'}, {'offset', 'phase'}),
}


def _number(where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f'{where} = {value!r}: expected a finite number')
    return float(value)


def _segment(where: str, data: Any) -> Segment:
    if not isinstance(data, dict):
        raise ScenarioError(f'{where}: expected a mapping with a type, got {data!r}')
    try:
        kind = SegmentType(data.get('type'))
    except ValueError:
        raise ScenarioError(f'{where}.type = {data.get("type")!r}: expected step, ramp or sine') from None
    required, optional = _SEGMENT_KEYS[kind]
    keys = set(data) - {'type'}
    if missing := sorted(required - keys):
        raise ScenarioError(f'{where}: {kind.value} needs {", ".join(missing)}')
    if unknown := sorted(keys - required - optional):
        raise ScenarioError(f'{where}.{unknown[0]}: unknown field of a {kind.value} '
                            f'(known: {", ".join(sorted(required | optional))})')
    num = {key: _number(f'{where}.{key}', data[key]) for key in keys}
    if kind is SegmentType.STEP:
        if num['time'] < 0:
            raise ScenarioError(f'{where}.time = {num["time"]:g}: must not be negative [s]')
        return Segment(kind, num['time'], num['time'], value=num['value'])
    if num['start'] < 0 or num['end'] <= num['start']:
        raise ScenarioError(f'{where}: start = {num["start"]:g} s, end = {num["end"]:g} s: need '
                            '0 <= start < end')
    if kind is SegmentType.RAMP:
        return Segment(kind, num['start'], num['end'], value=num['to'], origin=num.get('from'))
    if num['frequency'] <= 0:
        raise ScenarioError(f'{where}.frequency = {num["frequency"]:g}: must be positive [Hz]')
    return Segment(kind, num['start'], num['end'], origin=num.get('offset'), amplitude=num['amplitude'],
                   frequency=num['frequency'], phase=num.get('phase', 0.0))


def _profile(name: str, data: Any) -> Profile:
    if isinstance(data, list):
        data = {'segments': data}
    if not isinstance(data, dict):
        raise ScenarioError(f'{name}: expected a mapping with initial and segments, or a list of segments')
    if unknown := sorted(set(data) - {'initial', 'segments'}):
        raise ScenarioError(f'{name}.{unknown[0]}: unknown field (known: initial, segments)')
    initial = None if data.get('initial') is None else _number(f'{name}.initial', data['initial'])
    raw = data.get('segments') or []
    if not isinstance(raw, list):
        raise ScenarioError(f'{name}.segments: expected a list')
    segments = tuple(_segment(f'{name}.segments[{i}]', item) for i, item in enumerate(raw))
    for i in range(1, len(segments)):
        if segments[i].start < segments[i - 1].end or (
                segments[i].start == segments[i - 1].start and segments[i].kind is SegmentType.STEP):
            raise ScenarioError(f'{name}.segments[{i}]: starts at {segments[i].start:g} s, before the '
                                f'previous segment ends ({segments[i - 1].end:g} s)')
    return Profile(initial, segments)


def scenario_from_mapping(data: Mapping[str, Any]) -> Scenario:
    """Validate a scenario given as a mapping (see the module docstring).

    Raises:
        ScenarioError: Naming the first bad field.
    """
    if not isinstance(data, dict):
        raise ScenarioError('expected a mapping with duration and profiles')
    known = {'duration', 'rate', 'start'} | {k.value for k in CommandKind}
    if unknown := sorted(set(data) - known):
        raise ScenarioError(f'{unknown[0]}: unknown field (known: {", ".join(sorted(known))})')
    if 'duration' not in data:
        raise ScenarioError('duration: missing (simulated time in s)')
    duration = _number('duration', data['duration'])
    if not 0 < duration <= 3600:
        raise ScenarioError(f'duration = {duration:g}: must be in (0, 3600] s')
    rate = None if data.get('rate') is None else _number('rate', data['rate'])
    if rate is not None and not 1 <= rate <= 1e5:
        raise ScenarioError(f'rate = {rate:g}: must be in [1, 1e5] Hz')
    start = data.get('start', 0)
    if isinstance(start, bool) or not isinstance(start, int) or start < 0:
        raise ScenarioError(f'start = {start!r}: expected a whole number of ns >= 0')
    profiles = {kind: _profile(kind.value, data[kind.value]) for kind in CommandKind if kind.value in data}
    if not profiles:
        raise ScenarioError('no profile: give at least one of torque, preload, rack_force')
    for kind, profile in profiles.items():
        for i, seg in enumerate(profile.segments):
            if seg.start >= duration:  # it was dropped without a word
                raise ScenarioError(f'{kind.value}.segments[{i}]: starts at {seg.start:g} s, at or after the '
                                    f'end of the scenario (duration {duration:g} s)')
    return Scenario(duration, rate, start, profiles)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Raises:
        ScenarioError: ``FILE: field: problem`` for a missing, unreadable or invalid file.
    """
    path = Path(path)
    try:
        data = safe_load_yaml(path.read_text(encoding='utf-8'))
    except OSError as err:
        raise ScenarioError(f'{path}: cannot read scenario ({err.strerror})') from None
    except yaml.YAMLError as err:
        raise ScenarioError(f'{path}: not valid YAML ({" ".join(str(err).split())})') from None
    try:
        return scenario_from_mapping(data)
    except ScenarioError as err:
        raise ScenarioError(f'{path}: {err}') from None
