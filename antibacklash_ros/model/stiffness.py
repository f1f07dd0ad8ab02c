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
import warnings
from dataclasses import dataclass, field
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
    """A periodic piecewise cubic over one mesh cycle, on uniform or given knots.

    Cell j spans ``knots[j] <= u < knots[j + 1]`` and holds
    ``k = c0 + c1 t + c2 t^2 + c3 t^3`` with ``t = (u - knots[j]) / (knots[j + 1] - knots[j])``
    in [0, 1). Cells are independent polynomials, so the function may jump at a knot:
    :attr:`breaks` lists the knots where it does (the integrators split steps there).

    Attributes:
        coefficients: Array (n, 4) of c0..c3 per cell [N/m].
        knots: Array (n + 1,) from 0 to 1, strictly increasing (uniform ``j / n`` when built
            from samples).
        breaks: Fractions in [0, 1) where the stiffness jumps (empty for a continuous one).
    """

    coefficients: np.ndarray
    knots: np.ndarray = field(default=None)  # type: ignore[assignment]
    breaks: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        coef = np.ascontiguousarray(self.coefficients, dtype=float)
        object.__setattr__(self, 'coefficients', coef)
        if self.knots is None:
            object.__setattr__(self, 'knots', np.arange(coef.shape[0] + 1) / coef.shape[0])
        knots = np.asarray(self.knots, dtype=float)
        if knots.shape != (coef.shape[0] + 1,) or knots[0] != 0.0 or knots[-1] != 1.0 \
                or np.any(np.diff(knots) <= 0):
            raise ValueError('knots must rise strictly from 0 to 1, one more than the cells')
        object.__setattr__(self, 'knots', knots)

    @classmethod
    def from_samples(cls, values: np.ndarray) -> PeriodicSpline:
        """Interpolate samples taken at ``u_j = j / n`` periodically (C2, no breaks).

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

    @classmethod
    def piecewise_constant(cls, knots: np.ndarray, values: np.ndarray) -> PeriodicSpline:
        """A step function: ``values[j]`` on ``[knots[j], knots[j + 1])``; jumps are breaks.

        Args:
            knots: Array (n + 1,) from 0 to 1 [fraction of a cycle].
            values: Array (n,) of stiffness [N/m].
        """
        values = np.asarray(values, dtype=float)
        coef = np.zeros((values.size, 4))
        coef[:, 0] = values
        jumps = values != np.roll(values, 1)
        return cls(coef, np.asarray(knots, dtype=float),
                   tuple(float(k) for k, j in zip(knots[:-1], jumps, strict=True) if j))

    @classmethod
    def piecewise_linear(cls, knots: np.ndarray, values: np.ndarray) -> PeriodicSpline:
        """Linear between ``values[j]`` at ``knots[j]`` and ``values[j + 1]`` (periodic), no breaks."""
        values = np.asarray(values, dtype=float)
        coef = np.zeros((values.size, 4))
        coef[:, 0] = values
        coef[:, 1] = np.roll(values, -1) - values
        return cls(coef, np.asarray(knots, dtype=float))

    @property
    def size(self) -> int:
        """Number of cells per mesh cycle."""
        return int(self.coefficients.shape[0])

    @property
    def widths(self) -> np.ndarray:
        """Width of each cell [fraction of a cycle]."""
        return np.diff(self.knots)

    @property
    def mean(self) -> float:
        """Mean stiffness over a cycle [N/m] (exact integral of the pieces)."""
        c = self.coefficients
        return float(np.sum(self.widths * (c[:, 0] + c[:, 1] / 2 + c[:, 2] / 3 + c[:, 3] / 4)))

    def _cell(self, fraction: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        u = np.asarray(fraction, dtype=float)
        w = u - np.floor(u)
        j = np.clip(np.searchsorted(self.knots, w, side='right') - 1, 0, self.size - 1)
        t = (w - self.knots[j]) / self.widths[j]
        return j, t

    def __call__(self, fraction: np.ndarray | float) -> np.ndarray:
        """Evaluate at mesh-cycle fractions (any real, wrapped periodically) [N/m]."""
        j, t = self._cell(fraction)
        c = self.coefficients[j]
        return c[..., 0] + t * (c[..., 1] + t * (c[..., 2] + t * c[..., 3]))

    def derivative(self, fraction: np.ndarray | float) -> np.ndarray:
        """dk/du at mesh-cycle fractions [N/m per cycle] (one-sided, from the right, at breaks)."""
        j, t = self._cell(fraction)
        c = self.coefficients[j]
        return (c[..., 1] + t * (2.0 * c[..., 2] + 3.0 * t * c[..., 3])) / self.widths[j]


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

    def spline(self, n: int) -> PeriodicSpline:
        """The wave as a spline: exact steps when ``transition`` is 0, else ``n`` smoothed samples."""
        if self.transition == 0.0:
            eps = self.contact_ratio - 1.0
            return PeriodicSpline.piecewise_constant(
                np.array([0.0, eps, 1.0]), np.array([self.ratio * self.single, self.single]))
        return PeriodicSpline.from_samples(self.sample(n))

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


MAX_TABLE_STIFFNESS = 1e12
"""Largest stiffness a table may give [N/m] (the bound of ``stiffness.*.mean``)."""
LOW_TABLE_STIFFNESS = 1e5
"""Below this a table's stiffness is more likely in N/um than in N/m: a warning [N/m]."""
DIP_WARNING = 0.9
"""A cubic spline through a table's rows that dips below this fraction of its smallest row is
warned of (it is not the data: the rows are too sparse for a cubic where they change)."""


@dataclass(frozen=True)
class TableStiffness:
    """Stiffness from a table (e.g. finite-element results), interpolated periodically.

    Attributes:
        fraction: Mesh-cycle fractions in [0, 1), strictly increasing [1].
        stiffness: Stiffness at those fractions [N/m].
    """

    fraction: np.ndarray
    stiffness: np.ndarray

    def spline(self, n: int, interpolation: str = 'cubic') -> PeriodicSpline:
        """The table as a spline.

        Args:
            n: Samples per cycle of the resampled cubic spline (``'cubic'``).
            interpolation: ``'cubic'`` (periodic spline, resampled), ``'linear'`` between the
                rows, or ``'previous'`` (a row's value holds until the next: sharp switches).
        """
        if interpolation == 'cubic':
            return PeriodicSpline.from_samples(self.sample(n))
        # Knots must start at 0: add one there when the first row is later (its value wraps around).
        u, k = self.fraction, self.stiffness
        if u[0] > 0.0:
            if interpolation == 'previous':
                wrap = k[-1]
            else:
                before = u[-1] - 1.0  # the last row, one period back
                wrap = k[-1] + (k[0] - k[-1]) * (0.0 - before) / (u[0] - before)
            u, k = np.concatenate([[0.0], u]), np.concatenate([[wrap], k])
        knots = np.append(u, 1.0)
        if interpolation == 'previous':
            return PeriodicSpline.piecewise_constant(knots, k)
        if interpolation == 'linear':
            return PeriodicSpline.piecewise_linear(knots, k)
        raise ValueError(f'table interpolation {interpolation!r}: expected cubic, linear or previous')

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
            if not math.isclose(k[-1], k[0], rel_tol=1e-6):
                raise ConfigError(f'{path}: the last row, one mesh cycle after the first, must repeat its '
                                  f'stiffness (the table is periodic): {k[-1]:g} against {k[0]:g} N/m')
            x, k = x[:-1], k[:-1]  # last row repeats the first, one period on
        if np.any(k <= 0):
            raise ConfigError(f'{path}: stiffness must be positive (N/m)')
        if np.any(k > MAX_TABLE_STIFFNESS):
            raise ConfigError(f'{path}: stiffness {k.max():g} N/m is above {MAX_TABLE_STIFFNESS:g} N/m (the bound of '
                              'stiffness.*.mean); the column is in N/m')
        if k.min() < LOW_TABLE_STIFFNESS:
            warnings.warn(f'{path}: stiffness down to {k.min():g} N/m: mesh stiffness is 1e7-1e10 N/m; the column '
                          'is in N/m (a table in N/um needs a factor 1e6)', stacklevel=2)
        return cls(x - math.floor(x[0]), k)

    def check_interpolation(self, spline: PeriodicSpline, where: str) -> None:
        """Refuse an interpolation of the rows that leaves positive stiffness (a cubic spline
        through sparse rows with a jump overshoots: -9e7 N/m between rows of 1e7 and 1e9, which
        the integrator took as it was: TE of kilometres); warn where it dips below every row by more
        than 1 - :data:`DIP_WARNING`.

        Raises:
            ConfigError: Naming ``where`` (the table field) and the lowest value.
        """
        grid = (np.arange(spline.size * 16) + 0.5) / (spline.size * 16)
        values = spline(grid)
        lowest, at = float(values.min()), float(grid[np.argmin(values)])
        if lowest <= 0.0:
            raise ConfigError(f'{where}: the periodic cubic spline through the rows goes to {lowest:.3g} N/m at '
                              f'{at:.4f} of a mesh cycle: add rows where it jumps, or set table_interpolation '
                              'linear or previous')
        smallest = float(self.stiffness.min())
        if lowest < DIP_WARNING * smallest:
            warnings.warn(f'{where}: the periodic cubic spline through the rows dips to {lowest:.3g} N/m at '
                          f'{at:.4f} of a mesh cycle, {1 - lowest / smallest:.0%} below the smallest row '
                          f'({smallest:g} N/m): table_interpolation linear follows the rows', stacklevel=2)
