"""``antibacklash``: simulate, plot and analyse the mechanism; replay bags.

Every subcommand reads the same configuration (``--config FILE``, default the
paper's case study) with dotted overrides (``--set FIELD=VALUE``). Bad input
ends with a one-line error and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import re
import sys
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from antibacklash_ros.cli.common import CliError, terminate_as_interrupt
from antibacklash_ros.config import ConfigError
from antibacklash_ros.model.divergence import DivergedError, SpeedLimitError

if TYPE_CHECKING:
    from collections.abc import Iterator, Sequence

SUBCOMMAND_MODULES = (
    'antibacklash_ros.cli.simulate',
    'antibacklash_ros.cli.stiffness',
    'antibacklash_ros.cli.min_preload',
    'antibacklash_ros.cli.paper',
    'antibacklash_ros.cli.compare',
    'antibacklash_ros.cli.bag',
    'antibacklash_ros.cli.calibrate',
    'antibacklash_ros.cli.map',
)
"""Each module has ``add_parser(subparsers)`` that registers its subcommand and
sets ``func(args) -> int`` as the parser default."""


class _Parser(argparse.ArgumentParser):
    """argparse's parser, with ``-1e-6`` read as a negative number, as ``-1`` and ``-1.5`` are
    (Python 3.11's argparse took it for an option: ``--preload -1e-6`` said "expected one
    argument"). Subcommand parsers are of the class of their parent."""

    NEGATIVE_NUMBER = re.compile(r'^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$')

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = self.NEGATIVE_NUMBER


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every available subcommand."""
    parser = _Parser(
        prog='antibacklash',
        description='Digital twin of a three-pinion, one-rack antibacklash mechanism and the conventional '
        'designs beside it (SI units).',
    )
    sub = parser.add_subparsers(dest='command', metavar='COMMAND', required=True)
    for name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as err:
            if err.name == name:
                continue  # not built yet
            raise
        module.add_parser(sub)
    return parser


@contextmanager
def one_line_warnings(command: str) -> Iterator[None]:
    """Show each distinct warning once, as one line on stderr, while the block runs.

    The geometry warns (undercut, interference) from several places while one
    configuration is built; a user wants the message once, not Python's
    file-and-line form for each call site.
    """
    seen: set[str] = set()
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        text = str(message)
        if text not in seen:
            seen.add(text)
            print(f'antibacklash {command}: warning: {text}', file=file or sys.stderr)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = shown


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        _distinct_outputs(args)
        with terminate_as_interrupt(), one_line_warnings(args.command):
            return int(args.func(args) or 0)
    except BrokenPipeError:
        # the reader went away (| head): no error line, and none from Python at exit either
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as err:
        # errno text alone named no path ('[Errno 2] No such file or directory' for --plot /proc/x.png)
        where = f'{err.filename}: ' if err.filename else ''
        print(f'antibacklash {args.command}: error: {where}{err.strerror or err}', file=sys.stderr)
        return 2
    except (ConfigError, CliError, ValueError) as err:
        print(f'antibacklash {args.command}: error: {err}', file=sys.stderr)
        return 2
    except SpeedLimitError as err:
        print(f'antibacklash {args.command}: error: {err}', file=sys.stderr)
        return 2
    except DivergedError as err:
        # Valid but absurd values (a mass, inertia or module near 0, a stiffness near the top of its
        # range, an explicit method at a long step) whose modes the step cannot follow: a clear
        # line, not a traceback.
        print(f'antibacklash {args.command}: error: {err}: the model diverged: integrator.time_step does '
              f'not resolve the fastest modes of these masses, inertias, module and stiffnesses',
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'antibacklash {args.command}: interrupted', file=sys.stderr)
        return 130


OUTPUT_OPTIONS = ('out', 'plot', 'bag')
"""Options of the commands that name a file or bag they write."""


def _distinct_outputs(args: argparse.Namespace) -> None:
    """Refuse two outputs of one run at one path (``--out same.png --plot same.png`` wrote the
    CSV, then the plot over it, and said it wrote both).

    Raises:
        CliError: Naming the options and the path.
    """
    seen: dict[str, str] = {}
    for option in OUTPUT_OPTIONS:
        if option == 'bag' and args.command == 'bag':
            continue  # the bag tools' BAG is what they read
        value = getattr(args, option, None)
        if not value or not isinstance(value, str | Path):
            continue
        key = os.path.realpath(value)
        if key in seen:
            raise CliError(f'--{seen[key]} and --{option} both write {value}: give each its own path')
        seen[key] = option


if __name__ == '__main__':
    sys.exit(main())
