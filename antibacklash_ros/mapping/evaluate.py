"""What one point of a design map computes, in whichever process runs it.

A *run* is a configuration and what to compute on it; it depends on nothing
else (no state carried between runs, no clock, no random draw), so the same run
gives the same numbers in any worker and any order. Two quantities:

``min-preload``
    the smallest preload delta1 at which no mesh separates, by the bisection on
    nonlinear simulations of ``antibacklash min-preload`` (:func:`~antibacklash_ros.
    model.preload_search.min_preload_search`, same criterion, tolerance, run
    length and simulator: a point equals a single ``min-preload`` run bit for bit),
    and the static closed form beside it;
``dte``
    one nonlinear run of ``simulation.duration`` from the preloaded state with
    the torque step (ramped over ``input.torque_rise_time``), as ``antibacklash
    simulate``: the dynamic transmission error x - R1 theta1 (Eq. 6) sampled every
    ``simulation.output_interval`` after ``settle`` seconds, its mean, peak to
    peak and RMS about the mean, and the smallest ``delta_ij + x_ij`` per mesh.

:func:`evaluate_chunk` runs a list of runs in one worker, reusing a simulator
between runs that differ only in their commands (torque, preload), as
``min_preload_curve`` reuses one per speed.
"""

from __future__ import annotations

import functools
import math
import os
import time
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np

from antibacklash_ros.model.preload_search import (
    CONTACT_SLACK,
    SeparationCriterion,
    min_preload_search,
    simulator_for,
)
from antibacklash_ros.model.preload_static import static_min_preload

if TYPE_CHECKING:
    from collections.abc import Sequence

    from antibacklash_ros.config import Config
    from antibacklash_ros.model.simulator import Simulator

__all__ = [
    'RESULT_COLUMNS',
    'MapSettings',
    'Quantity',
    'Run',
    'compiled_in_this_process',
    'evaluate_chunk',
    'evaluate_run',
    'gap_errors_supported',
    'result_columns',
    'search_duration',
]


class Quantity(str, Enum):
    """What a point computes."""

    MIN_PRELOAD = 'min-preload'
    DTE = 'dte'


@dataclass(frozen=True)
class MapSettings:
    """How every point of a map is computed (part of each point's key).

    Attributes:
        quantities: What to compute.
        criterion: Separation criterion of the bisection (``min-preload --criterion``).
        tolerance: Bisection tolerance [m].
        settle: Time not counted [s]: by the ``steady`` criterion and by the DTE statistics.
        duration: Run length of the bisection [s]; None for its default (4 mesh cycles,
            at least 10 ms, after ``settle``).
    """

    quantities: tuple[Quantity, ...] = (Quantity.MIN_PRELOAD,)
    criterion: SeparationCriterion = SeparationCriterion.STEADY
    tolerance: float = 5e-9
    settle: float = 0.01
    duration: float | None = None

    def to_mapping(self) -> dict[str, Any]:
        """Plain values (for keys and the table's metadata)."""
        return {
            'quantities': [q.value for q in self.quantities], 'criterion': self.criterion.value,
            'tolerance': self.tolerance, 'settle': self.settle, 'duration': self.duration,
        }


RESULT_COLUMNS: dict[str, tuple[Quantity, str, str]] = {
    'min_preload': (Quantity.MIN_PRELOAD, 'm', 'minimum preload delta1, nonlinear bisection (criterion in metadata)'),
    'min_preload_static': (Quantity.MIN_PRELOAD, 'm', 'minimum preload delta1, static closed form |T| / (2 R k_p)'),
    'min_preload_runs': (Quantity.MIN_PRELOAD, '', 'nonlinear simulations of the bisection'),
    'te_mean': (Quantity.DTE, 'm', 'mean dynamic transmission error x - R1 theta1 after the settling time'),
    'te_peak_to_peak': (Quantity.DTE, 'm', 'peak-to-peak dynamic transmission error after the settling time'),
    'te_rms': (Quantity.DTE, 'm', 'RMS of the dynamic transmission error about its mean after the settling time'),
    'min_gap_12': (Quantity.DTE, 'm', 'smallest delta + x of mesh 12 after the settling time (< 0: separated)'),
    'min_gap_13': (Quantity.DTE, 'm', 'smallest delta + x of mesh 13 after the settling time'),
    'min_gap_24': (Quantity.DTE, 'm', 'smallest delta + x of mesh 24 after the settling time'),
    'min_gap_34': (Quantity.DTE, 'm', 'smallest delta + x of mesh 34 after the settling time'),
    'separated': (Quantity.DTE, '', '1 when a mesh separated after the settling time, else 0'),
}
"""Result columns: the quantity that fills them, their SI unit and their meaning."""

SHIFTED_BY_PRELOAD_ERROR = ('min_preload', 'min_preload_static')
"""Columns that a preload error (centre distance) moves: the screw must supply it too."""


def result_columns(quantities: Sequence[Quantity]) -> list[str]:
    """The result columns that ``quantities`` fill, in table order."""
    return [name for name, (q, _, _) in RESULT_COLUMNS.items() if q in quantities]


@dataclass(frozen=True)
class Run:
    """One independent computation.

    Attributes:
        config: The point's configuration (centre-distance errors already taken out
            as a preload error).
        delta1: Preload of the DTE run [m] (the configured one plus the preload error).
        settings: What to compute and how.
        key: Identity of the run (a digest of all the above, see ``engine``).
    """

    config: Config
    delta1: float
    settings: MapSettings
    key: str = field(default='', compare=False)


def _static_part(config: Config) -> tuple:
    """The part of a configuration a simulator is built from (not the commands)."""
    from antibacklash_ros.config import to_mapping

    data = to_mapping(config)
    data['input'] = {k: v for k, v in data['input'].items() if k != 'torque'}
    data['preload'] = {k: v for k, v in data['preload'].items() if k != 'delta1'}
    return repr(sorted((k, repr(v)) for k, v in data.items()))


def search_duration(config: Config, settings: MapSettings) -> float | None:
    """Run length of the bisection [s]: the setting, or None for the search's default.

    With gap errors (runout, tooth spacing) the default of 4 mesh cycles would
    see a sixth of a revolution: each run then lasts a whole revolution (Z mesh
    cycles, at least 10 ms) after ``settle``, so every tooth and every phase of
    the runout meets every mesh once.
    """
    from antibacklash_ros.model.errors import gap_error_samples

    if settings.duration is not None or gap_error_samples(config, samples=1) is None:
        return settings.duration
    speed = abs(config.initial.speed)
    revolution = 2.0 * math.pi / speed if speed > 0 else 1.0
    settle = settings.settle if settings.criterion is SeparationCriterion.STEADY else 0.0
    return settle + max(0.01, min(revolution, 1.0))


def _min_preload(run: Run, sim: Simulator) -> dict[str, float]:
    config, s = run.config, run.settings
    found = min_preload_search(
        config, config.input.torque, config.initial.speed, s.criterion, search_duration(config, s), s.settle,
        s.tolerance, simulator=sim,
    )
    return {
        'min_preload': found.delta1,
        'min_preload_static': static_min_preload(sim.mechanism, config.input.torque),
        'min_preload_runs': float(found.simulations),
    }


def _dte(run: Run) -> dict[str, float]:
    from antibacklash_ros.model.mechanism import Mechanism
    from antibacklash_ros.model.simulator import Simulator, record_steps

    config, settle = run.config, run.settings.settle
    duration = config.simulation.duration
    if not 0.0 <= settle < duration:
        raise ValueError(f'settle = {settle:g} s: must be shorter than simulation.duration = {duration:g} s')
    integ = config.integrator
    sim = Simulator(
        Mechanism.from_config(config), integ.time_step, torque=config.input.torque, delta1=run.delta1,
        rack_force=config.load.force, speed=config.initial.speed, position=config.initial.position,
        method=integ.method, fallback_step=integ.fallback_step,
    )
    every = record_steps(config.simulation.output_interval, sim.time_step)
    rise, level = config.input.torque_rise_time, config.input.torque

    def advance(seconds: float, record: int):  # noqa: ANN202
        steps = math.floor((sim.time + seconds) / sim.time_step + 1e-6) - sim.steps
        profile = None
        if rise > 0:
            t = (sim.steps + np.arange(steps)) * sim.time_step
            profile = level * np.minimum(1.0, t / rise)
        return sim.advance_steps(steps, record, profile)

    if settle > 0.0:
        advance(settle, 0)
        sim.reset_min_gap()
    te = advance(duration - settle, every).te
    gap = sim.min_gap.copy()
    mean = float(te.mean()) if te.size else math.nan
    return {
        'te_mean': mean,
        'te_peak_to_peak': float(te.max() - te.min()) if te.size else math.nan,
        'te_rms': float(np.sqrt(np.mean((te - mean) ** 2))) if te.size else math.nan,
        'min_gap_12': float(gap[0]), 'min_gap_13': float(gap[1]),
        'min_gap_24': float(gap[2]), 'min_gap_34': float(gap[3]),
        'separated': float(np.min(gap) < -CONTACT_SLACK),
    }


def evaluate_run(run: Run, simulator: Simulator | None = None) -> dict[str, float]:
    """Compute one run's results (the columns of :data:`RESULT_COLUMNS` its quantities fill).

    Args:
        run: The run.
        simulator: A :func:`~antibacklash_ros.model.preload_search.simulator_for` of the
            run's configuration to reuse for the bisection; built when None.
    """
    out: dict[str, float] = {}
    if Quantity.MIN_PRELOAD in run.settings.quantities:
        sim = simulator_for(run.config, run.config.initial.speed) if simulator is None else simulator
        out.update(_min_preload(run, sim))
    if Quantity.DTE in run.settings.quantities:
        out.update(_dte(run))
    return out


@functools.lru_cache(maxsize=1)
def gap_errors_supported() -> bool:
    """Whether the integrator takes the gap errors of ``model/errors.py`` (runout, tooth spacing).

    Decided by behaviour, not by a flag: a mechanism built with a runout must
    differ from one without (its pickled content, tables and all), else the
    errors would not reach the integrator. Until they do, only the
    centre-distance errors act (as a preload error) and the map refuses to vary
    the others rather than repeat one point.
    """
    import pickle

    from antibacklash_ros.config import load_config
    from antibacklash_ros.model.mechanism import Mechanism

    ideal = Mechanism.from_config(load_config())
    eccentric = Mechanism.from_config(load_config(overrides=['errors.runout=[1.0e-6, 0, 0]']))
    return pickle.dumps(ideal) != pickle.dumps(eccentric)


def compiled_in_this_process() -> int:
    """Number of compiled-loop signatures this process compiled instead of loading numba's cache."""
    from antibacklash_ros.model import kernel

    total = 0
    for value in vars(kernel).values():
        stats = getattr(value, 'stats', None)
        if stats is not None and hasattr(stats, 'cache_misses'):
            total += sum(stats.cache_misses.values())
    return total


def evaluate_chunk(runs: Sequence[Run]) -> list[tuple[str, dict[str, float], dict[str, Any]]]:
    """Evaluate runs one after the other in this process (the task a worker receives).

    Returns:
        Per run: its key, its results, and diagnostics (``pid``, ``seconds`` of
        wall time, ``compiled``: signatures this process had to compile so far).
    """
    out = []
    sims: dict[tuple, Simulator] = {}
    for run in runs:
        start = time.perf_counter()
        sim = None
        if Quantity.MIN_PRELOAD in run.settings.quantities:
            part = _static_part(run.config)
            if part not in sims:
                sims.clear()  # runs come grouped: keep one
                sims[part] = simulator_for(run.config, run.config.initial.speed)
            sim = sims[part]
        result = evaluate_run(run, sim)
        diag = {'pid': os.getpid(), 'seconds': time.perf_counter() - start, 'compiled': compiled_in_this_process()}
        out.append((run.key, result, diag))
    return out
