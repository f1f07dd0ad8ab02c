"""``antibacklash simulate``: a torque step (or profile) through the model, to CSV, a plot or a bag."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.cli.common import (
    CliError,
    Progress,
    add_config_options,
    config_from_args,
    output_file,
    partial_path,
    plot_file,
    set_preload,
)
from antibacklash_ros.config import replace_fields
from antibacklash_ros.model.simulator import Simulator, Trajectory

if TYPE_CHECKING:
    import argparse

    from antibacklash_ros.bag.scenario import Scenario
    from antibacklash_ros.config import Config

PLOT_POINTS = 200_000
"""Most samples drawn in a plot; longer runs are thinned evenly for it (the CSV keeps all)."""


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    parser = sub.add_parser(
        'simulate', help='simulate a torque step or profile; CSV, plot (Fig. 3) or bag',
        description='Simulate the mechanism (mechanism.kind) from its preloaded state under a torque step '
        '(or a scenario profile). Writes CSV with the columns t, the body coordinates, the mesh coordinates '
        'and te in s, rad and m: three_pinion t, theta1, theta2, theta3, x, x12, x13, x24, x34, te; '
        'single_pinion t, theta, x, x_m, te; split_pinion t, theta_a, theta_b, x, x_a, x_b, te; '
        'dual_pinion t, theta1, theta2, x, x_1, x_2, te.',
    )
    add_config_options(parser)
    parser.add_argument('--duration', type=float, metavar='S', help='simulated time [s] (simulation.duration)')
    parser.add_argument('--torque', type=float, metavar='NM', help='step torque T [N m] (input.torque)')
    parser.add_argument('--preload', type=float, metavar='VALUE',
                        help='preload of the mechanism: delta1 [m] (three_pinion, preload.delta1), spring '
                        'torque T_p [N m] (split_pinion), bias T_b [N m] (dual_pinion)')
    parser.add_argument('--rise-time', type=float, metavar='S',
                        help='ramp the torque over S seconds (input.torque_rise_time; 0 = step)')
    parser.add_argument('--interval', type=float, metavar='S', help='output interval [s] (simulation.output_interval)')
    parser.add_argument('--out', type=output_file, metavar='FILE.csv',
                        help='CSV file to write (default: a summary only)')
    parser.add_argument('--plot', type=plot_file, metavar='FILE.png', help='plot the transmission errors against time')
    from antibacklash_ros.cli.bag import add_scenario_options

    add_scenario_options(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    config = config_from_args(args, {
        'simulation.duration': args.duration, 'input.torque': args.torque,
        'input.torque_rise_time': args.rise_time, 'simulation.output_interval': args.interval,
    })
    config = set_preload(config, args.preload)
    scenario = _scenario(args)
    if scenario is not None:
        config = replace_fields(config, {'simulation.duration': scenario.duration})
    if args.bag:
        from antibacklash_ros.cli.bag import run_scenario_bag

        return run_scenario_bag(args, config, scenario)
    _check_span(config)
    sim = Simulator.from_config(config)
    mech = sim.mechanism
    profile = _torque_profile(args, config, scenario)
    progress = Progress('simulating')
    csv = _CsvStream(Path(args.out), mech.csv_columns) if args.out else None
    kept: list[Trajectory] = []  # for the plot: at most PLOT_POINTS samples
    every = max(1, math.ceil(config.simulation.duration / config.simulation.output_interval / PLOT_POINTS))
    samples, te_min, te_max, t_end = 0, math.inf, -math.inf, 0.0
    try:
        for part in sim.iter_run(config.simulation.duration, config.simulation.output_interval,
                                 torque_profile=profile, progress=progress):
            if not len(part):
                continue
            if csv is not None:
                csv.write(part)
            if args.plot:
                kept.append(part.every(every, offset=samples))
            samples += len(part)
            te_min, te_max, t_end = min(te_min, part.te.min()), max(te_max, part.te.max()), part.time[-1]
        if csv is not None:
            csv.close()
    finally:
        progress.done()
        if csv is not None:
            csv.discard()
    if args.plot:
        from antibacklash_ros.cli.plots import mesh_labels, te_tex, transmission_errors

        label = _preload_label(mech, config)
        transmission_errors({label: Trajectory.concatenate(kept)}, args.plot,
                            f'{mech.kind.value}: T = {config.input.torque:g} N m, '
                            f'{config.initial.speed * 30 / np.pi:.0f} rpm', mesh_labels(mech.mesh_symbols),
                            te_tex(mech.te_definition))
    gap = sim.min_gap + 0.0
    separated = ', '.join(m for m, g in zip(mech.mesh_names, gap, strict=True) if g < -1e-12) or 'none'
    # TE comes from the samples, the gaps' minima from every step (the kernel tracks them)
    print(f'simulated {sim.time:.6g} s, {samples} samples every {config.simulation.output_interval:g} s '
          f'(the last at {t_end:.6g} s); TE at the samples {te_min * 1e6:.4f} .. {te_max * 1e6:.4f} um; '
          f'min(delta + x) per mesh {np.array2string(gap * 1e6, precision=4)} um (over every step); separated '
          f'meshes: {separated}')
    for target in (args.out, args.plot):
        if target:
            print(f'wrote {target}')
    return 0


def _check_span(config: Config) -> None:
    """Refuse a run that ends before its first step or first sample after the start (it printed
    a summary of nothing: gaps of inf, or one sample and a separation the CSV does not show).

    Raises:
        CliError: Naming the fields.
    """
    sim, h = config.simulation, config.integrator.time_step
    if sim.duration < h * (1.0 - 1e-6):
        raise CliError(f'simulation.duration = {sim.duration:g} s: shorter than one step, integrator.time_step '
                       f'= {h:g} s')
    if sim.output_interval > sim.duration * (1.0 + 1e-9):
        raise CliError(f'simulation.output_interval = {sim.output_interval:g} s: longer than simulation.duration '
                       f'= {sim.duration:g} s, no sample after the start')


def _preload_label(mech, config) -> str:  # noqa: ANN001
    """Legend of the preload: delta1 in µm, T_p or T_b in N m, 'no preload'."""
    from antibacklash_ros.config import flatten

    channel = mech.preload
    if channel is None:
        return 'no preload'
    value = flatten(config)[channel.config_field]
    symbols = {'delta1': '$\\delta_1$', 'preload_torque': '$T_p$', 'bias': '$T_b$'}
    if channel.unit == 'm':
        return f'{symbols[channel.name.value]} = {value * 1e6:g} µm'
    return f'{symbols[channel.name.value]} = {value:g} N m'


def _scenario(args: argparse.Namespace) -> Scenario | None:
    """The ``--scenario`` file, its duration ``--duration`` where given; None without one.

    Raises:
        CliError: For options the scenario run would not use (each named), or ``--bag``
            without ``--scenario``.
        ScenarioError: For a bad scenario file.
    """
    if not args.scenario:
        if args.bag:
            raise CliError('--bag needs --scenario FILE (the profiles that drive the run)')
        if args.storage is not None:
            raise CliError('--storage is the storage of --bag, which is not given')
        return None
    from antibacklash_ros.bag.reader import CommandKind
    from antibacklash_ros.bag.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    unused = ['--rise-time'] if args.rise_time is not None else []  # the scenario's profile shapes T
    torque = scenario.profiles.get(CommandKind.TORQUE)
    if args.torque is not None and torque is not None and torque.initial is not None:
        unused.append('--torque')  # it is the torque until the first segment, which torque.initial sets
    if args.bag:
        unused += [opt for opt, value in (('--out', args.out), ('--plot', args.plot), ('--interval', args.interval))
                   if value is not None]
    if unused:
        where = ('with --bag the outputs go to the bag at the scenario\'s rate; --out, --plot and --interval '
                 'are for the CSV run without --bag' if args.bag else '')
        reasons = {'--rise-time': 'the scenario\'s torque profile shapes the torque',
                   '--torque': f'{args.scenario} sets the torque from t = 0 (torque.initial)'}
        named = '; '.join(f'{opt}: {reasons[opt]}' for opt in unused if opt in reasons)
        raise CliError(f'{", ".join(unused)} would be ignored with --scenario: ' + '; '.join(
            part for part in (named, where) if part))
    if args.duration is not None:
        scenario = dataclasses.replace(scenario, duration=args.duration)
    return scenario


def _torque_profile(args: argparse.Namespace, config: Config, scenario: Scenario | None):
    """T(t) for a rise time or a scenario's torque profile; None for a plain step.

    A scenario's torque is its commands (:meth:`Scenario.commands`: sampled at its rate, checked
    against the configured bounds), each held from the step a replay of its bag applies it at,
    so the CSV run is the run ``--bag`` writes.
    """
    if scenario is not None:
        from antibacklash_ros.bag.reader import CommandKind
        from antibacklash_ros.bag.replay import steps_of
        from antibacklash_ros.bag.topics import BagTopics

        others = set(scenario.profiles) - {CommandKind.TORQUE}
        if others:
            names = ', '.join(sorted(k.value for k in others))
            raise CliError(f'{args.scenario}: {names} profiles need --bag OUT (the CSV run takes a torque profile)')
        if CommandKind.TORQUE not in scenario.profiles:
            return None
        commands = scenario.commands(config, BagTopics.from_config(config))
        steps = steps_of(np.array([c.timestamp for c in commands], dtype=np.int64), scenario.start,
                              config.integrator.time_step)
        values = np.array([c.value for c in commands])
        h = config.integrator.time_step
        return lambda t: values[np.searchsorted(steps, np.rint(np.asarray(t) / h), side='right') - 1]
    rise = config.input.torque_rise_time
    if rise > 0:
        level = config.input.torque
        return lambda t: level * np.minimum(1.0, t / rise)
    return None


class _CsvStream:
    """CSV written chunk by chunk to ``.NAME.partial-PID`` (:func:`~antibacklash_ros.cli.common.partial_path`);
    renamed to ``NAME`` only when complete."""

    def __init__(self, path: Path, columns: tuple[str, ...]) -> None:
        self.path = path
        self.tmp = partial_path(path)
        self.file = self.tmp.open('w', encoding='utf-8')
        self.file.write(','.join(columns) + '\n')

    def write(self, part: Trajectory) -> None:
        """Append the rows of a chunk (full precision)."""
        np.savetxt(self.file, part.csv_rows(), delimiter=',', fmt='%.17g')

    def close(self) -> None:
        """Finish the file and put it in place."""
        self.file.close()
        self.tmp.replace(self.path)

    def discard(self) -> None:
        """Remove what is left of an unfinished file."""
        self.file.close()
        self.tmp.unlink(missing_ok=True)
