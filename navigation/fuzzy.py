"""A small fuzzy-logic toolkit: membership functions, rules, weighted-average defuzzifier.

Rules are zero/first-order Sugeno rules: a firing strength in [0, 1] (the product t-norm of
its antecedent memberships) and a crisp output; the controller output is the average of
the rule outputs weighted by their strengths.
"""

from __future__ import annotations

from collections.abc import Iterable


def trapezoid(x: float, a: float, b: float, c: float, d: float) -> float:
    """0 below a, rising to 1 at b, 1 up to c, falling to 0 at d (a ≤ b ≤ c ≤ d).
    A vertical edge (a == b or c == d) is a step."""
    if x < a or x > d:
        return 0.0
    if x < b:
        return (x - a) / (b - a)
    if x <= c:
        return 1.0
    if x < d:
        return (d - x) / (d - c)
    return 1.0 if c == d else 0.0


def triangle(x: float, a: float, b: float, c: float) -> float:
    """0 outside [a, c], peak 1 at b."""
    return trapezoid(x, a, b, b, c)


def falling(x: float, full: float, zero: float) -> float:
    """Left shoulder: 1 up to ``full``, linearly down to 0 at ``zero`` (full < zero)."""
    if x <= full:
        return 1.0
    if x >= zero:
        return 0.0
    return (zero - x) / (zero - full)


def rising(x: float, zero: float, full: float) -> float:
    """Right shoulder: 0 up to ``zero``, linearly up to 1 at ``full``."""
    return 1.0 - falling(x, zero, full)


def both(*memberships: float) -> float:
    """Fuzzy AND (product t-norm): complementary sets keep the strengths summing to 1."""
    result = 1.0
    for m in memberships:
        result *= m
    return result


def defuzzify(rules: Iterable[tuple[float, float]], default: float = 0.0) -> float:
    """Weighted average of (strength, output) rules; ``default`` when none fires."""
    total = 0.0
    weighted = 0.0
    for strength, output in rules:
        total += strength
        weighted += strength * output
    return weighted / total if total > 0.0 else default
