"""``antibacklash bag``: replay, compare and record rosbag2 bags of the twin.

``replay`` and ``compare`` need no ROS installation (they use ``rosbags``);
``record`` uses rclpy. Exit status: 0 success (compare: pass), 1 compare fail,
2 error (a one-line message).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from antibacklash_ros.bag.compare import (
    COMPARED_ROLES,
    DEFAULT_MIN_COVERAGE,
    Tolerance,
    Tolerances,
    compare,
    plain_json,
    plot,
)
from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.reader import check_mechanism, read_bag
from antibacklash_ros.bag.replay import CommandTiming, Origin, SampleTimes, check_span, resolve_origin
from antibacklash_ros.bag.run import replay_bag
from antibacklash_ros.bag.topics import (
    COMMAND_ROLES,
    BagTopics,
    Role,
    parse_topic_override,
)
from antibacklash_ros.bag.writer import Storage
from antibacklash_ros.cli.common import (
    CliError,
    Progress,
    add_config_options,
    config_from_args,
    plot_file,
    terminate_as_interrupt,
)

if TYPE_CHECKING:
    import argparse

    from antibacklash_ros.bag.compare import Comparison
    from antibacklash_ros.bag.reader import BagContents
    from antibacklash_ros.bag.scenario import Scenario
    from antibacklash_ros.config import Config

MAX_TAIL = 3600.0
"""Longest ``--tail`` [s]."""


RATE_RANGE = (1.0, 1e6)
"""Allowed ``--rate`` [Hz]."""


def _origin(text: str) -> Origin | int:
    try:
        return Origin(text)
    except ValueError:
        pass
    try:
        value = int(text)
    except ValueError:
        raise CliError(f'--origin {text!r}: expected auto, start, stamps or a bag time in ns') from None
    if value < 0:
        raise CliError(f'--origin {text}: a bag time cannot be negative (ns since 1970)')
    return value


def _check_replay_options(args: argparse.Namespace) -> None:
    """Refuse values that would do surprising things (one line each)."""
    if not (math.isfinite(args.tail) and 0.0 <= args.tail <= MAX_TAIL):
        raise CliError(f'--tail {args.tail!r}: must be a number of seconds in [0, {MAX_TAIL:g}]')
    if args.rate is not None and not (math.isfinite(args.rate) and RATE_RANGE[0] <= args.rate <= RATE_RANGE[1]):
        raise CliError(f'--rate {args.rate!r}: must be in [{RATE_RANGE[0]:g}, {RATE_RANGE[1]:g}] Hz')
    _origin(args.origin)


COMPARE_PREFIX = 'antibacklash-compare-'
"""Prefix of the temporary directory of a compare that replays on the fly (then its pid)."""


def remove_stale_temporaries() -> None:
    """Remove the temporary directories of compares whose process no longer runs (SIGKILL)."""
    import re
    import shutil

    pattern = re.compile(rf'^{COMPARE_PREFIX}(\d+)-')
    try:
        entries = list(Path(tempfile.gettempdir()).iterdir())
    except OSError:
        return
    for entry in entries:
        match = pattern.match(entry.name)
        if match and entry.is_dir() and not entry.is_symlink() and int(match.group(1)) != os.getpid():
            try:
                os.kill(int(match.group(1)), 0)
            except ProcessLookupError:
                shutil.rmtree(entry, ignore_errors=True)
            except PermissionError:
                pass


def add_topic_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--namespace`` and ``--topic ROLE=NAME``."""
    parser.add_argument('--namespace', default='', metavar='NS',
                        help='namespace the twin ran in, e.g. /twin (topics become /twin/joint_states, ...)')
    parser.add_argument('--topic', dest='topic_overrides', action='append', default=[], metavar='ROLE=NAME',
                        help='read or write another topic name for a role, e.g. torque=/machine/torque '
                        f'(roles: {", ".join(r.value for r in Role)}; repeatable)')


def topics_from_args(args: argparse.Namespace, config: Config) -> BagTopics:
    """Resolve the topic names of the configuration, ``--namespace`` and ``--topic``."""
    overrides = dict(parse_topic_override(text) for text in args.topic_overrides)
    return BagTopics.from_config(config, args.namespace, overrides)


def _add_replay_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--origin', default='auto', metavar='MODE',
                        help='simulated time zero: auto (default), start (first message), stamps (where the '
                        "recorded joint-state stamps were zero: the twin node's start), or a bag time in ns")
    parser.add_argument('--samples', choices=[m.value for m in SampleTimes], default='auto',
                        help='output sample times: the recorded joint-state stamps if any (auto), a grid at '
                        '--rate, or the recorded stamps')
    parser.add_argument('--command-timing', choices=[m.value for m in CommandTiming], default='auto',
                        help="auto (default): the node's applied_commands at their exact simulated steps "
                        '(applied) when the bag has them and sim_time, else ticks for a bag stamped with the '
                        "twin's simulated time, else recorded; recorded: at their bag times; ticks: at the "
                        "node's tick before them")
    parser.add_argument('--rate', type=float, metavar='HZ', help='output grid rate (default node.publish_rate)')
    parser.add_argument('--tail', type=float, default=0.0, metavar='S',
                        help='simulated time to go on after the last message (default 0)')


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``bag`` with ``replay``, ``compare`` and ``record``."""
    bag = subparsers.add_parser('bag', help='replay, compare and record rosbag2 bags',
                                description=__doc__.split('\n\n')[0])
    sub = bag.add_subparsers(dest='bag_command', metavar='ACTION', required=True)

    rp = sub.add_parser('replay', help='replay the commands of a bag through the model into a new bag',
                        description='Read the command topics of BAG (sqlite3 or MCAP), feed them through the '
                        'model at their recorded times and write the outputs to a new bag on the same timeline.')
    rp.add_argument('bag', metavar='BAG', help='bag directory, .db3 or .mcap file')
    rp.add_argument('--out', metavar='OUT', help='bag to write (must not exist; default BAG_replay)')
    rp.add_argument('--storage', choices=[s.value for s in Storage], default='sqlite3')
    _add_replay_options(rp)
    add_topic_options(rp)
    add_config_options(rp)
    rp.set_defaults(func=run_replay)

    cp = sub.add_parser('compare', help='compare replayed outputs against recorded ones (CI: exit 0/1/2)',
                        description='Compare the joint positions and DTE recorded in RECORDED with those of '
                        'REPLAYED, or of a replay of RECORDED made on the fly.')
    cp.add_argument('recorded', metavar='RECORDED')
    cp.add_argument('replayed', metavar='REPLAYED', nargs='?', help='replayed bag (default: replay now)')
    defaults = Tolerances()
    for kind, label, unit in (('angle', 'pinion angles', 'rad'), ('rack', 'rack position', 'm'),
                              ('dte', 'DTE', 'm')):
        tol = getattr(defaults, kind)
        cp.add_argument(f'--max-{kind}', type=float, metavar=unit.upper(),
                        help=f'largest error of the {label} [{unit}] (default {tol.max:g}, or the sensor\'s; '
                        'given, it wins over --sensor)')
        cp.add_argument(f'--rms-{kind}', type=float, metavar=unit.upper(),
                        help=f'largest RMS error of the {label} [{unit}] (default {tol.rms:g}, or the sensor\'s)')
    cp.add_argument('--min-coverage', type=float, default=DEFAULT_MIN_COVERAGE, metavar='SHARE',
                    help='share of the recorded samples of every signal that must be compared for a pass '
                    f'(default {DEFAULT_MIN_COVERAGE:g})')
    cp.add_argument('--sensor', action='store_true',
                    help='tolerances from the sensor model (sensor.*: encoder counts, rack scale, noise) '
                    'instead of the twin-against-twin defaults, for recordings of the machine')
    cp.add_argument('--json', action='store_true', help='print the report as JSON')
    cp.add_argument('--plot', type=plot_file, metavar='FILE.png', help='plot recorded against replayed')
    _add_replay_options(cp)
    add_topic_options(cp)
    add_config_options(cp)
    cp.set_defaults(func=run_compare)

    rc = sub.add_parser('record', help='record the twin\'s topics to a bag (rclpy, no rosbag2 needed)',
                        description='Record the command and output topics of the twin to OUT until Ctrl-C '
                        'or --duration.')
    rc.add_argument('out', metavar='OUT', help='bag to write (must not exist)')
    rc.add_argument('--storage', choices=[s.value for s in Storage], default='sqlite3')
    rc.add_argument('--duration', type=float, metavar='S', help='stop after S seconds of wall time')
    rc.add_argument('--roles', metavar='ROLE,...', help='record only these roles (default all)')
    add_topic_options(rc)
    add_config_options(rc)
    rc.set_defaults(func=run_record)


def _replay(args: argparse.Namespace, config: Config, topics: BagTopics, source: str, out: Path,
            storage: Storage) -> object:
    progress = Progress(f'replaying {source}')
    origin = _origin(args.origin)
    try:
        if isinstance(origin, int) and not isinstance(origin, Origin):
            from antibacklash_ros.model.mechanisms.registry import build_mechanism

            mechanism = build_mechanism(config)
            contents = read_bag(source, topics, COMMAND_ROLES + (Role.JOINT_STATES,), mechanism=mechanism)
            check_mechanism(contents, mechanism.kind.value)
            if origin > contents.end:
                raise CliError(f'--origin {origin}: after the last message of {source} ({contents.end} ns)')
            check_span(source, origin, contents.end + round(args.tail * 1e9))
        return replay_bag(source, out, config, topics, storage=storage, origin=origin,
                          samples=SampleTimes(args.samples), timing=CommandTiming(args.command_timing),
                          rate=args.rate, tail=args.tail, progress=progress)
    except BagError as err:
        raise CliError(str(err)) from None
    finally:
        progress.done()


def run_replay(args: argparse.Namespace) -> int:
    """``bag replay``."""
    config = config_from_args(args)
    try:
        topics = topics_from_args(args, config)
    except BagError as err:
        raise CliError(str(err)) from None
    _check_replay_options(args)
    source = Path(args.bag)
    if args.out is not None and not args.out.strip():
        raise CliError("--out '': expected a bag directory name")
    out = Path(args.out) if args.out else source.with_name(f'{source.stem if source.is_file() else source.name}'
                                                            '_replay')
    with terminate_as_interrupt():
        result = _replay(args, config, topics, args.bag, out, Storage(args.storage))
    s = result.summary
    what = 'inputs of the node applied at their steps' if s.timing == CommandTiming.APPLIED.value else \
        'commands applied'
    print(f'{result.path}: {s.samples} samples over {s.simulated:.6g} s simulated, {s.commands} {what}'
          + (f', {s.rejected} rejected' if s.rejected else '')
          + (f', {s.not_reached} after the last output sample not applied' if s.not_reached else '')
          + (f', {s.timeouts} command timeouts' if s.timeouts else '')
          + f' ({result.storage.value}, timing {s.timing})')
    return 0


def _given_tolerances(args: argparse.Namespace) -> dict[str, float]:
    """The ``--max-*`` and ``--rms-*`` given, by option name; each a positive finite number.

    Raises:
        CliError: For a tolerance that is not one (-1 and nan made every comparison fail, inf none).
    """
    given = {}
    for kind in ('angle', 'rack', 'dte'):
        for bound in ('max', 'rms'):
            value = getattr(args, f'{bound}_{kind}')
            if value is None:
                continue
            if not (math.isfinite(value) and value > 0.0):
                raise CliError(f'--{bound}-{kind} {value!r}: a tolerance must be a positive number')
            given[f'{bound}_{kind}'] = value
    return given


def run_compare(args: argparse.Namespace) -> int:
    """``bag compare``: 0 pass, 1 fail."""
    config = config_from_args(args)
    given = _given_tolerances(args)
    _check_replay_options(args)
    if args.replayed:
        unused = [option for option, value, default in (
            ('--samples', args.samples, 'auto'), ('--command-timing', args.command_timing, 'auto'),
            ('--rate', args.rate, None), ('--tail', args.tail, 0.0)) if value != default]
        if unused:  # they were taken and ignored: the replay is the REPLAYED bag
            raise CliError(f'{", ".join(unused)}: options of the replay made on the fly; with REPLAYED '
                           f'({args.replayed}) nothing is replayed')
    if not (math.isfinite(args.min_coverage) and 0.0 <= args.min_coverage <= 1.0):
        raise CliError(f'--min-coverage {args.min_coverage!r}: must be a share in [0, 1]')
    from antibacklash_ros.model.mechanisms.registry import build_mechanism

    mechanism = build_mechanism(config)
    joints = tuple(mechanism.joint_names)
    if args.sensor:  # issue 13: the hardware's resolution
        from antibacklash_ros.calibration.tolerances import describe, sensor_tolerances

        base = sensor_tolerances(config)
        source = describe(config, base)
    else:
        base = Tolerances()
        source = 'tolerances: defaults (twin against twin)'
    tolerances = Tolerances(**{kind: Tolerance(given.get(f'max_{kind}', getattr(base, kind).max),
                                               given.get(f'rms_{kind}', getattr(base, kind).rms))
                               for kind in ('angle', 'rack', 'dte')})
    if given:  # the options given win over the defaults and over --sensor
        source += '; given: ' + ', '.join(f'--{name.replace("_", "-")} {value:g}' for name, value in given.items())
    if not args.plot:  # the plot needs every sample: the whole bags
        return _compare_streamed(args, config, mechanism, tolerances, source)
    try:
        topics = topics_from_args(args, config)
        recorded = read_bag(args.recorded, topics, COMPARED_ROLES, require=(Role.JOINT_STATES,),
                            mechanism=mechanism)
        check_mechanism(recorded, mechanism.kind.value)
        remove_stale_temporaries()
        with terminate_as_interrupt(), tempfile.TemporaryDirectory(
                prefix=f'{COMPARE_PREFIX}{os.getpid()}-') as tmp:
            if args.replayed:
                replayed = read_bag(args.replayed, topics, COMPARED_ROLES, require=(Role.JOINT_STATES,),
                                    mechanism=mechanism)
                check_mechanism(replayed, mechanism.kind.value)
            else:
                out = Path(tmp) / 'replayed'
                _replay(args, config, topics, args.recorded, out, Storage.SQLITE3)
                replayed = read_bag(out, topics, COMPARED_ROLES, require=(Role.JOINT_STATES,),
                                    mechanism=mechanism)
                replayed = dataclasses.replace(replayed, path=Path("(replayed now)"))
        origin_text = replayed.custom_data.get('antibacklash.origin_ns')
        origin = int(origin_text) if origin_text else resolve_origin(recorded, _origin(args.origin))
        result = compare(recorded, replayed, origin, tolerances, min_coverage=args.min_coverage, joints=joints)
        if args.plot:
            plot(result, args.plot)
    except BagError as err:
        raise CliError(str(err)) from None
    return _print_comparison(args, result, source)


def _print_comparison(args: argparse.Namespace, result: Comparison, source: str) -> int:
    if args.json:
        print(json.dumps(plain_json({**result.to_dict(), 'tolerances': source}), indent=2, allow_nan=False))
    else:
        print(source)
        print(result.report())
    return 0 if result.passed else 1


def _compare_streamed(args: argparse.Namespace, config: Config, mechanism: object, tolerances: Tolerances,
                      source: str) -> int:
    """``bag compare`` without a plot: the bags read a block at a time (``compare_bags``)."""
    from antibacklash_ros.bag.reader import peek_bag
    from antibacklash_ros.bag.stream_compare import compare_bags

    joints = tuple(mechanism.joint_names)

    def origin_of(recorded: BagContents, replayed: BagContents) -> int:
        origin_text = replayed.custom_data.get('antibacklash.origin_ns')
        return int(origin_text) if origin_text else resolve_origin(recorded, _origin(args.origin))

    def check(contents: BagContents) -> None:
        check_mechanism(contents, mechanism.kind.value)

    try:
        topics = topics_from_args(args, config)
        remove_stale_temporaries()
        with terminate_as_interrupt(), tempfile.TemporaryDirectory(
                prefix=f'{COMPARE_PREFIX}{os.getpid()}-') as tmp:
            name = None
            if args.replayed:
                path = args.replayed  # both checked by compare_bags as it reads them: opening a
                # sqlite3 bag counts its messages, so a second open of each is a good part of a compare
            else:  # the recorded bag refused before the replay, not after
                check(peek_bag(args.recorded, topics, COMPARED_ROLES, require=(Role.JOINT_STATES,),
                               mechanism=mechanism))
                path = Path(tmp) / 'replayed'
                _replay(args, config, topics, args.recorded, path, Storage.SQLITE3)
                name = '(replayed now)'
            result = compare_bags(args.recorded, path, topics, origin_of, tolerances,
                                  min_coverage=args.min_coverage, joints=joints, mechanism=mechanism,
                                  replayed_name=name, check=check)
    except BagError as err:
        raise CliError(str(err)) from None
    return _print_comparison(args, result, source)


def run_record(args: argparse.Namespace) -> int:
    """``bag record``."""
    from antibacklash_ros.bag.record import record

    config = config_from_args(args)
    try:
        topics = topics_from_args(args, config)
        roles = tuple(Role) if args.roles is None else tuple(Role(r.strip()) for r in args.roles.split(','))
    except ValueError as err:
        raise CliError(f'--roles {args.roles!r}: {err}') from None
    except BagError as err:
        raise CliError(str(err)) from None
    if len(set(roles)) < len(roles):
        twice = sorted({r.value for r in roles if roles.count(r) > 1})
        raise CliError(f'--roles {args.roles!r}: {", ".join(twice)} given twice')
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise CliError(f'--duration {args.duration!r}: must be a positive number of seconds')
    if not args.out.strip():
        raise CliError("OUT '': expected a bag directory name")
    try:
        result = record(args.out, topics, storage=Storage(args.storage), duration=args.duration, roles=roles,
                        log=lambda text: print(text, file=sys.stderr))
    except BagError as err:
        raise CliError(str(err)) from None
    counts = ', '.join(f'{topic} {n}' for topic, n in result.counts.items())
    print(f'{result.path}: {result.messages} messages over {result.duration:.3f} s ({counts})')
    return 0


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--scenario FILE``, ``--bag OUT`` and ``--storage`` (for ``antibacklash simulate``)."""
    parser.add_argument('--scenario', metavar='FILE',
                        help='torque/preload/rack-force profiles against time (YAML, SI units)')
    parser.add_argument('--bag', metavar='OUT', help='write the run (commands and outputs) as a rosbag2 bag; '
                        'needs --scenario')
    parser.add_argument('--storage', choices=[s.value for s in Storage],
                        help='storage of --bag (default sqlite3)')


def run_scenario_bag(args: argparse.Namespace, config: Config, scenario: Scenario) -> int:
    """Run ``scenario`` (``--scenario``, its duration already ``--duration`` where given) and
    write ``--bag``; print one line. Returns 0.

    Raises:
        CliError: For a bad target.
        ScenarioError: For commands out of the configured bounds (a ValueError: exit 2).
    """
    from antibacklash_ros.bag.run import simulate_to_bag

    progress = Progress(f'simulating {args.scenario}')
    try:
        result = simulate_to_bag(scenario, args.bag, config, BagTopics.from_config(config),
                                 storage=Storage(args.storage or Storage.SQLITE3.value), progress=progress)
    except BagError as err:
        raise CliError(str(err)) from None
    finally:
        progress.done()
    s = result.summary
    print(f'{result.path}: {s.samples} samples over {s.simulated:.6g} s simulated, {s.commands} commands '
          f'({result.storage.value})')
    return 0
