"""``antibacklash min-preload``: the smallest preload delta1 that keeps every mesh in contact."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.cli.common import CliError, Progress, add_config_options, config_from_args

if TYPE_CHECKING:
    import argparse

METHODS = ('static', 'paper', 'harmonic', 'nonlinear')


def parse_values(text: str, what: str) -> np.ndarray:
    """Read ``24``, ``0,12,24`` or ``START:STOP:STEP`` (stop included) as numbers.

    Raises:
        CliError: For text that is none of these.
    """
    try:
        if ':' in text:
            start, stop, step = (float(v) for v in text.split(':'))
            if step <= 0 or stop < start:
                raise ValueError
            return np.arange(start, stop + 0.5 * step, step)
        return np.array([float(v) for v in text.split(',')])
    except ValueError:
        raise CliError(f'{what} {text!r}: expected a number, a list a,b,c or START:STOP:STEP') from None


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    parser = sub.add_parser(
        'min-preload', help='minimum preload by closed form, harmonic balance and nonlinear search',
        description='Minimum preload delta1 [m] for which no mesh separates, by each method, for a torque '
        'or a torque (and speed) sweep. static: closed form with mean stiffness; paper: Eq. 7-8 as '
        'printed; harmonic: full harmonic balance; nonlinear: bisection on full simulations.',
    )
    add_config_options(parser)
    parser.add_argument('--torque', default=None, metavar='NM',
                        help='torque(s) T [N m]: 24, 0,12,24 or 0:48:6 (default input.torque)')
    parser.add_argument('--speed', default=None, metavar='RAD_S',
                        help='speed(s) of pinion 1 [rad/s], same forms (default initial.speed)')
    parser.add_argument('--methods', default='static,paper,harmonic,nonlinear',
                        help=f'comma-separated subset of {",".join(METHODS)}')
    parser.add_argument('--harmonics', type=int, default=2, help='harmonics m of Eq. 7 (default 2, as the paper)')
    parser.add_argument('--criterion', choices=('steady', 'step'), default='steady',
                        help='nonlinear: judge the steady state only, or the torque-step transient too')
    parser.add_argument('--tolerance', type=float, default=5e-9, metavar='M', help='bisection tolerance [m]')
    parser.add_argument('--out', metavar='FILE.csv', help='write the table as CSV (SI units)')
    parser.add_argument('--plot', metavar='FILE.png', help='plot minimum preload against torque')
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    from antibacklash_ros.model.analysis import min_preload_curve

    config = config_from_args(args)
    torques = parse_values(args.torque, '--torque') if args.torque else np.array([config.input.torque])
    speeds = parse_values(args.speed, '--speed') if args.speed else np.array([config.initial.speed])
    methods = [m.strip() for m in args.methods.split(',') if m.strip()]
    unknown = sorted(set(methods) - set(METHODS))
    if unknown or not methods:
        raise CliError(f'--methods {args.methods!r}: choose from {", ".join(METHODS)}')
    if not 1 <= args.harmonics <= 512:
        raise CliError(f'--harmonics {args.harmonics}: expected 1..512')
    progress = Progress('searching')
    try:
        curve = min_preload_curve(config, torques, speeds, methods, progress, harmonics=args.harmonics,
                                  criterion=args.criterion, tol=args.tolerance)
    finally:
        progress.done()
    columns = {'torque': curve.torque, 'speed': curve.speed}
    for name in METHODS:
        values = getattr(curve, name)
        if values is not None:
            columns[name] = values
    names = list(columns)
    units = {'torque': '[N m]', 'speed': '[rad/s]'}
    print('  '.join(f'{n + " " + units.get(n, "[um]"):>16s}' for n in names))
    for row in np.column_stack(list(columns.values())):
        cells = [f'{v:16.4f}' if i < 2 else f'{v * 1e6:16.4f}' for i, v in enumerate(row)]
        print('  '.join(cells))
    print(f'(harmonics m = {curve.harmonics}; nonlinear criterion: {curve.criterion.value})')
    if args.out:
        np.savetxt(Path(args.out), np.column_stack(list(columns.values())), delimiter=',',
                   header=','.join(names), comments='', fmt='%.10g')
        print(f'wrote {args.out}')
    if args.plot:
        from antibacklash_ros.cli.plots import preload_curve

        preload_curve(curve, args.plot)
        print(f'wrote {args.plot}')
    return 0
