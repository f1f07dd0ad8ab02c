"""The compiled hot loop: exact steps in every contact state, events located inside steps.

The model is piecewise linear (``shared/MODEL.md``): in each combination of element
contact states it is linear with roll-periodic stiffness, and the state changes only
where a gap crosses 0 or -b (or the friction leaves its saturation). :func:`run`
advances a state by fixed steps of h; each step is

* **fast**: one tabulated step of the current contact state (:mod:`~antibacklash_ros.model.tables`):
  an extended lattice row or interpolated rolling row (constant-speed case: exact for the
  time-periodic system) that gives the state and every gap, rate and acceleration at the
  step end, or a fourth-order Magnus step where the load feeds back on the roll; then each
  gap is checked at the step end, and the cubic through the gap and its rate at both ends
  is searched for an excursion toward a boundary;
* **walked** when that check finds a crossing, or a gap within reach of a boundary: the
  step is retaken in J sub-steps with exact values at each sub-point; a crossing is
  located by Newton iteration on the exact (Taylor-evaluated, fourth-order Magnus)
  solution of the sub-step, refined on the generator of the piece up to it, the step is
  split there and continues in the new contact state; near a boundary the gap's minimum
  is found the same way (``min_gap`` is exact there);
* **band**: Runge-Kutta sub-steps where smoothed Coulomb friction is inside its tanh band
  (the only nonlinear part of the model; elsewhere the friction is a constant force).

Time is a whole number of steps, so any chunking of a run gives bit-identical results;
a step that would need tables not yet built is given back (status NEED_TABLE) and retaken
once they exist, so results never depend on which tables happen to exist. Inputs are held
over each step (zero-order hold). The system arrives as two flat arrays (fp, ip:
:mod:`~antibacklash_ros.model.packed`), generic in bodies n, elements m and inputs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from antibacklash_ros.model.packed import (
    CURVE_RECORD,
    F_BACKLASH,
    F_BODY_DAMPING,
    F_DAMP_SEP,
    F_DAMPING,
    F_FORCE_IN,
    F_INV_MASS,
    F_OFFSET_IN,
    F_PHASE,
    F_PROJ,
    F_RIGID,
    F_RIGID_GAP,
    F_SCALARS,
    F_WEIGHTS,
    I_BODY,
    I_CURVES,
    I_ERR_CURVES,
    I_ERR_IN,
    I_ERR_OF,
    I_FBLOCKS,
    I_FRIC_IN,
    I_KIND,
    I_M,
    I_N,
    I_NS,
    I_NW,
    I_ONE,
    I_SPLINE_OF,
    LOOKUP_PER_CELL,
    S_COULOMB,
    S_COULOMB_V,
    S_ERR_CYCLES,
    S_INV_PITCH,
    S_SATURATION,
)

SHAPE = (-1, -1, -1, -1)
"""Sizes (n, m, n_w, n_s) fixed at compile time, or -1 to read them from ``ip`` at run time.

This module is the generic kernel; :mod:`~antibacklash_ros.model.specialize` compiles the same
source with the sizes of a mechanism written here, so that the small loops (n bodies, m
elements) have constant trip counts that the compiler unrolls (2-3 times faster)."""

BLOCK = 4
"""K: steps of a LATTICE block (:data:`T_BLOCK`): the exact product of K tabulated steps, with
every gap's value, rate and acceleration after each of them, taken at once where all K are fast
(``benchmarks/bench_integrator.py``)."""

_FIXED_ROWS = 2 * SHAPE[0] + 3 * SHAPE[1] if SHAPE[0] >= 0 else -1
"""Extended rows (state, gaps, rates, accelerations) of a specialised kernel without a friction body."""
_FIXED_BLOCK_ROWS = 2 * SHAPE[0] + 3 * SHAPE[1] * BLOCK if SHAPE[0] >= 0 else -1
"""Rows of a block (state, then the gaps after each of its K steps) of a specialised kernel."""
_FIXED_SIZE = 2 * SHAPE[0] + SHAPE[2] + SHAPE[3] if SHAPE[0] >= 0 else -1
"""Entries of the augmented vector [q, q', x] of a specialised kernel."""

STATUS_OK = 0
STATUS_DIVERGED = 1
STATUS_NEED_TABLE = 2

COUNT_FAST, COUNT_WALKED, COUNT_BAND, COUNT_TAYLOR, COUNT_EVENTS, COUNT_SHARP = range(6)
COUNTERS = 6
"""Counters of :func:`run`: fast steps, walked steps, friction-band steps, sub-steps taken
on the Taylor-evaluated solution (no table), located events (contact changes, friction
band entries), Magnus steps walked because the stiffness varied sharply within them."""

T_MODE, T_SITES, T_ORIGIN, T_CELLS, T_SUBSTEPS, T_SPEED, T_OMEGA, T_BLOCK = range(8)
"""Table parameters (``tpar``): layout (0 LATTICE, 1 ROLLING, 2 MG4), lattice sites N, roll of
site 0 [cycles], cells G, sub-steps J, rigid speed of the constant-speed tables [m/s] (NaN for
MG4), highest natural frequency [rad/s] (interpolation margins), steps K of a block (LATTICE:
rows N .. 2N - 1 of the full table are the exact K-step products from each site; 1: none)."""
TPAR_SIZE = 8

GRAZE = 1e-8
"""A gap that may come within this of a boundary [m] is examined exactly (walked)."""

SHARPNESS = 2e-4
"""A Magnus step walks when its stiffness curvature, k'' (v h / p)^2 / k, exceeds this."""

HYSTERESIS = 1e-15
"""A gap crosses a boundary only when it goes this far past it [m]: a gap that rests on a
boundary (no torque and no preload put every mesh at 0 to rounding, 1e-22..1e-16 m) would
otherwise flip between the states at every sub-step (2.6 million located events a simulated
second, real-time factor 0.14), though their forces differ by k 1e-15 m, under 1e-6 N. The
event is then located where the gap is this far past (1e-15 m / |dz/dt| >= 1e-4 m/s: within
1e-11 s of the boundary crossing), and a gap must come back as far past the other way to
cross back."""

POSITION_ROUNDING = 64 * 2.220446049250313e-16
"""Rounding of a gap per metre of rigid travel [m/m], with a margin: the state holds absolute
angles and rack position, so a gap, a difference of terms of the size of the travel r, is known
to 6-11 eps |r| (measured resting at delta1 0 over 10 s: 1.7e-14 m at 10 m). The hysteresis of a
crossing grows by this times |r| (:func:`crossing_hysteresis`): 3.6e-13 m at 25 m of travel
(10 s at the paper's 2.5 m/s), 3.6 ns on an event at the slowest timed rate, 1e-4 m/s."""

RESTING = 1e-16
"""A gap whose path over an interval, as far as its ends' rates and curvature tell, moves by
less than this [m] (and half the rounding part of the hysteresis: the rounding of a resting gap
swings it at the mesh modes' frequency, about its amplitude a step) and stays inside its region
(with the hysteresis) by more than twice that is judged there without a search, even within
:data:`GRAZE` of a boundary: a gap resting on a boundary (to rounding) is not walked every step."""

CONSISTENCY = 1e-12
"""A contact state is reclassified from its gap only when the gap is this far outside [m]:
at a located event the gap sits on the boundary to rounding and must not flip back."""

ROOT_TIME = 1e-13
"""Events are located to this [s]."""

MAX_EVENTS_PER_STEP = 64
"""Events inside one step beyond which the rest of the step is taken without locating."""

GAUSS = math.sqrt(3.0) / 6.0

# Rows of the per-element scratch array ``g`` (8, m).
G_ZA, G_ZDA, G_ZDDA, G_ZB, G_ZDB, G_ZDDB, G_OFF, G_FORCE = range(8)
# Rows of the vector scratch array ``v`` (V_ROWS, S).
V_Z, V_Z2, V_YA, V_YB, V_YE, V_TERM, V_TERM2, V_RATE, V_DY, V_ACC, V_ACCA, V_RK = range(12)
V_EXT = 17  # V_RK .. V_RK + 4: Runge-Kutta stages and state; V_EXT: an extended row's product
V_ROWS = 18


def scratch(n: int, m: int, nx: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scratch arrays of one call: per-element rows g, vectors v, matrices (3, S, S)."""
    size = 2 * n + nx
    width = max(size, 2 * n + 3 * m + 1)
    return np.zeros((8, m)), np.zeros((V_ROWS, width)), np.zeros((3, size, size))


make_scratch = njit(cache=True)(scratch)


# Sizes ------------------------------------------------------------------------------------------

@njit(cache=True, inline='always')
def _N(ip: np.ndarray) -> int:
    return ip[I_N] if SHAPE[0] < 0 else SHAPE[0]


@njit(cache=True, inline='always')
def _M(ip: np.ndarray) -> int:
    return ip[I_M] if SHAPE[1] < 0 else SHAPE[1]


@njit(cache=True, inline='always')
def _NW(ip: np.ndarray) -> int:
    return ip[I_NW] if SHAPE[2] < 0 else SHAPE[2]


@njit(cache=True, inline='always')
def _NS(ip: np.ndarray) -> int:
    return ip[I_NS] if SHAPE[3] < 0 else SHAPE[3]


@njit(cache=True, inline='always')
def _NX(ip: np.ndarray) -> int:
    return _NW(ip) + _NS(ip)


@njit(cache=True, inline='always')
def _S(ip: np.ndarray) -> int:
    """Size of the augmented vector [q, q', x]."""
    return 2 * _N(ip) + _NX(ip)


# The packed system (model/packed.py) --------------------------------------------------------------------------------

@njit(cache=True, inline='always')
def block(ip: np.ndarray, b: int) -> int:
    """Offset in fp of block b."""
    return ip[ip[I_FBLOCKS] + b]


@njit(cache=True, error_model='numpy', inline='always')
def curve_eval(fp: np.ndarray, ip: np.ndarray, record: int, u: float) -> tuple[float, float, float]:
    """Value, d/du and d2/du2 of the periodic curve whose record starts at ip[record], at u.

    Calls nothing (see :func:`curve_value`).
    """
    if not (abs(u) < 1e300):  # NaN or inf: a diverging state; no table index may come from it
        return math.nan, math.nan, math.nan
    cells = ip[record]
    w = u - math.floor(u)
    if ip[record + 4] == 1:
        xx = w * cells
        j = int(xx)
        if j >= cells:
            j = cells - 1
        t = xx - j
        inv_width = float(cells)
    else:
        knots = ip[record + 1]
        n_lookup = LOOKUP_PER_CELL * cells
        b = int(w * n_lookup)
        if b >= n_lookup:
            b = n_lookup - 1
        j = ip[ip[record + 3] + b]
        while j + 1 < cells and fp[knots + j + 1] <= w:
            j += 1
        inv_width = 1.0 / (fp[knots + j + 1] - fp[knots + j])
        t = (w - fp[knots + j]) * inv_width
    k = ip[record + 2] + 4 * j
    c0, c1, c2, c3 = fp[k], fp[k + 1], fp[k + 2], fp[k + 3]
    value = c0 + t * (c1 + t * (c2 + t * c3))
    slope = (c1 + t * (2.0 * c2 + 3.0 * t * c3)) * inv_width
    curvature = (2.0 * c2 + 6.0 * t * c3) * inv_width * inv_width
    return value, slope, curvature


@njit(cache=True, error_model='numpy', inline='always')
def curve_value(fp: np.ndarray, ip: np.ndarray, record: int, u: float) -> float:
    """Value of the periodic curve whose record starts at ip[record], at u (the hot path).

    Calls nothing: numba counts references of the array arguments of any function that calls
    another one taking them, which costs several times the evaluation itself.
    """
    if not (abs(u) < 1e300):  # NaN or inf: a diverging state; no table index may come from it
        return math.nan
    cells = ip[record]
    w = u - math.floor(u)
    if ip[record + 4] == 1:
        xx = w * cells
        j = int(xx)
        if j >= cells:
            j = cells - 1
        t = xx - j
    else:
        knots = ip[record + 1]
        n_lookup = LOOKUP_PER_CELL * cells
        b = int(w * n_lookup)
        if b >= n_lookup:
            b = n_lookup - 1
        j = ip[ip[record + 3] + b]
        while j + 1 < cells and fp[knots + j + 1] <= w:
            j += 1
        t = (w - fp[knots + j]) / (fp[knots + j + 1] - fp[knots + j])
    k = ip[record + 2] + 4 * j
    return fp[k] + t * (fp[k + 1] + t * (fp[k + 2] + t * fp[k + 3]))


@njit(cache=True, error_model='numpy', inline='always')
def stiffness_at(fp: np.ndarray, ip: np.ndarray, e: int, u: float) -> float:
    """k_e at roll u [N/m]."""
    record = ip[I_CURVES] + CURVE_RECORD * ip[ip[I_SPLINE_OF] + e]
    return curve_value(fp, ip, record, u + fp[block(ip, F_PHASE) + e])


@njit(cache=True, error_model='numpy', inline='always')
def stiffness_curve(fp: np.ndarray, ip: np.ndarray, e: int, u: float) -> tuple[float, float, float]:
    """k_e, dk_e/du and d2k_e/du2 at roll u."""
    record = ip[I_CURVES] + CURVE_RECORD * ip[ip[I_SPLINE_OF] + e]
    return curve_eval(fp, ip, record, u + fp[block(ip, F_PHASE) + e])


@njit(cache=True, error_model='numpy')
def gap_error_at(fp: np.ndarray, ip: np.ndarray, e: int, u: float) -> float:
    """e_e at roll u [m] (0 without a gap error)."""
    j = ip[ip[I_ERR_OF] + e]
    if j < 0:
        return 0.0
    record = ip[I_ERR_CURVES] + CURVE_RECORD * j
    return curve_value(fp, ip, record, u / fp[block(ip, F_SCALARS) + S_ERR_CYCLES])


@njit(cache=True, error_model='numpy', inline='always')
def rigid_of(fp: np.ndarray, ip: np.ndarray, y: np.ndarray) -> float:
    """Rigid coordinate r = w_r . q [m] of a state."""
    n = _N(ip)
    w = block(ip, F_WEIGHTS)
    r = 0.0
    for i in range(n):
        r += fp[w + i] * y[i]
    return r


@njit(cache=True, error_model='numpy', inline='always')
def rigid_rate_of(fp: np.ndarray, ip: np.ndarray, y: np.ndarray) -> float:
    """Rigid speed dr/dt [m/s] of a state."""
    n = _N(ip)
    w = block(ip, F_WEIGHTS)
    v = 0.0
    for i in range(n):
        v += fp[w + i] * y[n + i]
    return v


@njit(cache=True, error_model='numpy', inline='always')
def inv_pitch(fp: np.ndarray, ip: np.ndarray) -> float:
    """1 / p [1/m]."""
    return fp[block(ip, F_SCALARS) + S_INV_PITCH]


@njit(cache=True, error_model='numpy')
def offsets(fp: np.ndarray, ip: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """Gap offsets D s of every element [m] for inputs x = [w, s] into ``out`` (m,).

    The gap errors are offset inputs too: the kernel holds them at their mid-step value.
    """
    m = _M(ip)
    nw = _NW(ip)
    ns = _NS(ip)
    d0 = block(ip, F_OFFSET_IN)
    for e in range(m):
        d = 0.0
        for k in range(ns):
            d += fp[d0 + e * ns + k] * x[nw + k]
        out[e] = d


@njit(cache=True, error_model='numpy', inline='always')
def classify(kind: int, z: float, b: float) -> int:
    """Contact state of an element of ``kind`` at gap z (Eq. 5 for meshes)."""
    if kind == 2:  # ElementKind.SPRING
        return 1
    if z > 0.0:
        return 1
    if kind == 0 and z <= -b:
        return 2
    return 0


@njit(cache=True, error_model='numpy')
def element_data(fp: np.ndarray, ip: np.ndarray, cs: np.ndarray, y: np.ndarray, x: np.ndarray,
                 g: np.ndarray, row: int, acc: np.ndarray) -> None:
    """Gaps, rates, accelerations (rows row, row + 1, row + 2 of g), element forces (g[G_FORCE]),
    gap offsets D s (g[G_OFF]) and body accelerations (acc) of state y.

    M q'' = -P^T F + G w - C_body q' with F_e = k_e(roll) f_e(z_e) + c_e z_e' in contact
    state ``cs`` (friction, when saturated, is a force input).
    """
    n = _N(ip)
    m = _M(ip)
    nw = _NW(ip)
    ns = _NS(ip)
    b_g = block(ip, F_FORCE_IN)
    b_bd = block(ip, F_BODY_DAMPING)
    b_p = block(ip, F_PROJ)
    b_d = block(ip, F_OFFSET_IN)
    b_c = block(ip, F_DAMPING)
    b_b = block(ip, F_BACKLASH)
    b_s = block(ip, F_DAMP_SEP)
    b_im = block(ip, F_INV_MASS)
    u = rigid_of(fp, ip, y) * inv_pitch(fp, ip)
    for i in range(n):
        a = 0.0
        for k in range(nw):
            a += fp[b_g + i * nw + k] * x[k]
        for k in range(n):
            a -= fp[b_bd + i * n + k] * y[n + k]
        acc[i] = a
    for e in range(m):
        d = 0.0
        for k in range(ns):
            d += fp[b_d + e * ns + k] * x[nw + k]
        g[G_OFF, e] = d
        zz = d
        zr = 0.0
        for i in range(n):
            p = fp[b_p + e * n + i]
            zz += p * y[i]
            zr += p * y[n + i]
        g[row, e] = zz
        g[row + 1, e] = zr
        s = cs[e]
        f = 0.0
        if s == 1:
            f = stiffness_at(fp, ip, e, u) * zz
        elif s == 2:
            f = stiffness_at(fp, ip, e, u) * (zz + fp[b_b + e])
        if s != 0 or fp[b_s + e] > 0.5:
            f += fp[b_c + e] * zr
        g[G_FORCE, e] = f
        for i in range(n):
            acc[i] -= fp[b_p + e * n + i] * f
    for i in range(n):
        acc[i] *= fp[b_im + i]
    for e in range(m):
        c = 0.0
        for i in range(n):
            c += fp[b_p + e * n + i] * acc[i]
        g[row + 2, e] = c


@njit(cache=True, error_model='numpy')
def linear_system_k(fp: np.ndarray, ip: np.ndarray, state: np.ndarray, k: np.ndarray, a_out: np.ndarray) -> None:
    """The augmented matrix [[A, B], [0, 0]] of contact ``state`` with stiffness k_e into ``a_out``.

    Shape (2n + n_x, 2n + n_x). In each contact state the force of element e is
    ``k_e (p_e . q + D_e s + b_e [back flank]) + c_e p_e . q'``; the back-flank b_e enters
    through the constant input (``I_ONE``), gap errors through their own offset inputs.
    Elements free in ``state`` get no stiffness whatever k says.
    """
    n = _N(ip)
    m = _M(ip)
    nw = _NW(ip)
    ns = _NS(ip)
    one = ip[I_ONE]
    b_g = block(ip, F_FORCE_IN)
    b_bd = block(ip, F_BODY_DAMPING)
    b_p = block(ip, F_PROJ)
    b_d = block(ip, F_OFFSET_IN)
    b_c = block(ip, F_DAMPING)
    b_b = block(ip, F_BACKLASH)
    b_s = block(ip, F_DAMP_SEP)
    b_im = block(ip, F_INV_MASS)
    size = 2 * n + nw + ns
    for i in range(size):
        for j in range(size):
            a_out[i, j] = 0.0
    for i in range(n):
        a_out[i, n + i] = 1.0
        im = fp[b_im + i]
        for kk in range(n):
            a_out[n + i, n + kk] = -fp[b_bd + i * n + kk] * im
        for kk in range(nw):
            a_out[n + i, 2 * n + kk] = fp[b_g + i * nw + kk] * im
    for e in range(m):
        s = state[e]
        k_e = k[e] if s != 0 else 0.0
        c_e = fp[b_c + e] if (s != 0 or fp[b_s + e] > 0.5) else 0.0
        for i in range(n):
            pi = fp[b_p + e * n + i] * fp[b_im + i]
            if pi == 0.0:
                continue
            for j in range(n):
                pj = fp[b_p + e * n + j]
                a_out[n + i, j] -= pi * k_e * pj
                a_out[n + i, n + j] -= pi * c_e * pj
            for kk in range(ns):
                a_out[n + i, 2 * n + nw + kk] -= pi * k_e * fp[b_d + e * ns + kk]
            if s == 2:
                a_out[n + i, 2 * n + one] -= pi * k_e * fp[b_b + e]


@njit(cache=True, error_model='numpy')
def linear_system(fp: np.ndarray, ip: np.ndarray, state: np.ndarray, u: float, a_out: np.ndarray) -> None:
    """The augmented matrix of contact ``state`` at roll u (stiffness from the curves)."""
    m = _M(ip)
    k = np.empty(m)
    for e in range(m):
        k[e] = stiffness_at(fp, ip, e, u)
    linear_system_k(fp, ip, state, k, a_out)


TAYLOR_TERMS = 14
"""Terms of the scaled Taylor series: with the state block's norm at most 1/2 the
truncation is below 0.5^15 / 15! ~ 2e-17 of the leading term."""


@njit(cache=True, error_model='numpy')
def expm_scaled(a: np.ndarray, n: int, tau: float, out: np.ndarray) -> None:
    """exp(tau a) for an augmented matrix a (rows from 2n on zero) by scaled Taylor and squaring.

    The similarity T = diag(1 for positions, 1/tau for rates, 1 for inputs) makes the
    state block of the scaled matrix dimensionless, O((omega tau)^2); it is halved until
    its norm is at most 1/2, summed to :data:`TAYLOR_TERMS` terms and squared back. Only
    the top 2n rows are computed (the input rows of the exponential are [0 | I]).
    """
    size = a.shape[0]
    rows = 2 * n
    x = np.empty((rows, size))
    for i in range(rows):
        fi = 1.0 if i < n else tau
        for j in range(size):
            fj = 1.0 / tau if (n <= j < rows) else 1.0
            x[i, j] = tau * a[i, j] * fi * fj
    norm = 0.0
    for i in range(rows):
        row = 0.0
        for j in range(rows):
            row += abs(x[i, j])
        norm = max(norm, row)
    squarings = 0
    while norm > 0.5:
        norm *= 0.5
        squarings += 1
    scale = 0.5 ** squarings
    for i in range(rows):
        for j in range(size):
            x[i, j] *= scale
    res = np.zeros((rows, size))
    term = np.empty((rows, size))
    nxt = np.empty((rows, size))
    for i in range(rows):
        res[i, i] = 1.0
        for j in range(size):
            term[i, j] = x[i, j]
            res[i, j] += x[i, j]
    for k in range(2, TAYLOR_TERMS + 1):
        inv = 1.0 / k
        for i in range(rows):
            for j in range(size):
                acc = 0.0
                for q in range(rows):
                    acc += term[i, q] * x[q, j]
                nxt[i, j] = acc * inv
        for i in range(rows):
            for j in range(size):
                term[i, j] = nxt[i, j]
                res[i, j] += nxt[i, j]
    for _ in range(squarings):
        # [R | S] [R | S] with input rows [0 | I]: [R R | R S + S]
        for i in range(rows):
            for j in range(size):
                acc = res[i, j] if j >= rows else 0.0
                for q in range(rows):
                    acc += res[i, q] * res[q, j]
                nxt[i, j] = acc
        for i in range(rows):
            for j in range(size):
                res[i, j] = nxt[i, j]
    for i in range(size):
        for j in range(size):
            if i < rows:
                fi = 1.0 if i < n else 1.0 / tau
                fj = tau if (n <= j < rows) else 1.0
                out[i, j] = res[i, j] * fi * fj
            else:
                out[i, j] = 1.0 if i == j else 0.0



# Small linear algebra ----------------------------------------------------------------------------

@njit(cache=True, error_model='numpy', fastmath={'contract'}, inline='always')
def apply_row(row: np.ndarray, z: np.ndarray, rows: int, size: int, out: np.ndarray) -> None:
    """out[:rows] <- M z for a tabulated row M (rows x size, column by column).

    Each entry is summed over the columns in order, one fused multiply-add per column, in both
    forms below, so they give the same bits. With the sizes fixed (a specialised kernel, the
    extended rows without a friction body) the loops are unrolled and each row is kept in a
    register; with sizes read at run time the rows are swept column by column instead (the
    compiler vectorises that one and not the other: ``benchmarks/bench_integrator.py``).
    """
    if _FIXED_ROWS > 0 and size == _FIXED_SIZE and rows == _FIXED_ROWS:
        for r in range(_FIXED_ROWS):
            acc = 0.0
            for c in range(_FIXED_SIZE):
                acc += row[c * _FIXED_ROWS + r] * z[c]
            out[r] = acc
        return
    if _FIXED_BLOCK_ROWS > 0 and size == _FIXED_SIZE and rows == _FIXED_BLOCK_ROWS:
        for r in range(_FIXED_BLOCK_ROWS):
            acc = 0.0
            for c in range(_FIXED_SIZE):
                acc += row[c * _FIXED_BLOCK_ROWS + r] * z[c]
            out[r] = acc
        return
    for r in range(rows):
        out[r] = 0.0
    for c in range(size):
        zc = z[c]
        k = c * rows
        for r in range(rows):
            out[r] += row[k + r] * zc


@njit(cache=True, error_model='numpy', fastmath={'contract'}, inline='always')
def apply_blend(lo: np.ndarray, hi: np.ndarray, a: float, z: np.ndarray, rows: int, size: int,
                out: np.ndarray) -> None:
    """out[:rows] <- ((1 - a) lo + a hi) z: a row interpolated between two tabulated rolls (summed
    as in :func:`apply_row`)."""
    if _FIXED_ROWS > 0 and rows == _FIXED_ROWS and size == _FIXED_SIZE:
        for r in range(_FIXED_ROWS):
            acc = 0.0
            for c in range(_FIXED_SIZE):
                k = c * _FIXED_ROWS + r
                acc += (lo[k] + a * (hi[k] - lo[k])) * z[c]
            out[r] = acc
        return
    for r in range(rows):
        out[r] = 0.0
    for c in range(size):
        zc = z[c]
        k = c * rows
        for r in range(rows):
            out[r] += (lo[k + r] + a * (hi[k + r] - lo[k + r])) * zc


@njit(cache=True, error_model='numpy', inline='always')
def _load(fp: np.ndarray, ip: np.ndarray, y: np.ndarray, x: np.ndarray, z: np.ndarray, rigid: float) -> None:
    """z <- [y with the rigid displacement n r taken out of the positions, x]."""
    n = _N(ip)
    b_n = block(ip, F_RIGID)
    for i in range(n):
        z[i] = y[i] - fp[b_n + i] * rigid
        z[n + i] = y[n + i]
    for k in range(_NX(ip)):
        z[2 * n + k] = x[k]


@njit(cache=True, error_model='numpy', inline='always')
def _stop_engaged(ip: np.ndarray, cs: np.ndarray) -> bool:
    """A rigid displacement deforms an engaged end stop: then it cannot be taken out."""
    kinds = ip[I_KIND]
    for e in range(_M(ip)):
        if ip[kinds + e] == 1 and cs[e] != 0:
            return True
    return False


@njit(cache=True, error_model='numpy', inline='always')
def _code(ip: np.ndarray, cs: np.ndarray) -> int:
    code = 0
    for e in range(_M(ip) - 1, -1, -1):
        code = code * 3 + cs[e]
    return code


@njit(cache=True, error_model='numpy', inline='always')
def _rigid_acceleration(fp: np.ndarray, ip: np.ndarray, acc: np.ndarray) -> float:
    w = block(ip, F_WEIGHTS)
    a = 0.0
    for i in range(_N(ip)):
        a += fp[w + i] * acc[i]
    return a


# Gaps and their checks ---------------------------------------------------------------------------

@njit(cache=True, error_model='numpy', inline='always')
def _bounds(kind: int, s: int, b: float) -> tuple[float, float]:
    """(lower, upper) boundary of a region: the gap stays > lower and <= upper."""
    if kind == 2:
        return -math.inf, math.inf
    if s == 1:
        return 0.0, math.inf
    if s == 2:
        return -math.inf, -b
    if kind == 0:
        return -b, 0.0
    return -math.inf, 0.0


@njit(cache=True, error_model='numpy', inline='always')
def _outside(kind: int, s: int, z: float, b: float) -> float:
    """How far gap z lies outside the region of state s [m] (<= 0 inside)."""
    lower, upper = _bounds(kind, s, b)
    return max(lower - z, z - upper)


@njit(cache=True, error_model='numpy', inline='always')
def hermite_minimum(da: float, dda: float, db: float, ddb: float, dt: float) -> tuple[float, float]:
    """Interior minimum (time, value) of the cubic Hermite of d on [0, dt]; (-1, inf) if none."""
    a0 = dda
    a1 = 6.0 * (db - da) / dt - 4.0 * dda - 2.0 * ddb
    a2 = -6.0 * (db - da) / dt + 3.0 * dda + 3.0 * ddb
    best_s, best_v = -1.0, math.inf
    r0 = r1 = -1.0
    count = 0
    if abs(a2) < 1e-300:
        if a1 != 0.0:
            r0 = -a0 / a1
            count = 1
    else:
        disc = a1 * a1 - 4.0 * a2 * a0
        if disc >= 0.0:
            sq = math.sqrt(disc)
            q = -0.5 * (a1 + math.copysign(sq, a1))
            if q != 0.0:
                r0 = q / a2
                r1 = a0 / q
                count = 2
            else:
                r0 = 0.0
                count = 1
    for i in range(count):
        s = r0 if i == 0 else r1
        if 0.0 < s < 1.0 and 2.0 * a2 * s + a1 > 0.0:
            s2 = s * s
            s3 = s2 * s
            v = (2 * s3 - 3 * s2 + 1) * da + (s3 - 2 * s2 + s) * dt * dda + (-2 * s3 + 3 * s2) * db \
                + (s3 - s2) * dt * ddb
            if v < best_v:
                best_s, best_v = s * dt, v
    return best_s, best_v


CHECK_OK, CHECK_CROSS, CHECK_NEAR = 0, 1, 2


@njit(cache=True, error_model='numpy', inline='always')
def crossing_hysteresis(r: float) -> float:
    """How far past a boundary a gap must go to cross it at rigid travel r [m]
    (:data:`HYSTERESIS` and the gaps' rounding, :data:`POSITION_ROUNDING`)."""
    return HYSTERESIS + POSITION_ROUNDING * abs(r)


@njit(cache=True, error_model='numpy', inline='always')
def check_interval(kind: int, s: int, b: float, za: float, zda: float, zdda: float, zb: float,
                   zdb: float, zddb: float, dt: float, omega: float, hyst: float) -> tuple[int, float]:
    """Whether an element left its region over an interval of dt, or may have come near a boundary.

    A gap whose curvature could not bring it within :data:`GRAZE` of a boundary is fine; else
    the cubic Hermite through the ends is searched for its minimum distance, with the cubic's
    error bound (dt^4 / 384 |z''''|, |z''''| <= omega^2 |z''|) as margin.

    Returns:
        (CHECK_OK | CHECK_CROSS | CHECK_NEAR, the mesh gap's smallest value over the
        interval as far as the ends and the cubic tell [m]; inf for other kinds).
    """
    if kind == 2:
        return CHECK_OK, math.inf
    lower, upper = _bounds(kind, s, b)
    lower, upper = lower - hyst, upper + hyst  # a crossing goes this far past (crossing_hysteresis)
    result = CHECK_OK
    if zb <= lower or zb >= upper:
        result = CHECK_CROSS
    zdd_max = max(abs(zdda), abs(zddb))
    reach = 0.25 * dt * dt * zdd_max  # twice the dip a bounded curvature allows
    margin = dt ** 4 / 384.0 * omega * omega * 2.0 * zdd_max + 1e-15 * (abs(za) + abs(zb)) + 1e-18
    if result == CHECK_OK:
        # resting: the gap barely moves over the interval and stays well inside its region
        motion = max(abs(zda), abs(zdb)) * dt + reach + margin
        if motion <= RESTING + 0.5 * (hyst - HYSTERESIS) and \
                min(za - lower, zb - lower, upper - za, upper - zb) > 2.0 * motion:
            lowest = min(za, zb) if kind == 0 else math.inf
            return CHECK_OK, lowest
    if result == CHECK_OK and lower > -math.inf:
        da, db = za - lower, zb - lower
        if min(da, db) <= reach + GRAZE:
            t, v = hermite_minimum(da, zda, db, zdb, dt)
            lo = min(da, db) if t < 0.0 else v
            if lo <= margin + GRAZE:
                result = CHECK_NEAR
    if result == CHECK_OK and upper < math.inf:
        da, db = upper - za, upper - zb
        if min(da, db) <= reach + GRAZE:
            t, v = hermite_minimum(da, -zda, db, -zdb, dt)
            lo = min(da, db) if t < 0.0 else v
            if lo <= margin + GRAZE:
                result = CHECK_NEAR
    lowest = math.inf
    if kind == 0:
        lowest = min(za, zb)
        if lowest <= reach + GRAZE or s != 1:
            t, v = hermite_minimum(za, zda, zb, zdb, dt)
            if t >= 0.0:
                lowest = min(lowest, v)
    return result, lowest


# The exact solution of a frozen interval, anywhere inside it --------------------------------------

@njit(cache=True, error_model='numpy')
def interval_system(fp: np.ndarray, ip: np.ndarray, cs: np.ndarray, u_a: float, u_b: float, dt: float,
                    mats: np.ndarray) -> None:
    """The interval's effective system into mats[0]: the fourth-order Magnus generator.

    ``Omega / dt = (A1 + A2) / 2 + sqrt(3) / 12 dt [A2, A1]`` with A at the Gauss points of
    the roll's path from u_a to u_b: its exponential matches the tabulated steps at the
    interval's end to O(dt^5), so events located on it agree with the tables.
    """
    amat = mats[0]
    a1 = mats[1]
    a2 = mats[2]
    size = _S(ip)
    linear_system(fp, ip, cs, u_a + (0.5 - GAUSS) * (u_b - u_a), a1)
    if u_b == u_a:
        for i in range(size):
            for j in range(size):
                amat[i, j] = a1[i, j]
        return
    linear_system(fp, ip, cs, u_a + (0.5 + GAUSS) * (u_b - u_a), a2)
    c = math.sqrt(3.0) / 12.0 * dt
    rows = 2 * _N(ip)
    for i in range(size):
        for j in range(size):
            comm = 0.0
            if i < rows:
                for q in range(rows):
                    comm += a2[i, q] * a1[q, j] - a1[i, q] * a2[q, j]
            amat[i, j] = 0.5 * (a1[i, j] + a2[i, j]) + c * comm


@njit(cache=True, error_model='numpy')
def taylor(ip: np.ndarray, amat: np.ndarray, y: np.ndarray, x: np.ndarray, dt: float, out: np.ndarray,
           rate: np.ndarray, term: np.ndarray, nxt: np.ndarray) -> None:
    """out <- y(dt) and rate <- y'(dt) of y' = A y + B x (amat), by its Taylor series.

    Terms are added until they fall below 1e-21 (positions) and 1e-21 / dt (rates), or 40.
    """
    n = _N(ip)
    rows = 2 * n
    nx = _NX(ip)
    size = rows + nx
    for i in range(rows):
        term[i] = y[i]
        out[i] = y[i]
        rate[i] = 0.0
    for k in range(nx):
        term[rows + k] = x[k]
    for k in range(1, 41):
        for i in range(rows):
            acc = 0.0
            for j in range(size):
                acc += amat[i, j] * term[j]
            nxt[i] = acc
        # nxt = dt^(k-1)/(k-1)! A^k y: a term of the rate; the next position term is nxt dt / k
        done = True
        for i in range(rows):
            rate[i] += nxt[i]
            term[i] = nxt[i] * dt / k
            out[i] += term[i]
            tol = 1e-21 if i < n else 1e-21 / dt
            if abs(term[i]) > tol:
                done = False
        for kk in range(nx):
            term[rows + kk] = 0.0
        if done:
            break


@njit(cache=True, error_model='numpy', inline='always')
def quintic(z0: float, d0: float, a0: float, z1: float, d1: float, a1: float,
            dt: float) -> tuple[float, float, float, float, float, float]:
    """Coefficients (in t / dt) of the quintic Hermite through value, rate and acceleration at both ends.

    Its error is at most dt^6 / 46080 |z^(6)| (about 1e-10 of the gap's oscillation over a
    sub-step at the highest natural frequency): exact for locating events to the picosecond.
    """
    d = z1 - z0
    v0 = d0 * dt
    v1 = d1 * dt
    w0 = a0 * dt * dt
    w1 = a1 * dt * dt
    return (z0, v0, 0.5 * w0, 10.0 * d - 6.0 * v0 - 4.0 * v1 - 1.5 * w0 + 0.5 * w1,
            -15.0 * d + 8.0 * v0 + 7.0 * v1 + 1.5 * w0 - w1, 6.0 * d - 3.0 * v0 - 3.0 * v1 - 0.5 * w0 + 0.5 * w1)


@njit(cache=True, error_model='numpy', inline='always')
def _poly(c: tuple[float, float, float, float, float, float], s: float) -> tuple[float, float, float]:
    """Value and first two derivatives (per unit s) of the quintic at s."""
    c0, c1, c2, c3, c4, c5 = c
    p = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
    d = c1 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)))
    dd = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5))
    return p, d, dd


QUINTIC_PROBES = 16
"""Points at which a quintic is sampled to bracket its first root or its minimum."""


@njit(cache=True, error_model='numpy')
def quintic_first_root(c: tuple[float, float, float, float, float, float], sign: float,
                       boundary: float) -> float:
    """First s in (0, 1] where sign (p(s) - boundary) <= 0 (Newton inside a bracket); -1 if none."""
    prev = sign * (c[0] - boundary)
    lo = 0.0
    hi = -1.0
    for k in range(1, QUINTIC_PROBES + 1):
        s = k / QUINTIC_PROBES
        g = sign * (_poly(c, s)[0] - boundary)
        if g <= 0.0:
            hi = s
            break
        prev = g
        lo = s
    if hi < 0.0:
        return -1.0
    a, b = lo, hi
    s = a + (b - a) * prev / (prev - sign * (_poly(c, hi)[0] - boundary)) if prev > 0.0 else a
    for _ in range(50):
        p, d, _ = _poly(c, s)
        g = sign * (p - boundary)
        if g > 0.0:
            a = s
        else:
            b = s
        gd = sign * d
        s_new = s - g / gd if gd != 0.0 else 0.5 * (a + b)
        if not (a <= s_new <= b):
            s_new = 0.5 * (a + b)
        if abs(s_new - s) < 1e-15 or b - a < 1e-15:
            return s_new
        s = s_new
    return s


@njit(cache=True, error_model='numpy')
def quintic_minimum(c: tuple[float, float, float, float, float, float]) -> tuple[float, float]:
    """(s, value) of the quintic's smallest value on [0, 1] (probes, then Newton on the rate)."""
    best_s, best = 0.0, c[0]
    for k in range(1, QUINTIC_PROBES + 1):
        s = k / QUINTIC_PROBES
        p = _poly(c, s)[0]
        if p < best:
            best_s, best = s, p
    s = best_s
    for _ in range(30):
        _, d, dd = _poly(c, s)
        if dd <= 0.0:
            break
        s_new = min(max(s - d / dd, 0.0), 1.0)
        if abs(s_new - s) < 1e-15:
            s = s_new
            break
        s = s_new
    p = _poly(c, s)[0]
    if p < best:
        return s, p
    return best_s, best


@njit(cache=True, error_model='numpy', inline='always')
def assemble(fp: np.ndarray, ip: np.ndarray, gen: np.ndarray, cs: np.ndarray, u_a: float, u_b: float,
             dt: float, amat: np.ndarray) -> None:
    """The fourth-order Magnus generator of an interval from a state's tabulated parts.

    ``Omega / dt = A_c + sum_e kbar_e E_e + sum_e (mu_e / dt) [A_c, E_e]`` with kbar the mean
    of the Gauss-point stiffness and ``mu_e = sqrt(3) / 12 dt^2 (k_e(t1) - k_e(t2))`` on the
    roll's path from u_a to u_b (generator_parts). Into amat (S x S, input rows 0).
    """
    n = _N(ip)
    m = _M(ip)
    rows = 2 * n
    size = _S(ip)
    block_size = rows * size
    u1 = u_a + (0.5 - GAUSS) * (u_b - u_a)
    u2 = u_a + (0.5 + GAUSS) * (u_b - u_a)
    c_mu = math.sqrt(3.0) / 12.0 * dt
    for i in range(rows):
        for j in range(size):
            amat[i, j] = gen[i * size + j]
    for i in range(rows, size):
        for j in range(size):
            amat[i, j] = 0.0
    for e in range(m):
        if cs[e] == 0:
            continue
        k1 = stiffness_at(fp, ip, e, u1)
        k2 = stiffness_at(fp, ip, e, u2)
        kbar = 0.5 * (k1 + k2)
        mu = c_mu * (k1 - k2)
        be = (1 + e) * block_size
        bg = (1 + m + e) * block_size
        for i in range(rows):
            for j in range(size):
                amat[i, j] += kbar * gen[be + i * size + j] + mu * gen[bg + i * size + j]


# Tabulated steps ---------------------------------------------------------------------------------

@njit(cache=True, error_model='numpy', inline='always')
def _cell(u: float, cells: int) -> tuple[int, float]:
    if not math.isfinite(u):
        return 0, math.nan
    s = (u - math.floor(u)) * cells
    j = int(s)
    if j >= cells:
        j = cells - 1
    return j, s - j


@njit(cache=True, error_model='numpy')
def magnus_step(fp: np.ndarray, ip: np.ndarray, lo: np.ndarray, hi: np.ndarray, f: float, gen: np.ndarray,
                cs: np.ndarray, y: np.ndarray, x: np.ndarray, dt: float, rigid: float, removed: float,
                speed: float, accel: float, g: np.ndarray, v: np.ndarray, out: np.ndarray) -> float:
    """Fourth-order Magnus step of dt: H (I + Y) H, H the frozen half step at the mid roll.

    ``Omega = dt A(u_m) + Y`` with ``Y = sum_e [(kbar_e - k_e(u_m)) dt E_e + mu_e [A, E_e]]``,
    E_e the derivative of A with respect to k_e, kbar the mean of k over the step and
    ``mu_e = sqrt(3) / 12 dt^2 (k_e(t1) - k_e(t2))`` at the Gauss points, from the stiffness
    and its derivatives at the mid roll; ``exp(Omega) ~ H (I + Y) H``. ``lo``, ``hi``, ``f``:
    the table rows around the mid roll; ``gen`` the state's generator parts (its damping block
    gives [A, E_e] applied to a vector); ``rigid`` the rigid coordinate r [m] (the roll), of
    which ``removed`` is taken out of the positions for the products (0 with a stop engaged).
    Returns the stiffness curvature over the step relative to the stiffness (a walk is taken
    above :data:`SHARPNESS`).
    """
    n = _N(ip)
    m = _M(ip)
    rows = 2 * n
    size = _S(ip)
    ipt = inv_pitch(fp, ip)
    b_p = block(ip, F_PROJ)
    b_im = block(ip, F_INV_MASS)
    b_b = block(ip, F_BACKLASH)
    b_n = block(ip, F_RIGID)
    z = v[V_Z]
    z2 = v[V_Z2]
    dy = v[V_DY]
    ve = v[V_ACC]
    du = speed * dt * ipt  # roll advance over the step
    um = (rigid + speed * 0.5 * dt + accel * dt * dt / 8.0) * ipt
    _load(fp, ip, y, x, z, removed)
    for r in range(rows):
        z2[r] = 0.0
    for c in range(size):  # H z with H blended once per entry
        zc = z[c]
        k0 = c * rows
        for r in range(rows):
            z2[r] += (lo[k0 + r] + f * (hi[k0 + r] - lo[k0 + r])) * zc
    for i in range(rows):
        z[i] = z2[i]
        dy[i] = 0.0
    sharp = 0.0
    c_mu = math.sqrt(3.0) / 12.0 * dt * dt
    for e in range(m):
        s = cs[e]
        if s == 0:
            continue
        k, dk, ddk = stiffness_curve(fp, ip, e, um)
        if dk == 0.0 and ddk == 0.0:
            continue
        dkbar = ddk * du * du / 24.0  # mean of k over the step minus k at its middle
        mu = -c_mu * dk * du / math.sqrt(3.0)  # k(t1) - k(t2) = -dk du / sqrt(3)
        if k > 0.0:
            sharp = max(sharp, abs(ddk) * du * du / k)
        zeta = g[G_OFF, e]
        if s == 2:
            zeta += fp[b_b + e]
        zd = 0.0
        for i in range(n):
            p = fp[b_p + e * n + i]
            zeta += p * (z[i] + fp[b_n + i] * removed)
            zd += p * z[n + i]
        for i in range(n):
            ve[i] = -fp[b_p + e * n + i] * zeta * fp[b_im + i]  # E_e z, velocity rows
        for i in range(n):
            dv = 0.0  # damping block of A on ve: [A, E_e] z = [ve; A_vv ve + M^-1 p_e zd]
            for k2 in range(n):
                dv += gen[(n + i) * size + n + k2] * ve[k2]
            dy[i] += mu * ve[i]
            dy[n + i] += dkbar * dt * ve[i] + mu * (dv + fp[b_p + e * n + i] * zd * fp[b_im + i])
    for i in range(rows):
        z[i] += dy[i]
    for r in range(rows):
        out[r] = 0.0
    for c in range(size):
        zc = z[c]
        k0 = c * rows
        for r in range(rows):
            out[r] += (lo[k0 + r] + f * (hi[k0 + r] - lo[k0 + r])) * zc
    for i in range(n):
        out[i] += fp[b_n + i] * removed
    return sharp


@njit(cache=True, error_model='numpy')
def _has_break(breaks: np.ndarray, u0: float, u1: float) -> bool:
    if breaks.size == 0 or u0 == u1:
        return False
    lo, hi = (u0, u1) if u1 > u0 else (u1, u0)
    for cycle in range(int(math.floor(lo)), int(math.floor(hi)) + 1):
        for b in breaks:
            if lo < cycle + b < hi:
                return True
    return False


@njit(cache=True, error_model='numpy')
def _first_break_time(breaks: np.ndarray, r: float, v: float, a: float, ip_: float, dt: float) -> float:
    """Earliest time in (0, dt) at which the roll crosses a stiffness break; dt if none."""
    best = dt
    if breaks.size == 0:
        return best
    u0 = r * ip_
    u1 = (r + v * dt + 0.5 * a * dt * dt) * ip_
    lo, hi = (u0, u1) if u1 > u0 else (u1, u0)
    for cycle in range(int(math.floor(lo)), int(math.floor(hi)) + 1):
        for b in breaks:
            ub = cycle + b
            if lo < ub < hi:
                target = ub / ip_ - r
                if abs(a) * dt < 1e-12 * (abs(v) + 1e-300):
                    t = target / v
                else:
                    disc = v * v + 2.0 * a * target
                    if disc < 0.0:
                        continue
                    sq = math.sqrt(disc)
                    ta = (-v + sq) / a
                    tb = (-v - sq) / a
                    t = dt
                    if 0.0 < ta < dt:
                        t = ta
                    if 0.0 < tb < t:
                        t = tb
                if 0.0 < t < best:
                    best = t
    return best


# The walk: a step retaken in sub-steps with events located ---------------------------------------

@njit(cache=True, error_model='numpy')
def _log_event(log: np.ndarray, t: float, element: int, state: int) -> None:
    """Append (time [s], element (-1: friction band), new state) to the event log (row 0: count)."""
    k = int(log[0, 0])
    if k + 1 < log.shape[0]:
        log[k + 1, 0] = t
        log[k + 1, 1] = element
        log[k + 1, 2] = state
        log[0, 0] = k + 1


@njit(cache=True, error_model='numpy', inline='always')
def _transition(kind: int, s: int, boundary_is_lower: bool) -> int:
    """The contact state entered when a gap crosses a boundary of state s."""
    if kind == 0:
        if s == 1 or s == 2:
            return 0
        return 2 if boundary_is_lower else 1
    return 0 if s == 1 else 1


@njit(cache=True, error_model='numpy', inline='always')
def _unpack_extended(fp: np.ndarray, ip: np.ndarray, ext: np.ndarray, removed: float, y: np.ndarray,
                     g: np.ndarray, end: bool) -> float:
    """Split an extended row's product into the state y and the gap rows of g; returns the
    acceleration of the friction's body (0 without friction)."""
    n = _N(ip)
    m = _M(ip)
    rows = 2 * n
    b_n = block(ip, F_RIGID)
    b_pn = block(ip, F_RIGID_GAP)
    r0 = G_ZB if end else G_ZA
    for i in range(n):
        y[i] = ext[i] + fp[b_n + i] * removed
        y[n + i] = ext[n + i]
    for e in range(m):
        g[r0, e] = ext[rows + e] + fp[b_pn + e] * removed
        g[r0 + 1, e] = ext[rows + m + e]
        g[r0 + 2, e] = ext[rows + 2 * m + e]
    if ip[I_BODY] >= 0:
        return ext[rows + 3 * m]
    return 0.0


@njit(cache=True, error_model='numpy')
def walk(fp: np.ndarray, ip: np.ndarray, tpar: np.ndarray, slot_of: np.ndarray, fine: np.ndarray,
         gen: np.ndarray, breaks: np.ndarray, cs: np.ndarray, y: np.ndarray, x: np.ndarray, h: float, site: int,
         u_start: float, g: np.ndarray, v: np.ndarray, mats: np.ndarray, min_gap: np.ndarray,
         counts: np.ndarray, t_step: float, log: np.ndarray) -> tuple[int, float, int]:
    """Retake a step in J sub-steps, locating every contact change; y and cs are updated in place.

    Each sub-step is a tabulated one (with the state's gaps, rates and accelerations at its
    end) or, after an event, the Taylor-evaluated solution of its fourth-order Magnus
    generator. Gaps are located on the quintic Hermite through value, rate and acceleration
    at the sub-step's ends; the state at an event is the Taylor solution of the generator of
    the piece up to it (fourth order: a piece's own generator, not the sub-step's).

    Returns:
        (code, t, need): ``code`` 0 when the step was completed, 1 when the friction entered
        its band at time t (the caller finishes the step with Runge-Kutta sub-steps), 2 when
        a contact state entered has no tables yet (``need``; the caller restores y and cs).
    """
    n = _N(ip)
    m = _M(ip)
    rows = 2 * n
    size = _S(ip)
    mode = int(tpar[T_MODE])
    cells = int(tpar[T_CELLS])
    J = int(tpar[T_SUBSTEPS])
    omega = tpar[T_OMEGA]
    v_speed = tpar[T_SPEED]
    tabulated = mode != 2
    tau = h / J
    ipt = inv_pitch(fp, ip)
    kinds = ip[I_KIND]
    b_b = block(ip, F_BACKLASH)
    body = ip[I_BODY]
    sc = block(ip, F_SCALARS)
    band_limit = fp[sc + S_SATURATION]
    fric_sign = 0.0
    if body >= 0:
        fric_sign = 1.0 if y[n + body] > 0.0 else -1.0
    ext_rows = 2 * n + 3 * m + (1 if body >= 0 else 0)
    ext = v[V_EXT]
    amat = mats[0]
    ya, yb, ye, rate = v[V_YA], v[V_YB], v[V_YE], v[V_RATE]
    term, nxt = v[V_TERM], v[V_TERM2]
    z = v[V_Z]
    acc_a = v[V_ACCA]
    t = 0.0
    j = 0
    aligned = True
    events = 0
    for i in range(rows):
        ya[i] = y[i]
    element_data(fp, ip, cs, ya, x, g, G_ZA, acc_a)
    vd_a = acc_a[body] if body >= 0 else 0.0
    while j < J:
        t_end = (j + 1) * tau
        dt = t_end - t
        slot = slot_of[_code(ip, cs)]
        r = rigid_of(fp, ip, ya)
        hyst = crossing_hysteresis(r)
        vr = rigid_rate_of(fp, ip, ya)
        ar = 0.0 if tabulated else _rigid_acceleration(fp, ip, acc_a)
        u_a = r * ipt
        u_b = (r + vr * dt + 0.5 * ar * dt * dt) * ipt
        aligned_piece = aligned
        if _has_break(breaks, u_a, u_b):
            tbk = _first_break_time(breaks, r, vr, ar, ipt, dt)
            if tbk < dt:  # take the piece up to the break
                t_end = t + tbk
                dt = tbk
                u_b = (r + vr * dt + 0.5 * ar * dt * dt) * ipt
                aligned_piece = False
        if slot < 0:
            # no tables for this contact state yet: give the step back (see the module docstring)
            return 2, t, _code(ip, cs)
        rig = r if not _stop_engaged(ip, cs) else 0.0
        have_generator = False
        vd_b = 0.0
        if aligned_piece and tabulated:
            _load(fp, ip, ya, x, z, rig)
            if mode == 0:  # LATTICE: the exact sub-step of this site
                apply_row(fine[slot, site * J + j], z, ext_rows, size, ext)
            else:  # ROLLING: the sub-step from its start roll on a constant-speed roll
                cj, f = _cell(u_start + j * v_speed * tau * ipt, cells)
                apply_blend(fine[slot, cj], fine[slot, cj + 1], f, z, ext_rows, size, ext)
            vd_b = _unpack_extended(fp, ip, ext, rig, yb, g, True)
        elif aligned_piece:  # MG4 sub-step
            um = (r + 0.5 * vr * dt + ar * dt * dt / 8.0) * ipt
            cj, f = _cell(um, cells)
            magnus_step(fp, ip, fine[slot, cj], fine[slot, cj + 1], f, gen[slot], cs, ya, x, dt, r, rig, vr,
                        ar, g, v, yb)
            element_data(fp, ip, cs, yb, x, g, G_ZB, v[V_ACC])
            vd_b = v[V_ACC, body] if body >= 0 else 0.0
        else:
            counts[COUNT_TAYLOR] += 1
            assemble(fp, ip, gen[slot], cs, u_a, u_b, dt, amat)
            have_generator = True
            taylor(ip, amat, ya, x, dt, yb, rate, term, nxt)
            element_data(fp, ip, cs, yb, x, g, G_ZB, v[V_ACC])
            vd_b = v[V_ACC, body] if body >= 0 else 0.0
        # Check every element; find the earliest event.
        first = -1
        t_first = dt
        first_lower = True
        for e in range(m):
            kind = ip[kinds + e]
            bl = fp[b_b + e]
            res, lowest = check_interval(kind, cs[e], bl, g[G_ZA, e], g[G_ZDA, e], g[G_ZDDA, e], g[G_ZB, e],
                                         g[G_ZDB, e], g[G_ZDDB, e], dt, omega, hyst)
            if res == CHECK_OK:
                if lowest < min_gap[e]:
                    min_gap[e] = lowest
                continue
            c = quintic(g[G_ZA, e], g[G_ZDA, e], g[G_ZDDA, e], g[G_ZB, e], g[G_ZDB, e], g[G_ZDDB, e], dt)
            if kind == 0:
                smin, zmin = quintic_minimum(c)
                if zmin < min_gap[e]:
                    min_gap[e] = zmin
            lower, upper = _bounds(kind, cs[e], bl)
            for side in range(2):
                bnd = lower - hyst if side == 0 else upper + hyst
                if not (-math.inf < bnd < math.inf):
                    continue
                sroot = quintic_first_root(c, 1.0 if side == 0 else -1.0, bnd)
                if sroot < 0.0:
                    continue
                te = sroot * dt
                if first == -1 or te < t_first:
                    first, t_first, first_lower = e, te, side == 0
        # Friction band entry: the body's rate against +-v_sat (a pseudo-element).
        band_entry = False
        if body >= 0:
            va = ya[n + body] * fric_sign - band_limit
            vb = yb[n + body] * fric_sign - band_limit
            t_b = dt
            if vb > 0.0:
                ts, vs = hermite_minimum(va, vd_a * fric_sign, vb, vd_b * fric_sign, dt)
                if ts > 0.0 and vs <= 0.0:
                    t_b = ts  # dips into the band inside: the crossing is before ts
            if vb <= 0.0 or t_b < dt:
                if not have_generator:
                    assemble(fp, ip, gen[slot], cs, u_a, u_b, dt, amat)
                    have_generator = True
                a_, b_ = 0.0, t_b
                for _ in range(80):
                    mid = 0.5 * (a_ + b_)
                    taylor(ip, amat, ya, x, mid, ye, rate, term, nxt)
                    if ye[n + body] * fric_sign - band_limit > 0.0:
                        a_ = mid
                    else:
                        b_ = mid
                    if b_ - a_ < ROOT_TIME:
                        break
                if first == -1 or b_ < t_first:
                    t_first = b_
                    first = -2
                    band_entry = True
        if first != -1:
            events += 1
            counts[COUNT_EVENTS] += 1
            # The state at the event: the piece [0, t_first] on its own generator.
            u_e = (r + vr * t_first + 0.5 * ar * t_first * t_first) * ipt
            assemble(fp, ip, gen[slot], cs, u_a, u_e, t_first, amat)
            taylor(ip, amat, ya, x, t_first, ye, rate, term, nxt)
            for i in range(rows):
                ya[i] = ye[i]
            t = t + t_first
            if band_entry:
                for i in range(rows):
                    y[i] = ya[i]
                _log_event(log, t_step + t, -1, 0)
                return 1, t, 0
            cs[first] = _transition(ip[kinds + first], cs[first], first_lower)
            _log_event(log, t_step + t, first, cs[first])
            aligned = False
            element_data(fp, ip, cs, ya, x, g, G_ZA, acc_a)
            vd_a = acc_a[body] if body >= 0 else 0.0
            if events > MAX_EVENTS_PER_STEP:
                # chattering: finish the step without locating (judged at sub-step ends)
                while t < h:
                    dt2 = min(tau, h - t)
                    ra = rigid_of(fp, ip, ya)
                    s2 = slot_of[_code(ip, cs)]
                    if s2 < 0:
                        interval_system(fp, ip, cs, ra * ipt, (ra + dt2 * rigid_rate_of(fp, ip, ya)) * ipt,
                                        dt2, mats)
                    else:
                        assemble(fp, ip, gen[s2], cs, ra * ipt, (ra + dt2 * rigid_rate_of(fp, ip, ya)) * ipt,
                                 dt2, amat)
                    taylor(ip, amat, ya, x, dt2, yb, rate, term, nxt)
                    element_data(fp, ip, cs, yb, x, g, G_ZB, v[V_ACC])
                    for e in range(m):
                        cs[e] = classify(ip[kinds + e], g[G_ZB, e], fp[b_b + e])
                    for i in range(rows):
                        ya[i] = yb[i]
                    t += dt2
                element_data(fp, ip, cs, ya, x, g, G_ZA, acc_a)
                break
            continue
        # accept the interval
        for i in range(rows):
            ya[i] = yb[i]
        for e in range(m):
            g[G_ZA, e] = g[G_ZB, e]
            g[G_ZDA, e] = g[G_ZDB, e]
            g[G_ZDDA, e] = g[G_ZDDB, e]
        if not (aligned_piece and tabulated):
            for i in range(n):
                acc_a[i] = v[V_ACC, i]
        vd_a = vd_b
        t = t_end
        if abs(t - (j + 1) * tau) <= 1e-9 * tau:
            t = (j + 1) * tau
            j += 1
            aligned = True
        else:
            aligned = False
    for i in range(rows):
        y[i] = ya[i]
    return 0, h, 0


# Friction band: the nonlinear right-hand side and Runge-Kutta -------------------------------------

@njit(cache=True, error_model='numpy')
def rhs(fp: np.ndarray, ip: np.ndarray, y: np.ndarray, x: np.ndarray, g: np.ndarray, cs: np.ndarray,
        acc: np.ndarray, out: np.ndarray) -> None:
    """y' of the full nonlinear model: dead zones by gap, friction by tanh, roll from the state.

    ``cs`` and ``acc`` are scratch: each element's contact state by its gap, body accelerations.
    """
    n = _N(ip)
    m = _M(ip)
    nw = _NW(ip)
    kinds = ip[I_KIND]
    b_b = block(ip, F_BACKLASH)
    b_p = block(ip, F_PROJ)
    b_d = block(ip, F_OFFSET_IN)
    ns = _NS(ip)
    for e in range(m):
        zz = 0.0
        for k in range(ns):
            zz += fp[b_d + e * ns + k] * x[nw + k]
        for i in range(n):
            zz += fp[b_p + e * n + i] * y[i]
        cs[e] = classify(ip[kinds + e], zz, fp[b_b + e])
    element_data(fp, ip, cs, y, x, g, G_ZB, acc)
    for i in range(n):
        out[n + i] = acc[i]
    body = ip[I_BODY]
    if body >= 0:
        sc = block(ip, F_SCALARS)
        out[n + body] -= fp[sc + S_COULOMB] * math.tanh(y[n + body] / fp[sc + S_COULOMB_V]) \
            * fp[block(ip, F_INV_MASS) + body]
    for i in range(n):
        out[i] = y[n + i]


@njit(cache=True, error_model='numpy')
def rk4(fp: np.ndarray, ip: np.ndarray, y: np.ndarray, x: np.ndarray, dt: float, substeps: int,
        g: np.ndarray, v: np.ndarray, min_gap: np.ndarray) -> None:
    """Classical RK4 over dt in ``substeps`` equal sub-steps, in place (friction band).

    The meshes' smallest gaps are taken at the sub-step ends.
    """
    n = _N(ip)
    rows = 2 * n
    m = _M(ip)
    kinds = ip[I_KIND]
    b_p = block(ip, F_PROJ)
    hs = dt / substeps
    k0, k1, k2, k3, tmp = v[V_RK], v[V_RK + 1], v[V_RK + 2], v[V_RK + 3], v[V_RK + 4]
    acc = v[V_ACC]
    cs = np.empty(m, dtype=np.int64)
    for _ in range(substeps):
        rhs(fp, ip, y, x, g, cs, acc, k0)
        for i in range(rows):
            tmp[i] = y[i] + 0.5 * hs * k0[i]
        rhs(fp, ip, tmp, x, g, cs, acc, k1)
        for i in range(rows):
            tmp[i] = y[i] + 0.5 * hs * k1[i]
        rhs(fp, ip, tmp, x, g, cs, acc, k2)
        for i in range(rows):
            tmp[i] = y[i] + hs * k2[i]
        rhs(fp, ip, tmp, x, g, cs, acc, k3)
        for i in range(rows):
            y[i] += hs / 6.0 * (k0[i] + 2.0 * k1[i] + 2.0 * k2[i] + k3[i])
        for e in range(m):
            if ip[kinds + e] != 0:
                continue
            z = g[G_OFF, e]
            for i in range(n):
                z += fp[b_p + e * n + i] * y[i]
            if z < min_gap[e]:
                min_gap[e] = z


# Step tables (model/tables.py orchestrates these) ----------------------------------------------

@njit(cache=True, error_model='numpy')
def _flatten(step: np.ndarray, rows: int, out: np.ndarray) -> None:
    size = step.shape[1]
    for c in range(size):
        for r in range(rows):
            out[c * rows + r] = step[r, c]


@njit(cache=True, error_model='numpy')
def _extend(fp: np.ndarray, ip: np.ndarray, state: np.ndarray, step: np.ndarray, u_end: float, out: np.ndarray) -> None:
    """The extended row of a step: [y_b; z_b; z_b'; z_b''; (v_b')] as a linear map of [y_a; x].

    ``step`` is the augmented step matrix (S x S); the gaps are ``D s + P q_b``, their rates
    ``P q_b'`` and accelerations ``P q_b''`` with ``q_b''`` from the system at the end roll.
    Written column by column into ``out`` (rows x S).
    """
    n = _N(ip)
    m = _M(ip)
    nw = _NW(ip)
    size = step.shape[0]
    rows = 2 * n + 3 * m + (1 if ip[I_BODY] >= 0 else 0)
    ns = _NS(ip)
    b_p = block(ip, F_PROJ)
    b_d = block(ip, F_OFFSET_IN)
    a = np.empty((size, size))
    linear_system(fp, ip, state, u_end, a)
    # accelerations at the end: velocity rows of A applied to the step
    acc = np.zeros((n, size))
    for i in range(n):
        for c in range(size):
            v = 0.0
            for q in range(size):
                v += a[n + i, q] * step[q, c]
            acc[i, c] = v
    ext = np.zeros((rows, size))
    for r in range(2 * n):
        for c in range(size):
            ext[r, c] = step[r, c]
    for e in range(m):
        for c in range(size):
            g = 0.0
            gd = 0.0
            gdd = 0.0
            for i in range(n):
                p = fp[b_p + e * n + i]
                g += p * step[i, c]
                gd += p * step[n + i, c]
                gdd += p * acc[i, c]
            if c >= 2 * n + nw:  # the offset inputs s enter the gap directly: D s
                g += fp[b_d + e * ns + c - 2 * n - nw]
            ext[2 * n + e, c] = g
            ext[2 * n + m + e, c] = gd
            ext[2 * n + 2 * m + e, c] = gdd
    if ip[I_BODY] >= 0:
        body = ip[I_BODY]
        for c in range(size):
            ext[2 * n + 3 * m, c] = acc[body, c]
    for c in range(size):
        for r in range(rows):
            out[c * rows + r] = ext[r, c]


@njit(cache=True, error_model='numpy', inline='always')
def extended_row_count(ip: np.ndarray) -> int:
    """Rows of an extended step (:func:`_extend`)."""
    return 2 * _N(ip) + 3 * _M(ip) + (1 if ip[I_BODY] >= 0 else 0)


@njit(cache=True, error_model='numpy', inline='always')
def block_row_count(ip: np.ndarray, block_steps: int) -> int:
    """Rows of a block (:func:`_extend_block`)."""
    return 2 * _N(ip) + 3 * _M(ip) * block_steps


@njit(cache=True, error_model='numpy')
def _extend_block(fp: np.ndarray, ip: np.ndarray, state: np.ndarray, partial: np.ndarray, u0: float,
                  step_roll: float, single: np.ndarray, out: np.ndarray) -> None:
    """The row of a block of K steps from roll u0 as a linear map of [y_a; x]: the state after the
    K steps and every element's gap, rate and acceleration after them, then after each earlier
    step q = 1 .. K - 1 (rows 2n + 3m q ..), column by column into ``out``.

    ``partial[q - 1]`` is the augmented product of the first q steps; ``single`` is scratch for
    one extended row (:func:`_extend`).
    """
    n = _N(ip)
    m = _M(ip)
    size = partial.shape[1]
    k_steps = partial.shape[0]
    rows = block_row_count(ip, k_steps)
    one = extended_row_count(ip)
    _extend(fp, ip, state, partial[k_steps - 1], u0 + k_steps * step_roll, single)
    for c in range(size):
        for r in range(2 * n + 3 * m):
            out[c * rows + r] = single[c * one + r]
    for q in range(1, k_steps):
        _extend(fp, ip, state, partial[q - 1], u0 + q * step_roll, single)
        for c in range(size):
            for r in range(3 * m):
                out[c * rows + 2 * n + 3 * m * q + r] = single[c * one + 2 * n + r]


@njit(cache=True, error_model='numpy')
def _frozen(fp: np.ndarray, ip: np.ndarray, state: np.ndarray, u: float, tau: float, out: np.ndarray) -> None:
    n = _N(ip)
    size = 2 * n + _NW(ip) + _NS(ip)
    a = np.empty((size, size))
    linear_system(fp, ip, state, u, a)
    expm_scaled(a, n, tau, out)


@njit(cache=True, error_model='numpy')
def _magnus4(fp: np.ndarray, ip: np.ndarray, state: np.ndarray, u0: float, du: float, tau: float,
             out: np.ndarray) -> None:
    """exp(Omega) of the fourth-order Magnus expansion over tau while the roll moves from u0 by du.

    ``Omega = tau / 2 (A1 + A2) + sqrt(3) / 12 tau^2 [A2, A1]`` with A at the two Gauss points
    (Iserles and Norsett): exact to O(tau^5) for smooth stiffness.
    """
    n = _N(ip)
    size = out.shape[0]
    g = math.sqrt(3.0) / 6.0
    a1 = np.empty((size, size))
    a2 = np.empty((size, size))
    linear_system(fp, ip, state, u0 + (0.5 - g) * du, a1)
    linear_system(fp, ip, state, u0 + (0.5 + g) * du, a2)
    omega = np.empty((size, size))
    c = math.sqrt(3.0) / 12.0 * tau
    for i in range(size):
        for j in range(size):
            comm = 0.0
            for q in range(size):
                comm += a2[i, q] * a1[q, j] - a1[i, q] * a2[q, j]
            omega[i, j] = 0.5 * (a1[i, j] + a2[i, j]) + c * comm
    expm_scaled(omega, n, tau, out)


@njit(cache=True, error_model='numpy')
def _rolling_piece(fp: np.ndarray, ip: np.ndarray, state: np.ndarray, u0: float, du: float, dt: float,
                   breaks: np.ndarray, out: np.ndarray) -> None:
    """Exact step of ``dt`` while the roll moves linearly from u0 by du, split at breaks.

    Each piece between breaks is a fourth-order Magnus step (:func:`_magnus4`): exact for
    piecewise-constant stiffness, O(piece^5) otherwise.
    """
    size = out.shape[0]
    cuts = [0.0]
    if du != 0.0 and breaks.size > 0:
        lo, hi = (u0, u0 + du) if du > 0 else (u0 + du, u0)
        base = math.floor(lo)
        for cycle in range(int(base), int(math.floor(hi)) + 1):
            for b in breaks:
                ub = cycle + b
                if lo < ub < hi:
                    cuts.append((ub - u0) / du)
        cuts.sort()
    cuts.append(1.0)
    piece = np.empty((size, size))
    tmp = np.empty((size, size))
    for i in range(size):
        for j in range(size):
            out[i, j] = 1.0 if i == j else 0.0
    for k in range(len(cuts) - 1):
        a, b = cuts[k], cuts[k + 1]
        if b - a <= 0.0:
            continue
        _magnus4(fp, ip, state, u0 + a * du, (b - a) * du, (b - a) * dt, piece)
        for i in range(size):
            for j in range(size):
                acc = 0.0
                for q in range(size):
                    acc += piece[i, q] * out[q, j]
                tmp[i, j] = acc
        for i in range(size):
            for j in range(size):
                out[i, j] = tmp[i, j]


@njit(cache=True, error_model='numpy', nogil=True)  # tables are built beside a run (TableSet.prefetch)
def build_lattice(fp: np.ndarray, ip: np.ndarray, state: np.ndarray, h: float, speed: float, u0: float, sites: int,
             substeps: int, breaks: np.ndarray, full: np.ndarray, fine: np.ndarray, block_steps: int) -> None:
    """Site j starts at roll u0 + j v h / p: sites follow the motion, whichever its sense.

    With ``block_steps`` K > 1, rows N + j of ``full`` are the exact K-step products from site j
    (the product of the steps of sites j .. j + K - 1, the lattice being periodic)."""
    n = _N(ip)
    size = 2 * n + _NW(ip) + _NS(ip)
    step_roll = speed * h * inv_pitch(fp, ip)
    du = step_roll / substeps
    sub = np.empty((size, size))
    prod = np.empty((size, size))
    tmp = np.empty((size, size))
    steps = np.empty((sites if block_steps > 1 else 0, size, size))
    for j in range(sites):
        for i in range(size):
            for k in range(size):
                prod[i, k] = 1.0 if i == k else 0.0
        for s in range(substeps):
            _rolling_piece(fp, ip, state, u0 + j * step_roll + s * du, du, h / substeps, breaks, sub)
            _extend(fp, ip, state, sub, u0 + j * step_roll + (s + 1) * du, fine[j * substeps + s])
            for i in range(size):
                for k in range(size):
                    acc = 0.0
                    for q in range(size):
                        acc += sub[i, q] * prod[q, k]
                    tmp[i, k] = acc
            for i in range(size):
                for k in range(size):
                    prod[i, k] = tmp[i, k]
        _extend(fp, ip, state, prod, u0 + (j + 1) * step_roll, full[j])
        if block_steps > 1:
            steps[j] = prod
    partial = np.empty((block_steps, size, size))
    single = np.empty(extended_row_count(ip) * size)
    for j in range(sites if block_steps > 1 else 0):
        partial[0] = steps[j]
        for q in range(1, block_steps):
            later = steps[(j + q) % sites]
            for i in range(size):
                for k in range(size):
                    acc = 0.0
                    for r in range(size):
                        acc += later[i, r] * partial[q - 1, r, k]
                    partial[q, i, k] = acc
        _extend_block(fp, ip, state, partial, u0 + j * step_roll, step_roll, single, full[sites + j])


@njit(cache=True, error_model='numpy', nogil=True)  # tables are built beside a run (TableSet.prefetch)
def build_rolling(fp: np.ndarray, ip: np.ndarray, state: np.ndarray, h: float, speed: float, cells: int, substeps: int,
             breaks: np.ndarray, full: np.ndarray, fine: np.ndarray) -> None:
    n = _N(ip)
    size = 2 * n + _NW(ip) + _NS(ip)
    du = speed * h * inv_pitch(fp, ip) / substeps
    sub = np.empty((size, size))
    prod = np.empty((size, size))
    tmp = np.empty((size, size))
    for g in range(cells + 1):
        u0 = g / cells
        for i in range(size):
            for k in range(size):
                prod[i, k] = 1.0 if i == k else 0.0
        for s in range(substeps):
            _rolling_piece(fp, ip, state, u0 + s * du, du, h / substeps, breaks, sub)
            for i in range(size):
                for k in range(size):
                    acc = 0.0
                    for q in range(size):
                        acc += sub[i, q] * prod[q, k]
                    tmp[i, k] = acc
            for i in range(size):
                for k in range(size):
                    prod[i, k] = tmp[i, k]
        _extend(fp, ip, state, prod, u0 + speed * h * inv_pitch(fp, ip), full[g])
        _rolling_piece(fp, ip, state, u0, du, h / substeps, breaks, sub)
        _extend(fp, ip, state, sub, u0 + du, fine[g])


@njit(cache=True, error_model='numpy', nogil=True)  # tables are built beside a run (TableSet.prefetch)
def build_halves(fp: np.ndarray, ip: np.ndarray, state: np.ndarray, h: float, cells: int, substeps: int,
                   full: np.ndarray, fine: np.ndarray) -> None:
    n = _N(ip)
    size = 2 * n + _NW(ip) + _NS(ip)
    sub = np.empty((size, size))
    for g in range(cells + 1):
        u0 = g / cells
        _frozen(fp, ip, state, u0, 0.5 * h, sub)
        _flatten(sub, 2 * n, full[g])
        _frozen(fp, ip, state, u0, 0.5 * h / substeps, sub)
        _flatten(sub, 2 * n, fine[g])


@njit(cache=True, error_model='numpy', nogil=True)  # tables are built beside a run (TableSet.prefetch)
def generator_parts(fp: np.ndarray, ip: np.ndarray, state: np.ndarray, out: np.ndarray) -> None:
    """The roll-independent parts of a contact state's system, for generators of any interval.

    A(k) = A_c + sum_e k_e E_e exactly (the stiffness enters linearly and [E_e, E_f] = 0), so
    the fourth-order Magnus generator of an interval is
    ``Omega / dt = A_c + sum_e kbar_e E_e + sum_e (mu_e / dt) [A_c, E_e]``. ``out`` receives the
    top 2n rows of A_c, then of each E_e, then of each [A_c, E_e], row by row.
    """
    n = _N(ip)
    m = _M(ip)
    size = 2 * n + _NW(ip) + _NS(ip)
    rows = 2 * n
    k = np.zeros(m)
    ac = np.empty((size, size))
    linear_system_k(fp, ip, state, k, ac)
    ae = np.empty((size, size))
    block_size = rows * size
    for i in range(rows):
        for j in range(size):
            out[i * size + j] = ac[i, j]
    for e in range(m):
        for f in range(m):
            k[f] = 1.0 if f == e else 0.0
        linear_system_k(fp, ip, state, k, ae)
        base_e = (1 + e) * block_size
        base_g = (1 + m + e) * block_size
        for i in range(rows):
            for j in range(size):
                ae[i, j] -= ac[i, j]  # E_e (zero for elements free in this state)
        for i in range(rows):
            for j in range(size):
                out[base_e + i * size + j] = ae[i, j]
                comm = 0.0
                for q in range(rows):
                    comm += ac[i, q] * ae[q, j] - ae[i, q] * ac[q, j]
                out[base_g + i * size + j] = comm



# Records -----------------------------------------------------------------------------------------

def record_width(n: int, m: int) -> int:
    """Columns of a recorded row: y (2n), element forces (m), external force on each body (n)."""
    return 3 * n + m


@njit(cache=True, error_model='numpy')
def outputs(fp: np.ndarray, ip: np.ndarray, cs: np.ndarray, y: np.ndarray, x: np.ndarray, band: bool,
            g: np.ndarray, v: np.ndarray, row: np.ndarray) -> None:
    """Fill a record row: y, element forces F_e [N], external force on each body [N m or N]."""
    n = _N(ip)
    m = _M(ip)
    nw = _NW(ip)
    element_data(fp, ip, cs, y, x, g, G_ZB, v[V_ACC])
    b_g = block(ip, F_FORCE_IN)
    b_bd = block(ip, F_BODY_DAMPING)
    for i in range(2 * n):
        row[i] = y[i]
    for e in range(m):
        row[2 * n + e] = g[G_FORCE, e]
    body = ip[I_BODY]
    sc = block(ip, F_SCALARS)
    for i in range(n):
        q = 0.0
        for k in range(nw):
            q += fp[b_g + i * nw + k] * x[k]
        for k in range(n):
            q -= fp[b_bd + i * n + k] * y[n + k]
        if band and i == body:
            q -= fp[sc + S_COULOMB] * math.tanh(y[n + i] / fp[sc + S_COULOMB_V])
        row[2 * n + m + i] = q


# The loop ----------------------------------------------------------------------------------------

@njit(cache=True, error_model='numpy', inline='always')
def _keep_rigid_speed(fp: np.ndarray, ip: np.ndarray, speed: float, y: np.ndarray) -> None:
    """Set the rigid speed of a state to ``speed`` [m/s] exactly (constant-speed tables: rounding
    would let it drift, and the lattice sites with it)."""
    n = _N(ip)
    b_n = block(ip, F_RIGID)
    drift = speed - rigid_rate_of(fp, ip, y)
    for i in range(n):
        y[n + i] += fp[b_n + i] * drift


@njit(cache=True, error_model='numpy', inline='always')
def _lattice_single(fp: np.ndarray, ip: np.ndarray, table_row: np.ndarray, y: np.ndarray, x: np.ndarray,
                    rigid_out: bool, speed: float, z: np.ndarray, ext: np.ndarray, y_new: np.ndarray,
                    g: np.ndarray, row_count: int) -> float:
    """One tabulated row of ``row_count`` rows applied: y_new and the end rows of g from y and the
    held inputs x (the arithmetic of a fast step of :func:`run`; a block row, of
    :func:`block_row_count` rows, gives K steps at once). Returns the rigid displacement taken
    out of the positions [m]."""
    r0 = rigid_of(fp, ip, y)
    rig = r0 if rigid_out else 0.0
    _load(fp, ip, y, x, z, rig)
    apply_row(table_row, z, row_count, _S(ip), ext)
    _unpack_extended(fp, ip, ext, rig, y_new, g, True)
    _keep_rigid_speed(fp, ip, speed, y_new)
    return rig


@njit(cache=True, error_model='numpy', inline='always')
def _lattice_try(fp: np.ndarray, ip: np.ndarray, table_row: np.ndarray, y: np.ndarray, x: np.ndarray,
                 rigid_out: bool, speed: float, z: np.ndarray, ext: np.ndarray, y_new: np.ndarray,
                 g: np.ndarray, cs: np.ndarray, min_gap: np.ndarray, dt: float, omega: float) -> bool:
    """:func:`_lattice_single`, then whether it was fast: every gap stayed in its region over dt
    and came near no boundary (:func:`check_interval`), and the state is finite."""
    _lattice_single(fp, ip, table_row, y, x, rigid_out, speed, z, ext, y_new, g, 2 * _N(ip) + 3 * _M(ip))
    m = _M(ip)
    kinds = ip[I_KIND]
    b_b = block(ip, F_BACKLASH)
    hyst = crossing_hysteresis(rigid_of(fp, ip, y))
    for e in range(m):
        res, lowest = check_interval(ip[kinds + e], cs[e], fp[b_b + e], g[G_ZA, e], g[G_ZDA, e], g[G_ZDDA, e],
                                     g[G_ZB, e], g[G_ZDB, e], g[G_ZDDB, e], dt, omega, hyst)
        if res != CHECK_OK:
            return False
        if lowest < min_gap[e]:
            min_gap[e] = lowest
    for i in range(2 * _N(ip)):
        if not math.isfinite(y_new[i]):
            return False
    return True


@njit(cache=True, error_model='numpy', inline='always')
def _lattice_block_try(fp: np.ndarray, ip: np.ndarray, table_row: np.ndarray, y: np.ndarray, x: np.ndarray,
                       rigid_out: bool, speed: float, z: np.ndarray, bext: np.ndarray, y_new: np.ndarray,
                       g: np.ndarray, cs: np.ndarray, min_gap: np.ndarray, h: float, omega: float,
                       block_steps: int) -> bool:
    """One block row (:func:`_extend_block`) applied, and whether all its K steps were fast: each
    gap checked over each step from its values, rates and accelerations after every step, as K
    single steps are checked (:func:`_lattice_try`). y_new and the end rows of g as one step's."""
    n = _N(ip)
    m = _M(ip)
    rows = 2 * n
    rig = _lattice_single(fp, ip, table_row, y, x, rigid_out, speed, z, bext, y_new, g,
                          block_row_count(ip, block_steps))
    kinds = ip[I_KIND]
    b_b = block(ip, F_BACKLASH)
    b_pn = block(ip, F_RIGID_GAP)
    hyst = crossing_hysteresis(rigid_of(fp, ip, y))
    for e in range(m):
        kind = ip[kinds + e]
        if kind == 2:
            continue
        if kind == 0 and cs[e] == 1:
            # a mesh in drive contact whose gap after every step is above the dip any curvature
            # seen allows: each step's check would pass without a search, its minimum the
            # smallest of the values (check_interval), so the K checks are one
            lowest = g[G_ZB, e]
            curv = max(abs(g[G_ZDDA, e]), abs(g[G_ZDDB, e]))
            lowest = min(lowest, g[G_ZA, e])
            for q in range(1, block_steps):
                o = rows + 3 * m * q
                lowest = min(lowest, bext[o + e] + fp[b_pn + e] * rig)
                curv = max(curv, abs(bext[o + 2 * m + e]))
            if lowest > 0.25 * h * h * curv + GRAZE:
                if lowest < min_gap[e]:
                    min_gap[e] = lowest
                continue
        for q in range(block_steps):
            oa = rows + 3 * m * q
            ob = rows + 3 * m * (q + 1) if q + 1 < block_steps else rows
            if q == 0:
                za, zda, zdda = g[G_ZA, e], g[G_ZDA, e], g[G_ZDDA, e]
            else:
                za, zda, zdda = bext[oa + e] + fp[b_pn + e] * rig, bext[oa + m + e], bext[oa + 2 * m + e]
            if q + 1 == block_steps:
                zb, zdb, zddb = g[G_ZB, e], g[G_ZDB, e], g[G_ZDDB, e]
            else:
                zb, zdb, zddb = bext[ob + e] + fp[b_pn + e] * rig, bext[ob + m + e], bext[ob + 2 * m + e]
            res, lowest = check_interval(kind, cs[e], fp[b_b + e], za, zda, zdda, zb, zdb, zddb, h, omega, hyst)
            if res != CHECK_OK:
                return False
            if lowest < min_gap[e]:
                min_gap[e] = lowest
    for i in range(rows):
        if not math.isfinite(y_new[i]):
            return False
    return True


@njit(cache=True, error_model='numpy', inline='always')
def _lattice_lane(fp: np.ndarray, ip: np.ndarray, tpar: np.ndarray, table: np.ndarray, site: int,
                  inputs: np.ndarray, held: np.ndarray, rigid_out: bool, cs: np.ndarray, y: np.ndarray,
                  y_new: np.ndarray, z: np.ndarray, ext: np.ndarray, g: np.ndarray, v: np.ndarray,
                  min_gap: np.ndarray, h: float, step: int, stop: int, step0: int, record_every: int,
                  due: int, out: np.ndarray, row: int, chain: np.ndarray, bext: np.ndarray) -> tuple[int, int, int]:
    """Fast lattice steps one after another, from ``step`` while the next one is fast, up to ``stop``.

    The same operations as a fast step of :func:`run` (one tabulated row, the gap checks, the
    rigid speed kept), without the bookkeeping a step of any kind needs there. Where the global
    step index is a multiple of the block K and the inputs are held over the next K steps, it
    first tries one block row (K steps in one product, each of them checked as a single step
    is, :func:`_lattice_block_try`); a record due inside
    a block is the state of single rows from the block's start (records never change the steps
    taken). It stops before a step whose inputs differ from ``held``, whose gap check fails or
    whose state is not finite, and :func:`run` takes that step itself. Needs: LATTICE tables,
    no friction body, no gap errors (the inputs are then the held ones), the carried start valid.

    Args:
        due: The 1-based step of this call after which the next row is recorded (records are
            written while ``row`` < rows of ``out``).
        chain: (2, 2n) scratch for the single rows inside a block.
        bext: Scratch for a block row's product (:func:`block_row_count` of the block).

    Returns:
        ``(step reached, lattice site there, rows recorded so far)``.
    """
    n = _N(ip)
    m = _M(ip)
    rows = 2 * n
    nx = _NX(ip)
    omega = tpar[T_OMEGA]
    speed = tpar[T_SPEED]
    sites = int(tpar[T_SITES])
    blk = int(tpar[T_BLOCK])
    n_rows = out.shape[0]
    now, then = y, y_new
    swapped = False
    while step < stop:
        src = inputs[step] if inputs.shape[0] > 1 else inputs[0]
        same = True
        for k in range(nx):
            if src[k] != held[k]:
                same = False
        if not same:
            break
        took = 0
        if blk > 1 and (step0 + step) % blk == 0 and step + blk <= stop:
            held_over = True
            if inputs.shape[0] > 1:
                for j in range(1, blk):
                    for k in range(nx):
                        if inputs[step + j, k] != held[k]:
                            held_over = False
            if held_over and _lattice_block_try(fp, ip, table[sites + site], now, held, rigid_out, speed, z,
                                                bext, then, g, cs, min_gap, h, omega, blk):
                took = blk
        if took == 0:
            if not _lattice_try(fp, ip, table[site], now, held, rigid_out, speed, z, ext, then, g, cs,
                                min_gap, h, omega):
                break
            took = 1
        # the new state becomes the current one (the buffers change roles instead of a copy)
        now, then = then, now
        swapped = not swapped
        for e in range(m):
            g[G_ZA, e] = g[G_ZB, e]
            g[G_ZDA, e] = g[G_ZDB, e]
            g[G_ZDDA, e] = g[G_ZDDB, e]
        if record_every > 0 and row < n_rows and due <= step + took:
            if due < step + took:  # inside a block: single rows from its start (in `then`)
                for i in range(rows):
                    chain[0, i] = then[i]
                cur = 0
                s = site
                for j in range(1, took):
                    _lattice_single(fp, ip, table[s], chain[cur], held, rigid_out, speed, z, ext,
                                    chain[1 - cur], g, 2 * n + 3 * m)
                    cur = 1 - cur
                    s = s + 1 if s + 1 < sites else 0
                    if step + j == due and row < n_rows:
                        outputs(fp, ip, cs, chain[cur], held, False, g, v, out[row])
                        row += 1
                        due += record_every
            if step + took == due and row < n_rows:
                outputs(fp, ip, cs, now, held, False, g, v, out[row])
                row += 1
                due += record_every
        site += took
        if site >= sites:
            site -= sites
        step += took
    if swapped:
        for i in range(rows):
            y[i] = now[i]
    return step, site, row


@njit(cache=True)
def save_offsets(rows: int, m: int, nx: int) -> tuple[int, int, int, int, int, int]:
    """Where each part of the float save of :func:`run` starts (the state y at 0, ``rows`` = 2n
    values): ``(carried state, carried acceleration, minima, carried inputs, event count, size)``.
    The int save holds the done flag, then the m contact states, then the counters."""
    carry_y = rows
    accel = 2 * rows
    minima = accel + 1
    inputs = minima + m
    events = inputs + nx
    return carry_y, accel, minima, inputs, events, events + 1


def save_sizes(n: int, m: int, nx: int) -> tuple[int, int]:
    """Sizes of the save of :func:`run`: ``save_f`` (:func:`save_offsets`) and ``save_i`` (done
    flag 1, contact states m, counters); ``save_g``, ``save_v``, ``save_mats`` are
    :func:`scratch` arrays."""
    return save_offsets(2 * n, m, nx)[-1], 1 + m + COUNTERS


@njit(cache=True, inline='always')
def _save_state(ip: np.ndarray, y: np.ndarray, cs: np.ndarray, min_gap: np.ndarray, counts: np.ndarray,
                log: np.ndarray, g: np.ndarray, v: np.ndarray, mats: np.ndarray, x_prev: np.ndarray,
                have_start: bool, vd_a: float, save_f: np.ndarray, save_i: np.ndarray, save_g: np.ndarray,
                save_v: np.ndarray, save_mats: np.ndarray) -> None:
    """Save what a call of :func:`run` ending here would leave (its carries as it writes them at its end)."""
    m = _M(ip)
    rows = 2 * _N(ip)
    nx = x_prev.size
    at_y, at_accel, at_min, at_x, at_log, _ = save_offsets(rows, m, nx)
    for i in range(rows):
        save_f[i] = y[i]
        save_f[at_y + i] = y[i] if have_start else math.nan
    save_f[at_accel] = vd_a
    for e in range(m):
        save_f[at_min + e] = min_gap[e]
    for k in range(nx):
        save_f[at_x + k] = x_prev[k]
    save_f[at_log] = log[0, 0]
    save_i[0] = 1
    for e in range(m):
        save_i[1 + e] = cs[e]
    for k in range(COUNTERS):
        save_i[1 + m + k] = counts[k]
    save_g[...] = g
    save_v[...] = v
    save_mats[...] = mats


@njit(cache=True, inline='always')
def _restore_state(ip: np.ndarray, cs: np.ndarray, min_gap: np.ndarray, counts: np.ndarray, log: np.ndarray,
                   carry_g: np.ndarray, carry_v: np.ndarray, carry_mats: np.ndarray, carry_x: np.ndarray,
                   carry_y: np.ndarray, carry_s: np.ndarray, save_f: np.ndarray, save_i: np.ndarray,
                   save_g: np.ndarray, save_v: np.ndarray, save_mats: np.ndarray) -> None:
    """Put back what :func:`_save_state` saved, except the state y."""
    m = _M(ip)
    rows = carry_y.size
    nx = carry_x.size
    at_y, at_accel, at_min, at_x, at_log, _ = save_offsets(rows, m, nx)
    for i in range(rows):
        carry_y[i] = save_f[at_y + i]
    carry_s[0] = save_f[at_accel]
    for e in range(m):
        min_gap[e] = save_f[at_min + e]
    for k in range(nx):
        carry_x[k] = save_f[at_x + k]
    log[0, 0] = save_f[at_log]
    for e in range(m):
        cs[e] = save_i[1 + e]
    for k in range(COUNTERS):
        counts[k] = save_i[1 + m + k]
    carry_g[...] = save_g
    carry_v[...] = save_v
    carry_mats[...] = save_mats


@njit(cache=True, error_model='numpy')
def run(
    y: np.ndarray,
    cs: np.ndarray,
    n_steps: int,
    h: float,
    inputs: np.ndarray,
    fp: np.ndarray,
    ip: np.ndarray,
    tpar: np.ndarray,
    slot_of: np.ndarray,
    full: np.ndarray,
    fine: np.ndarray,
    gen: np.ndarray,
    breaks: np.ndarray,
    band_substeps: int,
    record_every: int,
    first_record: int,
    out: np.ndarray,
    min_gap: np.ndarray,
    counts: np.ndarray,
    site_in: int,
    need: np.ndarray,
    rk4_only: bool,
    step0: int,
    log: np.ndarray,
    carry_g: np.ndarray,
    carry_v: np.ndarray,
    carry_mats: np.ndarray,
    carry_x: np.ndarray,
    carry_y: np.ndarray,
    carry_s: np.ndarray,
    restore: bool,
    save_at: int,
    save_f: np.ndarray,
    save_i: np.ndarray,
    save_g: np.ndarray,
    save_v: np.ndarray,
    save_mats: np.ndarray,
) -> tuple[int, int, int]:
    """Advance ``y`` (2n,) and its contact state ``cs`` (m,) in place by ``n_steps`` steps of h.

    Args:
        y: State [q, q'] (SI), updated in place.
        cs: Contact state of each element (0 free, 1 drive, 2 back), updated in place.
        n_steps: Steps to take.
        h: Time step [s].
        inputs: (n_steps or 1, n_x) inputs [w, s] per step (friction and gap-error inputs
            are filled here).
        fp, ip: The packed system.
        tpar: Table parameters (``T_*``).
        slot_of: (3^m,) table slot of each contact combination, -1 where not built.
        full: (slots, rows, R) full steps (extended rows for LATTICE and ROLLING).
        fine: (slots, rows, R) sub-steps (extended rows for LATTICE and ROLLING).
        gen: (slots, width) each contact state's generator parts (generator_parts).
        breaks: Sorted rolls in [0, 1) where some stiffness jumps.
        band_substeps: Runge-Kutta sub-steps per step inside the friction band.
        record_every: Record a row after every this many steps (0: never).
        first_record: Steps (1-based, within this call) after which the first row is recorded.
        out: (rows, :func:`record_width`) records.
        min_gap: (m,) running minimum of each mesh's gap [m], updated.
        counts: (COUNTERS,) int64, updated.
        site_in: Lattice site of the first step (LATTICE mode).
        need: (1,) int64: the contact combination whose table is missing (status NEED_TABLE).
        rk4_only: Take every step with Runge-Kutta sub-steps (``integrator.method: rk4``).
        step0: Steps before this call (event times are (step0 + step) h + t).
        log: (K, 3) event log: row 0 holds the count, then (time [s], element, new state);
            element -1 is the friction entering its band. A full log stops recording.
        carry_g, carry_v, carry_mats: Scratch (:func:`scratch`) kept between calls: it holds the
            gaps, rates and accelerations at the end of the last call.
        carry_x: (n_x,) the inputs the last call held (NaN: none).
        carry_y: (2n,) the state the last call ended with (NaN: none); the carried values are
            used only when ``y`` still equals it.
        carry_s: (1,) the friction body's acceleration at that end.
        restore: First put back what a save left (:func:`_restore_state`: all but ``y``, which
            the caller puts back, as it reads the tables for it).
        save_at: Global step index (``step0`` counted) at which to save everything this loop
            advances except ``y`` and ``log``'s events, as a call ending there would leave it
            (:func:`_save_state`), once (``save_i[0]`` becomes 1); -1: no save.
        save_f, save_i, save_g, save_v, save_mats: The save (:func:`save_sizes`).

    Returns:
        ``(steps taken, status, lattice site after them)``; fewer steps than asked when the
        state went non-finite (y then holds the last finite state) or a table is needed.
    """
    n = _N(ip)
    m = _M(ip)
    rows = 2 * n
    nx = _NX(ip)
    mode = int(tpar[T_MODE])
    sites = int(tpar[T_SITES])
    cells = int(tpar[T_CELLS])
    omega = tpar[T_OMEGA]
    g = carry_g
    v = carry_v
    mats = carry_mats
    x = np.empty(nx)
    x_prev = carry_x
    y_new = np.empty(rows)
    cs_start = np.empty(m, dtype=np.int64)
    counts_start = np.empty(COUNTERS, dtype=np.int64)
    body = ip[I_BODY]
    ext_rows = 2 * n + 3 * m + (1 if body >= 0 else 0)
    ext = np.empty(ext_rows)
    kinds = ip[I_KIND]
    b_b = block(ip, F_BACKLASH)
    sc = block(ip, F_SCALARS)
    ipt = fp[sc + S_INV_PITCH]
    v_sat = fp[sc + S_SATURATION]
    fric_force = fp[sc + S_COULOMB]
    fric_in = ip[I_FRIC_IN]
    err_in = ip[I_ERR_IN]
    z = v[V_Z]
    acc_a = v[V_ACCA]
    acc = v[V_ACC]
    za, zda, zdda = g[G_ZA], g[G_ZDA], g[G_ZDDA]
    zb, zdb, zddb = g[G_ZB], g[G_ZDB], g[G_ZDDB]
    row = 0
    n_rows = out.shape[0]
    site = site_in
    status = STATUS_OK
    done = n_steps
    # What the last call left (gaps, rates and accelerations at its end, the inputs it held) is
    # used as it is when the state is the one it ended with: a run cut into calls then takes
    # exactly the steps of one call. A state set from outside is looked at afresh.
    if restore:
        _restore_state(ip, cs, min_gap, counts, log, carry_g, carry_v, carry_mats, carry_x, carry_y, carry_s,
                       save_f, save_i, save_g, save_v, save_mats)
    save_local = save_at - step0 if save_at >= 0 and save_i[0] == 0 else -1
    have_start = carry_y.size == rows
    for i in range(rows):
        if have_start and carry_y[i] != y[i]:
            have_start = False
    vd_a = carry_s[0]
    code = _code(ip, cs)
    tabulated = mode != 2  # LATTICE and ROLLING: extended rows give the gaps directly
    # fast lattice steps in a row go through _lattice_lane: the same operations, less bookkeeping
    lane = mode == 0 and sites > 0 and not rk4_only and body < 0 and err_in < 0
    chain = np.empty((2, rows))
    bext = np.empty(block_row_count(ip, max(1, int(tpar[T_BLOCK]))))
    step = 0
    while step < n_steps:
        if step == save_local:
            _save_state(ip, y, cs, min_gap, counts, log, g, v, mats, x_prev, have_start, vd_a,
                        save_f, save_i, save_g, save_v, save_mats)
            save_local = -1
        if lane and have_start and slot_of[code] >= 0:
            due = first_record  # the 1-based step after which the next row is recorded
            if record_every > 0 and step + 1 > due:
                due += (step + 1 - due + record_every - 1) // record_every * record_every
            stop = save_local if step < save_local else n_steps
            reached, site, row = _lattice_lane(fp, ip, tpar, full[slot_of[code]], site, inputs, x_prev,
                                               not _stop_engaged(ip, cs), cs, y, y_new, z, ext, g, v, min_gap,
                                               h, step, stop, step0, record_every, due, out, row, chain,
                                               bext)
            if reached > step:
                counts[COUNT_FAST] += reached - step
                vd_a = 0.0
                step = reached
                if step >= n_steps:
                    break
                if step == save_local:
                    continue  # save first
        src = inputs[step] if inputs.shape[0] > 1 else inputs[0]
        for k in range(nx):
            x[k] = src[k]
        # friction: saturated force or the band
        fric_sign = 0.0
        if body >= 0:
            vel = y[n + body]
            if vel > v_sat:
                fric_sign = 1.0
            elif vel < -v_sat:
                fric_sign = -1.0
            x[fric_in] = -fric_force * fric_sign
        # gap errors held at their mid-step value
        if err_in >= 0:
            u_mid = (rigid_of(fp, ip, y) + 0.5 * h * rigid_rate_of(fp, ip, y)) * ipt
            for e in range(m):
                x[err_in + e] = gap_error_at(fp, ip, e, u_mid)
        changed = not have_start
        for k in range(nx):
            if x[k] != x_prev[k]:
                changed = True
        if changed:
            element_data(fp, ip, cs, y, x, g, G_ZA, acc_a)
            # A state that contradicts its gaps by more than CONSISTENCY (a new command moved a
            # gap across a boundary, or the state was set from outside) is classified again.
            moved = False
            for e in range(m):
                c = classify(ip[kinds + e], za[e], fp[b_b + e])
                if c != cs[e] and _outside(ip[kinds + e], cs[e], za[e], fp[b_b + e]) > CONSISTENCY:
                    cs[e] = c
                    moved = True
            if moved:
                element_data(fp, ip, cs, y, x, g, G_ZA, acc_a)
            if body >= 0:
                vd_a = acc_a[body]
            for k in range(nx):
                x_prev[k] = x[k]
            code = _code(ip, cs)
            have_start = True
        band = rk4_only or (body >= 0 and fric_sign == 0.0)
        walked = False
        slot = slot_of[code]
        if slot < 0 and not band:
            need[0] = code
            status = STATUS_NEED_TABLE
            done = step
            break
        for i in range(rows):
            y_new[i] = y[i]
        vd_b = 0.0
        if band:
            counts[COUNT_BAND] += 1
            for e in range(m):
                if ip[kinds + e] == 0 and za[e] < min_gap[e]:
                    min_gap[e] = za[e]
            if body >= 0:
                x[fric_in] = 0.0
            rk4(fp, ip, y_new, x, h, band_substeps, g, v, min_gap)
        else:
            r0 = rigid_of(fp, ip, y)
            u_start = r0 * ipt
            rig = r0 if not _stop_engaged(ip, cs) else 0.0
            if tabulated:
                _load(fp, ip, y, x, z, rig)
                if mode == 0:
                    apply_row(full[slot, site], z, ext_rows, _S(ip), ext)
                else:
                    j, f = _cell(u_start, cells)
                    apply_blend(full[slot, j], full[slot, j + 1], f, z, ext_rows, _S(ip), ext)
                vd_b = _unpack_extended(fp, ip, ext, rig, y_new, g, True)
            else:
                ar = _rigid_acceleration(fp, ip, acc_a)
                vr = rigid_rate_of(fp, ip, y)
                um = (r0 + vr * 0.5 * h + ar * h * h / 8.0) * ipt
                j, f = _cell(um, cells)
                sharp = magnus_step(fp, ip, full[slot, j], full[slot, j + 1], f, gen[slot], cs, y, x, h, r0,
                                    rig, vr, ar, g, v, y_new)
                if sharp > SHARPNESS or _has_break(breaks, u_start, (r0 + vr * h + 0.5 * ar * h * h) * ipt):
                    walked = True
                    counts[COUNT_SHARP] += 1
                else:
                    element_data(fp, ip, cs, y_new, x, g, G_ZB, acc)
                    if body >= 0:
                        vd_b = acc[body]
            if not walked:
                for e in range(m):
                    res, lowest = check_interval(ip[kinds + e], cs[e], fp[b_b + e], za[e], zda[e], zdda[e],
                                                 zb[e], zdb[e], zddb[e], h, omega, crossing_hysteresis(r0))
                    if res != CHECK_OK:
                        walked = True
                        break
                    if lowest < min_gap[e]:
                        min_gap[e] = lowest
                if not walked and body >= 0:
                    va = y[n + body] * fric_sign - v_sat
                    vb = y_new[n + body] * fric_sign - v_sat
                    ts, vs = hermite_minimum(va, vd_a * fric_sign, vb, vd_b * fric_sign, h)
                    if vb <= 0.0 or (ts > 0.0 and vs <= 0.05 * v_sat):
                        walked = True
            if walked:
                counts[COUNT_WALKED] += 1
                for i in range(rows):
                    y_new[i] = y[i]
                for e in range(m):
                    cs_start[e] = cs[e]
                log_start = log[0, 0]
                for k in range(COUNTERS):
                    counts_start[k] = counts[k]
                kind, t_band, missing = walk(fp, ip, tpar, slot_of, fine, gen, breaks, cs, y_new, x, h, site,
                                             u_start, g, v, mats, min_gap, counts, (step0 + step) * h, log)
                if kind == 2:
                    for e in range(m):
                        cs[e] = cs_start[e]
                    log[0, 0] = log_start
                    for k in range(COUNTERS):
                        counts[k] = counts_start[k]
                    need[0] = missing
                    status = STATUS_NEED_TABLE
                    done = step
                    break
                if kind == 1:
                    counts[COUNT_BAND] += 1
                    x[fric_in] = 0.0
                    band = True
                    rest = h - t_band
                    if rest > 0.0:
                        rk4(fp, ip, y_new, x, rest, max(1, int(math.ceil(band_substeps * rest / h))), g, v,
                            min_gap)
                code = _code(ip, cs)
            else:
                counts[COUNT_FAST] += 1
        if tabulated and not band:
            # constant speed: keep the invariant rigid speed exactly (rounding would let it drift,
            # and the lattice sites with it)
            _keep_rigid_speed(fp, ip, tpar[T_SPEED], y_new)
        finite = True
        for i in range(rows):
            if not math.isfinite(y_new[i]):
                finite = False
        if not finite:
            status = STATUS_DIVERGED
            done = step
            break
        for i in range(rows):
            y[i] = y_new[i]
        if band:
            # after Runge-Kutta the contact states follow the gaps (changes logged at the step end)
            element_data(fp, ip, cs, y, x, g, G_ZA, acc_a)
            for e in range(m):
                c = classify(ip[kinds + e], za[e], fp[b_b + e])
                if c != cs[e]:
                    cs[e] = c
                    _log_event(log, (step0 + step + 1) * h, e, c)
            element_data(fp, ip, cs, y, x, g, G_ZA, acc_a)
            if body >= 0:
                vd_a = acc_a[body]
            code = _code(ip, cs)
        elif walked:
            if body >= 0:
                vd_a = acc_a[body]
        else:
            for e in range(m):
                za[e] = zb[e]
                zda[e] = zdb[e]
                zdda[e] = zddb[e]
            if tabulated:
                vd_a = vd_b
            else:
                for i in range(n):
                    acc_a[i] = acc[i]
                if body >= 0:
                    vd_a = acc[body]
        if mode == 0 and sites > 0:
            site += 1
            if site == sites:
                site = 0
        if record_every > 0 and row < n_rows and step + 1 >= first_record:
            if (step + 1 - first_record) % record_every == 0:
                outputs(fp, ip, cs, y, x, band, g, v, out[row])
                # outputs overwrote the end rows of g: the start rows (za) are untouched
                row += 1
        step += 1
    for i in range(rows):
        carry_y[i] = y[i] if (have_start and status != STATUS_NEED_TABLE) else math.nan
    carry_s[0] = vd_a
    return done, status, site
