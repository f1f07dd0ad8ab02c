"""The compiled hot loop: equations of motion, RK4 and exponential steps (numba).

State ``y = [theta1, theta2, theta3, x, omega1, omega2, omega3, v]`` in rad,
m, rad/s, m/s. The equations are those of ``shared/MODEL.md``:

    F_ij = k_ij(roll) f(delta_ij + x_ij) + c_ij dx_ij/dt        (Eq. 3, 5)
    I1 theta1'' = T + R1 F12 - R1 F13
    I2 theta2'' = -R2 F12 + R2 F24
    I3 theta3'' = R3 F13 - R3 F34
    m  x''      = -F24 + F34 + F_rack

Each step of :func:`run` is one of:

* a lattice step: the exact step of the time-periodic system from a table row,
  when the load is the constant-speed case and a mesh cycle is a whole number
  of steps (the roll then visits the same rows cycle after cycle);
* a rolling step: the same, interpolated between 4096 rolls per cycle;
* a composed step: three exponential midpoint steps with frozen stiffness
  (Yoshida's fourth-order composition) for any other linear load;
* RK4 substeps wherever the model is not linear (a mesh separated, Coulomb
  friction, an end stop near), also throughout with ``integrator.method: rk4``.

The tables come from :mod:`antibacklash_ros.model.exponential`. Everything the
loop needs is packed by :func:`pack` into a float array (see the ``P_*``
indices) and a stiffness-coefficient array, so that the loop runs without
Python objects. Inputs are held constant over each step (zero-order hold),
given as arrays per step or of length 1 for a constant.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

if TYPE_CHECKING:
    from antibacklash_ros.model.mechanism import Mechanism

P_R = 0  # R1, R2, R3 [m]
P_I = 3  # I1, I2, I3 [kg m^2]
P_M = 6  # rack mass [kg]
P_Z = 7  # teeth of pinions 1..3
P_PHASE = 10  # phases of meshes 12, 13, 24, 34 [cycle]
P_C = 14  # damping of the meshes [N s/m]
P_B = 18  # backlash of the meshes [m]
P_DAMP_SEP = 22  # 1: damping acts while separated
P_LOAD = 23  # 0 constant speed, 1 external
P_VISC = 24  # [N s/m]
P_COUL = 25  # [N]
P_VC = 26  # [m/s]
P_TRAVEL = 27  # 1: end stops on
P_XMIN = 28  # [m]
P_XMAX = 29  # [m]
P_KSTOP = 30  # [N/m]
P_CSTOP = 31  # [N s/m]
P_DRATIO = 32  # delta2 / delta1
P_W = 33  # rigid-body coordinate weights for theta1..3, x
P_INVP = 37  # 1 / circular pitch [1/m]
P_VREF = 38  # rigid-body speed for which the rolling table holds [m/s]
P_N = 39  # rigid-body motion per metre of r: 1/R1, 1/R2, 1/R3, 1
P_LATTICE_U0 = 43  # roll [cycles] of the first site of the lattice table
P_SIZE = 44

RECORD_WIDTH = 12
"""Columns of a recorded row: y (8) then the mesh forces F12, F13, F24, F34 [N]."""


def pack(mech: Mechanism) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pack a mechanism for the compiled loop.

    Returns:
        ``(params, coefficients, sizes)``: the parameter vector, spline
        coefficients of shape (4, n_max, 4) and the number of cells per mesh.
    """
    p = np.zeros(P_SIZE)
    p[P_R : P_R + 3] = mech.radii
    p[P_I : P_I + 3] = mech.inertias
    p[P_M] = mech.rack_mass
    p[P_Z : P_Z + 3] = mech.teeth
    p[P_PHASE : P_PHASE + 4] = mech.phases
    p[P_C : P_C + 4] = mech.damping
    p[P_B : P_B + 4] = mech.backlash
    p[P_DAMP_SEP] = float(mech.damping_when_separated)
    p[P_LOAD] = float(mech.load_mode)
    p[P_VISC] = mech.viscous
    p[P_COUL] = mech.coulomb
    p[P_VC] = mech.coulomb_velocity
    p[P_TRAVEL] = float(mech.travel_limits)
    p[P_XMIN], p[P_XMAX] = mech.travel
    p[P_KSTOP] = mech.stop_stiffness
    p[P_CSTOP] = mech.stop_damping
    p[P_DRATIO] = mech.preload_ratio
    p[P_W : P_W + 4] = mech.rigid_weights
    p[P_INVP] = 1.0 / mech.circular_pitch
    p[P_N : P_N + 4] = (1.0 / mech.radii[0], 1.0 / mech.radii[1], 1.0 / mech.radii[2], 1.0)
    sizes = np.array([s.size for s in mech.splines], dtype=np.int64)
    coef = np.zeros((4, int(sizes.max()), 4))
    for i, spline in enumerate(mech.splines):
        coef[i, : spline.size] = spline.coefficients
    return p, coef, sizes


@njit(cache=True, error_model='numpy')
def _stiffness(coef: np.ndarray, sizes: np.ndarray, i: int, u: float) -> float:
    n = sizes[i]
    s = (u - math.floor(u)) * n
    j = int(s)
    if j >= n:
        j = n - 1
    t = s - j
    return coef[i, j, 0] + t * (coef[i, j, 1] + t * (coef[i, j, 2] + t * coef[i, j, 3]))


@njit(cache=True, error_model='numpy')
def _dead_zone(zeta: float, b: float) -> float:
    """Eq. 5: zeta in contact, 0 in the backlash, zeta + b on the back flank."""
    if zeta > 0.0:
        return zeta
    if zeta > -b:
        return 0.0
    return zeta + b


@njit(cache=True, error_model='numpy')
def _mesh_force(
    p: np.ndarray, coef: np.ndarray, sizes: np.ndarray, i: int, xi: float, vi: float, u: float,
    d: float,
) -> float:
    """F_ij = k_ij f(delta_ij + x_ij) + c_ij dx_ij/dt, Eq. 3 and 5, for mesh i."""
    b = p[P_B + i]
    zeta = d + xi
    force = _stiffness(coef, sizes, i, u + p[P_PHASE + i]) * _dead_zone(zeta, b)
    if p[P_DAMP_SEP] > 0.5 or zeta > 0.0 or zeta <= -b:
        force += p[P_C + i] * vi
    return force


@njit(cache=True, error_model='numpy')
def _forces(
    p: np.ndarray, coef: np.ndarray, sizes: np.ndarray, th1: float, th2: float, th3: float,
    x: float, w1: float, w2: float, w3: float, v: float, delta1: float,
) -> tuple[float, float, float, float]:
    r1, r2, r3 = p[P_R], p[P_R + 1], p[P_R + 2]
    # Roll of the meshes: the rigid-body coordinate in circular pitches (MODEL notes, mechanism.py).
    u = (p[P_W] * th1 + p[P_W + 1] * th2 + p[P_W + 2] * th3 + p[P_W + 3] * x) * p[P_INVP]
    d2 = delta1 * p[P_DRATIO]
    # Eq. 1: mesh coordinates and their rates.
    f12 = _mesh_force(p, coef, sizes, 0, -r1 * th1 + r2 * th2, -r1 * w1 + r2 * w2, u, delta1)
    f13 = _mesh_force(p, coef, sizes, 1, r1 * th1 - r3 * th3, r1 * w1 - r3 * w3, u, delta1)
    f24 = _mesh_force(p, coef, sizes, 2, -r2 * th2 + x, -r2 * w2 + v, u, d2)
    f34 = _mesh_force(p, coef, sizes, 3, r3 * th3 - x, r3 * w3 - v, u, d2)
    return f12, f13, f24, f34


@njit(cache=True, error_model='numpy')
def mesh_forces(
    y: np.ndarray, p: np.ndarray, coef: np.ndarray, sizes: np.ndarray, delta1: float, out: np.ndarray
) -> None:
    """Write the mesh forces F12, F13, F24, F34 [N] of state ``y`` into ``out``."""
    f = _forces(p, coef, sizes, y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], delta1)
    for i in range(4):
        out[i] = f[i]


@njit(cache=True, error_model='numpy')
def _accelerations(
    p: np.ndarray, coef: np.ndarray, sizes: np.ndarray, th1: float, th2: float, th3: float,
    x: float, w1: float, w2: float, w3: float, v: float, torque: float, rack_force: float,
    delta1: float,
) -> tuple[float, float, float, float]:
    """Newton's equations per body (MODEL.md): returns the four accelerations."""
    f12, f13, f24, f34 = _forces(p, coef, sizes, th1, th2, th3, x, w1, w2, w3, v, delta1)
    r1, r2, r3 = p[P_R], p[P_R + 1], p[P_R + 2]
    if p[P_LOAD] < 0.5:
        f_rack = -torque / r1  # the paper's constant-speed case
    else:
        f_rack = rack_force - p[P_VISC] * v - p[P_COUL] * math.tanh(v / p[P_VC])
    if p[P_TRAVEL] > 0.5:
        if x > p[P_XMAX]:
            f_rack -= p[P_KSTOP] * (x - p[P_XMAX]) + p[P_CSTOP] * v
        elif x < p[P_XMIN]:
            f_rack -= p[P_KSTOP] * (x - p[P_XMIN]) + p[P_CSTOP] * v
    a1 = (torque + r1 * f12 - r1 * f13) / p[P_I]
    a2 = (-r2 * f12 + r2 * f24) / p[P_I + 1]
    a3 = (r3 * f13 - r3 * f34) / p[P_I + 2]
    a4 = (-f24 + f34 + f_rack) / p[P_M]
    return a1, a2, a3, a4


@njit(cache=True, error_model='numpy')
def _rk4(
    p: np.ndarray, coef: np.ndarray, sizes: np.ndarray, h: float,
    q1: float, q2: float, q3: float, q4: float, w1: float, w2: float, w3: float, w4: float,
    tq: float, fr: float, d1: float,
) -> tuple[float, float, float, float, float, float, float, float]:
    """One classical RK4 step of ``h`` seconds; returns the new state."""
    half = 0.5 * h
    sixth = h / 6.0
    a1, a2, a3, a4 = _accelerations(p, coef, sizes, q1, q2, q3, q4, w1, w2, w3, w4, tq, fr, d1)
    v1, v2, v3, v4 = w1 + half * a1, w2 + half * a2, w3 + half * a3, w4 + half * a4
    b1, b2, b3, b4 = _accelerations(
        p, coef, sizes, q1 + half * w1, q2 + half * w2, q3 + half * w3, q4 + half * w4,
        v1, v2, v3, v4, tq, fr, d1)
    u1, u2, u3, u4 = w1 + half * b1, w2 + half * b2, w3 + half * b3, w4 + half * b4
    c1, c2, c3, c4 = _accelerations(
        p, coef, sizes, q1 + half * v1, q2 + half * v2, q3 + half * v3, q4 + half * v4,
        u1, u2, u3, u4, tq, fr, d1)
    s1, s2, s3, s4 = w1 + h * c1, w2 + h * c2, w3 + h * c3, w4 + h * c4
    e1, e2, e3, e4 = _accelerations(
        p, coef, sizes, q1 + h * u1, q2 + h * u2, q3 + h * u3, q4 + h * u4,
        s1, s2, s3, s4, tq, fr, d1)
    return (
        q1 + sixth * (w1 + 2.0 * v1 + 2.0 * u1 + s1),
        q2 + sixth * (w2 + 2.0 * v2 + 2.0 * u2 + s2),
        q3 + sixth * (w3 + 2.0 * v3 + 2.0 * u3 + s3),
        q4 + sixth * (w4 + 2.0 * v4 + 2.0 * u4 + s4),
        w1 + sixth * (a1 + 2.0 * b1 + 2.0 * c1 + e1),
        w2 + sixth * (a2 + 2.0 * b2 + 2.0 * c2 + e2),
        w3 + sixth * (a3 + 2.0 * b3 + 2.0 * c3 + e3),
        w4 + sixth * (a4 + 2.0 * b4 + 2.0 * c4 + e4),
    )


@njit(cache=True, error_model='numpy')
def _in_linear_regime(p: np.ndarray, y: np.ndarray, d1: float, margin: float) -> bool:
    """All four meshes in drive-flank contact, no Coulomb friction, clear of the end stops."""
    r1, r2, r3 = p[P_R], p[P_R + 1], p[P_R + 2]
    d2 = d1 * p[P_DRATIO]
    if d1 - r1 * y[0] + r2 * y[1] <= 0.0 or d1 + r1 * y[0] - r3 * y[2] <= 0.0:
        return False
    if d2 - r2 * y[1] + y[3] <= 0.0 or d2 + r3 * y[2] - y[3] <= 0.0:
        return False
    if p[P_LOAD] > 0.5 and p[P_COUL] > 0.0:
        return False
    if p[P_TRAVEL] > 0.5:
        if y[3] >= p[P_XMAX] - margin or y[3] <= p[P_XMIN] + margin:
            return False
    return True


COMPOSITION = (
    1.0 / (2.0 - 2.0 ** (1.0 / 3.0)),
    -(2.0 ** (1.0 / 3.0)) / (2.0 - 2.0 ** (1.0 / 3.0)),
    1.0 / (2.0 - 2.0 ** (1.0 / 3.0)),
)
"""Yoshida's triple jump: three symmetric second-order steps of these fractions of h
make a fourth-order step (H. Yoshida, Phys. Lett. A 150, 1990)."""


TABLE_WIDTH = 88
"""Entries of one tabulated step: the columns of [Phi | Gamma] (8 x (8 + 3)),
column-major, so that the eight rows accumulate side by side."""


@njit(cache=True, error_model='numpy', fastmath={'contract'})
def _apply(lo: np.ndarray, hi: np.ndarray, a: float, nq: np.ndarray, wq: np.ndarray, z: np.ndarray) -> None:
    """z[:8] <- ((1 - a) lo + a hi) z for tabulated steps ``lo``, ``hi`` (TABLE_WIDTH each).

    The rigid-body displacement ``n r`` is taken out of the positions before the
    product and put back after (a step leaves it unchanged), so that rounding
    scales with the mesh deflections and not with the distance travelled.
    """
    rigid = wq[0] * z[0] + wq[1] * z[1] + wq[2] * z[2] + wq[3] * z[3]
    for i in range(4):
        z[i] -= nq[i] * rigid
    # Two partial sums per row halve the dependency chain of the products.
    e0 = e1 = e2 = e3 = e4 = e5 = e6 = e7 = 0.0
    o0 = o1 = o2 = o3 = o4 = o5 = o6 = o7 = 0.0
    for c in range(0, 11, 2):
        zc = z[c]
        k = 8 * c
        e0 += (lo[k] + a * (hi[k] - lo[k])) * zc
        e1 += (lo[k + 1] + a * (hi[k + 1] - lo[k + 1])) * zc
        e2 += (lo[k + 2] + a * (hi[k + 2] - lo[k + 2])) * zc
        e3 += (lo[k + 3] + a * (hi[k + 3] - lo[k + 3])) * zc
        e4 += (lo[k + 4] + a * (hi[k + 4] - lo[k + 4])) * zc
        e5 += (lo[k + 5] + a * (hi[k + 5] - lo[k + 5])) * zc
        e6 += (lo[k + 6] + a * (hi[k + 6] - lo[k + 6])) * zc
        e7 += (lo[k + 7] + a * (hi[k + 7] - lo[k + 7])) * zc
    for c in range(1, 11, 2):
        zc = z[c]
        k = 8 * c
        o0 += (lo[k] + a * (hi[k] - lo[k])) * zc
        o1 += (lo[k + 1] + a * (hi[k + 1] - lo[k + 1])) * zc
        o2 += (lo[k + 2] + a * (hi[k + 2] - lo[k + 2])) * zc
        o3 += (lo[k + 3] + a * (hi[k + 3] - lo[k + 3])) * zc
        o4 += (lo[k + 4] + a * (hi[k + 4] - lo[k + 4])) * zc
        o5 += (lo[k + 5] + a * (hi[k + 5] - lo[k + 5])) * zc
        o6 += (lo[k + 6] + a * (hi[k + 6] - lo[k + 6])) * zc
        o7 += (lo[k + 7] + a * (hi[k + 7] - lo[k + 7])) * zc
    z[0] = e0 + o0 + nq[0] * rigid
    z[1] = e1 + o1 + nq[1] * rigid
    z[2] = e2 + o2 + nq[2] * rigid
    z[3] = e3 + o3 + nq[3] * rigid
    z[4] = e4 + o4
    z[5] = e5 + o5
    z[6] = e6 + o6
    z[7] = e7 + o7


@njit(cache=True, error_model='numpy')
def _exponential_substep(
    tables: np.ndarray, table: int, cells: int, dt: float, wq: np.ndarray, nq: np.ndarray,
    inv_pitch: float, z: np.ndarray,
) -> None:
    """One tabulated step in place on ``z = [y, T, F_rack, delta1]``.

    The table row is taken at the roll of the mid-step (``dt / 2`` ahead at the
    current speed) and interpolated linearly between its two neighbours.
    """
    rigid = wq[0] * z[0] + wq[1] * z[1] + wq[2] * z[2] + wq[3] * z[3]
    speed = wq[0] * z[4] + wq[1] * z[5] + wq[2] * z[6] + wq[3] * z[7]
    u = (rigid + 0.5 * dt * speed) * inv_pitch
    s = (u - math.floor(u)) * cells
    j = int(s)
    if j >= cells:
        j = cells - 1
    _apply(tables[table, j], tables[table, j + 1], s - j, nq, wq, z)


@njit(cache=True, error_model='numpy')
def run(
    y: np.ndarray,
    n_steps: int,
    h: float,
    torque: np.ndarray,
    rack_force: np.ndarray,
    delta1: np.ndarray,
    p: np.ndarray,
    coef: np.ndarray,
    sizes: np.ndarray,
    tables: np.ndarray,
    lattice: np.ndarray,
    n_sub: int,
    record_every: int,
    first_record: int,
    out: np.ndarray,
    min_gap: np.ndarray,
    counts: np.ndarray,
) -> int:
    """Advance ``y`` in place by ``n_steps`` fixed steps of ``h`` seconds.

    Each step is exponential (when ``phi`` has rows and the state is in the
    linear regime, see :mod:`antibacklash_ros.model.exponential`) or else
    ``n_sub`` classical RK4 substeps of ``h / n_sub``.

    Args:
        y: State (8,), updated in place.
        n_steps: Steps to take.
        h: Time step [s].
        torque: T per step [N m] (length n_steps, or 1 for a constant).
        rack_force: External rack force per step [N] (same convention).
        delta1: Preload delta1 per step [m] (same convention).
        p: Parameter vector from :func:`pack`.
        coef: Stiffness coefficients from :func:`pack`.
        sizes: Spline cells per mesh from :func:`pack`.
        tables: Exponential steps [Phi | Gamma] (3, G + 1, TABLE_WIDTH) over a mesh
            cycle: frozen stiffness for COMPOSITION[0] h and COMPOSITION[1] h, and
            the rolling step of h at the speed P_VREF; or (3, 0, 88) for RK4 only.
        lattice: Rolling steps (N, TABLE_WIDTH) at the rolls P_LATTICE_U0 + j / N
            when a mesh cycle is a whole number N of steps, else (0, 88): a run
            that starts on the lattice stays on it, needing no interpolation.
        n_sub: RK4 substeps per step where the exponential step does not apply.
        record_every: Record a row after every this many steps (0: never).
        first_record: Steps (1-based, within this call) after which the first row is recorded.
        out: Rows (n_rows, 12): y then F, written for each record.
        min_gap: (4,) running minimum of delta_ij + x_ij at the step ends [m], updated.
        counts: (2,) int64: exponential steps and RK4-substepped steps taken, updated.

    Returns:
        Steps taken; fewer than ``n_steps`` only when the state went non-finite
        (``y`` then holds the last finite state).
    """
    row = 0
    n_rows = out.shape[0]
    r1, r2, r3 = p[P_R], p[P_R + 1], p[P_R + 2]
    ratio = p[P_DRATIO]
    cells = tables.shape[1] - 1
    wq = p[P_W : P_W + 4]
    nq = p[P_N : P_N + 4]
    inv_pitch = p[P_INVP]
    h_sub = h / n_sub
    new = np.empty(8)
    z = np.empty(11)
    c_outer = COMPOSITION[0] * h
    c_inner = COMPOSITION[1] * h
    vref = p[P_VREF]
    n_lattice = lattice.shape[0]
    u_lattice = p[P_LATTICE_U0]
    # The rigid speed is invariant (constant-speed load): checked once per call. Every step,
    # exact or not, then moves the roll by exactly one lattice site.
    speed = wq[0] * y[4] + wq[1] * y[5] + wq[2] * y[6] + wq[3] * y[7]
    rolling = cells > 0 and abs(speed - vref) <= 1e-6 * (1.0 + abs(vref))
    site = -1
    if rolling and n_lattice > 0:
        rigid = wq[0] * y[0] + wq[1] * y[1] + wq[2] * y[2] + wq[3] * y[3]
        position = (rigid * inv_pitch - u_lattice) * n_lattice
        nearest = round(position)
        if abs(position - nearest) < 1e-6:
            site = int(nearest) % n_lattice
    g0, g1, g2, g3 = min_gap[0], min_gap[1], min_gap[2], min_gap[3]
    done = n_steps
    for step in range(n_steps):
        tq = torque[step] if torque.shape[0] > 1 else torque[0]
        fr = rack_force[step] if rack_force.shape[0] > 1 else rack_force[0]
        d1 = delta1[step] if delta1.shape[0] > 1 else delta1[0]
        d2 = d1 * ratio
        exact = False
        if cells > 0 and _in_linear_regime(p, y, d1, 2.0 * abs(y[7]) * h + 1e-9):
            for r in range(8):
                z[r] = y[r]
            z[8], z[9], z[10] = tq, fr, d1
            if p[P_LOAD] < 0.5:
                # Constant speed: one exact step of the time-periodic system, valid
                # at the speed the table was built for (the rigid speed is invariant).
                if rolling:
                    if site >= 0:
                        _apply(lattice[site], lattice[site], 0.0, nq, wq, z)
                    else:
                        _exponential_substep(tables, 2, cells, 0.0, wq, nq, inv_pitch, z)
                    # Keep the invariant rigid speed exactly (rounding would make it drift).
                    drift = vref - (wq[0] * z[4] + wq[1] * z[5] + wq[2] * z[6] + wq[3] * z[7])
                    for i in range(4):
                        z[4 + i] += nq[i] * drift
                    exact = True
            else:
                # Fourth-order composition of exponential midpoint steps.
                _exponential_substep(tables, 0, cells, c_outer, wq, nq, inv_pitch, z)
                _exponential_substep(tables, 1, cells, c_inner, wq, nq, inv_pitch, z)
                _exponential_substep(tables, 0, cells, c_outer, wq, nq, inv_pitch, z)
                exact = True
            if exact:
                for r in range(8):
                    new[r] = z[r]
                exact = _in_linear_regime(p, new, d1, 0.0)
        if exact:
            counts[0] += 1
        else:
            counts[1] += 1
            q1, q2, q3, q4, w1, w2, w3, w4 = y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7]
            for _ in range(n_sub):
                q1, q2, q3, q4, w1, w2, w3, w4 = _rk4(
                    p, coef, sizes, h_sub, q1, q2, q3, q4, w1, w2, w3, w4, tq, fr, d1)
            new[0], new[1], new[2], new[3] = q1, q2, q3, q4
            new[4], new[5], new[6], new[7] = w1, w2, w3, w4
        finite = True
        for r in range(8):
            if not math.isfinite(new[r]):
                finite = False
        if not finite:
            done = step
            break
        for r in range(8):
            y[r] = new[r]
        if site >= 0:
            site += 1
            if site == n_lattice:
                site = 0
        g0 = min(g0, d1 - r1 * y[0] + r2 * y[1])
        g1 = min(g1, d1 + r1 * y[0] - r3 * y[2])
        g2 = min(g2, d2 - r2 * y[1] + y[3])
        g3 = min(g3, d2 + r3 * y[2] - y[3])
        if record_every > 0 and row < n_rows and step + 1 >= first_record:
            if (step + 1 - first_record) % record_every == 0:
                f = _forces(p, coef, sizes, y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], d1)
                for r in range(8):
                    out[row, r] = y[r]
                for r in range(4):
                    out[row, 8 + r] = f[r]
                row += 1
    min_gap[0], min_gap[1], min_gap[2], min_gap[3] = g0, g1, g2, g3
    return done
