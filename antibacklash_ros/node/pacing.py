"""Real-time pacing of the twin: how much simulated time each timer tick integrates.

The node's steady-clock timer calls :meth:`Pacer.tick` once per period. With a
real-time factor r > 0 a tick integrates exactly the steady-clock time elapsed
since the previous tick times r, so simulated time follows the wall clock
whatever the timer's jitter. When a tick falls so far behind that it would
have to catch up more than ``max_backlog`` of simulated time, it integrates
``max_backlog``, drops the rest and counts an overrun: the backlog never grows
without bound. With r = 0 a tick integrates chunks of simulated time until its
share of the period's wall time is spent (as fast as possible while staying
responsive to commands and services): one period first, then each chunk what the
rest of the budget holds at the speed of the one before, from one period to
:data:`MAX_CHUNK_PERIODS` (a call's own cost in Python is then spread over more
steps; the results do not depend on the chunks, bit for bit).

No ROS import here: this is unit-tested with a fake clock.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Callable

BUDGET_FRACTION = 1.0
"""Share of the period a tick spends integrating when the real-time factor is 0: a whole
period, then it publishes and the next tick follows at once (outputs come a little below the
publish rate; commands and services get their turn between two ticks)."""

MAX_CHUNK_PERIODS = 8
"""Most periods of simulated time one call integrates when the real-time factor is 0. The
integrator's own speed grows with the chunk (a call costs about 20 us in Python besides its
steps: 1 ms chunks give RTF 31, 4 ms 57, 8 ms 78 for the default case, one-off script); the cap
bounds how far a chunk that meets a slow stretch (tooth separations) can run past the budget."""


@dataclass(frozen=True)
class PacingWindow:
    """Pacing figures over a window of ticks (e.g. one diagnostics period).

    Attributes:
        ticks: Ticks in the window.
        wall_time: Steady-clock time covered [s].
        sim_time: Simulated time integrated [s].
        real_time_factor: Achieved ``sim_time / wall_time`` (0 for an empty window).
        mean_interval: Mean time between ticks [s].
        jitter: Standard deviation of the time between ticks [s].
        max_interval: Longest time between ticks [s].
        overruns: Ticks whose catch-up was capped at ``max_backlog``.
        dropped: Simulated time not integrated because of overruns [s].
        busy: Steady-clock time spent inside ticks [s].
    """

    ticks: int
    wall_time: float
    sim_time: float
    real_time_factor: float
    mean_interval: float
    jitter: float
    max_interval: float
    overruns: int
    dropped: float
    busy: float


MIN_ACHIEVED_RATIO = 0.9
"""A window whose real-time factor is below this share of the requested one is slow."""

MIN_TICK_RATIO = 0.5
"""A window whose ticks (and outputs) fall below this share of the tick rate is thin: a tick
that takes longer than its period integrates the time it took, so the real-time factor holds
while the outputs thin out (336 of 1000 a second were reported OK)."""


def pacing_notes(window: PacingWindow, real_time_factor: float, tick_rate: float) -> list[str]:
    """What the diagnostics say of a window's pacing (nothing when it kept up).

    Args:
        window: The window.
        real_time_factor: Requested (0: as fast as possible, no rate to keep).
        tick_rate: Requested ticks per second (``node.publish_rate``) [Hz].

    >>> w = PacingWindow(336, 1.0, 1.0, 1.0, 0.003, 0.0, 0.004, 0, 0.0, 0.99)
    >>> pacing_notes(w, 1.0, 1000.0)
    ['336 ticks/s of node.publish_rate 1000 Hz']
    """
    notes = []
    if real_time_factor <= 0:
        return notes
    if window.ticks > 1 and window.real_time_factor < MIN_ACHIEVED_RATIO * real_time_factor:
        notes.append(f'real-time factor {window.real_time_factor:.2f} of {real_time_factor:g}')
    rate = window.ticks / window.wall_time if window.wall_time > 0 else 0.0
    if window.wall_time > 0 and rate < MIN_TICK_RATIO * tick_rate:
        notes.append(f'{rate:.0f} ticks/s of node.publish_rate {tick_rate:g} Hz')
    return notes


def clock_notes(sim_time_active: bool, ros_now_ns: int, previous_ns: int | None, timeout_enabled: bool) -> list[str]:
    """What the diagnostics say of ROS time under ``use_sim_time`` (nothing without it).

    The twin ticks on the steady clock whatever ROS time does, but stamps its outputs and runs
    the command timeout on ROS time: with no ``/clock``, or one that stopped, the stamps stand
    still and the timeout cannot expire, which looks like a running twin otherwise.

    Args:
        sim_time_active: ``use_sim_time`` is on and the twin does not publish ``/clock`` itself.
        ros_now_ns: ROS time now [ns].
        previous_ns: ROS time at the previous report [ns] (None for the first).
        timeout_enabled: ``input.command_timeout`` is on.

    >>> clock_notes(True, 0, None, True)
    ['use_sim_time: no /clock received (ROS time 0): output stamps 0, the command timeout cannot expire']
    >>> clock_notes(True, 5_000_000_000, 5_000_000_000, False)
    ['use_sim_time: /clock stands at 5 s: output stamps stand still']
    >>> clock_notes(False, 0, 0, True)
    []
    """
    if not sim_time_active:
        return []
    consequence = 'the command timeout cannot expire' if timeout_enabled else ''
    if ros_now_ns == 0:
        what = 'no /clock received (ROS time 0): output stamps 0'
    elif previous_ns is not None and ros_now_ns == previous_ns:
        what = f'/clock stands at {ros_now_ns * 1e-9:.9g} s: output stamps stand still'
    else:
        return []
    return [f'use_sim_time: {what}' + (f', {consequence}' if consequence else '')]


class Pacer:
    """Turns steady-clock ticks into simulated durations.

    Args:
        period: Timer period [s] (1 / publish rate).
        real_time_factor: Simulated seconds per wall second; 0 = as fast as possible.
        max_backlog: Most simulated time one tick may integrate [s].
        clock: Steady clock returning seconds (``time.monotonic`` by default).

    Raises:
        ValueError: For a non-positive period or backlog, or a negative factor.

    Example:
        >>> now = [0.0]
        >>> pacer = Pacer(0.001, 1.0, 0.05, clock=lambda: now[0])
        >>> pacer.start()
        >>> now[0] = 0.0012
        >>> steps = []
        >>> round(pacer.tick(steps.append), 9)
        0.0012
    """

    def __init__(
        self,
        period: float,
        real_time_factor: float,
        max_backlog: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not (period > 0 and max_backlog > 0 and real_time_factor >= 0):
            raise ValueError(
                f'period = {period!r} s, max_backlog = {max_backlog!r} s must be > 0 and '
                f'real_time_factor = {real_time_factor!r} >= 0'
            )
        self.period = float(period)
        self.real_time_factor = float(real_time_factor)
        self.max_backlog = float(max_backlog)
        self._clock = clock
        self._last: float | None = None
        self.total_overruns = 0
        self.total_dropped = 0.0
        self.total_ticks = 0
        self._clear_window(clock())

    def _clear_window(self, now: float) -> None:
        self._window_start = now
        self._ticks = 0
        self._sum = 0.0
        self._sum_sq = 0.0
        self._max = 0.0
        self._sim = 0.0
        self._overruns = 0
        self._dropped = 0.0
        self._busy = 0.0

    def start(self) -> None:
        """Start (or restart after a pause) timing from now, owing nothing; new window."""
        self._last = self._clock()
        self._clear_window(self._last)

    def set_real_time_factor(self, real_time_factor: float) -> None:
        """Change the real-time factor from the next tick on (window restarts)."""
        self.real_time_factor = float(real_time_factor)
        self._clear_window(self._clock())

    def tick(self, advance: Callable[[float], object], stop: Callable[[], bool] | None = None) -> float:
        """Integrate what this tick owes by calling ``advance(duration_s)``.

        Args:
            advance: Integrates the given simulated time [s]; may be called
                several times (real-time factor 0, or more owed than ``MAX_CHUNK_PERIODS``
                periods) or not at all.
            stop: Asked between calls: True ends the tick there (a node shutting down does not
                finish seconds of a slow tick first; the simulator's chunks are exact, so a tick
                cut into calls takes the steps of one).

        Returns:
            The simulated time integrated in this tick [s].
        """
        now = self._clock()
        if self._last is None:
            self._last = now
        interval = now - self._last
        self._last = now
        self.total_ticks += 1
        self._ticks += 1
        self._sum += interval
        self._sum_sq += interval * interval
        self._max = max(self._max, interval)
        if self.real_time_factor > 0:
            owed = interval * self.real_time_factor
            if owed > self.max_backlog:
                self._overruns += 1
                self.total_overruns += 1
                self._dropped += owed - self.max_backlog
                self.total_dropped += owed - self.max_backlog
                owed = self.max_backlog
            done = 0.0
            longest = MAX_CHUNK_PERIODS * self.period * self.real_time_factor
            while done < owed:
                # the rest in one call when it is short (the usual tick: one call of what it owes)
                chunk = owed - done if owed - done <= longest else longest
                advance(chunk)
                done += chunk
                if stop is not None and done < owed and stop():
                    break
        else:
            done = 0.0
            deadline = now + BUDGET_FRACTION * self.period
            longest = MAX_CHUNK_PERIODS * self.period
            size = self.period
            before = now
            while True:
                chunk = min(size, self.max_backlog - done)
                advance(chunk)
                done += chunk
                after = self._clock()
                if done >= self.max_backlog or after >= deadline or (stop is not None and stop()):
                    break
                spent = after - before
                before = after
                # the next chunk: what the rest of the budget holds at this chunk's speed
                size = longest if spent <= 0.0 else min(longest, max(self.period, chunk * (deadline - after) / spent))
        self._sim += done
        self._busy += self._clock() - now
        return done

    def window(self) -> PacingWindow:
        """Return the figures since the previous call and start a new window."""
        now = self._clock()
        wall = now - self._window_start
        n = self._ticks
        mean = self._sum / n if n else 0.0
        var = max(0.0, self._sum_sq / n - mean * mean) if n else 0.0
        out = PacingWindow(
            ticks=self._ticks,
            wall_time=wall,
            sim_time=self._sim,
            real_time_factor=self._sim / wall if wall > 0 else 0.0,
            mean_interval=mean,
            jitter=math.sqrt(var),
            max_interval=self._max,
            overruns=self._overruns,
            dropped=self._dropped,
            busy=self._busy,
        )
        self._clear_window(now)
        return out
