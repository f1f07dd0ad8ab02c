"""Shared command-line pieces: configuration options, errors, progress."""

from __future__ import annotations

import math
import sys
import time
from typing import TYPE_CHECKING

from antibacklash_ros.config import ConfigError, load_config

if TYPE_CHECKING:
    import argparse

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


__all__ = ['CliError', 'ConfigError', 'Progress', 'TimeLeft', 'add_config_options', 'config_from_args', 'require_kind',
           'set_preload']
