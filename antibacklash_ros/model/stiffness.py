"""Mesh stiffness as a periodic function of roll angle.

Every stiffness model (constant, single/double-contact wave, a table from
finite elements, the tooth-geometry model) is reduced to one representation
that the compiled hot loop evaluates cheaply: a periodic cubic spline on a
uniform grid of the mesh-cycle fraction ``u`` in [0, 1). One mesh cycle is one
tooth: ``2 pi / Z`` rad of the pinion's roll angle.

For a periodic cubic spline on a uniform grid the integral over a period is
the mean of the samples times the period, so the mean stiffness of a model is
exactly the mean of its samples.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from scipy.interpolate import CubicSpline

from antibacklash_ros.config.fields import ConfigError


class StiffnessModel(Protocol):
    """A mesh stiffness over one mesh cycle."""

    def sample(self, n: int) -> np.ndarray:
        """Return the stiffness [N/m] at the fractions ``u_j = j / n``, j = 0..n-1."""


@dataclass(frozen=True)
class PeriodicSpline:
    """A periodic cubic spline on a uniform grid over one mesh cycle.

    Attributes:
        coefficients: Array (n, 4): on cell j, ``k = c0 + c1 t + c2 t^2 + c3 t^3``
            with ``t = n u - j`` in [0, 1) [N/m].
    """

    coefficients: np.ndarray

    @classmethod
    def from_samples(cls, values: np.ndarray) -> PeriodicSpline:
        """Interpolate samples taken at ``u_j = j / n`` periodically.

        Args:
            values: Stiffness samples [N/m], n >= 1.

        Returns:
            The spline through them.
        """
        values = np.asarray(values, dtype=float)
        n = values.size
        if n < 4 or np.all(values == values[0]):
            coef = np.zeros((max(n, 1), 4))
            coef[:, 0] = values.mean() if n < 4 else values
            return cls(coef)
        grid = np.arange(n + 1, dtype=float)
        spline = CubicSpline(grid, np.append(values, values[0]), bc_type='periodic')
        # scipy stores c[m, j] for (t - x_j)^(3 - m); reverse to ascending powers.
        return cls(np.ascontiguousarray(spline.c[::-1].T))

    @property
    def size(self) -> int:
        """Number of cells per mesh cycle."""
        return int(self.coefficients.shape[0])

    @property
    def mean(self) -> float:
        """Mean stiffness over a cycle [N/m] (exact integral of the spline)."""
        c = self.coefficients
        return float(np.mean(c[:, 0] + c[:, 1] / 2 + c[:, 2] / 3 + c[:, 3] / 4))

    def __call__(self, fraction: np.ndarray | float) -> np.ndarray:
        """Evaluate at mesh-cycle fractions (any real, wrapped periodically) [N/m]."""
        u = np.asarray(fraction, dtype=float)
        s = (u - np.floor(u)) * self.size
        j = np.minimum(s.astype(np.int64), self.size - 1)
        t = s - j
        c = self.coefficients[j]
        return c[..., 0] + t * (c[..., 1] + t * (c[..., 2] + t * c[..., 3]))


@dataclass(frozen=True)
class ConstantStiffness:
    """Constant mesh stiffness.

    Attributes:
        mean: Stiffness [N/m].
    """

    mean: float

    def sample(self, n: int) -> np.ndarray:
        """Return ``n`` equal samples [N/m]."""
        return np.full(n, float(self.mean))


@dataclass(frozen=True)
class WaveStiffness:
    """Single/double-contact wave from a mean, a ratio and the contact ratio.

    Two tooth pairs are in contact for the fraction ``contact_ratio - 1`` of each
    cycle (stiffness ``ratio * k_single``), one pair for the rest (``k_single``).
    The switches are smoothed by a moving average over ``transition`` of a cycle,
    which keeps the mean exact:
    ``mean = k_single ((2 - eps) + ratio (eps - 1))``.

    Attributes:
        mean: Mean stiffness [N/m].
        ratio: Double-contact over single-contact stiffness [1].
        contact_ratio: Contact ratio eps, 1 < eps < 2 [1].
        transition: Width of the smoothed switch, fraction of a cycle [1].
    """

    mean: float
    ratio: float
    contact_ratio: float
    transition: float

    @property
    def single(self) -> float:
        """Stiffness with one tooth pair in contact [N/m]."""
        eps = self.contact_ratio
        return self.mean / ((2.0 - eps) + self.ratio * (eps - 1.0))

    def sample(self, n: int) -> np.ndarray:
        """Return the smoothed wave at ``u_j = j / n`` [N/m].

        Double contact occupies ``0 <= u < contact_ratio - 1``.
        """
        fine = max(8192, 16 * n)
        u = (np.arange(fine) + 0.5) / fine
        double = (u < self.contact_ratio - 1.0).astype(float)
        width = max(1, round(self.transition * fine))
        kernel = np.zeros(fine)
        kernel[:width] = 1.0 / width
        kernel = np.roll(kernel, -(width // 2))
        smooth = np.real(np.fft.ifft(np.fft.fft(double) * np.fft.fft(kernel)))
        k_fine = self.single * (1.0 + (self.ratio - 1.0) * smooth)
        # Average the fine samples onto the coarse grid's nearest points.
        u_fine = u
        return np.interp(np.arange(n) / n, u_fine, k_fine, period=1.0)


@dataclass(frozen=True)
class TableStiffness:
    """Stiffness from a table (e.g. finite-element results), interpolated periodically.

    Attributes:
        fraction: Mesh-cycle fractions in [0, 1), strictly increasing [1].
        stiffness: Stiffness at those fractions [N/m].
    """

    fraction: np.ndarray
    stiffness: np.ndarray

    def sample(self, n: int) -> np.ndarray:
        """Return the table interpolated by a periodic cubic spline at ``u_j = j / n`` [N/m]."""
        u = np.append(self.fraction, self.fraction[0] + 1.0)
        k = np.append(self.stiffness, self.stiffness[0])
        spline = CubicSpline(u, k, bc_type='periodic')
        grid = np.arange(n) / n
        return spline(np.where(grid < self.fraction[0], grid + 1.0, grid))

    @classmethod
    def from_csv(cls, path: str | Path, abscissa: str, teeth: int) -> TableStiffness:
        """Read a two-column CSV table (a header row is allowed).

        Args:
            path: CSV file: abscissa, stiffness [N/m].
            abscissa: ``'fraction'`` of a mesh cycle or ``'roll_angle'`` [rad].
            teeth: Teeth of the pinion whose roll angle is given (period 2 pi / Z).

        Returns:
            The table.

        Raises:
            ConfigError: When the file is missing or its contents are not a table.
        """
        path = Path(path)
        try:
            with path.open(newline='', encoding='utf-8') as fh:
                rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith('#')]
        except OSError as err:
            raise ConfigError(f'{path}: cannot read stiffness table ({err.strerror})') from None
        values: list[tuple[float, float]] = []
        for i, row in enumerate(rows):
            try:
                values.append((float(row[0]), float(row[1])))
            except (ValueError, IndexError):
                if i == 0:
                    continue  # header
                raise ConfigError(f'{path}:{i + 1}: expected two numbers, got {row!r}') from None
        if len(values) < 4:
            raise ConfigError(f'{path}: a stiffness table needs at least 4 rows, got {len(values)}')
        data = np.array(values)
        x, k = data[:, 0], data[:, 1]
        if abscissa == 'roll_angle':
            x = x * teeth / (2.0 * math.pi)
        if not np.all(np.isfinite(data)):
            raise ConfigError(f'{path}: the table has non-finite values')
        if np.any(np.diff(x) <= 0):
            raise ConfigError(f'{path}: the abscissa must be strictly increasing')
        span = x[-1] - x[0]
        if span > 1.0 + 1e-9:
            raise ConfigError(f'{path}: the table spans {span:g} mesh cycles; give one cycle')
        if math.isclose(span, 1.0, rel_tol=0, abs_tol=1e-9):
            x, k = x[:-1], k[:-1]  # last row repeats the first, one period on
        if np.any(k <= 0):
            raise ConfigError(f'{path}: stiffness must be positive (N/m)')
        return cls(x - math.floor(x[0]), k)
