"""Stepping the model: a stateful simulator advanced in chunks of any size.

Time is kept as a whole number of fixed steps, so advancing 1 s in one call or
in a thousand calls of 1 ms takes the same steps with the same inputs and gives
bit-identical results. This is what the node does tick by tick and what the
bag replay does between recorded commands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.model import kernel
from antibacklash_ros.model.exponential import frozen_step_table, rolling_step_table
from antibacklash_ros.model.mechanism import LoadMode, Mechanism

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator

    from antibacklash_ros.config.schema import Config

STATE_SIZE = 8
"""y = [theta1, theta2, theta3, x, omega1, omega2, omega3, v] in rad, m, rad/s, m/s."""

EXPONENTIAL_CELLS = 4096
"""Rolls per mesh cycle at which the exponential step is tabulated; linear
interpolation between them errs by (1 / G)^2 / 8 of the stiffness curvature."""

_STEP_TOLERANCE = 1e-6
"""Fraction of a step by which a requested time may fall short and still count."""


@dataclass(frozen=True)
class Trajectory:
    """Recorded samples of a run.

    Attributes:
        time: Simulated time [s], shape (n,).
        state: y at each sample, shape (n, 8) [rad, m, rad/s, m/s].
        mesh: Mesh coordinates x12, x13, x24, x34 (Eq. 1) [m], shape (n, 4).
        mesh_rate: Their rates [m/s], shape (n, 4).
        force: Mesh forces F12, F13, F24, F34 [N], shape (n, 4).
        te: Total transmission error x - R1 theta1 (Eq. 6) [m], shape (n,).
    """

    time: np.ndarray
    state: np.ndarray
    mesh: np.ndarray
    mesh_rate: np.ndarray
    force: np.ndarray
    te: np.ndarray

    CSV_COLUMNS = ('t', 'theta1', 'theta2', 'theta3', 'x', 'x12', 'x13', 'x24', 'x34', 'te')
    """Columns written by :meth:`csv_rows` (SI units: s, rad, m)."""

    def __len__(self) -> int:
        """Number of samples."""
        return int(self.time.size)

    def csv_rows(self) -> np.ndarray:
        """Return the rows of :attr:`CSV_COLUMNS`."""
        return np.column_stack([self.time, self.state[:, :4], self.mesh, self.te])

    def every(self, step: int, offset: int = 0) -> Trajectory:
        """Every ``step``-th sample, counting from a global sample index ``offset``."""
        start = (-offset) % step
        fields = ('time', 'state', 'mesh', 'mesh_rate', 'force', 'te')
        return Trajectory(*(getattr(self, f)[start::step] for f in fields))

    @staticmethod
    def concatenate(parts: list[Trajectory]) -> Trajectory:
        """Join trajectories recorded one after the other."""
        fields = ('time', 'state', 'mesh', 'mesh_rate', 'force', 'te')
        return Trajectory(*(np.concatenate([getattr(p, f) for p in parts]) for f in fields))


_EMPTY = Trajectory(np.zeros(0), np.zeros((0, 8)), np.zeros((0, 4)), np.zeros((0, 4)), np.zeros((0, 4)),
                    np.zeros(0))


@dataclass(frozen=True)
class Snapshot:
    """The simulator's outputs at one instant (all SI).

    Attributes:
        time: Simulated time [s].
        state: y [rad, m, rad/s, m/s].
        mesh: x12, x13, x24, x34 [m].
        mesh_rate: Their rates [m/s].
        force: F12, F13, F24, F34 [N].
        contact: Per mesh: 1 drive-flank contact, 0 in the backlash, -1 back-flank contact.
        te: Dynamic transmission error x - R1 theta1 [m].
        torque: Input torque T [N m].
        delta1: Preload delta1 [m].
        rack_force: External rack force command [N].
        applied_rack_force: Force the load applies to the rack [N] (without end stops).
    """

    time: float
    state: np.ndarray
    mesh: np.ndarray
    mesh_rate: np.ndarray
    force: np.ndarray
    contact: np.ndarray
    te: float
    torque: float
    delta1: float
    rack_force: float
    applied_rack_force: float


class DivergedError(RuntimeError):
    """The integration produced a non-finite state."""


_TABLE_CACHE: dict[tuple[bytes, bytes, float, float], np.ndarray] = {}
_TABLE_CACHE_SIZE = 8


def _tables(mechanism: Mechanism, time_step: float, speed: float) -> np.ndarray:
    """The exponential tables (kernel.run) for a mechanism, step and rigid speed.

    Only those the load case uses are filled: the rolling step for the
    constant-speed case, the frozen-stiffness steps of the composition otherwise.

    Building them takes a fraction of a second; they are cached by content, so
    that repeated runs of one configuration (a preload search) build them once.
    """
    params, coef, _ = kernel.pack(mechanism)
    params[kernel.P_VREF] = 0.0
    key = (params.tobytes(), coef.tobytes(), time_step, speed)
    if key in _TABLE_CACHE:
        return _TABLE_CACHE[key]
    cells = EXPONENTIAL_CELLS
    if mechanism.load_mode == LoadMode.CONSTANT_SPEED:
        rolling = rolling_step_table(mechanism, time_step, speed, cells)
        tables = [np.zeros_like(rolling), np.zeros_like(rolling), rolling]
    else:
        tables = [frozen_step_table(mechanism, f * time_step, cells) for f in kernel.COMPOSITION[:2]]
        tables.append(np.zeros_like(tables[0]))
    if len(_TABLE_CACHE) >= _TABLE_CACHE_SIZE:
        _TABLE_CACHE.pop(next(iter(_TABLE_CACHE)))
    _TABLE_CACHE[key] = np.stack(tables)
    return _TABLE_CACHE[key]


MAX_LATTICE = 100_000
"""Most steps per mesh cycle for which the lattice table of exact steps is built."""


_LATTICE_CACHE: dict[tuple[bytes, bytes, float, float, float, int], np.ndarray] = {}


def _lattice(mechanism: Mechanism, time_step: float, speed: float, u0: float, n: int) -> np.ndarray:
    """Rolling steps at the n rolls u0 + j / n of one mesh cycle (cached by content)."""
    params, coef, _ = kernel.pack(mechanism)
    key = (params.tobytes(), coef.tobytes(), time_step, speed, u0, n)
    if key not in _LATTICE_CACHE:
        if len(_LATTICE_CACHE) >= _TABLE_CACHE_SIZE:
            _LATTICE_CACHE.pop(next(iter(_LATTICE_CACHE)))
        _LATTICE_CACHE[key] = rolling_step_table(mechanism, time_step, speed, n, start=u0)[:n]
    return _LATTICE_CACHE[key]


class Simulator:
    """The 4-DOF model advanced by fixed RK4 steps in the compiled loop.

    Args:
        mechanism: Physical parameters.
        time_step: Fixed step h [s].
        torque: Initial input torque T [N m].
        delta1: Initial preload delta1 [m].
        rack_force: Initial external rack force [N].
        speed: Initial speed of pinion 1 [rad/s]; the others move rigidly with it.
        position: Initial rack position [m] (mesh deflections start at zero).
        method: ``'exponential'`` (exact steps in full contact, RK4 substeps
            otherwise) or ``'rk4'``.
        fallback_step: Longest RK4 substep of an exponential step [s].
    """

    def __init__(
        self,
        mechanism: Mechanism,
        time_step: float,
        *,
        torque: float = 0.0,
        delta1: float = 0.0,
        rack_force: float = 0.0,
        speed: float = 0.0,
        position: float = 0.0,
        method: str = 'exponential',
        fallback_step: float = 5e-7,
    ) -> None:
        if not (math.isfinite(time_step) and time_step > 0):
            raise ValueError(f'time_step = {time_step!r}: must be a positive number of seconds')
        if method not in ('exponential', 'rk4'):
            raise ValueError(f"method = {method!r}: expected 'exponential' or 'rk4'")
        self.time_step = float(time_step)
        self.method = method
        self._substeps = max(1, math.ceil(time_step / fallback_step - 1e-9)) if method == 'exponential' else 1
        self.set_mechanism(mechanism)
        self._initial = (torque, delta1, rack_force, speed, position)
        self._scratch = np.empty((0, kernel.RECORD_WIDTH))
        self.reset()

    @classmethod
    def from_config(cls, config: Config) -> Simulator:
        """Build a simulator in the initial state a configuration describes."""
        return cls(
            Mechanism.from_config(config),
            config.integrator.time_step,
            torque=config.input.torque,
            delta1=config.preload.delta1,
            rack_force=config.load.force,
            speed=config.initial.speed,
            position=config.initial.position,
            method=config.integrator.method,
            fallback_step=config.integrator.fallback_step,
        )

    def set_mechanism(self, mechanism: Mechanism) -> None:
        """Change the physical parameters (e.g. the load) and keep the current state."""
        self.mechanism = mechanism
        self._params, self._coef, self._sizes = kernel.pack(mechanism)
        self._tables = np.zeros((3, 0, kernel.TABLE_WIDTH))
        self._lattice = np.zeros((0, kernel.TABLE_WIDTH))
        self._rolling_speed = math.nan

    def _prepare_tables(self) -> None:
        """Build the exponential tables the next steps need (cached per mechanism and speed)."""
        if self.method != 'exponential':
            return
        speed = float(self.mechanism.rigid_weights @ self.y[4:])
        if self._tables.shape[1] and (
            self.mechanism.load_mode != LoadMode.CONSTANT_SPEED
            or abs(speed - self._rolling_speed) <= 1e-9 * (1.0 + abs(self._rolling_speed))
        ):
            return  # the rigid speed is invariant in the constant-speed case: same tables
        self._tables = _tables(self.mechanism, self.time_step, speed)
        self._rolling_speed = speed
        self._params[kernel.P_VREF] = speed
        self._lattice = np.zeros((0, kernel.TABLE_WIDTH))
        if self.mechanism.load_mode == LoadMode.CONSTANT_SPEED and speed != 0.0:
            per_cycle = self.mechanism.circular_pitch / (abs(speed) * self.time_step)
            n = round(per_cycle)
            if 2 <= n <= MAX_LATTICE and abs(per_cycle - n) < 1e-9 * per_cycle:
                u0 = float(self.mechanism.mesh_fraction(self.y[:4]))
                self._lattice = _lattice(self.mechanism, self.time_step, speed, u0 - math.floor(u0), n)
                self._params[kernel.P_LATTICE_U0] = u0 - math.floor(u0)

    def reset(self) -> None:
        """Return to the initial state and the initial commands."""
        torque, delta1, rack_force, speed, position = self._initial
        r = self.mechanism.radii
        self.y = np.array(
            [position / r[0], position / r[1], position / r[2], position,
             speed, speed * r[0] / r[1], speed * r[0] / r[2], speed * r[0]]
        )
        self.steps = 0
        self._target = 0.0
        self.torque = float(torque)
        self.delta1 = float(delta1)
        self.rack_force = float(rack_force)
        self.diverged = False
        self.reset_min_gap()

    def reset_min_gap(self) -> None:
        """Restart the running minimum of delta_ij + x_ij and the step counts."""
        self.min_gap = np.full(4, np.inf)
        self.step_counts = np.zeros(2, dtype=np.int64)
        """Steps taken exponentially and with RK4 substeps (a mesh separated)."""

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.steps * self.time_step

    def _steps_until(self, duration: float) -> int:
        if not (math.isfinite(duration) and duration >= 0):
            raise ValueError(f'duration = {duration!r}: must be a non-negative number of seconds')
        self._target += duration
        total = math.floor(self._target / self.time_step + _STEP_TOLERANCE)
        return max(0, total - self.steps)

    def advance(
        self,
        duration: float,
        record_every: int = 0,
        torque: np.ndarray | None = None,
    ) -> Trajectory:
        """Advance by ``duration`` with the current commands.

        Args:
            duration: Simulated time to advance [s]; fractions of a step carry over.
            record_every: Record the state at every global step index that is a
                multiple of this (0: record nothing).
            torque: Optional T per step [N m] (length = steps taken), overriding
                the current torque; for profiles.

        Returns:
            The recorded samples (empty when ``record_every`` is 0).

        Raises:
            DivergedError: When the state goes non-finite (the simulator then
                holds the last finite state and refuses to go on until reset).
        """
        n = self._steps_until(duration)
        return self._run(n, record_every, torque)

    def advance_steps(self, n_steps: int, record_every: int = 0,
                      torque: np.ndarray | None = None) -> Trajectory:
        """Advance by a whole number of steps (see :meth:`advance`)."""
        self._target = (self.steps + n_steps) * self.time_step
        return self._run(n_steps, record_every, torque)

    def _run(self, n: int, record_every: int, torque: np.ndarray | None) -> Trajectory:
        if self.diverged:
            raise DivergedError('the simulation diverged; reset it')
        self._prepare_tables()
        if record_every > 0:
            first = record_every - self.steps % record_every
            rows = 0 if n < first else 1 + (n - first) // record_every
        else:
            first, rows = 0, 0
        out = np.empty((rows, kernel.RECORD_WIDTH)) if rows else self._scratch
        t_in = np.array([self.torque]) if torque is None else np.ascontiguousarray(torque, float)
        if t_in.size not in (1, n) and n > 0:
            raise ValueError(f'torque profile has {t_in.size} values for {n} steps')
        done = kernel.run(
            self.y, n, self.time_step, t_in, np.array([self.rack_force]), np.array([self.delta1]),
            self._params, self._coef, self._sizes, self._tables, self._lattice, self._substeps,
            record_every, first, out, self.min_gap, self.step_counts,
        )
        self.steps += done
        if done < n:
            self.diverged = True
            raise DivergedError(f'the state went non-finite at t = {self.time:.9g} s')
        first_index = self.steps - done + first
        times = (first_index + record_every * np.arange(rows)) * self.time_step
        return self._trajectory(times, out)

    def _trajectory(self, times: np.ndarray, rows: np.ndarray) -> Trajectory:
        if rows.shape[0] == 0:
            return _EMPTY
        proj = self.mechanism.projection
        state = rows[:, :8]
        mesh = state[:, :4] @ proj.T
        rate = state[:, 4:] @ proj.T
        te = state[:, 3] - self.mechanism.radii[0] * state[:, 0]
        return Trajectory(times, state, mesh, rate, rows[:, 8:12], te)

    def snapshot(self) -> Snapshot:
        """Return the outputs at the current instant."""
        forces = np.empty(4)
        kernel.mesh_forces(self.y, self._params, self._coef, self._sizes, self.delta1, forces)
        proj = self.mechanism.projection
        mesh = proj @ self.y[:4]
        gap = self.mechanism.preloads(self.delta1) + mesh
        b = np.array(self.mechanism.backlash)
        contact = np.where(gap > 0, 1, np.where(gap <= -b, -1, 0)).astype(np.int8)
        return Snapshot(
            time=self.time,
            state=self.y.copy(),
            mesh=mesh,
            mesh_rate=proj @ self.y[4:],
            force=forces,
            contact=contact,
            te=float(self.y[3] - self.mechanism.radii[0] * self.y[0]),
            torque=self.torque,
            delta1=self.delta1,
            rack_force=self.rack_force,
            applied_rack_force=self.applied_rack_force(),
        )

    def applied_rack_force(self) -> float:
        """Force the load applies to the rack now [N] (end stops not included)."""
        mech = self.mechanism
        if mech.load_mode == 0:
            return -self.torque / mech.radii[0]
        v = self.y[7]
        return self.rack_force - mech.viscous * v - mech.coulomb * math.tanh(v / mech.coulomb_velocity)

    def run(
        self,
        duration: float,
        record_interval: float,
        torque_profile: Callable[[np.ndarray], np.ndarray] | None = None,
        chunk_rows: int = 20000,
        progress: Callable[[float], None] | None = None,
    ) -> Trajectory:
        """Run for ``duration`` and record every ``record_interval``.

        Args:
            duration: Simulated time [s].
            record_interval: Output interval [s]; rounded to a whole number of steps.
            torque_profile: T(t) [N m] for an array of step start times [s];
                the current torque when None.
            chunk_rows: Rows per compiled call (bounds memory of the inputs).
            progress: Called with the fraction done after each chunk.

        Returns:
            The samples, the initial state first.
        """
        return Trajectory.concatenate(
            list(self.iter_run(duration, record_interval, torque_profile, chunk_rows, progress))
        )

    def iter_run(
        self,
        duration: float,
        record_interval: float,
        torque_profile: Callable[[np.ndarray], np.ndarray] | None = None,
        chunk_rows: int = 20000,
        progress: Callable[[float], None] | None = None,
    ) -> Iterator[Trajectory]:
        """As :meth:`run`, but yield the samples chunk by chunk (bounded memory).

        Yields:
            The initial state, then up to ``chunk_rows`` samples at a time.
        """
        every = max(1, round(record_interval / self.time_step))
        total = self._steps_until(duration)
        self._target -= duration  # advance_steps below moves the target
        yield self._trajectory(np.array([self.time]), self._initial_row())
        done = 0
        while done < total:
            n = min(total - done, chunk_rows * every)
            profile = None
            if torque_profile is not None:
                t = (self.steps + np.arange(n)) * self.time_step
                profile = np.asarray(torque_profile(t), dtype=float)
            yield self.advance_steps(n, every, profile)
            done += n
            if progress is not None:
                progress(done / total)

    def _initial_row(self) -> np.ndarray:
        row = np.empty((1, kernel.RECORD_WIDTH))
        row[0, :8] = self.y
        forces = np.empty(4)
        kernel.mesh_forces(self.y, self._params, self._coef, self._sizes, self.delta1, forces)
        row[0, 8:] = forces
        return row


def warm_up() -> None:
    """Compile the hot loop (numba caches it beside the module for later processes)."""
    from antibacklash_ros.config import load_config

    sim = Simulator.from_config(load_config(overrides=['integrator.method=rk4']))
    sim.advance(1e-4, record_every=5)
    sim.snapshot()


if __name__ == '__main__':
    warm_up()
