"""``antibacklash map``: minimum preload and DTE over a grid, a Latin hypercube or Monte Carlo samples.

The points run in parallel (local processes by default, or a Dask cluster),
their results go to a tidy table (Parquet or CSV, SI units), a plot shows them
over the first two axes, and a map that was interrupted picks up where it
stopped: each finished point is appended to ``OUT.journal`` at once, keyed by
its inputs, and a rerun of the same command computes only what is missing.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from antibacklash_ros.cli.common import CliError, TimeLeft, add_config_options, config_from_args, output_file, plot_file
from antibacklash_ros.config import ConfigError, to_mapping

if TYPE_CHECKING:
    import argparse

    from antibacklash_ros.config import Config
    from antibacklash_ros.mapping.axes import Axis, FieldRef
    from antibacklash_ros.mapping.evaluate import Quantity

IGNORED_ALWAYS = ('node.', 'topics.', 'input.max_torque', 'input.max_preload', 'input.max_rack_force')
"""Fields no map point reads (the node's pacing, topic names, command bounds)."""
DTE_ONLY = ('simulation.duration', 'simulation.output_interval', 'input.torque_rise_time')
"""Fields only the DTE run reads (the bisection has its own run length and a step torque)."""
LARGE_MAP = 10_000
"""Points from which the map says how long their preparation takes before its progress line."""
PREPARE_SECONDS = 1.5e-4
"""Preparation of a point (its configuration and keys) [s], measured: 100 000 points in 13-15 s."""
GAP_ERROR_FIELDS = ('errors.runout', 'errors.runout_phase', 'errors.spacing_sigma', 'errors.spacing_seed',
                    'errors.layout_angle', 'errors.samples')
"""Fields that act only through the gap errors of the integrator."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    parser = sub.add_parser(
        'map', help='design maps: minimum preload and DTE over grids, Latin hypercubes, Monte Carlo',
        description='Minimum preload (nonlinear bisection, as min-preload) and/or DTE (a nonlinear run, as '
        'simulate) at every point of a grid or Latin hypercube over configuration fields, or of Monte Carlo '
        'samples of manufacturing errors; in parallel, resumable, to a Parquet or CSV table (SI units).',
    )
    add_config_options(parser)
    parser.add_argument('--vary', action='append', default=[], metavar='FIELD=START:STOP:N',
                        help='a varied field: START:STOP:N (N values, both ends: a count, where min-preload '
                        '--torque takes a step) or a,b,c; with --sample lhs '
                        'LOW:HIGH; list elements as stiffness.phases[2] (repeatable; the first two are plotted)')
    parser.add_argument('--sample', default='grid', metavar='grid|lhs:N',
                        help='every combination of the --vary values (default) or N Latin-hypercube points')
    parser.add_argument('--compute', default='min-preload', metavar='WHAT',
                        help='min-preload, dte or min-preload,dte (default min-preload)')
    parser.add_argument('--criterion', choices=('steady', 'step'), default='steady',
                        help='min-preload: judge the steady state only, or the torque-step transient too')
    parser.add_argument('--tolerance', type=float, default=5e-9, metavar='M', help='bisection tolerance [m]')
    parser.add_argument('--settle', type=float, default=0.01, metavar='S',
                        help='time not counted by the steady criterion and the DTE statistics [s]')
    parser.add_argument('--search-duration', type=float, default=None, metavar='S',
                        help='run length of each bisection run [s] (default 4 mesh cycles, >= 10 ms, + settle)')
    mc = parser.add_argument_group('Monte Carlo of manufacturing errors')
    mc.add_argument('--error', action='append', default=[], metavar='FIELD=DIST',
                    help='a random error field: normal:MEAN:STD, uniform:LOW:HIGH or rayleigh:SCALE, e.g. '
                    'errors.centre_distance=normal:0:2e-6 (a list field without index: each element; repeatable)')
    mc.add_argument('--samples', default='auto', metavar='N|auto',
                    help='samples per point; auto: from --half-width at the target probability (default)')
    mc.add_argument('--half-width', type=float, default=0.005, metavar='P',
                    help='auto: half-width the 95 %% interval must reach at 1 - --contact-probability (default 0.005)')
    mc.add_argument('--contact-probability', type=float, default=0.99, metavar='P',
                    help='target probability of keeping contact (default 0.99)')
    mc.add_argument('--preload', action='append', type=float, default=[], metavar='M',
                    help='preload delta1 [m] at which to give the probability of separation (default preload.delta1)')
    parser.add_argument('--seed', type=int, default=0, help='seed of the Latin hypercube and the Monte Carlo')
    parser.add_argument('--out', required=True, type=output_file, metavar='FILE',
                        help='table: .parquet or .csv (journal: FILE.journal)')
    parser.add_argument('--plot', type=plot_file, metavar='FILE.png',
                        help='heat map over the first two axes (Monte Carlo: P(separation))')
    parser.add_argument('--scheduler', default=None, metavar='ADDRESS',
                        help='local (processes, the default), serial, dask (Dask configuration) or a Dask scheduler '
                        'address tcp://host:8786; default: Dask when its configuration names a scheduler')
    parser.add_argument('--workers', type=int, default=None, metavar='N', help='local processes (default: all cores)')
    parser.add_argument('--fresh', action='store_true', help='ignore and replace the journal of an earlier run')
    parser.set_defaults(func=run)


def _quantities(text: str) -> tuple[Quantity, ...]:
    from antibacklash_ros.mapping.evaluate import Quantity

    names = [t.strip() for t in text.split(',') if t.strip()]
    try:
        wanted = {Quantity(n) for n in names}
    except ValueError:
        raise CliError(f'--compute {text!r}: choose min-preload, dte or min-preload,dte') from None
    if not wanted:
        raise CliError(f'--compute {text!r}: choose min-preload, dte or min-preload,dte')
    return tuple(q for q in Quantity if q in wanted)


def check_effect(ref: FieldRef, quantities: tuple[Quantity, ...], option: str) -> None:
    """Refuse a field that the map's points do not read (it would only repeat the same point).

    Raises:
        ConfigError: Saying why the field has no effect here.
    """
    from antibacklash_ros.mapping.evaluate import Quantity, gap_errors_supported

    name = ref.field
    if any(name == f or name.startswith(f) for f in IGNORED_ALWAYS if f.endswith('.')) or name in IGNORED_ALWAYS:
        raise ConfigError(f'{option} {ref.name}: no map point reads it (node and command settings)')
    if name in DTE_ONLY and Quantity.DTE not in quantities:
        raise ConfigError(f'{option} {ref.name}: only the DTE run reads it; add --compute dte')
    if name == 'preload.delta1' and Quantity.MIN_PRELOAD in quantities:
        raise ConfigError(f'{option} {ref.name}: the min-preload bisection sets it; vary it with --compute dte')
    if name in GAP_ERROR_FIELDS and not gap_errors_supported():
        raise ConfigError(f'{option} {ref.name}: the integrator does not take gap errors yet (issue 9); only '
                          'errors.centre_distance acts (as a preload error)')


MECHANISM_SECTIONS = ('mechanism.', 'pinion.', 'rack.', 'stiffness.', 'damping.', 'backlash.', 'errors.',
                      'travel.', 'sensor.')
"""Sections whose fields act on the points only through the mechanism built from them."""
ACTS_OUTSIDE_THE_MECHANISM = ('errors.centre_distance', 'mechanism.kind')
"""Fields of those sections that act otherwise (the centre-distance errors as a preload error)."""


def check_mechanism_effect(axis: Axis, config: Config, refs: dict[str, FieldRef]) -> None:
    """Refuse an axis whose lowest and highest values build the same mechanism: a field of
    another ``mechanism.kind``, another stiffness model, an error that is off, or the sensor's,
    which the points never read (a map of identical rows).

    Raises:
        ConfigError: Naming the field and the two values.
    """
    from antibacklash_ros.mapping import axes as ax
    from antibacklash_ros.model.mechanisms.registry import build_mechanism

    name = axis.ref.field
    if not name.startswith(MECHANISM_SECTIONS) or name in ACTS_OUTSIDE_THE_MECHANISM or axis.low == axis.high:
        return
    try:
        low, high = (build_mechanism(ax.point_config(config, {axis.ref.name: value}, refs))
                     for value in (axis.low, axis.high))
    except (ConfigError, ValueError):
        return  # the points say what is wrong with them
    if _same(low, high):
        raise ConfigError(f'--vary {axis.ref.name}: no map point reads it here (the mechanism at {axis.low:g} is '
                          f'the one at {axis.high:g}: a field of another mechanism.kind or stiffness model, an '
                          'error that is off, or the sensor model, which the points do not apply)')


def _same(a: Any, b: Any) -> bool:
    """Equal as built: dataclasses field by field, arrays element by element (NaN equal to NaN)."""
    import dataclasses

    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        return type(a) is type(b) and all(_same(getattr(a, f.name), getattr(b, f.name))
                                          for f in dataclasses.fields(a))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        if a.shape != b.shape:
            return False
        if a.dtype.kind in 'fc' and b.dtype.kind in 'fc':
            return bool(np.array_equal(a, b, equal_nan=True))
        return bool(np.array_equal(a, b))
    if isinstance(a, tuple | list) and isinstance(b, tuple | list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _settings(args: argparse.Namespace, quantities: tuple[Quantity, ...]):  # noqa: ANN202
    from antibacklash_ros.mapping.evaluate import MapSettings
    from antibacklash_ros.model.preload_search import SeparationCriterion

    if not (args.tolerance > 0 and np.isfinite(args.tolerance)):
        raise CliError(f'--tolerance {args.tolerance}: must be a positive length [m]')
    if not (args.settle >= 0 and np.isfinite(args.settle)):
        raise CliError(f'--settle {args.settle}: must be a non-negative time [s]')
    if args.search_duration is not None and not (args.search_duration > args.settle):
        raise CliError(f'--search-duration {args.search_duration}: must be longer than --settle')
    return MapSettings(quantities, SeparationCriterion(args.criterion), args.tolerance, args.settle,
                       args.search_duration)


def build_points(args: argparse.Namespace, config: Config, quantities: tuple[Quantity, ...]):  # noqa: ANN202
    """The map's points and its axes (validated; one-line errors)."""
    from antibacklash_ros.mapping import axes as ax
    from antibacklash_ros.mapping import monte_carlo as mc
    from antibacklash_ros.mapping.engine import Point

    sampling, _, count = args.sample.partition(':')
    if sampling not in ('grid', 'lhs') or (sampling == 'lhs') != bool(count):
        raise CliError(f'--sample {args.sample!r}: expected grid or lhs:N')
    if sampling == 'lhs':
        if not count.isdigit() or int(count) < 1:
            raise CliError(f'--sample {args.sample!r}: N must be a whole number >= 1')
        if not args.vary:
            raise CliError('--sample lhs needs at least one --vary FIELD=LOW:HIGH')
    axes = [ax.parse_vary(v, sampling) for v in args.vary]
    specs = [mc.parse_error_spec(e) for e in args.error]
    refs = {a.ref.name: a.ref for a in axes}
    for spec in specs:
        refs.update({r.name: r for r in spec.refs})
    ax.check_distinct([a.ref for a in axes] + [r for s in specs for r in s.refs])
    for a in axes:
        check_effect(a.ref, quantities, '--vary')
        check_mechanism_effect(a, config, refs)
    for spec in specs:
        for r in spec.refs:
            check_effect(r, quantities, '--error')
    base = ax.grid_points(axes) if sampling == 'grid' else ax.latin_hypercube_points(axes, int(count), args.seed)
    samples = None
    if specs:
        n = _sample_count(args)
        drawn = {r.field for s in specs for r in s.refs}
        spacing = any(config.errors.spacing_sigma) or 'errors.spacing_sigma' in drawn
        if spacing:
            refs['errors.spacing_seed'] = ax.field_ref('errors.spacing_seed')
        samples = mc.draw_samples(specs, n, args.seed, spacing)
    points = []
    for values in base:
        for i, draw in enumerate(samples if samples is not None else [None]):
            point = dict(values)
            if draw is not None:
                point['sample'] = i
                point.update(draw)
            fields = {k: v for k, v in point.items() if k != 'sample'}
            points.append(Point(point, ax.point_config(config, fields, refs)))
    return points, axes, specs, refs


def _sample_count(args: argparse.Namespace) -> int:
    from antibacklash_ros.mapping.monte_carlo import samples_for_half_width

    if not 0.5 < args.contact_probability < 1.0:
        raise CliError(f'--contact-probability {args.contact_probability}: must be in (0.5, 1)')
    if args.samples == 'auto':
        if not 0.0 < args.half_width < 0.5:
            raise CliError(f'--half-width {args.half_width}: must be in (0, 0.5)')
        return samples_for_half_width(1.0 - args.contact_probability, args.half_width)
    if not args.samples.isdigit() or int(args.samples) < 1:
        raise CliError(f'--samples {args.samples!r}: a whole number >= 1 or auto')
    return int(args.samples)


class _PointProgress:
    """``map: 57/143 points, 12.3 s, 18.4 s left`` on stderr, after a second."""

    def __init__(self) -> None:
        self.start = time.monotonic()
        self.shown = False
        self.last = 0.0
        self._left = TimeLeft()

    def __call__(self, done: int, total: int) -> None:
        now = time.monotonic()
        left = self._left(done / total, now) if total else math.nan
        elapsed = now - self.start
        if elapsed < 1.0 or (now - self.last < 0.2 and done < total) or total == 0:
            return
        self.last = now
        self.shown = True
        sys.stderr.write(f'\rmap: {done}/{total} points  {elapsed:6.1f} s elapsed, {TimeLeft.text(left)} ')
        sys.stderr.flush()

    def done(self) -> None:
        if self.shown:
            sys.stderr.write('\n')
            sys.stderr.flush()


def table_columns(result: Any, refs: dict[str, FieldRef], quantities: tuple[Quantity, ...]):  # noqa: ANN201
    """The columns of the tidy table: point, varied and drawn fields, results."""
    from antibacklash_ros.mapping.evaluate import RESULT_COLUMNS, result_columns
    from antibacklash_ros.mapping.table import Column

    points = result.points
    cols: dict[str, Column] = {'point': Column(np.arange(len(points)), '', 'index of the point')}
    names = list(points[0].values) if points else []
    for name in names:
        if name == 'sample':
            cols[name] = Column([p.values[name] for p in points], '', 'Monte Carlo sample (seeded on its own)')
            continue
        ref = refs[name]
        values = np.array([p.values[name] for p in points])
        cols[name] = Column(values, ref.unit if ref.unit not in ('text', 'bool') else '', ref.info.spec.description)
    for name in result_columns(quantities):
        _, unit, desc = RESULT_COLUMNS[name]
        cols[name] = Column(np.array([r[name] for r in result.results]), unit, desc)
    if any(result.preload_errors):
        cols['preload_error'] = Column(np.array(result.preload_errors), 'm',
                                       'delta1 equivalent of the centre-distance errors (subtracted from min_preload)')
    return cols


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    from antibacklash_ros.mapping.engine import describe, run_map
    from antibacklash_ros.mapping.executors import make_executor, warm_cache
    from antibacklash_ros.mapping.journal import Journal, journal_path
    from antibacklash_ros.mapping.table import check_format, write_table

    out = Path(args.out)
    check_format(out)
    if args.workers is not None and args.workers < 1:
        raise CliError(f'--workers {args.workers}: must be at least 1')
    config = config_from_args(args)
    quantities = _quantities(args.compute)
    settings = _settings(args, quantities)
    points, axes, specs, refs = build_points(args, config, quantities)
    if specs and _min_preload_missing(quantities) and args.preload:
        raise CliError('--preload needs --compute min-preload (the DTE run holds its configured preload)')
    journal = Journal(journal_path(out), fresh=args.fresh)
    if journal.dropped:
        print(f'antibacklash map: note: dropped {journal.dropped} unfinished line(s) of {journal.path}',
              file=sys.stderr)
    if len(points) >= LARGE_MAP:
        print(f'map: {len(points)} points: preparing their runs (about {len(points) * PREPARE_SECONDS:.0f} s)',
              file=sys.stderr)
    compiled = warm_cache()
    executor = make_executor(args.scheduler, args.workers)
    progress = _PointProgress()
    start = time.perf_counter()
    try:
        result = run_map(points, settings, executor, journal, progress)
    finally:
        progress.done()
        executor.close()
        journal.close()
    seconds = time.perf_counter() - start
    cols = table_columns(result, refs, quantities)
    metadata = {**describe(settings), 'vary': args.vary, 'sample': args.sample, 'error': args.error,
                'seed': args.seed, 'config': to_mapping(config)}
    write_table(out, cols, metadata)
    journal.remove()
    worker_compiles = sum(1 for d in result.diagnostics if d['compiled'])
    print(f'map: {len(points)} points ({result.resumed} from the journal), {result.runs} runs in {seconds:.1f} s '
          f'on {executor.workers} {executor.name} worker(s); numba: {compiled} compiled here, '
          f'{worker_compiles} runs in workers that compiled')
    if specs:
        _monte_carlo_report(args, config, result, axes, quantities)
    print(f'wrote {out}')
    if args.plot:
        from antibacklash_ros.cli.map_plots import map_plot

        map_plot(cols, [a.ref.name for a in axes], args.plot,
                 monte_carlo=bool(specs), preloads=args.preload or [config.preload.delta1],
                 probability=args.contact_probability)
        print(f'wrote {args.plot}')
    return 0


def _min_preload_missing(quantities: tuple[Quantity, ...]) -> bool:
    from antibacklash_ros.mapping.evaluate import Quantity

    return Quantity.MIN_PRELOAD not in quantities


def _monte_carlo_report(args: argparse.Namespace, config: Config, result: Any, axes: list,
                        quantities: tuple[Quantity, ...]) -> None:
    from antibacklash_ros.mapping.monte_carlo import contact_preload, separation_probability, wilson_interval

    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(result.points):
        groups.setdefault(tuple(p.values[a.ref.name] for a in axes), []).append(i)
    preloads = args.preload or [config.preload.delta1]
    for key, index in groups.items():
        label = ', '.join(f'{a.ref.name} = {v:g}' for a, v in zip(axes, key)) or 'the configuration'
        print(f'Monte Carlo at {label}: {len(index)} samples')
        if not _min_preload_missing(quantities):
            required = np.array([result.results[i]['min_preload'] for i in index])
            for delta in preloads:
                est = separation_probability(required, delta)
                print(f'  P(separation at delta1 = {delta * 1e6:.4f} um) = {est.probability:.4f}  '
                      f'(95 % Wilson interval {est.low:.4f} .. {est.high:.4f}; {est.separated}/{est.samples})')
            estimate, conservative = contact_preload(required, args.contact_probability)
            text = f'{conservative * 1e6:.4f} um' if conservative is not None else 'needs more samples'
            print(f'  preload for {args.contact_probability:g} contact probability: {estimate * 1e6:.4f} um '
                  f'(with 95 % confidence: {text})')
        else:
            k = int(sum(result.results[i]['separated'] for i in index))
            low, high = wilson_interval(k, len(index))
            print(f'  P(separation at the configured preload) = {k / len(index):.4f}  '
                  f'(95 % Wilson interval {low:.4f} .. {high:.4f}; {k}/{len(index)})')


__all__ = ['ConfigError', 'add_parser', 'run']
