"""``antibacklash compare``: the paper's three-pinion mechanism beside the conventional ones, on one case.

Runs every ``mechanism.kind`` on the same configuration (stiffness, damping, backlash,
integrator; :mod:`antibacklash_ros.model.mechanisms.comparison`): the paper's torque step,
a torque reversal, the preload each needs, and both again with rigid teeth. Prints the
table, writes it as CSV (SI units) and plots the transmission errors side by side.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.cli.common import (
    CliError,
    Progress,
    add_config_options,
    atomic_output,
    config_from_args,
    output_file,
    plot_file,
)

if TYPE_CHECKING:
    import argparse

    from antibacklash_ros.model.mechanisms.comparison import CompareCase, MechanismResult


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    parser = sub.add_parser(
        'compare', help='three-pinion vs single, split and dual pinion: DTE, lost motion, preload',
        description='Run the paper\'s mechanism and the conventional ones (single pinion, spring-loaded split '
        'pinion, dual pinion) on the same case: a torque step T at the configured speed (the paper\'s case), '
        'a reversal +T -> -T (ramps of --ramp s), the preload each needs to keep every mesh on its flank '
        '(closed form and bisection on the reversal), and both with rigid teeth. Values in SI units.',
    )
    add_config_options(parser)
    parser.add_argument('--torque', type=float, metavar='NM', help='torque T [N m] (default input.torque)')
    parser.add_argument('--kinds', default='three_pinion,single_pinion,split_pinion,dual_pinion',
                        help='comma-separated mechanism kinds, in row order')
    parser.add_argument('--rigid-factor', type=float, default=100.0, metavar='F',
                        help='mesh stiffness factor of the rigid-teeth runs (default 100; 0 = none)')
    parser.add_argument('--low-spring-preload', type=float, default=None, metavar='NM',
                        help='T_p of an extra split-pinion row below the reverse torque (default T/2; 0 = none)')
    parser.add_argument('--no-search', action='store_true', help='skip the nonlinear required-preload bisection')
    parser.add_argument('--tolerance', type=float, default=0.01, metavar='REL',
                        help='bisection tolerance relative to the static preload (default 0.01)')
    parser.add_argument('--step-duration', type=float, default=0.03, metavar='S', help='step run [s]')
    parser.add_argument('--settle', type=float, default=0.01, metavar='S', help='steady window starts [s]')
    parser.add_argument('--ramp', type=float, default=0.005, metavar='S', help='torque ramps of the reversal [s]')
    parser.add_argument('--reverse-at', type=float, default=0.015, metavar='S', help='reversal starts [s]')
    parser.add_argument('--duration', type=float, default=0.03, metavar='S', help='reversal run [s]')
    parser.add_argument('--out', type=output_file, metavar='FILE.csv', help='write the table as CSV (SI units)')
    parser.add_argument('--plot', type=plot_file, metavar='FILE.png', help='plot TE against time, every mechanism')
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    from antibacklash_ros.config.choices import MechanismKind, parse_choice
    from antibacklash_ros.model.mechanisms.comparison import TABLE_COLUMNS, CompareCase, compare, table_rows

    config = config_from_args(args, {'input.torque': args.torque})
    kinds = [parse_choice(MechanismKind, '--kinds', k.strip()) for k in args.kinds.split(',') if k.strip()]
    if not kinds:
        raise CliError(f'--kinds {args.kinds!r}: name at least one mechanism kind')
    if not 0 < args.tolerance < 1:
        raise CliError(f'--tolerance {args.tolerance!r}: expected a fraction in (0, 1)')
    torque = config.input.torque
    if torque <= 0:
        # the case steps to +T and reverses through -T: both directions are in it already
        raise CliError(f'--torque (input.torque) = {torque:g}: the comparison steps to +T and reverses to -T, '
                       'so it needs T > 0 (both directions are in it)')
    low = 0.5 * torque if args.low_spring_preload is None else args.low_spring_preload
    try:
        case = CompareCase(torque=torque, step_duration=args.step_duration, settle=args.settle, ramp=args.ramp,
                           reverse_at=args.reverse_at, duration=args.duration, rigid_factor=args.rigid_factor,
                           search=not args.no_search, rtol=args.tolerance, low_spring_preload=max(0.0, low))
    except ValueError as err:
        raise CliError(str(err)) from None
    progress = Progress('comparing')
    try:
        results = compare(config, case, kinds, progress)
    finally:
        progress.done()
    print(report(results, case, config.initial.speed))
    if args.out:
        _write_csv(Path(args.out), TABLE_COLUMNS, table_rows(results))
        print(f'wrote {args.out}')
    if args.plot:
        from antibacklash_ros.cli.plots import comparison

        comparison(results, case, args.plot)
        print(f'wrote {args.plot}')
    return 0


def _fmt(value: float, scale: float, digits: int = 3) -> str:
    return '-' if value is None or not math.isfinite(value) else f'{value * scale:.{digits}f}'


def _preload_text(r: MechanismResult, value: float) -> str:
    if r.preload is None or not math.isfinite(value):
        return '-'
    if r.preload.unit == 'm':
        return f'{value * 1e6:.3f} um'
    return f'{value:.2f} N m'


def report(results: list[MechanismResult], case: CompareCase, speed: float) -> str:
    """The comparison as readable text (µm, N, N m)."""
    lines = [f'case: T = {case.torque:g} N m step and +-{case.torque:g} N m reversal at '
             f'{speed * 30 / np.pi:.0f} rpm (rack force -T/R unless load.mode = external); '
             f'TE = rack position - rack travel of the driven pinion',
             '']
    head = ('mechanism', 'preload', 'F_pre [N]', 'req. static', 'req. nonlin.', 'F_req [N]', 'TE mean [um]',
            'DTE p-p [um]', 'DTE rms [um]', 'lost motion [um]', 'F_max [N]', 'contact')
    rows = []
    for r in results:
        e = r.elastic
        contact = ('yes' if e.step_contact else 'no') + '/' + ('yes' if e.reversal_contact else 'no')
        rows.append((r.label, _preload_text(r, r.preload_value), _fmt(r.preload_force, 1, 0),
                     _preload_text(r, r.required_static), _preload_text(r, r.required_nonlinear),
                     _fmt(r.required_force, 1, 0), _fmt(e.te_mean, 1e6), _fmt(e.dte_p2p, 1e6), _fmt(e.dte_rms, 1e6),
                     _fmt(e.lost_motion, 1e6), _fmt(max(e.step_max_force, e.reversal_max_force), 1, 0), contact))
    lines += _columns(head, rows)
    if any(r.rigid is not None for r in results):
        lines += ['', f'rigid teeth (mesh stiffness x {case.rigid_factor:g}; delta1 / {case.rigid_factor:g}, '
                  'T_p and T_b unchanged):']
        head2 = ('mechanism', 'TE mean [um]', 'DTE p-p [um]', 'DTE rms [um]', 'lost motion [um]', 'contact')
        rows2 = []
        for r in results:
            g = r.rigid
            if g is None:
                continue
            contact = ('yes' if g.step_contact else 'no') + '/' + ('yes' if g.reversal_contact else 'no')
            rows2.append((r.label, _fmt(g.te_mean, 1e6, 4), _fmt(g.dte_p2p, 1e6, 4), _fmt(g.dte_rms, 1e6, 4),
                          _fmt(g.lost_motion, 1e6, 4), contact))
        lines += _columns(head2, rows2)
    lines += ['', 'F_pre: mean mesh force at T = 0 at the configured preload; req.: preload that keeps every mesh '
              'on its flank (static closed form; nonlinear bisection on the reversal run); F_req: mesh force '
              'at the nonlinear one; DTE in the steady state of the step; lost motion: mean TE held at -T minus '
              'at +T; F_max: largest mesh force; contact: every mesh on its flank in the step\'s steady state / '
              'through the reversal.']
    return '\n'.join(lines)


def _columns(head: tuple[str, ...], rows: list[tuple[str, ...]]) -> list[str]:
    widths = [max(len(head[i]), *(len(r[i]) for r in rows)) for i in range(len(head))]
    out = ['  '.join(h.rjust(w) if i else h.ljust(w) for i, (h, w) in enumerate(zip(head, widths, strict=True)))]
    for row in rows:
        out.append('  '.join(c.rjust(w) if i else c.ljust(w) for i, (c, w) in enumerate(zip(row, widths,
                                                                                              strict=True))))
    return out


def _write_csv(path: Path, columns: tuple[str, ...], rows: list[list[object]]) -> None:
    """Write the table whole or not at all (:func:`~antibacklash_ros.cli.common.atomic_output`)."""
    with atomic_output(path) as tmp, tmp.open('w', encoding='utf-8', newline='') as file:
        writer = csv.writer(file)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([f'{v:.10g}' if isinstance(v, float) else v for v in row])
