"""Units a number may carry in a program, the factor to the project's base units, and their dimensions.

The checker tracks the dimension of an expression where a unit or a pose
component gives it (a length, an angle, a duration) and refuses mixing two;
a bare number has none, so it takes the meaning of where it stands (a
pose's x is in mm, its a in degrees, a WAIT in seconds).
"""

from __future__ import annotations

import math

#: Unit -> (factor, base unit): lengths in mm, angles in degrees, durations in seconds.
UNITS: dict[str, tuple[float, str]] = {
    "mm": (1.0, "mm"),
    "cm": (10.0, "mm"),
    "m": (1000.0, "mm"),
    "deg": (1.0, "deg"),
    "rad": (180.0 / math.pi, "deg"),
    "ms": (0.001, "s"),
    "s": (1.0, "s"),
}

#: Base unit -> its dimension.
DIMENSIONS: dict[str, str] = {"mm": "length", "deg": "angle", "s": "time"}
#: Dimension -> its base unit, as messages name it.
UNIT_OF: dict[str, str] = {dimension: unit for unit, dimension in DIMENSIONS.items()}


def component_dimension(component: str) -> str:
    """A pose component's dimension: x, y, z are lengths, a, b, c angles."""
    return "length" if component in ("x", "y", "z") else "angle"


def dimension_name(dimension: str) -> str:
    """``a length``, ``an angle``, ``a duration``."""
    return {"length": "a length", "angle": "an angle", "time": "a duration"}[dimension]
