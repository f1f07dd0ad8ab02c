"""Stepping the model: a stateful simulator advanced in chunks of any size.

Time is kept as a whole number of fixed steps, so advancing 1 s in one call or
in a thousand calls of 1 ms takes the same steps with the same inputs and gives
bit-identical results. This is what the node does tick by tick and what the
bag replay does between recorded commands.
"""

from __future__ import annotations

import dataclasses
import math
import queue
import threading
import time
from concurrent.futures import Future
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.model import instant, kernel, specialize
from antibacklash_ros.model.divergence import BLOW_UP, MAX_CYCLES_PER_STEP, DivergedError, SpeedLimitError
from antibacklash_ros.model.mechanism import Mechanism
from antibacklash_ros.model.packed import Packed, contact_code, contact_of_code, pack
from antibacklash_ros.model.stiffness import PeriodicSpline
from antibacklash_ros.model.system import Contact, ElementKind, System
from antibacklash_ros.model.tables import (
    BLOCK,
    CELLS,
    SUBSTEPS,
    TableMode,
    build_tables,
    extended_rows,
    full_width,
    generator_width,
    lattice_block,
)

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Iterator

    from antibacklash_ros.config.schema import Config

_STEP_TOLERANCE = 1e-6
"""Fraction of a step by which a requested time may fall short and still count."""

_FIELDS = ('time', 'state', 'mesh', 'mesh_rate', 'force', 'te', 'effort')


def record_steps(interval: float, time_step: float) -> int:
    """Steps between output samples for an output interval [s] (``simulation.output_interval``).

    Raises:
        ValueError: When the interval is not a whole number of steps (samples come after whole
            steps: 1.5e-5 s at 1e-5 s was 2e-5 s without a word), naming the nearest ones.
    """
    steps = interval / time_step
    whole = math.isfinite(steps) and abs(steps - round(steps)) <= _STEP_TOLERANCE
    if not whole or steps < 1.0 - _STEP_TOLERANCE:
        near = {max(1, math.floor(steps)), max(1, math.ceil(steps))} if math.isfinite(steps) else {1}
        nearest = ' or '.join(f'{k * time_step:g}' for k in sorted(near))
        raise ValueError(f'simulation.output_interval = {interval:g} s: must be a whole number of '
                         f'integrator.time_step = {time_step:g} s (the nearest: {nearest} s)')
    return round(steps)


@dataclass(frozen=True)
class Trajectory:
    """Recorded samples of a run (n bodies, their meshes).

    Attributes:
        time: Simulated time [s], shape (k,).
        state: y = [q, q'] at each sample, shape (k, 2n) [rad, m, rad/s, m/s].
        mesh: Mesh coordinates x_ij (Eq. 1) [m], shape (k, meshes).
        mesh_rate: Their rates [m/s].
        force: Mesh forces F_ij [N] (compression positive).
        te: Transmission error (Eq. 6: x - R1 theta1) [m], shape (k,).
        effort: External force on each body: input torque, load force [N m or N], shape (k, n).
    """

    time: np.ndarray
    state: np.ndarray
    mesh: np.ndarray
    mesh_rate: np.ndarray
    force: np.ndarray
    te: np.ndarray
    effort: np.ndarray

    CSV_COLUMNS = ('t', 'theta1', 'theta2', 'theta3', 'x', 'x12', 'x13', 'x24', 'x34', 'te')
    """Columns written by :meth:`csv_rows` (SI units: s, rad, m)."""

    def __len__(self) -> int:
        """Number of samples."""
        return int(self.time.size)

    def csv_rows(self) -> np.ndarray:
        """Return the rows of :attr:`CSV_COLUMNS`."""
        n = self.state.shape[1] // 2
        return np.column_stack([self.time, self.state[:, :n], self.mesh, self.te])

    def every(self, step: int, offset: int = 0) -> Trajectory:
        """Every ``step``-th sample, counting from a global sample index ``offset``."""
        start = (-offset) % step
        return Trajectory(*(getattr(self, f)[start::step] for f in _FIELDS))

    @staticmethod
    def concatenate(parts: list[Trajectory]) -> Trajectory:
        """Join trajectories recorded one after the other."""
        return Trajectory(*(np.concatenate([getattr(p, f) for p in parts]) for f in _FIELDS))


def _empty(system: System) -> Trajectory:
    n, meshes = system.bodies, int(np.sum(system.kind == ElementKind.MESH))
    return Trajectory(np.zeros(0), np.zeros((0, 2 * n)), np.zeros((0, meshes)), np.zeros((0, meshes)),
                      np.zeros((0, meshes)), np.zeros(0), np.zeros((0, n)))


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
        effort: External force on each body [N m or N]: the joint efforts of ``joint_states``.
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
    effort: np.ndarray


_CONTACT_SIGN = np.zeros(3, dtype=np.int8)
_CONTACT_SIGN[[Contact.FREE, Contact.DRIVE, Contact.BACK]] = [0, 1, -1]
"""Snapshot.contact of each :class:`Contact`: 1 drive flank, 0 in the backlash, -1 back flank."""
_MESH_SIGNS = _CONTACT_SIGN[[Contact.DRIVE, Contact.BACK, Contact.FREE]]
"""The same in the order :func:`instant.mesh_outputs` takes them."""


class _TableBuilder:
    """One daemon thread that builds step tables beside a run (:meth:`TableSet.prefetch`).

    The compiled builders release the GIL, so the build runs on another core while the run
    goes on. The last job submitted runs first (the neighbours of the state entered last are
    the likeliest next); each gives its result through a Future.
    """

    def __init__(self) -> None:
        self._jobs: queue.LifoQueue = queue.LifoQueue()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def submit(self, build: Callable[[], tuple[np.ndarray, ...]]) -> Future:
        """Queue ``build()``; its result (or exception) arrives in the returned Future."""
        future: Future = Future()
        with self._lock:
            if self._thread is None or not self._thread.is_alive():
                self._thread = threading.Thread(target=self._work, name='antibacklash_tables', daemon=True)
                self._thread.start()
        self._jobs.put((future, build))
        return future

    def _work(self) -> None:
        while True:
            future, build = self._jobs.get()
            if not future.set_running_or_notify_cancel():
                continue
            try:
                future.set_result(build())
            except BaseException as err:  # noqa: BLE001 - handed to whoever waits for the table
                future.set_exception(err)


_BUILDER = _TableBuilder()


def _grown(tables: np.ndarray, count: int) -> np.ndarray:
    """``tables`` (its first ``count`` slots used) with twice the slots: the new ones are zero pages
    the system has not committed yet (``np.zeros``), so a slot costs memory only once it is filled
    (6 MB a contact state for the paper's mechanism)."""
    out = np.zeros((2 * max(1, count), *tables.shape[1:]))
    out[:count] = tables[:count]
    return out


class TableSet:
    """The step tables of one mechanism, step and table layout, per visited contact state.

    Tables are built when the kernel first enters a contact state (a fraction of a
    second at most) and kept; :meth:`kernel_tables` hands them to the compiled loop.
    :meth:`prefetch` builds those of the neighbouring states beside the run, so that entering
    them does not stop it for the build: the tables are the same, and so are the steps.
    """

    def __init__(self, simulator_system: System, packed: Packed, h: float, mode: TableMode, *,
                 speed: float, origin: float, sites: int, omega_max: float) -> None:
        self.system = simulator_system
        self.compiled = specialize.kernel_for(specialize.shape_of(simulator_system))
        self.packed = packed
        self.h = h
        self.mode = mode
        self.speed = speed
        self.origin = origin
        self.sites = sites
        self.omega_max = omega_max
        self.step_roll = speed * h / simulator_system.pitch
        """Roll of one step [mesh cycles] (lattice tables)."""
        m = simulator_system.elements
        self.slot_of = -np.ones(3**m, dtype=np.int64)
        n = simulator_system.bodies
        size = 2 * n + simulator_system.inputs
        width = 2 * n * size
        wide = extended_rows(packed) * size if mode != TableMode.MG4 else width
        self.block = lattice_block(packed, BLOCK) if mode == TableMode.LATTICE else 1
        rows = (2 * sites if self.block > 1 else sites) if mode == TableMode.LATTICE else CELLS + 1
        fine_rows = sites * SUBSTEPS if mode == TableMode.LATTICE else CELLS + 1
        self._full = np.zeros((1, rows, full_width(packed, mode, self.block)))
        self._fine = np.zeros((1, fine_rows, wide))
        self._gen = np.zeros((1, generator_width(packed)))
        self.count = 0
        self.build_time = 0.0
        breaks = set()
        for e in range(m):
            spline = simulator_system.splines[simulator_system.spline_of[e]]
            breaks.update((b - simulator_system.phase[e]) % 1.0 for b in spline.breaks)
        self.breaks = np.array(sorted(breaks), dtype=float)
        self._kernel: tuple | None = None
        self._pending: dict[int, Future] = {}
        self._prefetched: set[int] = set()

    def _build(self, code: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        state = contact_of_code(code, self.system.elements)
        return build_tables(self.packed, self.system, state, self.mode, self.h, speed=self.speed,
                            lattice_origin=self.origin, sites=self.sites, block=self.block, compiled=self.compiled)

    def add(self, code: int) -> None:
        """Build the tables of a contact combination (or take those :meth:`prefetch` built,
        waiting for them if they are being built); ``build_time`` counts the time spent here."""
        if self.slot_of[code] >= 0:
            return
        start = time.perf_counter()
        pending = self._pending.pop(code, None)
        if pending is not None and pending.cancel():
            pending = None  # still queued: building it here is sooner than waiting for the queue
        full, fine, gen = pending.result() if pending is not None else self._build(code)
        if self.count == self._full.shape[0]:
            self._full, self._fine, self._gen = (_grown(a, self.count) for a in (self._full, self._fine, self._gen))
        self._full[self.count] = full
        self._fine[self.count] = fine
        self._gen[self.count] = gen
        self.slot_of[code] = self.count
        self.count += 1
        self._kernel = None
        self.build_time += time.perf_counter() - start

    def neighbours(self, code: int) -> list[int]:
        """The contact combinations one element's change away from ``code``: a mesh from the
        drive flank or the back flank into the backlash, or out of it to either; an end stop
        in or out of contact (a spring always acts)."""
        state = contact_of_code(code, self.system.elements)
        out = []
        for e, kind in enumerate(self.system.kind):
            if kind == ElementKind.MESH:
                moves = (int(Contact.FREE),) if state[e] != Contact.FREE else (int(Contact.DRIVE), int(Contact.BACK))
            elif kind == ElementKind.STOP:
                moves = (int(Contact.FREE) if state[e] == Contact.DRIVE else int(Contact.DRIVE),)
            else:
                moves = ()
            out.extend(code + (c - int(state[e])) * 3**e for c in moves)
        return out

    def contact_combinations(self, code: int) -> list[int]:
        """The contact combinations with every mesh in the backlash or on its drive flank, the
        other elements (back flanks excepted, end stops, springs) as in ``code``: the states a torque
        reversal at a small preload crosses within a tick (the loaded branch leaves its flanks
        while the other takes up its backlash), ``2**meshes`` of them, ``code``'s own among them
        when none of its meshes is on a back flank."""
        state = contact_of_code(code, self.system.elements)
        meshes = [e for e, kind in enumerate(self.system.kind) if kind == ElementKind.MESH]
        base = code - sum(int(state[e]) * 3**e for e in meshes)
        return [base + sum(3**e for j, e in enumerate(meshes) if bits >> j & 1)
                for bits in range(2 ** len(meshes))]

    def prefetch(self, code: int) -> None:
        """Start building, on the builder thread, the tables of the neighbours of ``code``
        (:meth:`neighbours`) that are neither built nor being built (once per code)."""
        if code in self._prefetched:
            return
        self._prefetched.add(code)
        for other in self.neighbours(code):
            if self.slot_of[other] < 0 and other not in self._pending:
                self._pending[other] = _BUILDER.submit(lambda other=other: self._build(other))

    def prepare(self, codes: Iterable[int], stop: Callable[[], bool] | None = None) -> None:
        """Build now the tables of ``codes`` not built yet, on this thread and the builder's at
        once (the compiled builders release the GIL: two cores halve the wait); ``stop`` as
        :meth:`finish_prefetch`."""
        for code in codes:
            if self.slot_of[code] < 0 and code not in self._pending:
                self._pending[code] = _BUILDER.submit(lambda code=code: self._build(code))
        self.finish_prefetch(stop)

    def finish_prefetch(self, stop: Callable[[], bool] | None = None) -> None:
        """Install every table :meth:`prefetch` started (waiting for them); those still queued
        are built here, oldest first, while the builder thread takes the newest.

        Args:
            stop: Asked between tables: True cancels those not started (a node shutting down
                during its start; each is built again when a run needs it).
        """
        for code in list(self._pending):
            if stop is not None and stop():
                for other in list(self._pending):
                    if self._pending[other].cancel():
                        del self._pending[other]
                return
            self.add(code)

    def kernel_tables(self) -> tuple[np.ndarray, ...]:
        """``(tpar, slot_of, full, fine, gen, breaks)`` as the compiled loop takes them."""
        if self._kernel is None:
            tpar = np.zeros(kernel.TPAR_SIZE)
            tpar[kernel.T_MODE] = int(self.mode)
            tpar[kernel.T_SITES] = self.sites
            tpar[kernel.T_ORIGIN] = self.origin
            tpar[kernel.T_CELLS] = CELLS
            tpar[kernel.T_SUBSTEPS] = SUBSTEPS
            tpar[kernel.T_SPEED] = self.speed if self.mode != TableMode.MG4 else math.nan
            tpar[kernel.T_OMEGA] = self.omega_max
            tpar[kernel.T_BLOCK] = self.block
            self._kernel = (tpar, self.slot_of, self._full, self._fine, self._gen, self.breaks)
        return self._kernel


_TABLE_CACHE: dict[tuple, TableSet] = {}
_TABLE_CACHE_SIZE = 8


def _table_set(system: System, packed: Packed, h: float, mode: TableMode, speed: float, origin: float,
               sites: int, omega_max: float) -> TableSet:
    """A table set from the cache (by content: a preload search reuses one mechanism's tables)."""
    key = (packed.fp.tobytes(), packed.ip.tobytes(), h, int(mode), speed, origin, sites)
    found = _TABLE_CACHE.get(key)
    if found is None:
        if len(_TABLE_CACHE) >= _TABLE_CACHE_SIZE:
            _TABLE_CACHE.pop(next(iter(_TABLE_CACHE)))
        found = TableSet(system, packed, h, mode, speed=speed, origin=origin, sites=sites, omega_max=omega_max)
        _TABLE_CACHE[key] = found
    return found


MAX_LATTICE = 100_000
"""Most steps per mesh cycle for which the lattice of exact steps is used."""

_LATTICE_TOLERANCE = 1e-9
"""Relative mismatch below which a mesh cycle counts as a whole number of steps."""

_SITE_TOLERANCE = 1e-3
"""Distance from the lattice [steps] within which a roll takes the nearest site.

The roll is recomputed from the positions at every call, and the positions integrate with
rounding: at the paper's speed the rigid displacement leaves its lattice by 1e-6 of a step after
about 30 s simulated, 2e-6 after 100 s. With a tolerance of 1e-6 every such call built a new
lattice with a new origin: 241 table sets in 600 s, the 8 kept in memory growing a replay's peak by
110 MB. Within 1e-3 of a step the nearest site's stiffness phase is 1e-3 h v off, 4e-6 of a mesh
cycle at the paper's speed: far below the integrator's accuracy. A roll really off the lattice
(another initial position, a speed change) still gets its own lattice.
"""


def highest_frequency(system: System) -> float:
    """Highest natural frequency [rad/s] with every element in contact at its stiffest."""
    k = np.array([system.splines[system.spline_of[e]].coefficients[:, 0].max()
                  for e in range(system.elements)])
    stiff = system.projection.T @ np.diag(k) @ system.projection
    inv_sqrt = 1.0 / np.sqrt(system.mass)
    eig = np.linalg.eigvalsh(inv_sqrt[:, None] * stiff * inv_sqrt[None, :])
    return float(np.sqrt(max(eig.max(), 0.0)))


class Simulator:
    """A mechanism advanced by fixed steps in the compiled loop (:mod:`~antibacklash_ros.model.kernel`).

    Args:
        mechanism: Physical parameters (anything with a ``system`` and the mechanism attributes).
        time_step: Fixed step h [s].
        torque: Initial input torque T [N m].
        delta1: Initial preload delta1 [m].
        rack_force: Initial external rack force [N].
        speed: Initial speed of the driven pinion (pinion 1) [rad/s]; the others move rigidly with it.
        position: Initial rack position [m] (element deflections start at zero).
        method: ``'exponential'`` (exact steps in every contact state, events located) or
            ``'rk4'`` (classical Runge-Kutta sub-steps throughout).
        fallback_step: Longest Runge-Kutta sub-step [s] (method ``rk4``, and inside the band of
            smoothed Coulomb friction).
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
        # rk4: one RK4 step per step; exponential: RK4 sub-steps of at most fallback_step where
        # the friction is inside its band.
        self._substeps = max(1, math.ceil(time_step / fallback_step - 1e-9)) if method == 'exponential' else 1
        self._initial = (torque, delta1, rack_force, speed, position)
        self.prefetch_tables = False
        """On entering a contact state whose tables had to be built, build those of its neighbours
        beside the run (:meth:`TableSet.prefetch`): entering them later then does not stop a call
        for the build (the node's ticks). The steps are the same either way."""
        self.set_mechanism(mechanism)
        self.reset()

    @classmethod
    def from_config(cls, config: Config) -> Simulator:
        """Build a simulator in the initial state a configuration describes."""
        from antibacklash_ros.model.mechanisms.registry import build_mechanism

        return cls(
            build_mechanism(config),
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
        self.system = mechanism.system
        self._packed = pack(self.system)
        # Tables never read the gap errors (they are inputs): build and cache them from the system
        # with its gap errors zeroed, so that mechanisms differing only in them share tables.
        zero = PeriodicSpline.from_samples(np.zeros(1))
        self._table_packed = pack(dataclasses.replace(
            self.system, gap_errors=tuple(None if e is None else zero for e in self.system.gap_errors)))
        self._kernel = specialize.kernel_for(specialize.shape_of(self.system))
        self._omega_max = highest_frequency(self.system)
        self._mesh = np.flatnonzero(self.system.kind == ElementKind.MESH)
        self._tables: TableSet | None = None
        # read at every call of the kernel
        self._bodies = self.system.bodies
        self._rigid_weights = self.system.rigid_weights
        self._pitch = self.system.pitch
        self._invariant_speed = self.system.invariant_speed
        names = self.system.force_input_names + self.system.offset_input_names
        self._input_names = names
        # per-call constants and scratch of the outputs (a node calls advance and snapshot each tick)
        self._width = kernel.record_width(self.system.bodies, self.system.elements)
        self._out_scratch = kernel.scratch(self.system.bodies, self.system.elements, self.system.inputs)[:2]
        self._empty_trajectory = _empty(self.system)
        self._no_rows = np.empty((0, self._width))  # the kernel writes no row into it
        self._need = np.zeros(1, dtype=np.int64)  # the kernel's request for a table (overwritten)
        self._gap_errors = any(e is not None for e in self.system.gap_errors)
        self._mesh_backlash = np.ascontiguousarray(np.asarray(self.system.backlash, dtype=float)[self._mesh])
        self._mesh_projection = np.ascontiguousarray(self.system.projection[self._mesh], dtype=float)
        self._mesh_offsets = np.ascontiguousarray(self.system.offset_inputs[self._mesh], dtype=float)
        self._te_weights = np.ascontiguousarray(self.system.transmission_error, dtype=float)
        self._no_gap_error = np.zeros(self._mesh.size)
        columns = 2 * self.system.bodies + self._mesh  # the meshes' forces in a row of outputs
        contiguous = columns.size > 0 and np.array_equal(columns, np.arange(columns[0], columns[0] + columns.size))
        self._force_columns = slice(int(columns[0]), int(columns[-1]) + 1) if contiguous else columns
        self._effort_columns = slice(2 * self.system.bodies + self.system.elements, None)
        self._force_input_count = self.system.force_inputs.shape[1]
        self._row = np.empty(self._width)  # write_outputs' row of outputs (overwritten)
        self._inputs_key: tuple | None = None
        self._inputs_now = np.zeros((1, len(names)))
        self._forget()
        if hasattr(self, 'y'):
            self._cs = self._classify()

    # State ------------------------------------------------------------------------------------

    def reset(self) -> None:
        """Return to the initial state and the initial commands."""
        torque, delta1, rack_force, speed, position = self._initial
        rigid = self.system.rigid_mode
        r1 = self.mechanism.drive_radius  # the driven pinion's speed sets the rigid speed
        self.y = np.concatenate([rigid * position, rigid * speed * r1])
        self.commands: dict[str, float] = dict(self.mechanism.initial_commands)
        """Commands other than torque, delta1 and rack_force, by input name (e.g. 'bias')."""
        rest = self.mechanism.rest_deflection(self.commands)
        if rest is not None:
            self.y[: self.system.bodies] += rest
        self.steps = 0
        self._target = 0.0
        self.torque = float(torque)
        self.delta1 = float(delta1)
        self.rack_force = float(rack_force)
        self.diverged = False
        self._cs = self._classify()
        self._forget()
        self.reset_min_gap()

    def _classify(self) -> np.ndarray:
        x = self._input_vector(np.array([self.torque]))[0]
        nw = self.system.force_inputs.shape[1]
        gap = self.system.projection @ self.y[: self.system.bodies] + self.system.offset_inputs @ x[nw:]
        return self.system.contact_of(gap).astype(np.int64)

    def _forget(self) -> None:
        """Drop what the kernel carries from one call to the next (a new state or mechanism)."""
        self._behind: tuple | None = None
        g, v, mats = kernel.scratch(self.system.bodies, self.system.elements, self.system.inputs)
        n = 2 * self.system.bodies
        self._carry = (g, v, mats, np.full(self.system.inputs, np.nan), np.full(n, np.nan), np.zeros(1))
        # where the kernel saves its state at the last multiple of the block before a call's end
        size_f, size_i = kernel.save_sizes(self.system.bodies, self.system.elements, self.system.inputs)
        self._save = (np.zeros(size_f), np.zeros(size_i, dtype=np.int64),
                      *kernel.scratch(self.system.bodies, self.system.elements, self.system.inputs))
        m = self.system.elements
        _, _, at_min, at_x, at_log, _ = kernel.save_offsets(n, m, self.system.inputs)
        self._saved_y = self._save[0][:n]
        self._saved_min_gap = self._save[0][at_min:at_x]
        self._saved_log_count = self._save[0][at_log:at_log + 1]
        self._saved_counts = self._save[1][1 + m:]

    def reset_min_gap(self) -> None:
        """Restart the running minimum of every mesh's drive gap and the step counts.

        Between two multiples of the block (see :meth:`_run`) the steps since the last one are
        taken again by the next call, and count (and set minima) after the restart.
        """
        self._min_gap = np.full(self.system.elements, np.inf)
        self._counts = np.zeros(kernel.COUNTERS, dtype=np.int64)
        self.clear_events()
        self._saved_min_gap[...] = np.inf
        self._saved_counts[...] = 0

    def clear_events(self, capacity: int = 0) -> None:
        """Start an empty log of located events (capacity 0: log none)."""
        self._log = np.zeros((capacity + 1, 3))
        self._saved_log_count[0] = 0.0

    @property
    def events(self) -> np.ndarray:
        """Located events since :meth:`clear_events`: rows (time [s], element, new contact state)."""
        k = int(self._log[0, 0])
        return self._log[1 : k + 1].copy()

    @property
    def min_gap(self) -> np.ndarray:
        """Smallest drive gap delta_ij + x_ij of each mesh since the last reset [m] (exact near 0)."""
        return self._min_gap[self._mesh]

    @property
    def step_counts(self) -> np.ndarray:
        """Steps taken by exact steps (fast or walked through events) and by Runge-Kutta sub-steps."""
        c = self._counts
        return np.array([c[kernel.COUNT_FAST] + c[kernel.COUNT_WALKED] - c[kernel.COUNT_BAND] *
                         0, c[kernel.COUNT_BAND]], dtype=np.int64)

    @property
    def counters(self) -> dict[str, int]:
        """Detailed counts since the last :meth:`reset_min_gap` (see kernel.COUNTERS)."""
        names = ('fast', 'walked', 'band', 'taylor', 'events', 'sharp')
        return {name: int(v) for name, v in zip(names, self._counts, strict=True)}

    @property
    def contact_state(self) -> np.ndarray:
        """Contact state of every element (0 free, 1 drive, 2 back flank)."""
        return self._cs.copy()

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.steps * self.time_step

    # Tables -----------------------------------------------------------------------------------

    def _prepare_tables(self, roll: float) -> tuple[TableSet, int]:
        """The tables for the state now and its lattice site (0 off a lattice), at roll ``roll``
        [mesh cycles] (``System.roll`` of the positions)."""
        system = self.system
        if self._invariant_speed:
            speed = float(self._rigid_weights @ self.y[self._bodies:])
            t = self._tables
            if t is not None and t.mode != TableMode.MG4 and \
                    abs(speed - t.speed) <= 1e-9 * (1.0 + abs(t.speed)):
                site = self._site_of(t, roll)
                if site is not None:  # always for rolling tables (site 0)
                    return t, site
            h = self.time_step
            per_cycle = system.pitch / (abs(speed) * h) if speed != 0.0 else math.inf
            n = round(per_cycle) if math.isfinite(per_cycle) else 0
            lattice = 2 <= n <= MAX_LATTICE and abs(per_cycle - n) < _LATTICE_TOLERANCE * per_cycle
            if lattice:
                origin = roll - math.floor(roll)
                self._tables = _table_set(system, self._table_packed, h, TableMode.LATTICE, speed, origin, n,
                                          self._omega_max)
                if self._site_of(self._tables, roll) is None:  # a cached lattice of another origin
                    self._tables = _table_set(system, self._table_packed, h, TableMode.LATTICE, speed, origin, n,
                                              self._omega_max)
            else:
                self._tables = _table_set(system, self._table_packed, h, TableMode.ROLLING, speed, 0.0, 0,
                                          self._omega_max)
        elif self._tables is None:
            self._tables = _table_set(system, self._table_packed, self.time_step, TableMode.MG4, math.nan, 0.0, 0,
                                      self._omega_max)
        return self._tables, self._site_of(self._tables, roll) or 0

    @staticmethod
    def _site_of(tables: TableSet, roll: float) -> int | None:
        """Lattice site of a roll, None when the roll is off the lattice."""
        if tables.mode != TableMode.LATTICE:
            return 0
        position = (roll - tables.origin) / tables.step_roll
        nearest = round(position)
        if abs(position - nearest) > _SITE_TOLERANCE:
            return None
        return int(nearest) % tables.sites

    # Inputs -----------------------------------------------------------------------------------

    def _input_vector(self, torque: np.ndarray) -> np.ndarray:
        """Inputs [w, s] per step (rows) for a torque per step (or one value), filled by input name.

        The commands are the attributes (torque, rack_force, delta1) and :attr:`commands`; the
        mechanism may derive inputs from the torque per step (a bias schedule). Gap-error
        inputs are filled by the compiled loop; any other input without a command raises.
        For one torque the row is kept while the commands stay the same (read it, do not write it).
        """
        if torque.size == 1:
            return self._inputs_for(float(torque[0]))
        return self._fill_inputs(torque)

    def _inputs_for(self, torque: float) -> np.ndarray:
        """The inputs row (1, n_w + n_s) for one torque [N m] and the other commands now (kept
        while the commands stay the same: read it, do not write it)."""
        key = (torque, self.rack_force, self.delta1, tuple(self.commands.items()))
        if key != self._inputs_key:
            self._inputs_now = self._fill_inputs(np.array([torque]))
            self._inputs_key = key
        return self._inputs_now

    def _fill_inputs(self, torque: np.ndarray) -> np.ndarray:
        values = {'torque': 0.0, 'rack_force': self.rack_force, 'friction': 0.0, 'delta1': self.delta1,
                  'one': 1.0, **self.commands}
        scheduled = self.mechanism.scheduled_inputs(torque, values)
        x = np.zeros((torque.size, len(self._input_names)))
        for k, name in enumerate(self._input_names):
            if name == 'torque':
                x[:, k] = torque
            elif name in scheduled:
                x[:, k] = scheduled[name]
            elif name in values:
                x[:, k] = values[name]
            elif not name.startswith('gap_error_'):
                raise KeyError(f'input {name!r} of the {self.mechanism.kind.value} mechanism has no command')
        return x

    # Stepping ---------------------------------------------------------------------------------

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
        """Advance by n steps: the kernel's own steps up to the last multiple of the block K, the
        rest from there on a state that the next call takes up again from that multiple.

        The kernel takes K steps at once where it can (:data:`~antibacklash_ros.model.tables.BLOCK`),
        only at global step indices that are multiples of K and with the inputs of all K known.
        A call ending between two multiples therefore has the kernel save its state (y, contact,
        carries, minima, counters, event count) at the last multiple, with the inputs applied
        since, and shows the state at its end from single steps taken on from there in the same
        kernel call; the next call goes on from the saved multiple with those inputs and its own
        (the kernel puts its save back). Any cut of a run into calls so takes the same steps as
        one call, bit for bit.
        """
        if self.diverged:
            raise DivergedError('the simulation diverged; reset it')
        if torque is None:
            inputs = self._inputs_for(self.torque)
        else:
            t_in = np.ascontiguousarray(torque, float)
            if t_in.size not in (1, n) and n > 0:
                raise ValueError(f'torque profile has {t_in.size} values for {n} steps')
            inputs = self._input_vector(t_in)
        start = self.steps
        end = start + n
        if record_every > 0:
            first_index = (start // record_every + 1) * record_every
            rows = 0 if first_index > end else 1 + (end - first_index) // record_every
        else:
            first_index, rows = 0, 0
        out = np.empty((rows, self._width)) if rows else self._no_rows
        block = self._block_steps()
        behind = self._take_up_behind()
        if behind is None:
            origin, span = start, inputs
        else:
            origin, pending, count = behind
            span = self._joined(pending, count, inputs, n)
        aligned = max(origin, end // block * block)
        self.steps = origin
        self._span(end - origin, span, record_every, start, out, behind is not None, aligned if aligned < end else -1)
        if aligned < end:
            rest = span[aligned - origin:] if span.shape[0] > 1 else span
            self._behind = (aligned, rest, end - aligned, self.y.tobytes(), self._cs.tobytes())
        if rows == 0:
            return self._empty_trajectory  # zero-size arrays: nothing a caller could change
        times = (first_index + record_every * np.arange(rows)) * self.time_step
        return self._trajectory(times, out)

    def _block_steps(self) -> int:
        """K of the kernel's blocks (1 when it takes none: Runge-Kutta, a speed that varies)."""
        return BLOCK if self.method == 'exponential' and self._invariant_speed else 1

    def _roll(self) -> float:
        """Roll of the positions now [mesh cycles]: System.roll, the same operations."""
        return float(self.y[:self._bodies] @ self._rigid_weights) / self._pitch

    @staticmethod
    def _joined(pending: np.ndarray, count: int, inputs: np.ndarray, n: int) -> np.ndarray:
        """The inputs per step of the ``count`` pending steps (``pending``: one row per step, or
        one row for all), then of n new ones (one row if all are the same bits)."""
        if inputs.shape[0] == 1 and pending.shape[0] == 1 and pending.tobytes() == inputs.tobytes():
            return inputs
        # Filled into a C-ordered array: np.concatenate of broadcast rows (stride 0) returns one in
        # Fortran order, which the compiled loop takes as another signature (a second compile, or
        # 80 ms to load it from the cache, in the middle of a node's tick).
        out = np.empty((count + n, inputs.shape[1]))
        out[:count] = pending
        out[count:] = inputs
        return out

    def _take_up_behind(self) -> tuple[int, np.ndarray, int] | None:
        """Go back to the state the last call left at its last multiple of the block, if the
        state it showed is still the one now (the same bits); returns (that step, the inputs
        applied since: one row per step or one for all, their count). Puts back y; the kernel
        puts back the rest of its save (``restore``)."""
        behind, self._behind = self._behind, None
        if behind is None:
            return None
        steps, pending, count, shown_y, shown_cs = behind
        if self.steps - steps != count or self.y.tobytes() != shown_y or self._cs.tobytes() != shown_cs:
            return None  # a state set from outside: it is taken as it is
        self.y[...] = self._saved_y
        return steps, pending, count

    def _span(self, n: int, inputs: np.ndarray, record_every: int, after: int, out: np.ndarray,
              restore: bool, save_at: int) -> None:
        """Advance the kernel's state by n steps from ``self.steps``; record the rows of global
        step indices (multiples of ``record_every``) above ``after`` into ``out``.

        ``restore``: the kernel first puts back its save (y is back already); ``save_at``: the
        global step at which it saves its state again (-1: none).
        """
        row0 = 0
        if record_every > 0:
            first_index = (max(self.steps, after) // record_every + 1) * record_every
            first = first_index - self.steps
        else:
            first = 0
        done_total = 0
        need = self._need
        rk4_only = self.method == 'rk4'
        save = self._save
        save[1][0] = 0  # not saved yet
        while done_total < n:
            tables, site = self._prepare_tables(self._roll())
            part = inputs[done_total:] if inputs.shape[0] > 1 else inputs
            remaining = n - done_total
            # first record (1-based within this call) and the rows still to fill
            first_here = first - done_total
            while record_every > 0 and first_here < 1:
                first_here += record_every
            tpar, slot_of, full, fine, gen, breaks = tables.kernel_tables()
            done, status, _ = self._kernel.run(
                self.y, self._cs, remaining, self.time_step, part, self._packed.fp, self._packed.ip, tpar,
                slot_of, full, fine, gen, breaks, self._substeps, record_every, first_here, out[row0:],
                self._min_gap, self._counts, site, need, rk4_only, self.steps, self._log, *self._carry,
                restore, save_at, *save,
            )
            restore = False
            if record_every > 0 and done >= first_here:
                row0 += 1 + (done - first_here) // record_every
            done_total += done
            self.steps += done
            if status == kernel.STATUS_DIVERGED:
                self.diverged = True
                raise DivergedError(f'the state went non-finite at t = {self.time:.9g} s')
            speed = float(self.y[self._bodies:] @ self._rigid_weights)  # rigid speed [m/s]
            cycles = abs(speed) / self._pitch * self.time_step
            if cycles > BLOW_UP * MAX_CYCLES_PER_STEP:  # no load runs away this far: an unstable step
                self.diverged = True
                raise DivergedError(f'the state is going non-finite at t = {self.time:.9g} s (the rack at '
                                    f'{speed:.3g} m/s)')
            if cycles > MAX_CYCLES_PER_STEP:
                # e.g. an external load that does not hold the torque: the rack runs away
                self.diverged = True
                raise SpeedLimitError(
                    f'at t = {self.time:.9g} s the rack runs at {speed:.4g} m/s, {cycles:.3g} mesh cycles a '
                    f'step of integrator.time_step = {self.time_step:g} s: beyond the {MAX_CYCLES_PER_STEP:g} '
                    f'the step resolves (the mesh stiffness aliases)')
            if status == kernel.STATUS_NEED_TABLE:
                tables.add(int(need[0]))
        if self.prefetch_tables and n > 0:
            tables.prefetch(contact_code(self._cs))  # the state the call ended in

    def _trajectory(self, times: np.ndarray, rows: np.ndarray) -> Trajectory:
        if rows.shape[0] == 0:
            return self._empty_trajectory  # zero-size arrays: nothing a caller could change
        sysm = self.system
        n, m = sysm.bodies, sysm.elements
        state = rows[:, : 2 * n]
        proj = sysm.projection[self._mesh]
        mesh = state[:, :n] @ proj.T
        rate = state[:, n:] @ proj.T
        te = state[:, :n] @ sysm.transmission_error
        return Trajectory(times, state, mesh, rate, rows[:, 2 * n + self._mesh], te, rows[:, 2 * n + m:])

    def _row_now(self, x: np.ndarray | None = None, row: np.ndarray | None = None) -> np.ndarray:
        row = np.empty(self._width) if row is None else row
        x = self._inputs_for(self.torque)[0] if x is None else x
        coulomb = self.system.coulomb
        band = False
        if coulomb is not None:
            speed = self.y[self.system.bodies + coulomb.body]
            band = abs(speed) <= coulomb.saturation
            if not band:  # outside the smoothed band: a constant force against the motion
                x = x.copy()
                x[coulomb.input] = -coulomb.force * math.copysign(1.0, speed)
        g, v = self._out_scratch
        self._kernel.outputs(self._packed.fp, self._packed.ip, self._cs, self.y, x, band, g, v, row)
        return row

    def write_outputs(self, position: np.ndarray, velocity: np.ndarray, effort: np.ndarray, mesh: np.ndarray,
                      mesh_rate: np.ndarray, force: np.ndarray, contact: np.ndarray) -> float:
        """Write the outputs at the current instant into the caller's arrays (what
        :meth:`snapshot` returns, without allocating: a node fills its messages with it).

        Args:
            position: Out: q (n,) [rad, m].
            velocity: Out: q' (n,) [rad/s, m/s].
            effort: Out: the external force on each body (n,) [N m or N].
            mesh: Out: the meshes' deflections x = P q (k,) [m].
            mesh_rate: Out: their rates (k,) [m/s].
            force: Out: the mesh forces (k,) [N].
            contact: Out: per mesh 1 drive flank, 0 in the backlash, -1 back flank (k,) int8.

        Returns:
            The dynamic transmission error [m].
        """
        n = self._bodies
        y = self.y
        x = self._inputs_for(self.torque)[0]
        row = self._row_now(x, self._row)
        position[:] = y[:n]
        velocity[:] = y[n:]
        effort[:] = row[self._effort_columns]
        force[:] = row[self._force_columns]
        # the meshes' gaps delta + e + x_ij, classified as System.contact_of does for meshes
        sysm = self.system
        error = sysm.gap_error(sysm.roll(y[:n]))[self._mesh] if self._gap_errors else self._no_gap_error
        return instant.mesh_outputs(self._mesh_projection, self._mesh_offsets, self._force_input_count,
                                    self._mesh_backlash, self._te_weights, y, x, error, _MESH_SIGNS, mesh, mesh_rate,
                                    contact)

    def snapshot(self) -> Snapshot:
        """Return the outputs at the current instant."""
        n, k = self._bodies, self._mesh.size
        state, effort = np.empty(2 * n), np.empty(n)
        mesh, rate, force, contact = np.empty(k), np.empty(k), np.empty(k), np.empty(k, dtype=np.int8)
        te = self.write_outputs(state[:n], state[n:], effort, mesh, rate, force, contact)
        return Snapshot(
            time=self.time,
            state=state,
            mesh=mesh,
            mesh_rate=rate,
            force=force,
            contact=contact,
            te=te,
            torque=self.torque,
            delta1=self.delta1,
            rack_force=self.rack_force,
            applied_rack_force=float(effort[-1]),
            effort=effort,
        )

    def prepare_start_tables(self, stop: Callable[[], bool] | None = None) -> None:
        """Build now the tables of the contact states a run is likely to enter first (a node's
        start, so that its first ticks find them), states a tick may cross several of, too soon
        for a build beside the run (none for ``method`` rk4, which takes no tables; ``stop`` as
        :meth:`TableSet.finish_prefetch`):

        - those next to the current one (:meth:`TableSet.neighbours`);
        - every combination of meshes in the backlash or on the drive flank
          (:meth:`TableSet.contact_combinations`): a torque reversal at a small preload;
        - those next to the states where an end stop next to the current one is entered or left:
          the impact on a stop unloads a mesh at once.
        """
        if self.method == 'rk4':
            return  # it built them all the same: 37 s at integrator.time_step 1e-7
        tables, _ = self._prepare_tables(self._roll())
        code = contact_code(self._cs)
        tables.prefetch(code)
        codes = tables.contact_combinations(code)
        stops = self.system.kind == ElementKind.STOP
        for other in tables.neighbours(code):
            if np.any((contact_of_code(other, self._cs.size) != self._cs) & stops):
                codes += tables.neighbours(other)
        tables.prepare(codes, stop)

    def applied_rack_force(self) -> float:
        """Force the load applies to the rack now [N] (end stops not included)."""
        return float(self._row_now()[-1])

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
            record_interval: Output interval [s]: a whole number of steps (:func:`record_steps`).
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
        every = record_steps(record_interval, self.time_step)
        total = self._steps_until(duration)
        self._target -= duration  # advance_steps below moves the target
        yield self._trajectory(np.array([self.time]), self._row_now()[None, :])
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


def warm_up() -> None:
    """Compile the hot loop (numba caches it for later processes): the kernel specialised to the
    paper's mechanism and the generic one (every other mechanism and load), and the table builders."""
    from antibacklash_ros.config import load_config

    for overrides in ([], ['load.mode=external']):
        sim = Simulator.from_config(load_config(overrides=overrides))
        sim.advance(1e-4, record_every=5)
        sim.snapshot()


if __name__ == '__main__':
    warm_up()
