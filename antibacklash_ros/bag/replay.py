"""Replaying recorded commands through the model, deterministically.

A bag of the twin node (``applied_commands`` and ``sim_time`` recorded) is replayed
exactly: the node says which inputs it held over each tick (``applied_commands``,
stamped with the tick) and the simulated time at the end of each tick (``sim_time``,
same stamp), so each input is applied at the step at which the node's tick started
and the outputs are taken at the step at which the node published them
(:attr:`CommandTiming.APPLIED`, what ``auto`` picks for such bags). Resets of the node
(``applied_commands`` with frame_id 'reset') are replayed as resets. The outputs come out
bit for bit when the recording covers the node from its first tick; when the recorder
joined later, the replay integrates the unrecorded start in one call where the node made
many, and the integrator's tables, built as a run goes, may then differ: the state agrees
to rounding (about 1e-12 rad after seconds of rotation), far within the compare tolerances.

Other bags (from a real machine, made offline, or of a node before ``sim_time``):
the replay starts the simulator in the configured initial state at the time
origin, applies each command at the step boundary at or after the time it was
recorded (the fixed step is ``integrator.time_step``, 2 us by default), in the
recorded order (or at the node's tick boundary before it, :class:`CommandTiming`),
and takes the outputs on a grid of ``1 / rate`` from the origin to the last
message, or at the stamps of the joint states recorded in the bag
(:class:`SampleTimes`). Commands due at a sample time are applied before that
sample is taken. Commands are accepted by the node's rule (:mod:`antibacklash_ros.node.commands`):
out of the configured bounds (``input.max_*``, negative preload) or not finite they are
rejected, a ``joint_commands`` message is taken whole or not at all, and the command
timeout (``input.command_timeout``) sets torque and rack force to 0 once it expires
(at the instant it expires, on the bag clock).

Time is kept in integer nanoseconds and whole simulator steps, so the same
commands and configuration give bit-identical outputs however they are read.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.messages import NS_PER_S
from antibacklash_ros.bag.reader import CommandKind
from antibacklash_ros.model.simulator import _CONTACT_SIGN, Simulator
from antibacklash_ros.model.system import ElementKind
from antibacklash_ros.model.mechanisms.base import set_command
from antibacklash_ros.model.sensor import SensorModel
from antibacklash_ros.node.layout import NodeLayout
from antibacklash_ros.node.commands import (
    SAFE_RACK_FORCE,
    SAFE_TORQUE,
    CommandError,
    CommandLimits,
    CommandTimeout,
    check_preload_command,
    check_rack_force,
    check_torque,
)

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from antibacklash_ros.bag.reader import BagContents, Command
    from antibacklash_ros.config import Config
    from antibacklash_ros.model.simulator import Snapshot

_STEP_TOLERANCE = 1e-6
"""Fraction of a step by which a time may fall short of a step boundary and count."""

CLOCK_OFFSET_THRESHOLD = NS_PER_S
"""A clock offset above this (1 s) means the header stamps are the twin's simulated time."""

def step_of(t_ns: int, origin: int, time_step: float) -> int:
    """The simulated step a bag time [ns] falls in, counted from ``origin`` [ns]: a command at that
    time is applied from this step on, a sample at it is the state after it (times before the
    origin are step 0). The one rule of every replay, scenario run and their bags."""
    return math.floor(max(0, t_ns - origin) / NS_PER_S / time_step + _STEP_TOLERANCE)


def steps_of(t_ns: np.ndarray, origin: int, time_step: float) -> np.ndarray:
    """:func:`step_of` of many bag times [ns] (the same operations, element-wise)."""
    t = np.asarray(t_ns, dtype=np.int64)
    return np.floor(np.maximum(0, t - origin) / NS_PER_S / time_step + _STEP_TOLERANCE).astype(np.int64)



class Origin(str, enum.Enum):
    """Where simulated time zero lies on the bag's timeline."""

    AUTO = 'auto'
    """STAMPS when the recorded joint states are stamped on another clock, else START."""
    START = 'start'
    """The first message of the bag (bags from the real machine or made offline)."""
    STAMPS = 'stamps'
    """The bag time at which the recorded joint-state header stamps were zero: where the
    twin node started, for bags recorded from it (its stamps are simulated time)."""


def resolve_origin(contents: BagContents, origin: Origin | int) -> int:
    """Return simulated time zero as a bag time [ns].

    Args:
        contents: The bag.
        origin: A mode, or an explicit bag time [ns].

    Raises:
        BagError: For STAMPS without recorded joint states.
    """
    if isinstance(origin, int) and not isinstance(origin, Origin):
        return origin
    origin = Origin(origin)
    offset = contents.clock_offset
    if origin is Origin.STAMPS:
        if offset is None:
            raise BagError(f'{contents.path}: --origin stamps needs recorded joint states')
        return offset
    if origin is Origin.AUTO and offset is not None and offset > CLOCK_OFFSET_THRESHOLD and \
            contents.start - offset <= MAX_SPAN * NS_PER_S:
        # stamps on another clock that started at most a day before the bag: the twin's simulated
        # time; further back they are another machine's wall clock (a stamp 10 s behind the bag
        # time put zero at 1970 + 10 s, and the replay simulated 1.7e9 s)
        return offset
    return contents.start


MAX_SPAN = 86_400.0
"""Longest simulated span of a replay [s]: from the origin to the last sample (a day)."""


def check_span(path: object, origin: int, end: int) -> None:
    """Refuse a replay from ``origin`` to the bag time ``end`` [ns] of more than :data:`MAX_SPAN`.

    Raises:
        BagError: Naming the bag, the span and the way out.
    """
    span = (end - origin) / NS_PER_S
    if span > MAX_SPAN:
        raise BagError(f'{path}: the replay would simulate {span:.4g} s from the origin {origin} ns to {end} ns '
                       f'(more than {MAX_SPAN:g} s): check --origin (e.g. --origin start) and the bag\'s times')


@dataclass(frozen=True)
class ReplaySummary:
    """What a replay did.

    Attributes:
        origin: Bag time of simulated time zero [ns].
        end: Bag time of the last output sample [ns].
        samples: Output samples taken.
        commands: Command messages applied (a ``joint_commands`` message counts once; with
            timing ``applied``, the node's ``applied_commands`` messages).
        rejected: Command messages rejected by the node's rule (bounds, form, stale stamp).
        simulated: Simulated time [s].
        not_reached: Command messages after the last output sample, not applied.
        timeouts: Times the command timeout set torque and rack force to 0.
        timing: How the commands were timed (a :class:`CommandTiming` value).
    """

    origin: int
    end: int
    samples: int
    commands: int
    rejected: int
    simulated: float
    not_reached: int = 0
    timeouts: int = 0
    timing: str = 'recorded'


_CHECKS = {CommandKind.TORQUE: check_torque, CommandKind.RACK_FORCE: check_rack_force}


def layout_of(config: Config) -> NodeLayout:
    """The node's layout of the configured mechanism (its preload channel)."""
    from antibacklash_ros.model.mechanisms.registry import build_mechanism

    return NodeLayout.of(build_mechanism(config))


def _check(kind: CommandKind, value: float, limits: CommandLimits, layout: NodeLayout) -> float:
    """The node's check of one command (node/commands.py); a preload on the kind's own channel."""
    if kind is CommandKind.PRELOAD:
        return check_preload_command(layout.preload, value, limits, layout.no_preload_reason())
    return _CHECKS[kind](value, limits)


def accepts(config: Config, kind: CommandKind, value: float, layout: NodeLayout | None = None) -> bool:
    """True when the node would accept a command value: its own checks (node/commands.py).

    ``layout``: :func:`layout_of` the configuration, when the caller has it (built here otherwise).
    """
    try:
        _check(kind, value, CommandLimits.from_config(config), layout_of(config) if layout is None else layout)
    except CommandError:
        return False
    return True


def period_ns(rate: float) -> int:
    """Output period [ns] for a rate [Hz], rounded to whole nanoseconds.

    Raises:
        BagError: For a rate that is not positive or above 1 GHz.
    """
    if not (math.isfinite(rate) and rate > 0):
        raise BagError(f'output rate {rate!r} Hz: must be positive')
    period = round(NS_PER_S / rate)
    if period < 1:
        raise BagError(f'output rate {rate!r} Hz: above 1 GHz')
    return period


def grid(origin: int, end: int, rate: float) -> np.ndarray:
    """Bag times [ns] of a uniform output grid from ``origin`` through ``end``."""
    period = period_ns(rate)
    return origin + period * np.arange(max(0, end - origin) // period + 1, dtype=np.int64)


def stamp_shift(contents: BagContents) -> int:
    """What to add to the recorded joint-state header stamps to put them on the bag clock [ns].

    The clock offset when the stamps are the twin's simulated time (offset above
    :data:`CLOCK_OFFSET_THRESHOLD`), else 0 (stamps already on the bag clock).
    """
    offset = contents.clock_offset
    return offset if offset is not None and offset > CLOCK_OFFSET_THRESHOLD else 0


class SampleTimes(str, enum.Enum):
    """When the replay takes its output samples."""

    AUTO = 'auto'
    """RECORDED when the bag holds recorded joint states, else GRID (for a bag with the
    node's ``sim_time``, the node's ticks)."""
    GRID = 'grid'
    """Every 1 / rate from the origin through the last message."""
    RECORDED = 'recorded'
    """At the header stamps of the recorded joint states, so both sides can be compared
    sample by sample (the node's stamps are its simulated time, not a fixed grid)."""


class CommandTiming(str, enum.Enum):
    """When the replay applies a recorded command.

    ``applied`` needs the node's ``applied_commands`` and ``sim_time`` and is exact;
    ``auto`` picks it when the bag has them, else ``ticks`` for bags whose joint states
    are stamped with the twin's simulated time (old node), else ``recorded``.

    For bags whose joint states are stamped with the twin's simulated time, a
    command's bag time is first put on the node's clock: minus the local clock
    offset, the smallest ``bag time - stamp`` of the joint states recorded within
    :data:`TICK_WINDOW` of it. This follows a node that falls behind real time
    (it drops simulated time when a tick overruns).
    """

    RECORDED = 'recorded'
    """At the time at which it was recorded."""
    AUTO = 'auto'
    """APPLIED when the bag has the node's timebase, else TICKS for simulated-time stamps, else RECORDED."""
    APPLIED = 'applied'
    """The inputs the node says it applied (``applied_commands``), each at the simulated step at
    which its tick started (``sim_time`` of the tick before): exact."""
    TICKS = 'ticks'
    """At the tick boundary at which the node applied it: the last recorded joint-state
    stamp at or before the command's time. A command received between two ticks acts
    from the end of the earlier tick (and shows in the effort of the next joint state);
    when its delivery races a tick the replay can still be one tick off."""


TICK_WINDOW = NS_PER_S // 2
"""Half-width of the window of joint states that gives the local clock offset [ns]."""


def sample_times(contents: BagContents, origin: int, mode: SampleTimes, rate: float,
                 tail: int = 0) -> np.ndarray:
    """Bag times [ns] at which to take the outputs of a replay.

    Args:
        contents: The bag replayed.
        origin: Simulated time zero [ns].
        mode: Which times.
        rate: Output rate of the grid [Hz].
        tail: Time after the last message to go on for, on the grid [ns].
    """
    js = contents.joint_states
    if mode is SampleTimes.RECORDED or (mode is SampleTimes.AUTO and js is not None and len(js)):
        if js is None or not len(js):
            raise BagError(f'{contents.path}: --samples recorded needs recorded joint states')
        times = js.stamps + stamp_shift(contents)
        times = np.unique(times[times >= origin])
        if tail > 0:
            times = np.concatenate([times, grid(times[-1], times[-1] + tail, rate)[1:]])
        return times
    return grid(origin, max(contents.end, origin) + tail, rate)


def retime_commands(contents: BagContents, timing: CommandTiming) -> list[Command]:
    """The commands of a bag with the times at which the replay applies them.

    Raises:
        BagError: For TICKS without recorded joint states.
    """
    commands = list(contents.commands)
    js = contents.joint_states
    shift = stamp_shift(contents)
    if timing is CommandTiming.TICKS and (js is None or not len(js)):
        raise BagError(f'{contents.path}: --command-timing ticks needs recorded joint states')
    if js is None or not len(js) or (timing is CommandTiming.RECORDED and shift == 0):
        return commands
    ticks = np.sort(js.stamps + shift)
    offsets = js.times - js.stamps
    out = []
    for cmd in commands:
        near = np.abs(js.times - cmd.timestamp) <= TICK_WINDOW
        if not near.any():
            out.append(cmd)
            continue
        t = cmd.timestamp - int(offsets[near].min()) + shift
        if timing is CommandTiming.TICKS:
            i = int(np.searchsorted(ticks, t, side='right')) - 1
            t = int(ticks[i]) if i >= 0 else cmd.timestamp
        out.append(dataclasses.replace(cmd, timestamp=t))
    return out


def resolve_timing(contents: BagContents, timing: CommandTiming | str) -> CommandTiming:
    """The command timing a replay of ``contents`` uses (AUTO resolved).

    Raises:
        BagError: For APPLIED on a bag without the node's ``applied_commands`` and ``sim_time``.
    """
    timing = CommandTiming(timing)
    if timing is CommandTiming.APPLIED and not contents.has_timebase:
        raise BagError(f'{contents.path}: --command-timing applied needs the node\'s applied_commands and '
                       'sim_time in the bag (record them, or use recorded or ticks)')
    if timing is not CommandTiming.AUTO:
        return timing
    if contents.has_timebase:
        return CommandTiming.APPLIED
    if stamp_shift(contents):
        return CommandTiming.TICKS
    return CommandTiming.RECORDED


# The schedule: what happens at which global step ------------------------------------------

_BEFORE, _SAMPLE, _AFTER = 0, 1, 2
"""Order of what falls on one step: commands (of a bag without timebase), the output sample,
then the inputs of the next tick (the node publishes a tick before the next one starts)."""


@dataclass
class _State:
    sim: Simulator
    base: int = 0  # global steps before the last reset

    @property
    def steps(self) -> int:
        return self.base + self.sim.steps

    def advance_to(self, step: int) -> None:
        if step > self.steps:
            advance_in_calls(self.sim, step - self.steps)


def _run_schedule(
    config: Config,
    events: Sequence[tuple[int, int, Callable[[_State], bool]]],
    sample_steps: np.ndarray,
    sample_ns: np.ndarray,
    sink: Callable[[int, Snapshot, int], None],
    progress: Callable[[float], None] | None,
) -> tuple[_State, int, int]:
    """Apply ``events`` (global step, order, action) and take samples at ``sample_steps``.

    ``sink`` gets (bag time of the sample [ns], outputs, global step). An action returns True
    when it counts as applied. Returns the state, the events applied and those not reached.
    """
    state = _State(Simulator.from_config(config))
    order = sorted(range(len(events)), key=lambda i: (events[i][0], events[i][1], i))
    nxt = applied = 0
    total = int(sample_steps.size)
    report_every = max(1, total // 200)
    for k in range(total):
        key = (int(sample_steps[k]), _SAMPLE)
        while nxt < len(order) and events[order[nxt]][:2] < key:
            step, _, action = events[order[nxt]]
            nxt += 1
            state.advance_to(step)
            applied += bool(action(state))
        state.advance_to(key[0])
        sink(int(sample_ns[k]), state.sim.snapshot(), state.steps)
        if progress is not None and (k % report_every == 0 or k == total - 1):
            progress((k + 1) / total)
    return state, applied, len(order) - nxt


@dataclass(frozen=True, slots=True)
class _Inputs:
    """What an event sets (None: unchanged); called on the state, it applies itself."""

    torque: float | None = None
    rack_force: float | None = None
    delta1: float | None = None  # the kind's preload channel, in its unit
    reset: bool = False

    def __call__(self, state: _State) -> bool:
        if self.reset:
            state.base = state.steps
            state.sim.reset()
        if self.torque is not None:
            state.sim.torque = self.torque
        if self.rack_force is not None:
            state.sim.rack_force = self.rack_force
        if self.delta1 is not None:
            channel = state.sim.mechanism.preload
            if channel is not None:  # a kind without one has none to set (0 in applied_commands)
                set_command(state.sim, channel.name, self.delta1)
        return True


def _set_inputs(torque: float | None = None, rack_force: float | None = None,
                delta1: float | None = None, reset: bool = False) -> _Inputs:
    return _Inputs(torque, rack_force, delta1, reset)


_CHUNK = 1024
"""Output samples per compiled call of the fast path (fewer where they span more than
:data:`MAX_STEPS_PER_CALL` steps)."""

MAX_STEPS_PER_CALL = 1 << 18
"""Most steps of one compiled call of a replay (2.6 s simulated at 10 us): a signal is taken
between calls (SIGTERM waited for one call of 1.7e9 s), and a call's per-step inputs stay small
(one call to the first sample asked for 2.47 TiB of them)."""


def chunk_samples(step_period: int) -> int:
    """Output samples per compiled call at ``step_period`` steps apart (at least 1)."""
    return max(1, min(_CHUNK, MAX_STEPS_PER_CALL // max(1, step_period)))


def advance_in_calls(sim: Simulator, steps: int, torque_at: Callable[[int, int], np.ndarray] | None = None) -> None:
    """Advance ``sim`` by ``steps`` steps in calls of at most :data:`MAX_STEPS_PER_CALL` (the same
    steps as one call: the simulator's chunks are exact), recording nothing.

    Args:
        torque_at: (a, b) -> the torque at each step of [a, b) counted from the start of this
            advance [N m]; None keeps the torque in force.
    """
    done = 0
    while done < steps:
        n = min(MAX_STEPS_PER_CALL, steps - done)
        sim.advance_steps(n, 0, None if torque_at is None else torque_at(done, done + n))
        done += n


def _fast_path(config: Config, events: Sequence[tuple[int, int, _Inputs]], sample_steps: np.ndarray,
               sink: object) -> int:
    """The sample period in steps when the replay can run a chunk of samples per compiled call,
    else 0: samples on a uniform grid of whole steps from step 0, events that change the torque
    only (the compiled loop takes a torque per step), the three-pinion outputs, a batch sink."""
    if not hasattr(sink, 'add_batch') or sample_steps.size < 2 or config.mechanism.kind != 'three_pinion':
        return 0
    period = int(sample_steps[1] - sample_steps[0])
    if period <= 0 or sample_steps[0] % period or np.any(np.diff(sample_steps) != period):
        return 0
    for _, _, action in events:
        if not isinstance(action, _Inputs) or action.reset or action.delta1 is not None or (
                action.rack_force is not None and action.rack_force != config.load.force):
            return 0
    return period


def _run_fast(config: Config, events: Sequence[tuple[int, int, _Inputs]], sample_steps: np.ndarray,
              sample_ns: np.ndarray, sink: object, period: int,
              progress: Callable[[float], None] | None) -> _State:
    """As :func:`_run_schedule` for :func:`_fast_path` replays: the torque of every step from the
    events, ``_CHUNK`` samples recorded by one compiled call (the same steps, cut elsewhere)."""
    state = _State(Simulator.from_config(config))
    sim = state.sim
    order = sorted(range(len(events)), key=lambda i: (events[i][0], events[i][1], i))
    ev_steps = np.array([events[i][0] for i in order], dtype=np.int64)
    ev_torque = np.array([np.nan if events[i][2].torque is None else events[i][2].torque for i in order])
    known = ~np.isnan(ev_torque)
    ev_steps, ev_torque = ev_steps[known], ev_torque[known]
    initial = sim.torque

    def torque_at(steps: np.ndarray) -> np.ndarray:
        i = np.searchsorted(ev_steps, steps, side='right') - 1
        return np.where(i >= 0, ev_torque[np.maximum(i, 0)] if ev_torque.size else initial, initial)

    sysm = sim.system
    n = sysm.bodies
    meshes = np.flatnonzero(sysm.kind == ElementKind.MESH)
    nw = sysm.force_inputs.shape[1]
    total = int(sample_steps.size)
    first = int(sample_steps[0])
    if first > 0:
        advance_in_calls(sim, first, lambda a, b: torque_at(np.arange(a, b)))
    sim.torque = float(torque_at(np.array([first]))[0])
    sink.add(int(sample_ns[0]), sim.snapshot(), state.steps)
    done = 1
    per_call = chunk_samples(period)
    while done < total:
        k = min(per_call, total - done)
        a, b = state.steps, int(sample_steps[done + k - 1])
        traj = sim.advance_steps(b - a, period, torque_at(np.arange(a, b)))
        steps = sample_steps[done:done + k]
        torque = torque_at(steps)
        sim.torque = float(torque[-1])
        x = sim._input_vector(torque)  # noqa: SLF001 - the inputs at each sample, as snapshot() takes them
        gap = np.zeros((k, sysm.elements))
        gap[:, meshes] = x[:, nw:] @ sysm.offset_inputs[meshes].T + traj.mesh + \
            sysm.gap_error(sysm.roll(traj.state[:, :n]))[:, meshes]
        contact = _CONTACT_SIGN[sysm.contact_of(gap)[:, meshes]]
        effort = traj.effort.copy()
        effort[:, 0] = torque  # the torque in force at the sample (after its commands), as snapshot() has it
        sink.add_batch(sample_ns[done:done + k], steps, traj.state, effort, traj.mesh, traj.mesh_rate,
                       traj.force, contact, traj.te)
        done += k
        if progress is not None:
            progress(done / total)
    return state


def replay(
    commands: Sequence[Command],
    config: Config,
    *,
    origin: int,
    times: Sequence[int] | np.ndarray,
    sink: Callable[[int, Snapshot], None],
    progress: Callable[[float], None] | None = None,
    timeout: bool = True,
) -> ReplaySummary:
    """Feed commands through a fresh simulator and pass the outputs to ``sink``.

    The node's rule decides which commands are applied (see the module docstring).

    Args:
        commands: Commands in the order to apply them (bag order); each applies
            at the first step boundary at or after its time.
        config: Model configuration.
        origin: Bag time of simulated time zero [ns]; earlier commands apply at zero.
        times: Bag times of the output samples [ns], increasing, not before ``origin``.
        sink: Called with (bag time [ns], outputs) at each sample time, in order; a sink
            that takes a third argument gets the global step of the sample too.
            The outputs as the sensor model reports them (``sensor.*``, model/sensor.py; the
            model state itself while ``sensor.enabled`` is false).
        progress: Called with the fraction done now and then.
        timeout: Apply ``input.command_timeout`` as the node does (on the bag clock).

    Returns:
        A summary.

    Raises:
        BagError: For sample times before the origin or out of order.
        DivergedError: When the simulation diverges.
    """
    times = np.asarray(times, dtype=np.int64)
    if times.size and (times[0] < origin or np.any(np.diff(times) <= 0)):
        raise BagError('replay sample times must increase from the origin')
    step = config.integrator.time_step
    sensor = SensorModel.from_config(config)  # issue 13: off by default (the snapshot itself)
    if sensor.enabled:
        sink = _measured(sink, sensor)

    def steps_at(t_ns: int) -> int:
        return step_of(t_ns, origin, step)

    limits = CommandLimits.from_config(config)
    layout = layout_of(config)
    rule = CommandTimeout.from_config(config) if timeout else CommandTimeout(0)
    # The node's rule, message by message: every command of a message acceptable, or none applied.
    queue = np.argsort(np.array([c.timestamp for c in commands], dtype=np.int64), kind='stable').tolist()
    groups: list[list[Command]] = []
    for i in queue:
        cmd = commands[i]
        if groups and cmd.message >= 0 and groups[-1][0].message == cmd.message:
            groups[-1].append(cmd)
        else:
            groups.append([cmd])
    events: list[tuple[int, int, Callable[[_State], bool]]] = []
    rejected = timeouts = 0
    accepted: list[list[Command]] = []
    last_drive, timed_out = origin, False
    for group in groups:
        t = group[0].timestamp
        if rule.enabled and not timed_out and rule.expired(last_drive, t):
            events.append((steps_at(last_drive + rule.timeout_ns + 1), _BEFORE,
                           _set_inputs(SAFE_TORQUE, SAFE_RACK_FORCE)))
            timed_out, timeouts = True, timeouts + 1
        ok = all(_accepted(cmd, limits, layout) for cmd in group) and not any(
            rule.stale(cmd.stamp, cmd.timestamp) for cmd in group)
        if not ok:
            rejected += 1
            continue
        accepted.append(group)
        values = {cmd.kind: cmd.value for cmd in group}
        events.append((steps_at(t), _BEFORE, _set_inputs(values.get(CommandKind.TORQUE),
                                                        values.get(CommandKind.RACK_FORCE),
                                                        values.get(CommandKind.PRELOAD))))
        if CommandKind.TORQUE in values or CommandKind.RACK_FORCE in values:
            stamp = group[0].stamp
            last_drive = rule.command_time(stamp, t) if stamp > 0 and stamp <= t else t
            timed_out = False
    end = int(times[-1]) if times.size else origin
    if rule.enabled and not timed_out and rule.expired(last_drive, end):
        events.append((steps_at(last_drive + rule.timeout_ns + 1), _BEFORE,
                       _set_inputs(SAFE_TORQUE, SAFE_RACK_FORCE)))
        timeouts += 1
    sample_steps = steps_of(times, origin, step)
    period = _fast_path(config, events, sample_steps, sink)
    if period:
        state = _run_fast(config, events, sample_steps, times, sink, period, progress)
    else:
        state, _, _ = _run_schedule(config, events, sample_steps, times, _sink3(sink), progress)
    last_step = int(sample_steps[-1]) if sample_steps.size else -1
    not_reached = sum(1 for g in accepted if steps_at(g[0].timestamp) > last_step)
    return ReplaySummary(
        origin=origin,
        end=end,
        samples=int(times.size),
        commands=len(accepted) - not_reached,
        rejected=rejected,
        simulated=state.steps * step,
        not_reached=not_reached,
        timeouts=timeouts,
        timing='recorded',
    )


def _accepted(cmd: Command, limits: CommandLimits, layout: NodeLayout) -> bool:
    try:
        _check(cmd.kind, cmd.value, limits, layout)
    except CommandError:
        return False
    return True


def _measured(sink: Callable[..., None], sensor: SensorModel) -> Callable[[int, Snapshot, int], None]:
    """``sink`` given the outputs as the sensor model reports them (the node's rule, model/sensor.py).

    Without ``add_batch`` the replay takes the per-sample path, so every snapshot passes here, in
    order (the sensor's delay and seeded noise are a stream).
    """
    sink3 = _sink3(sink)

    def measured(t: int, snap: Snapshot, step: int) -> None:
        sink3(t, sensor.measure(round(snap.time * 1e9), snap), step)

    return measured


def _sink3(sink: Callable[..., None]) -> Callable[[int, Snapshot, int], None]:
    import inspect

    try:
        params = inspect.signature(sink).parameters.values()
        # a third positional parameter without a default takes the step (one with a default is
        # the caller's own, e.g. ``lambda t, s, on=on: ...``)
        three = sum(p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty
                    for p in params) >= 3 or any(p.kind is p.VAR_POSITIONAL for p in params)
    except (TypeError, ValueError):
        three = False
    if three:
        return sink
    return lambda t, snap, _step: sink(t, snap)


@dataclass(frozen=True)
class Timebase:
    """The node's ticks as recorded: the exact simulated step of every output and input.

    Attributes:
        stamps: Header stamps of the ticks [ns] (``sim_time``), in recorded order.
        steps: Global simulated step at the end of each tick (``time_ref`` / step).
        starts: Step at which each ``applied_commands`` row took effect.
        inputs: Torque [N m], rack force [N], preload (the kind's channel, its unit) of each row;
            shape (n, 3).
        reset: Whether each row's tick started from a reset.
        unmatched: Rows whose tick stamp is not among the recorded ``sim_time`` stamps (their
            start is then the end of the last recorded tick before them, or 0).
        step_ns: The integrator step [ns].
    """

    stamps: np.ndarray
    steps: np.ndarray
    starts: np.ndarray
    inputs: np.ndarray
    reset: np.ndarray
    unmatched: int
    step_ns: int

    @property
    def origin(self) -> int:
        """About the ROS time at which simulated time was zero [ns]: the first tick's stamp less
        its simulated time (exact only at real-time factor 1; for the record)."""
        return int(self.stamps[0]) - int(self.steps[0]) * self.step_ns if self.stamps.size else 0


def timebase_of(contents: BagContents, config: Config) -> Timebase:
    """Put the node's applied inputs and outputs on simulated steps.

    Raises:
        BagError: Without ``applied_commands`` and ``sim_time``, or for a ``time_ref`` that is
            not a whole number of steps of ``integrator.time_step`` (another step: the replay
            cannot be exact).
    """
    if not contents.has_timebase:
        raise BagError(f'{contents.path}: no applied_commands and sim_time of the node to replay exactly')
    step_ns = config.integrator.time_step_ns
    st = contents.sim_time
    refs = st.values.astype(np.int64)
    bad = refs % step_ns != 0
    if bad.any():
        i = int(np.argmax(bad))
        raise BagError(f'{contents.path}: sim_time time_ref {int(refs[i])} ns is not a whole number of '
                       f'integrator.time_step = {step_ns} ns steps: the node ran with another step')
    steps = refs // step_ns
    stamps = st.stamps
    applied = contents.applied
    j = np.searchsorted(stamps, applied.stamps, side='left')
    inside = j < stamps.size
    matched = inside & (stamps[np.minimum(j, stamps.size - 1)] == applied.stamps)
    # The tick of a row starts at the end of the tick before it: the last recorded tick stamped
    # earlier than the row (its own tick is j when matched).
    before = j - 1
    starts = np.where(before >= 0, steps[np.maximum(before, 0)], 0)
    return Timebase(stamps, steps, starts.astype(np.int64), applied.inputs, applied.reset,
                    int(np.count_nonzero(~matched)), step_ns)


def replay_timebase(
    timebase: Timebase,
    config: Config,
    *,
    sink: Callable[[int, Snapshot, int], None],
    progress: Callable[[float], None] | None = None,
) -> ReplaySummary:
    """Replay the node's applied inputs at their steps; outputs at the node's ticks.

    Args:
        timebase: From :func:`timebase_of`.
        config: Model configuration (the node's).
        sink: Called with (the tick's stamp [ns], outputs, global step) per recorded tick.
        progress: Called with the fraction done now and then.

    Returns:
        A summary (``commands``: the applied inputs used).
    """
    events = [(int(s), _AFTER, _set_inputs(float(row[0]), float(row[1]), float(row[2]), bool(reset)))
              for s, row, reset in zip(timebase.starts, timebase.inputs, timebase.reset, strict=True)]
    sensor = SensorModel.from_config(config)  # issue 13: off by default (the snapshot itself)
    if sensor.enabled:
        sink = _measured(sink, sensor)
    state, done, not_reached = _run_schedule(config, events, timebase.steps, timebase.stamps, sink, progress)
    return ReplaySummary(
        origin=timebase.origin,
        end=int(timebase.stamps[-1]) if timebase.stamps.size else timebase.origin,
        samples=int(timebase.steps.size),
        commands=done,
        rejected=0,
        simulated=state.steps * config.integrator.time_step,
        not_reached=not_reached,
        timing=CommandTiming.APPLIED.value,
    )
