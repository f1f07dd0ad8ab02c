"""Replaying a bag's commands as they are read: memory flat in the bag's length.

:func:`~antibacklash_ros.bag.replay.replay` takes every command and every sample time at
once; a 10-minute bag at 1 kHz is 600 000 of each, held as Python objects. For the bags
whose replay runs the fast path (three-pinion mechanism, torque commands only, outputs on
a grid: what a torque profile recorded from a machine or a scenario gives),
:func:`replay_grid_stream` does the same replay from a stream of command blocks: the
events of the node's rule are made as the commands arrive, the grid is cut into the same
compiled calls of ``_CHUNK`` samples as :func:`~antibacklash_ros.bag.replay._run_fast`
makes, with the same torque per step, so the outputs are bit for bit those of
:func:`~antibacklash_ros.bag.replay.replay`; only the events of the samples being run
and a read-ahead of one block of commands are kept.

A stream that turns out not to fit the fast path (a grid not of whole steps, fewer than
two samples) raises :class:`NotStreamable` before anything is simulated or written; the
caller then replays the bag whole.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.bag.reader import CommandKind, CommandRun
from antibacklash_ros.bag.replay import (
    _CHUNK,
    ReplaySummary,
    _accepted,
    _State,
    advance_in_calls,
    chunk_samples,
    layout_of,
    period_ns,
    step_of,
    steps_of,
)
from antibacklash_ros.config.schema import commands_accepted
from antibacklash_ros.model.simulator import _CONTACT_SIGN, Simulator
from antibacklash_ros.model.system import ElementKind
from antibacklash_ros.node.commands import SAFE_RACK_FORCE, SAFE_TORQUE, CommandLimits, CommandTimeout

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Iterator

    from antibacklash_ros.bag.reader import Command
    from antibacklash_ros.config import Config


class NotStreamable(Exception):  # noqa: N818 - a signal to the caller, not an error
    """The replay cannot run from the stream (raised before anything is simulated)."""


def streamable(config: Config, command_kinds: Iterable[CommandKind], sink: object) -> bool:
    """True when a replay of commands of these kinds on a grid runs the fast path whatever
    their values: the three-pinion mechanism, torque commands only (a command timeout sets the
    rack force to :data:`SAFE_RACK_FORCE`, so it must be the configured one), a batch sink and
    no sensor model (whose per-sample stream needs the per-sample path)."""
    from antibacklash_ros.model.sensor import SensorModel

    kinds = set(command_kinds)
    timeout = CommandTimeout.from_config(config)
    return (config.mechanism.kind == 'three_pinion' and kinds <= {CommandKind.TORQUE}
            and hasattr(sink, 'add_batch') and not SensorModel.from_config(config).enabled
            and (not timeout.enabled or config.load.force == SAFE_RACK_FORCE))


class _Events:
    """The node's rule over a command stream (as :func:`~antibacklash_ros.bag.replay.replay`):
    messages taken whole or not at all, bounds, stale stamps, the command timeout; the torque
    events it makes, in the order :func:`replay` sorts them (commands arrive in bag-time order,
    so that order is the order they are made in)."""

    def __init__(self, config: Config, origin: int, blocks: Iterator[list[Command]]) -> None:
        self.origin = origin
        self.step = config.integrator.time_step
        self.limits = CommandLimits.from_config(config)
        self.layout = layout_of(config)
        self.rule = CommandTimeout.from_config(config)
        self.blocks = blocks
        self.last_drive, self.timed_out = origin, False
        self.rejected = self.timeouts = self.accepted = 0
        self.ended = False
        self.group: list[Command] = []
        self.steps: list[int] = []  # events not yet behind the simulation: step, torque
        self.torques: list[float] = []
        self.accepted_steps: list[int] = []  # accepted messages not yet behind a sample
        self.last_read = -1  # step of the last command read (all later events are at or after it)
        self.last_t = origin  # bag time of the last command read [ns] (the origin before any)

    def steps_at(self, t_ns: int) -> int:
        return step_of(t_ns, self.origin, self.step)

    def _add(self, step: int, torque: float) -> None:
        if self.steps and step < self.steps[-1]:
            # Commands in bag-time order make events in step order (a timeout falls after the
            # command that set its clock: stale commands are rejected); replay() sorts otherwise.
            raise RuntimeError(f'replay event at step {step} after one at step {self.steps[-1]}')
        self.steps.append(step)
        self.torques.append(torque)

    def _take(self, group: list[Command]) -> None:
        rule = self.rule
        t = group[0].timestamp
        if rule.enabled and not self.timed_out and rule.expired(self.last_drive, t):
            self._add(self.steps_at(self.last_drive + rule.timeout_ns + 1), SAFE_TORQUE)
            self.timed_out, self.timeouts = True, self.timeouts + 1
        ok = all(_accepted(cmd, self.limits, self.layout) for cmd in group) and not any(
            rule.stale(cmd.stamp, cmd.timestamp) for cmd in group)
        if not ok:
            self.rejected += 1
            return
        step = self.steps_at(t)
        self.accepted += 1
        self.accepted_steps.append(step)
        values = {cmd.kind: cmd.value for cmd in group}
        self._add(step, values[CommandKind.TORQUE])
        stamp = group[0].stamp
        self.last_drive = rule.command_time(stamp, t) if stamp > 0 and stamp <= t else t
        self.timed_out = False

    def _take_run(self, run: CommandRun) -> None:
        """:meth:`_take` of each command of a run in turn (one unstamped torque message each), at
        once: the same events, counts and clock (``test_bag_stream`` holds the two together).

        A message is judged against the drive clock of the last accepted one before it (the
        ``segment`` it is in); the clock is late from its first message more than the timeout
        after it on (bag times increase), and only that first one adds the timeout event, unless
        the clock carried in had timed out already.
        """
        t, values, rule = run.timestamps, run.values, self.rule
        ok = commands_accepted('torque', values, self.limits)
        accepted = int(ok.sum())
        segment = np.cumsum(ok) - ok
        clock = np.concatenate([np.array([self.last_drive], dtype=np.int64), t[ok]])[segment]
        if rule.enabled:
            late = t - clock > rule.timeout_ns
            timeouts = late.copy()
            timeouts[1:] &= ~(late[:-1] & (segment[1:] == segment[:-1]))
            if self.timed_out:
                timeouts &= segment > 0
        else:
            timeouts = np.zeros(t.size, dtype=bool)
        steps = self._steps_of(t)
        keys = np.concatenate([2 * np.flatnonzero(timeouts), 2 * np.flatnonzero(ok) + 1])
        order = np.argsort(keys, kind='stable')
        events = np.concatenate([self._steps_of(clock[timeouts] + rule.timeout_ns + 1), steps[ok]])[order]
        torques = np.concatenate([np.full(int(timeouts.sum()), SAFE_TORQUE), values[ok]])[order]
        if events.size and (np.any(np.diff(events) < 0) or (self.steps and events[0] < self.steps[-1])):
            raise RuntimeError(f'replay events out of step order in the run from {int(t[0])} ns')
        self.steps.extend(events.tolist())
        self.torques.extend(torques.tolist())
        self.accepted += accepted
        self.rejected += t.size - accepted
        self.timeouts += int(timeouts.sum())
        self.accepted_steps.extend(steps[ok].tolist())
        if accepted:
            self.last_drive = int(t[ok][-1])
            self.timed_out = bool(timeouts[segment == accepted].any())
        else:
            self.timed_out = self.timed_out or bool(timeouts.any())

    def _steps_of(self, t_ns: np.ndarray) -> np.ndarray:
        """:meth:`steps_at` of many bag times [ns] (the same operations, element-wise)."""
        return steps_of(t_ns, self.origin, self.step)

    def read_block(self) -> None:
        """Take the next block of commands."""
        block = next(self.blocks, None)
        if block is None:
            self.ended = True
            if self.group:
                self._take(self.group)
                self.group = []
            return
        for cmd in block:
            if isinstance(cmd, CommandRun):
                if self.group:
                    self._take(self.group)
                    self.group = []
                if cmd.kind is CommandKind.TORQUE:
                    self._take_run(cmd)
                else:
                    for one in cmd.commands():
                        self._take([one])
                last = int(cmd.timestamps[-1])
                self.last_read = self.steps_at(last)
                self.last_t = max(self.last_t, last)
                continue
            if self.group and not (cmd.message >= 0 and self.group[0].message == cmd.message):
                self._take(self.group)
                self.group = []
            self.group.append(cmd)
            self.last_read = self.steps_at(cmd.timestamp)
            self.last_t = max(self.last_t, cmd.timestamp)
        if self.group:  # a message is never cut between blocks (BagScan yields between messages)
            self._take(self.group)
            self.group = []

    def finish(self, end: int) -> None:
        """The timeout after the last command, through the last sample at bag time ``end``."""
        rule = self.rule
        if rule.enabled and not self.timed_out and rule.expired(self.last_drive, end):
            self._add(self.steps_at(self.last_drive + rule.timeout_ns + 1), SAFE_TORQUE)
            self.timeouts += 1

    def window(self, before: int) -> tuple[np.ndarray, np.ndarray]:
        """The events from ``before`` on, led by the last one before it (at step -1), as arrays."""
        steps = np.array(self.steps, dtype=np.int64)
        torques = np.array(self.torques, dtype=float)
        keep = int(np.searchsorted(steps, before, side='left'))
        if keep > 0:
            steps, torques = steps[keep - 1:], torques[keep - 1:]
            steps[0] = -1
            self.steps, self.torques = steps.tolist(), torques.tolist()
        return steps, torques

    def passed(self, step: int) -> None:
        """Forget the accepted messages at or before the sample at ``step``."""
        i = 0
        while i < len(self.accepted_steps) and self.accepted_steps[i] <= step:
            i += 1
        del self.accepted_steps[:i]


def replay_grid_stream(
    blocks: Iterable[list[Command]],
    config: Config,
    *,
    origin: int,
    rate: float,
    end_of: Callable[[], int],
    tail: int = 0,
    expected_end: int | None = None,
    sink: object,
    progress: Callable[[float], None] | None = None,
) -> ReplaySummary:
    """Replay a stream of commands on the grid of ``1 / rate`` from ``origin`` through the last
    message (+ ``tail``), chunk by chunk: the outputs of
    :func:`~antibacklash_ros.bag.replay.replay` with ``times = grid(origin, max(end, origin) +
    tail, rate)``, bit for bit, for commands that :func:`streamable` admits.

    Args:
        blocks: The commands in bag order, a block at a time (commands of one message together
            or across consecutive blocks).
        config: Model configuration.
        origin: Bag time of simulated time zero [ns].
        rate: Output rate [Hz].
        end_of: The bag time of the last message read [ns], asked once the stream has ended.
        tail: Time after the last message to go on for [ns].
        expected_end: About the bag time of the last message [ns] (from the bag's index), for
            the progress fraction only.
        sink: A batch sink (``add`` and ``add_batch`` of
            :class:`~antibacklash_ros.bag.encode.SnapshotBuffer`).
        progress: Called with the fraction done now and then.

    Raises:
        NotStreamable: For fewer than two samples or a grid not of whole steps (nothing run).
        DivergedError: When the simulation diverges.
    """
    period = period_ns(rate)
    step = config.integrator.time_step
    events = _Events(config, origin, iter(blocks))
    ahead = max(0, (expected_end or origin) + tail - origin) // period + 1
    total: int | None = None

    def sample_ns(lo: int, hi: int) -> np.ndarray:
        return origin + period * np.arange(lo, hi, dtype=np.int64)

    def sample_steps(times: np.ndarray) -> np.ndarray:  # as replay() puts its sample times on steps
        return steps_of(times, origin, step)

    def need(count: int) -> int:
        """Read until samples [0, count) are known to exist and every event through the step of
        the last of them is known, or the stream ends; the number of those samples that exist."""
        nonlocal total
        last = int(sample_ns(count - 1, count)[0])
        last_step = int(sample_steps(np.array([last]))[0])
        while not events.ended and (events.last_read <= last_step or last > max(events.last_t, origin) + tail):
            events.read_block()
        if events.ended and total is None:
            end = max(end_of(), origin) + tail
            total = max(0, end - origin) // period + 1
            events.finish(int(sample_ns(total - 1, total)[0]))  # replay(): the timeout after the last
        return count if total is None else min(count, total)

    # The first chunk decides the path, before anything runs (replay() checks the whole grid).
    head = need(1 + _CHUNK)
    if head < 2:
        raise NotStreamable('fewer than two samples')
    head_steps = sample_steps(sample_ns(0, head))
    step_period = int(head_steps[1] - head_steps[0])
    if step_period <= 0 or head_steps[0] % step_period or np.any(np.diff(head_steps) != step_period):
        raise NotStreamable('a grid not of whole steps')
    state = _State(Simulator.from_config(config))
    sim = state.sim
    initial = sim.torque
    sysm = sim.system
    n = sysm.bodies
    meshes = np.flatnonzero(sysm.kind == ElementKind.MESH)
    nw = sysm.force_inputs.shape[1]

    def torque_at(ev: tuple[np.ndarray, np.ndarray], steps: np.ndarray) -> np.ndarray:
        ev_steps, ev_torque = ev
        i = np.searchsorted(ev_steps, steps, side='right') - 1
        return np.where(i >= 0, ev_torque[np.maximum(i, 0)] if ev_torque.size else initial, initial)

    def torque_over(ev: tuple[np.ndarray, np.ndarray], a: int, b: int) -> np.ndarray:
        """``torque_at(ev, np.arange(a, b))``, the torque at each step of [a, b), by repeating each
        event's torque over its steps instead of searching every step (a chunk's 50 000 steps)."""
        ev_steps, ev_torque = ev
        lo, hi = np.searchsorted(ev_steps, [a, b - 1], side='right')  # events in (a, b - 1]: lo..hi-1
        values = np.concatenate([torque_at(ev, np.array([a])), ev_torque[lo:hi]])
        starts = np.concatenate([[a], ev_steps[lo:hi], [b]]) - a
        return np.repeat(values, np.diff(starts))  # equal event steps: the last one holds (count 0 before)

    first = int(head_steps[0])
    ev = events.window(0)
    if first > 0:
        advance_in_calls(sim, first, lambda a, b: torque_over(ev, a, b))
    sim.torque = float(torque_at(ev, np.array([first]))[0])
    sink.add(origin, sim.snapshot(), state.steps)
    events.passed(first)
    done = 1
    per_call = chunk_samples(step_period)
    while True:
        k = need(done + per_call) - done
        if k <= 0:
            break
        times = sample_ns(done, done + k)
        steps = sample_steps(times)
        if np.any(np.diff(steps) != step_period) or int(steps[0]) - state.steps != step_period:
            raise NotStreamable('a grid not of whole steps')  # after a uniform first chunk: hours on
        a, b = state.steps, int(steps[-1])
        ev = events.window(a)
        traj = sim.advance_steps(b - a, step_period, torque_over(ev, a, b))
        torque = torque_at(ev, steps)
        sim.torque = float(torque[-1])
        x = sim._input_vector(torque)  # noqa: SLF001 - the inputs at each sample, as snapshot() takes them
        gap = np.zeros((k, sysm.elements))
        gap[:, meshes] = x[:, nw:] @ sysm.offset_inputs[meshes].T + traj.mesh + \
            sysm.gap_error(sysm.roll(traj.state[:, :n]))[:, meshes]
        contact = _CONTACT_SIGN[sysm.contact_of(gap)[:, meshes]]
        effort = traj.effort.copy()
        effort[:, 0] = torque  # the torque in force at the sample (after its commands), as snapshot() has it
        sink.add_batch(times, steps, traj.state, effort, traj.mesh, traj.mesh_rate, traj.force, contact, traj.te)
        events.passed(b)
        done += k
        if progress is not None:
            progress(done / total if total is not None and done >= total else min(done / ahead, 0.999))
    assert total is not None
    end = int(sample_ns(total - 1, total)[0])
    last_step = int(sample_steps(np.array([end]))[0])
    not_reached = sum(1 for s in events.accepted_steps if s > last_step)
    return ReplaySummary(
        origin=origin,
        end=end,
        samples=int(total),
        commands=events.accepted - not_reached,
        rejected=events.rejected,
        simulated=state.steps * step,
        not_reached=not_reached,
        timeouts=events.timeouts,
        timing='recorded',
    )
