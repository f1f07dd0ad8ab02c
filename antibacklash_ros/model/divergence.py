"""The error of an integration that went non-finite (no ROS, no numba: the command line
catches it without loading the integrator)."""

from __future__ import annotations


class DivergedError(RuntimeError):
    """The integration produced a non-finite state."""
