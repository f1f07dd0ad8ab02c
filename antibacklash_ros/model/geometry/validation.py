"""Argument checks shared by the tooth-geometry modules.

Every public constructor and function of :mod:`antibacklash_ros.model.geometry`
validates its inputs with these helpers, so a bad value fails early with a
``ValueError`` that names the argument, the value and the allowed range.
"""

from __future__ import annotations

import math


def check_range(
    name: str,
    value: float,
    low: float | None = None,
    high: float | None = None,
    *,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
    unit: str = '',
) -> float:
    """Return ``float(value)`` if it is finite and lies in the given range.

    Args:
        name: Argument name used in the error message.
        value: The value to check.
        low: Lower bound, or None for no lower bound.
        high: Upper bound, or None for no upper bound.
        low_inclusive: Whether ``value == low`` is allowed.
        high_inclusive: Whether ``value == high`` is allowed.
        unit: Unit appended to the bounds in the message (e.g. ``'m'``).

    Returns:
        The value as a float.

    Raises:
        ValueError: If the value is not a finite number or is out of range.
    """
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number, got {value!r}') from None
    lo_txt = '-inf' if low is None else f'{low:g}'
    hi_txt = 'inf' if high is None else f'{high:g}'
    bracket = ('[' if low_inclusive and low is not None else '(') + f'{lo_txt}, {hi_txt}' + (
        ']' if high_inclusive and high is not None else ')'
    )
    allowed = f'{bracket}{" " + unit if unit else ""}'
    ok = math.isfinite(number)
    if ok and low is not None:
        ok = number >= low if low_inclusive else number > low
    if ok and high is not None:
        ok = number <= high if high_inclusive else number < high
    if not ok:
        raise ValueError(f'{name} = {value!r} is outside the allowed range {allowed}')
    return number


def check_int(name: str, value: int, low: int, high: int | None = None) -> int:
    """Return ``value`` if it is an integer in ``[low, high]``.

    Args:
        name: Argument name used in the error message.
        value: The value to check (bool is rejected).
        low: Smallest allowed value.
        high: Largest allowed value, or None.

    Returns:
        The value as an int.

    Raises:
        ValueError: If the value is not an integer or out of range.
    """
    if isinstance(value, bool) or not isinstance(value, (int,)) and not (
        isinstance(value, float) and value.is_integer()
    ):
        raise ValueError(f'{name} must be an integer, got {value!r}')
    number = int(value)
    if number < low or (high is not None and number > high):
        hi_txt = 'inf' if high is None else str(high)
        raise ValueError(f'{name} = {value!r} is outside the allowed range [{low}, {hi_txt}]')
    return number
