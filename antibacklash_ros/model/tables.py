"""Tabulated exact steps of each contact state (the data the compiled kernel steps with).

In every combination of contact states the model is linear (``shared/MODEL.md``): over
a step its exact solution is ``[y_{k+1}] = [Phi | Gamma] [y_k, x]`` with the inputs x
held. The stiffness varies with the roll, so the step matrices are tabulated over the
roll, per contact state, in one of three layouts (:class:`TableMode`):

``LATTICE``
    constant-speed case with a whole number N of steps per mesh cycle: the roll visits
    the same N sites cycle after cycle; row j is the exact step of the time-periodic
    system from site j (a product of J sub-steps, each split at stiffness breaks and
    frozen at its mid roll), and the J sub-steps are kept too (for events inside a step).
``ROLLING``
    constant-speed case otherwise: the exact step from G + 1 start rolls (interpolated),
    and frozen sub-steps of h / J at G + 1 rolls for the walks through events.
``MG4``
    the load feeds back on the roll (external load, end stops): frozen steps of h / 2 and
    of h / (2 J) at G + 1 rolls, for the fourth-order Magnus step of the kernel.

Rows hold the top 2n rows of the augmented matrix column by column (2n x (2n + n_x)
entries): the layout :func:`antibacklash_ros.model.kernel.apply_row` multiplies.
"""

from __future__ import annotations

from enum import IntEnum
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.model import kernel as _kernel
from antibacklash_ros.model.packed import I_BODY, I_M, I_N, I_NS, I_NW

if TYPE_CHECKING:
    from types import ModuleType

    from antibacklash_ros.model.packed import Packed
    from antibacklash_ros.model.system import System


class TableMode(IntEnum):
    """Layout of the step tables (see the module docstring)."""

    LATTICE = 0
    ROLLING = 1
    MG4 = 2


SUBSTEPS = 8
"""J: sub-steps per step in the tables and in the walks through events."""

CELLS = 4096
"""G: rolls per mesh cycle of the ROLLING and MG4 tables."""

BLOCK = _kernel.BLOCK
"""K: steps of a LATTICE block row (the exact product of K steps with every gap after each of
them, taken at once where all K steps are fast; :data:`antibacklash_ros.model.kernel.BLOCK`)."""


def break_points(system: System, state: np.ndarray) -> np.ndarray:
    """Rolls in [0, 1) where the stiffness of an element in contact jumps, sorted (with phases)."""
    points = []
    for e in range(system.elements):
        if state[e] == 0:
            continue
        spline = system.splines[system.spline_of[e]]
        points.extend((b - system.phase[e]) % 1.0 for b in spline.breaks)
    return np.array(sorted(set(points)), dtype=float)


def extended_rows(pk: Packed) -> int:
    """Rows of an extended step: the state (2n), every element's gap, rate and acceleration
    (3m) and, with Coulomb friction, the acceleration of the friction's body (1)."""
    ip = pk.ip
    return int(2 * ip[I_N] + 3 * ip[I_M] + (1 if ip[I_BODY] >= 0 else 0))


def lattice_block(pk: Packed, block: int = BLOCK) -> int:
    """K of a LATTICE table set: ``block``, or 1 (no blocks) with a friction body (whose extended
    rows the blocks do not carry)."""
    return block if block > 1 and int(pk.ip[I_BODY]) < 0 else 1


def full_width(pk: Packed, mode: TableMode, block: int = BLOCK) -> int:
    """Entries of a row of the full table: an extended step (a block's, if wider, in LATTICE)."""
    n, m = int(pk.ip[I_N]), int(pk.ip[I_M])
    size = 2 * n + int(pk.ip[I_NW] + pk.ip[I_NS])
    if mode == TableMode.MG4:
        return 2 * n * size
    wide = extended_rows(pk) * size
    k = lattice_block(pk, block) if mode == TableMode.LATTICE else 1
    return max(wide, (2 * n + 3 * m * k) * size) if k > 1 else wide


def generator_width(pk: Packed) -> int:
    """Entries of a contact state's generator parts (see :func:`antibacklash_ros.model.kernel.generator_parts`)."""
    n, m = int(pk.ip[I_N]), int(pk.ip[I_M])
    size = 2 * n + int(pk.ip[I_NW] + pk.ip[I_NS])
    return (1 + 2 * m) * 2 * n * size


def build_tables(pk: Packed, system: System, state: np.ndarray, mode: TableMode, h: float, *,
                 speed: float = 0.0, lattice_origin: float = 0.0, sites: int = 0,
                 cells: int = CELLS, substeps: int = SUBSTEPS, block: int = BLOCK,
                 compiled: ModuleType | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tabulate the steps of one contact state.

    Args:
        pk: The packed system.
        system: The same system (for the stiffness breaks).
        state: Contact state of each element (0 free, 1 drive, 2 back).
        mode: Table layout.
        h: Time step [s].
        speed: Rigid speed dr/dt [m/s] (LATTICE, ROLLING).
        lattice_origin: Roll of site 0 [cycles] (LATTICE).
        sites: Steps per mesh cycle N (LATTICE).
        cells: Rolls per cycle G (ROLLING, MG4).
        substeps: J.
        block: K (LATTICE, without a friction body: :func:`lattice_block`): the full table
            then has N more rows, the blocks from each site, and rows of :func:`full_width`.
        compiled: The kernel module that builds them (:func:`~antibacklash_ros.model.specialize.kernel_for`
            of the system's sizes; the generic :mod:`~antibacklash_ros.model.kernel` when None).

    Returns:
        ``(full, fine, gen)``: LATTICE (N, or 2 N with blocks, :func:`full_width`) and (N J, R_x); ROLLING (G + 1, R_x) twice;
        MG4 (G + 1, R) twice, with R = 2n S entries of a step and R_x = :func:`extended_rows` S;
        and the state's generator parts (:func:`antibacklash_ros.model.kernel.generator_parts`).
    """
    n = int(pk.ip[I_N])
    size = 2 * n + int(pk.ip[I_NW] + pk.ip[I_NS])
    width = 2 * n * size
    wide = extended_rows(pk) * size
    state = np.ascontiguousarray(state, dtype=np.int64)
    breaks = break_points(system, state)
    k = compiled if compiled is not None else _kernel
    gen = np.empty(generator_width(pk))
    k.generator_parts(pk.fp, pk.ip, state, gen)
    if mode == TableMode.LATTICE:
        blocks = lattice_block(pk, block)
        full = np.zeros((2 * sites if blocks > 1 else sites, full_width(pk, mode, block)))
        fine = np.empty((sites * substeps, wide))
        k.build_lattice(pk.fp, pk.ip, state, h, speed, lattice_origin, sites, substeps, breaks, full, fine, blocks)
    elif mode == TableMode.ROLLING:
        full, fine = np.empty((cells + 1, wide)), np.empty((cells + 1, wide))
        k.build_rolling(pk.fp, pk.ip, state, h, speed, cells, substeps, breaks, full, fine)
    else:
        full, fine = np.empty((cells + 1, width)), np.empty((cells + 1, width))
        k.build_halves(pk.fp, pk.ip, state, h, cells, substeps, full, fine)
    return full, fine, gen
