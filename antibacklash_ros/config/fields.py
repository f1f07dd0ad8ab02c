"""Declarative configuration fields: one description per value, reused everywhere.

A configuration section is a frozen dataclass whose fields are declared with
:func:`param`. The metadata attached to each field (unit, description, allowed
range or choices, whether it may change at run time) is the single source that
the YAML loader validates against, that the command line's ``--set`` overrides
use, and that the ROS node turns into parameter descriptors.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong type or out of range."""


@dataclass(frozen=True)
class FieldSpec:
    """What a configuration field accepts.

    Attributes:
        unit: SI unit of the value ('' for dimensionless, 'bool', 'text').
        description: One line for help texts and parameter descriptors.
        low: Smallest allowed value (numbers), or None.
        high: Largest allowed value (numbers), or None.
        low_open: True when ``low`` itself is not allowed.
        high_open: True when ``high`` itself is not allowed.
        choices: Allowed strings (enumerations), or None.
        length: Required length of a list value, or None.
        runtime: True when the node may change the value while running.
    """

    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] | None = None
    length: int | None = None
    runtime: bool = False

    def range_text(self) -> str:
        """Return the allowed range as readable text, e.g. ``(0, inf)``."""
        if self.choices is not None:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        lo = '-inf' if self.low is None else f'{self.low:g}'
        hi = 'inf' if self.high is None else f'{self.high:g}'
        left = '(' if self.low is None or self.low_open else '['
        right = ')' if self.high is None or self.high_open else ']'
        return f'{left}{lo}, {hi}{right}'


def param(
    default: Any,
    unit: str,
    description: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    choices: tuple[str, ...] | None = None,
    runtime: bool = False,
) -> Any:
    """Declare a configuration field with its default and its allowed values.

    Args:
        default: Default value (a float, int, bool, str or tuple of floats).
        unit: SI unit ('' for dimensionless).
        description: One line stating what the value is.
        low: Smallest allowed value.
        high: Largest allowed value.
        low_open: Exclude ``low`` itself.
        high_open: Exclude ``high`` itself.
        choices: Allowed strings.
        runtime: The node may change it while running.

    Returns:
        A dataclass field carrying a :class:`FieldSpec`.
    """
    length = len(default) if isinstance(default, tuple) else None
    spec = FieldSpec(unit, description, low, high, low_open, high_open, choices, length, runtime)
    return dataclasses.field(default=default, metadata={'spec': spec})


def spec_of(field: dataclasses.Field[Any]) -> FieldSpec:
    """Return the :class:`FieldSpec` of a dataclass field."""
    return field.metadata['spec']


def _check_number(name: str, value: Any, spec: FieldSpec, kind: type) -> float | int:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f'{name} = {value!r}: expected a number in {spec.unit or "1"}')
    if kind is int:
        if isinstance(value, float) and not value.is_integer():
            raise ConfigError(f'{name} = {value!r}: expected a whole number')
        value = int(value)
    else:
        value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f'{name} = {value!r}: must be finite, allowed {spec.range_text()}')
    bad_low = spec.low is not None and (value < spec.low or (spec.low_open and value == spec.low))
    bad_high = spec.high is not None and (
        value > spec.high or (spec.high_open and value == spec.high)
    )
    if bad_low or bad_high:
        unit = f' {spec.unit}' if spec.unit and spec.unit not in ('bool', 'text') else ''
        raise ConfigError(f'{name} = {value!r}: out of range, allowed {spec.range_text()}{unit}')
    return value


def check_value(name: str, value: Any, spec: FieldSpec, kind: type) -> Any:
    """Validate and normalise one value.

    Args:
        name: Dotted name of the field, used in the error message.
        value: The value read from a file, a command line or a parameter.
        spec: What the field accepts.
        kind: Python type of the default (float, int, bool, str, tuple).

    Returns:
        The value converted to ``kind``.

    Raises:
        ConfigError: Naming the field, the value and what is allowed.
    """
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{name} = {value!r}: expected true or false')
        return value
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f'{name} = {value!r}: expected text')
        if spec.choices is not None and value not in spec.choices:
            raise ConfigError(f'{name} = {value!r}: allowed {spec.range_text()}')
        return value
    if kind is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f'{name} = {value!r}: expected a list of {spec.length} numbers')
        if spec.length is not None and len(value) != spec.length:
            raise ConfigError(
                f'{name} = {list(value)!r}: expected {spec.length} numbers, got {len(value)}'
            )
        return tuple(_check_number(f'{name}[{i}]', v, spec, float) for i, v in enumerate(value))
    return _check_number(name, value, spec, kind)
