"""Monotone change functions for property tests: linear, the GP2D12's 1/(d+b) shape, arctan.

Each is scaled so that its slope at the root is ``slope`` (signal units per
mm or deg) and stays strictly monotone over [-2R, 2R] for the mapping's
range R — the farthest an offset plus a correction can reach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hypothesis import strategies as st

SHAPES = ("linear", "gp2d12", "arctan")


@dataclass(frozen=True)
class ChangeFunction:
    shape: str
    slope: float  # f'(0), signed
    scale: float  # R: the range half-width, mm or deg

    def __call__(self, x: float) -> float:
        k, r = self.slope, self.scale
        if self.shape == "linear":
            return k * x
        if self.shape == "gp2d12":  # 1/(d + b) like the sensor: 81x steeper at one end than the other
            return -k * 6.25 * r * (1.0 / (2.5 + x / r) - 0.4)
        return k * r * math.atan(x / r)

    def min_slope(self) -> float:
        """The smallest |f'| over [-2R, 2R]."""
        k = abs(self.slope)
        if self.shape == "linear":
            return k
        if self.shape == "gp2d12":
            return k * 6.25 / 4.5**2
        return k / 5.0


def change_functions(max_range: float = 300.0) -> st.SearchStrategy[ChangeFunction]:
    return st.builds(
        ChangeFunction,
        st.sampled_from(SHAPES),
        st.sampled_from((1.0, -1.0)).flatmap(lambda sign: st.floats(0.2, 20.0).map(lambda k: sign * k)),
        st.floats(5.0, max_range),
    )
