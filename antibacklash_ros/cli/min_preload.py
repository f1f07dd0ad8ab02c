"""``antibacklash min-preload``: the smallest preload delta1 that keeps every mesh in contact."""

from __future__ import annotations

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

METHODS = ('static', 'paper', 'harmonic', 'nonlinear')
GENERIC_METHODS = ('static', 'nonlinear')
"""The methods that apply to every mechanism with a preload (the others are the three-pinion's)."""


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
        'printed; harmonic: full harmonic balance; nonlinear: bisection on full simulations. For '
        'mechanism.kind split_pinion (spring torque T_p [N m]: the sign of T matters, a reverse torque '
        'unloads the driven half) and dual_pinion (bias T_b [N m]) static and nonlinear apply.',
    )
    add_config_options(parser)
    parser.add_argument('--torque', default=None, metavar='NM',
                        help='torque(s) T [N m]: 24, 0,12,24 or START:STOP:STEP such as 0:48:6 (a step: '
                        'map --vary takes START:STOP:N, a count) (default input.torque)')
    parser.add_argument('--speed', default=None, metavar='RAD_S',
                        help='speed(s) of pinion 1 [rad/s], same forms (default initial.speed)')
    parser.add_argument('--methods', default='static,paper,harmonic,nonlinear',
                        help=f'comma-separated subset of {",".join(METHODS)}')
    parser.add_argument('--harmonics', type=int, default=None,
                        help='harmonics m of both harmonic methods (default: 2 for paper, as printed; 64 for '
                        'harmonic, converged)')
    parser.add_argument('--criterion', choices=('steady', 'step'), default='steady',
                        help='nonlinear: judge the steady state only, or the torque-step transient too')
    parser.add_argument('--tolerance', type=float, default=5e-9, metavar='M', help='bisection tolerance [m]')
    parser.add_argument('--out', type=output_file, metavar='FILE.csv', help='write the table as CSV (SI units)')
    parser.add_argument('--plot', type=plot_file, metavar='FILE.png', help='plot minimum preload against torque')
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    from antibacklash_ros.config.choices import MechanismKind
    from antibacklash_ros.model.analysis import min_preload_curve
    from antibacklash_ros.model.mechanisms.registry import mechanism_kind, preload_channel

    config = config_from_args(args)
    torques = parse_values(args.torque, '--torque') if args.torque else np.array([config.input.torque])
    from antibacklash_ros.config.schema import check_command

    for torque in torques:  # the rule of every torque command: finite, within input.max_torque
        check_command('torque', float(torque), config.input, '--torque')
    speeds = parse_values(args.speed, '--speed') if args.speed else np.array([config.initial.speed])
    methods = [m.strip() for m in args.methods.split(',') if m.strip()]
    unknown = sorted(set(methods) - set(METHODS))
    if unknown or not methods:
        raise CliError(f'--methods {args.methods!r}: choose from {", ".join(METHODS)}')
    if args.harmonics is not None and not 1 <= args.harmonics <= 512:
        raise CliError(f'--harmonics {args.harmonics}: expected 1..512')
    kind = mechanism_kind(config)
    if kind is not MechanismKind.THREE_PINION:
        if preload_channel(kind) is None:
            raise CliError(f"mechanism.kind = '{kind.value}' has no preload: its backlash cannot be removed")
        if args.methods == parser_default_methods():
            methods = list(GENERIC_METHODS)
        others = [m for m in methods if m not in GENERIC_METHODS]
        if others:
            raise CliError(f"--methods {','.join(others)}: Eq. 7-8 and the harmonic balance apply to three_pinion "
                           f"only; for mechanism.kind = '{kind.value}' use {','.join(GENERIC_METHODS)}")
        return _run_other_kind(args, config, torques, speeds, methods)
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
    used = [f'{name} m = {m}' for name, m in (('paper', curve.harmonics), ('harmonic', curve.full_harmonics))
            if name in names]
    print(f'({"; ".join([*used, f"nonlinear criterion: {curve.criterion.value}"])})')
    for name in names[2:]:
        _note_beyond_bound(name, curve.torque, columns[name], config.input.max_preload, 1e-6, 'um',
                           'input.max_preload')
    _note_load_mode(config, names)
    if args.out:
        with atomic_output(args.out) as tmp:
            np.savetxt(tmp, np.column_stack(list(columns.values())), delimiter=',',
                       header=','.join(names), comments='', fmt='%.10g')
        print(f'wrote {args.out}')
    if args.plot:
        from antibacklash_ros.cli.plots import preload_curve

        preload_curve(curve, args.plot)
        print(f'wrote {args.plot}')
    return 0


def _note_load_mode(config, names: list[str]) -> None:  # noqa: ANN001
    """Say that the closed forms hold the rack force at -T/R (``load.mode constant_speed``): under
    an external load the rack accelerates and the static value is not the mechanism's (1.116 um
    beside the bisection's 1.330 um at 24 N m, printed side by side without a word)."""
    from antibacklash_ros.config.choices import LoadMode

    closed = [n for n in names if n in ('static', 'paper', 'harmonic')]
    if closed and config.load.mode == LoadMode.EXTERNAL.value:
        verb = 'assumes' if len(closed) == 1 else 'assume'
        print(f'note: {", ".join(closed)} {verb} load.mode constant_speed (rack force -T/R, no acceleration); '
              'under load.mode external only nonlinear is the mechanism\'s')


def _note_beyond_bound(method: str, torques: np.ndarray, values: np.ndarray, bound: float, unit_scale: float,
                       unit: str, field: str) -> None:
    """Print a note where a method's required preload is above what a preload command may be.

    Args:
        unit_scale: One displayed unit in SI (1e-6 for um).
    """
    over = np.flatnonzero(np.asarray(values) > bound)
    if not over.size:
        return
    worst = over[np.argmax(np.asarray(values)[over])]
    at = ', '.join(f'{t:g}' for t in np.asarray(torques)[over][:6]) + (', ...' if over.size > 6 else '')
    print(f'note: {method} needs more than {field} = {bound / unit_scale:g} {unit} at T = {at} N m (up to '
          f'{values[worst] / unit_scale:.4f} {unit}): the node and replays refuse such a preload command; '
          f'raise {field} to use it')


def parser_default_methods() -> str:
    """The ``--methods`` default (all the three-pinion's methods)."""
    return ','.join(METHODS)


def _run_other_kind(args: argparse.Namespace, config, torques: np.ndarray, speeds: np.ndarray,  # noqa: ANN001
                    methods: list[str]) -> int:
    """min-preload for a kind other than the paper's: closed form and bisection on its preload."""
    from antibacklash_ros.config import replace_fields
    from antibacklash_ros.model.mechanisms.preload import required_preload
    from antibacklash_ros.model.mechanisms.registry import build_mechanism
    from antibacklash_ros.model.simulator import Simulator

    mech = build_mechanism(config)
    channel = mech.preload
    rows = []
    progress = Progress('searching')
    try:
        for i, speed in enumerate(speeds):
            sim = Simulator.from_config(replace_fields(config, {'initial.speed': float(speed)})) \
                if 'nonlinear' in methods else None
            for j, torque in enumerate(torques):
                row = [float(torque), float(speed)]
                if 'static' in methods:
                    row.append(mech.static_required_preload([torque]))
                if sim is not None:
                    done = (i * len(torques) + j) / (len(torques) * len(speeds))
                    found = required_preload(
                        sim, _step_drive(float(torque), args.criterion, duration=_duration(mech, float(speed))),
                        np.array([torque]), rtol=1e-3, atol=args.tolerance,
                        progress=lambda f, d=done: progress(d + f / (len(torques) * len(speeds))))
                    row.append(found.value)
                rows.append(row)
    finally:
        progress.done()
    names = ['torque', 'speed'] + [m for m in GENERIC_METHODS if m in methods]
    unit = channel.unit
    shown, scale = ('um', 1e6) if unit == 'm' else (unit.replace('*', ' '), 1.0)
    units = {'torque': '[N m]', 'speed': '[rad/s]'}
    print(f'required {channel.name.value} of {mech.kind.value}: {channel.description}')
    print('  '.join(f'{n + " " + units.get(n, "[" + shown + "]"):>16s}' for n in names))
    for row in rows:
        print('  '.join(f'{v * (1.0 if i < 2 else scale):16.4f}' for i, v in enumerate(row)))
    print(f'(nonlinear criterion: {args.criterion})')
    _note_load_mode(config, names)
    table = np.array(rows)
    for k, name in enumerate(names[2:], start=2):
        # the N m preloads are commands bounded by input.max_torque (schema.command_bounds)
        bound, field = (config.input.max_preload, 'input.max_preload') if unit == 'm' else \
            (config.input.max_torque, 'input.max_torque')
        _note_beyond_bound(name, table[:, 0], table[:, k], bound, 1.0 / scale, shown, field)
    if args.out:
        with atomic_output(args.out) as tmp:
            np.savetxt(tmp, np.array(rows), delimiter=',', header=','.join(names), comments='', fmt='%.10g')
        print(f'wrote {args.out}')
    if args.plot:
        from antibacklash_ros.cli.plots import required_preload_curve

        table = np.array(rows)
        columns = {n: table[:, k] for k, n in enumerate(names) if k >= 2}
        required_preload_curve(table[:, 0], columns, unit, f'{mech.kind.value}: required {channel.name.value}',
                               args.plot)
        print(f'wrote {args.plot}')
    return 0


def _duration(mech, speed: float) -> float:  # noqa: ANN001
    """Run length: 4 mesh cycles, at least 10 ms, plus 10 ms to settle."""
    from antibacklash_ros.model.mechanisms.comparison import mesh_period

    period = mesh_period(mech, speed)
    return max(0.01, min(4.0 * period, 1.0)) + 0.01


def _step_drive(torque: float, criterion: str, duration: float, settle: float = 0.01):  # noqa: ANN202
    """A run of the torque step from rest; ``steady`` forgets the first ``settle`` seconds."""
    def drive(sim) -> None:  # noqa: ANN001
        sim.torque = torque
        if criterion == 'steady':
            sim.advance(settle)
            sim.reset_min_gap()
            sim.advance(duration - settle)
        else:
            sim.advance(duration)
    return drive
