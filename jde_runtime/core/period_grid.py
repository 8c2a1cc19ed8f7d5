"""The period grid of a schema's iterations, computed so that no clock value and no period
can make it raise: schemas of one period iterate at the same multiples of it, and a value
that would break that arithmetic (a zero, negative or non-finite period; a clock so far out
that the grid index is no longer an exact integer) degrades to "one period from now"."""

from __future__ import annotations

import math

GRID_TOLERANCE = 1e-6  # periods: a clock this close to a grid instant is on it
MIN_PERIOD = 1e-3  # s: the smallest period the framework accepts (params ranges "*")
MAX_PERIOD = 3600.0  # s
DEFAULT_PERIOD = 0.1  # s: instead of a period that is not a number at all
_EXACT = 2.0 ** 52  # beyond this a float has no fractional part: the grid index is meaningless


def usable_period(value: object) -> float:
    """``value`` as a period in [MIN_PERIOD, MAX_PERIOD] s (DEFAULT_PERIOD when it is not a
    finite number). The parameter ranges refuse such values first; this keeps the loop alive
    for a schema class whose own ``period`` property misbehaves."""
    try:
        period = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        return DEFAULT_PERIOD
    if math.isnan(period):
        return DEFAULT_PERIOD
    return min(max(period, MIN_PERIOD), MAX_PERIOD)


def next_instant(now: float, period: float) -> float:
    """The first multiple of ``period`` after ``now`` (s); ``now + period`` when ``now`` is
    too far out for an exact grid."""
    index = now / period + GRID_TOLERANCE
    if not -_EXACT < index < _EXACT:
        return now + period
    return (math.floor(index) + 1) * period
