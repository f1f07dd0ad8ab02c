"""``antibacklash simulate``: a torque step (or profile) through the model, to CSV, a plot or a bag."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.cli.common import CliError, Progress, add_config_options, config_from_args

if TYPE_CHECKING:
    import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    parser = sub.add_parser(
        'simulate', help='simulate a torque step or profile; CSV, plot (Fig. 3) or bag',
        description='Simulate the mechanism from its preloaded state under a torque step (or a '
        'scenario profile). Writes CSV with the columns t, theta1, theta2, theta3, x, x12, x13, x24, '
        'x34, te in s, rad and m.',
    )
    add_config_options(parser)
    parser.add_argument('--duration', type=float, metavar='S', help='simulated time [s] (simulation.duration)')
    parser.add_argument('--torque', type=float, metavar='NM', help='step torque T [N m] (input.torque)')
    parser.add_argument('--preload', type=float, metavar='M', help='preload delta1 [m] (preload.delta1)')
    parser.add_argument('--rise-time', type=float, metavar='S',
                        help='ramp the torque over S seconds (input.torque_rise_time; 0 = step)')
    parser.add_argument('--interval', type=float, metavar='S', help='output interval [s] (simulation.output_interval)')
    parser.add_argument('--out', metavar='FILE.csv', help='CSV file to write (default: a summary only)')
    parser.add_argument('--plot', metavar='FILE.png', help='plot the transmission errors against time')
    from antibacklash_ros.cli.bag import add_scenario_options

    add_scenario_options(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    config = config_from_args(args, {
        'simulation.duration': args.duration, 'input.torque': args.torque, 'preload.delta1': args.preload,
        'input.torque_rise_time': args.rise_time, 'simulation.output_interval': args.interval,
    })
    if args.bag:
        from antibacklash_ros.cli.bag import run_scenario_bag

        return run_scenario_bag(args, config)
    from antibacklash_ros.model.simulator import Simulator

    sim = Simulator.from_config(config)
    profile = _torque_profile(args, config)
    progress = Progress('simulating')
    try:
        traj = sim.run(config.simulation.duration, config.simulation.output_interval,
                       torque_profile=profile, progress=progress)
    finally:
        progress.done()
    if args.out:
        _write_csv(Path(args.out), traj)
    if args.plot:
        from antibacklash_ros.cli.plots import transmission_errors

        label = f'$\\delta_1$ = {config.preload.delta1 * 1e6:g} µm'
        transmission_errors({label: traj}, args.plot,
                            f'T = {config.input.torque:g} N m, {config.initial.speed * 30 / np.pi:.0f} rpm')
    gap = sim.min_gap + 0.0
    separated = ', '.join(m for m, g in zip(('12', '13', '24', '34'), gap) if g < -1e-12) or 'none'
    print(f'simulated {traj.time[-1]:.6g} s, {len(traj)} samples; TE {traj.te.min() * 1e6:.4f} .. '
          f'{traj.te.max() * 1e6:.4f} um; min(delta + x) per mesh {np.array2string(gap * 1e6, precision=4)} um; '
          f'separated meshes: {separated}')
    for target in (args.out, args.plot):
        if target:
            print(f'wrote {target}')
    return 0


def _torque_profile(args: argparse.Namespace, config):
    """T(t) for a rise time or a scenario's torque profile; None for a plain step."""
    if args.scenario:
        from antibacklash_ros.bag.reader import CommandKind
        from antibacklash_ros.bag.scenario import load_scenario

        scenario = load_scenario(args.scenario)
        others = set(scenario.profiles) - {CommandKind.TORQUE}
        if others:
            names = ', '.join(sorted(k.value for k in others))
            raise CliError(f'{args.scenario}: {names} profiles need --bag OUT (the CSV run takes a torque profile)')
        torque = scenario.profiles.get(CommandKind.TORQUE)
        if torque is None:
            return None
        return lambda t: torque.evaluate(t, config.input.torque)
    rise = config.input.torque_rise_time
    if rise > 0:
        level = config.input.torque
        return lambda t: level * np.minimum(1.0, t / rise)
    return None


def _write_csv(path: Path, traj) -> None:
    """Write the trajectory with a header row; the file appears only when complete."""
    tmp = path.with_name(path.name + '.partial')
    header = ','.join(traj.CSV_COLUMNS)
    try:
        np.savetxt(tmp, traj.csv_rows(), delimiter=',', header=header, comments='', fmt='%.17g')
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
