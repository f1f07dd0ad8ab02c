"""Shared command-line pieces: configuration options, errors, progress."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from antibacklash_ros.config import ConfigError, load_config

if TYPE_CHECKING:
    import argparse
    from collections.abc import Iterator

    from antibacklash_ros.config import Config


class CliError(Exception):
    """An error reported to the user as one line, with exit status 2."""


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--config`` and ``--set`` to a subcommand."""
    parser.add_argument('--config', metavar='FILE', help='configuration YAML (plain or ROS 2 parameter file); '
                        'default: the paper case study')
    parser.add_argument('--set', dest='overrides', metavar='FIELD=VALUE', action='append', default=[],
                        help='override a field, e.g. --set stiffness.pinion_pinion.model=constant (repeatable)')


def config_from_args(args: argparse.Namespace, extra: dict[str, object] | None = None) -> Config:
    """Load the configuration named by ``--config`` with ``--set`` and option overrides.

    Args:
        args: Parsed arguments with ``config`` and ``overrides``.
        extra: ``{dotted field: value}`` from dedicated options (None values are skipped).

    Raises:
        ConfigError: For a bad file or value.
    """
    overrides = list(args.overrides)
    for name, value in (extra or {}).items():
        if value is not None:
            overrides.append(f'{name}={value!r}' if isinstance(value, str) else f'{name}={value}')
    return load_config(args.config, overrides)


def require_kind(config: Config, what: str, kinds: tuple[str, ...] = ('three_pinion',)) -> None:
    """Refuse a configuration whose ``mechanism.kind`` a command does not support (one line).

    Raises:
        CliError: Naming the kind, what does not apply and the kinds that work.
    """
    from antibacklash_ros.model.mechanisms.registry import mechanism_kind

    kind = mechanism_kind(config)
    if kind.value not in kinds:
        raise CliError(f"mechanism.kind = '{kind.value}': {what} applies to {', '.join(kinds)} only")


def set_preload(config: Config, value: float | None, option: str = '--preload') -> Config:
    """Set the preload of the configured kind (delta1 [m], T_p [N m] or T_b [N m]); None: unchanged.

    Raises:
        CliError: For a kind without a preload.
    """
    if value is None:
        return config
    from antibacklash_ros.config import replace_fields
    from antibacklash_ros.model.mechanisms.registry import mechanism_kind, preload_channel

    channel = preload_channel(mechanism_kind(config))
    if channel is None:
        raise CliError(f"{option}: mechanism.kind = '{config.mechanism.kind}' has no preload")
    return replace_fields(config, {channel.config_field: value})


class TimeLeft:
    """The time a run has left, judged from its progress since its first report, not since its
    start: what a run does before its first fraction (imports, tables, reading, starting
    workers) says nothing of its speed: counted in, it showed "570 s left" for a replay that took
    1.6 s."""

    def __init__(self) -> None:
        self._first: tuple[float, float] | None = None

    def __call__(self, fraction: float, now: float) -> float:
        """Seconds left at ``fraction`` (0..1) done at monotonic time ``now`` [s]; 0 when done,
        NaN before any progress since the first report."""
        if fraction >= 1.0:
            return 0.0
        if self._first is None:
            self._first = (now, fraction)
        t0, f0 = self._first
        if fraction <= f0 or now <= t0:
            return math.nan
        return (now - t0) * (1.0 - fraction) / (fraction - f0)

    @staticmethod
    def text(seconds: float) -> str:
        """``  12.3 s left``, or ``   ... s left`` for NaN."""
        return '   ... s left' if math.isnan(seconds) else f'{seconds:6.1f} s left'


class Progress:
    """A one-line progress indication on stderr for runs longer than a moment (the time left:
    :class:`TimeLeft`).

    Args:
        label: What is running.
        delay: Seconds before anything is shown (short runs stay quiet).
    """

    def __init__(self, label: str, delay: float = 1.0) -> None:
        self.label = label
        self.delay = delay
        self.start = time.monotonic()
        self.shown = False
        self._last = 0.0
        self._left = TimeLeft()

    def __call__(self, fraction: float) -> None:
        """Report the fraction done, 0..1."""
        now = time.monotonic()
        left = self._left(fraction, now)
        elapsed = now - self.start
        if elapsed < self.delay or (now - self._last < 0.2 and fraction < 1.0):
            return
        self._last = now
        self.shown = True
        sys.stderr.write(f'\r{self.label}: {100 * fraction:5.1f} %  {elapsed:6.1f} s elapsed, '
                         f'{TimeLeft.text(left)} ')
        sys.stderr.flush()

    def done(self) -> None:
        """End the progress line."""
        if self.shown:
            sys.stderr.write('\n')
            sys.stderr.flush()


def partial_path(path: Path) -> Path:
    """The file an output is written to before it is complete: ``.NAME.partial-PID`` beside it
    (hidden, and of this process alone: two runs writing the same ``--out`` each write their own
    and the last to finish leaves its whole file, never a mix of both)."""
    return path.with_name(f'.{path.name}.partial-{os.getpid()}')


@contextlib.contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Write an output file whole or not at all: yields :func:`partial_path`, renamed to ``path``
    when the block ends normally and removed when it does not (an error, Ctrl-C, SIGTERM under
    :func:`terminate_as_interrupt`).

    Raises:
        CliError: When the file cannot be written or put in place (naming it).
    """
    path = Path(path)
    tmp = partial_path(path)
    try:
        yield tmp
        tmp.replace(path)
    except OSError as err:
        raise CliError(f'{path}: cannot write ({err.strerror or err})') from None
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM ends the command as Ctrl-C does: partial outputs and temporary directories are
    removed on the way out."""
    def on_term(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def output_file(text: str) -> str:
    """``type=`` of an output file option: refused when parsed, before any work, when it is
    empty, an existing directory, or in a directory that does not exist (it was found only after
    the whole run, or taken as no output when empty).

    Raises:
        argparse.ArgumentTypeError: Saying which.
    """
    import argparse

    if not text.strip():
        raise argparse.ArgumentTypeError('empty file name')
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: is a directory, not a file')
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: no such directory {str(path.parent)!r}')
    return text


def plot_file(text: str) -> str:
    """``type=`` of a ``--plot`` option: an :func:`output_file` whose extension names a format
    matplotlib writes (without one it wrote ``NAME.png`` and said ``wrote NAME``).

    Raises:
        argparse.ArgumentTypeError: Saying which, with the formats.
    """
    import argparse

    from matplotlib.backend_bases import FigureCanvasBase

    output_file(text)
    formats = FigureCanvasBase.get_supported_filetypes()
    if Path(text).suffix.lower().lstrip('.') not in formats:
        raise argparse.ArgumentTypeError(f'{text}: the extension names the format, one of '
                                         f'{", ".join("." + f for f in sorted(formats))}')
    return text


__all__ = ['CliError', 'ConfigError', 'Progress', 'TimeLeft', 'add_config_options', 'atomic_output',
           'config_from_args', 'output_file', 'partial_path', 'plot_file', 'require_kind', 'set_preload',
           'terminate_as_interrupt']
