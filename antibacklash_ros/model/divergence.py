"""The error of an integration that went non-finite (no ROS, no numba: the command line
catches it without loading the integrator)."""

from __future__ import annotations


class DivergedError(RuntimeError):
    """The integration produced a non-finite state."""


class SpeedLimitError(DivergedError):
    """The mechanism rolls faster than the time step resolves its mesh cycles."""


MAX_CYCLES_PER_STEP = 0.5
"""Mesh cycles a step may roll over (the stiffness of a cycle sampled twice a cycle at least:
beyond, it aliases and contact states come out wrong). The TE error against the reference
grows before that: 0.06 nm at 0.004 cycles a step (the paper's 2.5 m/s), 0.27 nm at 0.04, 1.7 nm
at 0.1, 3.4 nm at 0.19 (delta1 4 um, 10 ms, 2026-12-25; README)."""

BLOW_UP = 1e4
"""Beyond this many times :data:`MAX_CYCLES_PER_STEP` (3e6 m/s at 10 us) the speed is no runaway
load but an unstable step on its way to non-finite (RK4 at 0.1 ms: 3e113 m/s in 5 ms): that is a
divergence, not a speed limit."""
