"""Bounds of a real variable: an interval with open or closed ends, as plain values
(``app.schemas.common.Range`` adds request validation to them)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Bounds:
    """``[low, high]``, either end open when ``low_open`` / ``high_open`` (the variable's
    unit)."""

    low: float
    high: float
    low_open: bool = False
    high_open: bool = False

    def text(self) -> str:
        """The interval, e.g. ``(0, 200]``."""
        left = "(" if self.low_open else "["
        right = ")" if self.high_open else "]"
        return f"{left}{self.low:.6g}, {self.high:.6g}{right}"

    def contains(self, value: float) -> bool:
        """Whether ``value`` lies in the interval."""
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below
