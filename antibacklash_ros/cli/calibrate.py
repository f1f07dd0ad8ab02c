"""``antibacklash calibrate BAG --fit FIELD,...``: identify the twin from a recording.

Fits the chosen configuration fields by least squares over the replay residuals of
``bag compare`` (``antibacklash_ros/calibration/fit.py``), starting from ``--config``/``--set``
(whose ``sensor.*`` describe the recording's sensors), prints the estimates with standard
errors, their correlations, the parameters the bag cannot identify (and what to record
instead), the residual before and after, and writes the calibrated configuration as a ROS 2
parameter file (``--out``) that the node (``--params-file``) and the command line (``--config``)
read. Exit status 0; 1 when the fitted replay stays far from the recording (:data:`FIT_FAILED`); 2
with one line for a bad bag or an ill-posed fit.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING

from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.replay import CommandTiming
from antibacklash_ros.cli.bag import _origin, add_topic_options, topics_from_args
from antibacklash_ros.cli.common import (
    CliError,
    add_config_options,
    atomic_output,
    config_from_args,
    require_kind,
)
from antibacklash_ros.config import dump_ros_parameters

if TYPE_CHECKING:
    import argparse


FIT_FAILED = 100.0
"""Normalised RMS of the fitted residuals (1 = the recording's noise) above which a fit is
reported as failed, exit status 1: the replay does not follow the bag at all (a good fit ends
near 1, a local minimum was seen at 7.5)."""


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``calibrate``."""
    p = subparsers.add_parser('calibrate', help='fit configuration fields to a recorded bag (least squares)',
                              description='Identify the twin from a recording. ' + __doc__.split('\n\n')[1]
                              .replace('``', ''))
    p.add_argument('bag', metavar='BAG', help='bag with commands and recorded joint states (directory, .db3, .mcap)')
    p.add_argument('--fit', action='append', default=[], metavar='FIELD,...', required=True,
                   help='fields to fit, comma-separated (repeatable), e.g. stiffness.pinion_pinion.mean,'
                   'damping.pinion_pinion_ratio,backlash.rack_pinion,pinion.inertia')
    p.add_argument('--out', metavar='FILE.yaml', help='write the calibrated configuration here (ROS 2 parameter '
                   'file; default BAG_calibrated.yaml beside the bag)')
    p.add_argument('--skip-unidentifiable', action='store_true',
                   help='fit the others when some fields have no effect on the bag (default: refuse)')
    p.add_argument('--max-iterations', type=int, default=40, metavar='N',
                   help='most least-squares iterations (each one replay per fitted field, plus one)')
    p.add_argument('--origin', default='auto', metavar='MODE',
                   help='simulated time zero: auto, start, stamps or a bag time in ns (as bag replay)')
    p.add_argument('--command-timing', choices=[m.value for m in CommandTiming], default='recorded',
                   help='apply commands at their bag times (recorded) or at the tick before them (ticks)')
    p.add_argument('--quiet', action='store_true', help='no progress lines on stderr')
    add_topic_options(p)
    add_config_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``calibrate``: print the report, write the parameter file."""
    from antibacklash_ros.calibration.fit import CalibrationError, calibrate, load_recording

    config = config_from_args(args)
    require_kind(config, 'calibrate (the bag tools)')
    names = [n for text in args.fit for n in text.split(',')]
    source = Path(args.bag)
    out = Path(args.out) if args.out else source.with_name(
        f'{source.stem if source.is_file() else source.name}_calibrated.yaml')
    if args.max_iterations < 1:
        raise CliError(f'--max-iterations {args.max_iterations}: must be at least 1')

    def progress(line: str) -> None:
        if not args.quiet:
            print(f'calibrate: {line}', file=sys.stderr, flush=True)

    try:
        topics = topics_from_args(args, config)
        recording = load_recording(args.bag, topics, origin=_origin(args.origin),
                                   timing=CommandTiming(args.command_timing))
        progress(f'{recording.times.size} samples over {(recording.times[-1] - recording.origin) * 1e-9:.4g} s, '
                 f'{len(recording.commands)} commands; fitting {", ".join(names)}')
        result = calibrate(recording, config, names, skip_unidentifiable=args.skip_unidentifiable,
                           max_evaluations=args.max_iterations, progress=progress)
    except (BagError, CalibrationError) as err:
        raise CliError(str(err)) from None
    header = [f'# Calibrated by antibacklash calibrate from {source} (fitted: '
              f'{", ".join(e.name for e in result.estimates if e.identifiable)}).']
    for e in result.estimates:
        if e.identifiable:
            header.append(f'# {e.name}: {e.value:.9g} +- {e.stderr:.3g} {e.unit} (start {e.start:.9g})')
        else:  # the file keeps the start: say that value, and what the fit gave beside it
            header.append(f'# {e.name}: {e.start:.9g} {e.unit} kept at the start, NOT IDENTIFIABLE (the fit gave '
                          f'{e.value:.9g} +- {e.stderr:.3g})')
    failed = result.after.rms > FIT_FAILED
    if failed:
        header.append(f'# NOT A CALIBRATION: the fitted replay is {result.after.rms:.3g} times the noise from the '
                      'recording')
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CliError(f'{out}: cannot write ({err.strerror})') from None
    with atomic_output(out) as tmp:
        tmp.write_text('\n'.join(header) + '\n' + dump_ros_parameters(result.config), encoding='utf-8')
    print(result.report())
    if failed:
        print(f'antibacklash calibrate: error: the fitted replay stays {result.after.rms:.3g} times the noise from '
              f'the recording (a fit follows it to about 1): the configuration does not describe this bag (its '
              f'speed, mechanism, sensors or timing?); {out} is written for inspection, not as a calibration',
              file=sys.stderr)
        return 1
    print(f'calibrated configuration: {out}')
    return 0
