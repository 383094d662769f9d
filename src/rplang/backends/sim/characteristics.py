"""Sensor characteristics: the physical curves behind simulated readings.

The GP2D12 curve is the fit from the shared reference (RMS error 5 mV over
the datasheet table): V(d) = 29.04 / (d + 2.19) + 0.0716 with d in cm,
valid from 10 cm to 80 cm (below 10 cm the real curve folds over, so a
reading there is ambiguous). Readings go through an ADC: a 10-bit converter
at 5 V makes one count 4.9 mV, so the paper's SNR values (5 and 10) read as
counts.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:  # numpy only where arrays are used: the simulator reads one value at a time
    import numpy as np
    import numpy.typing as npt

    from rplang.backends.sim.model import Characteristic

#: The GP2D12's valid range (mm): 10-80 cm.
GP2D12_VALID_MM = (100.0, 800.0)


Distances = TypeVar("Distances", float, "npt.NDArray[np.float64]")


def gp2d12(d_cm: Distances) -> Distances:
    """The typical GP2D12 output (V) at distance ``d_cm`` (cm); element-wise for an array."""
    return 29.04 / (d_cm + 2.19) + 0.0716


def gp2d12_mm(d_mm: float) -> float:
    """:func:`gp2d12` at ``d_mm`` (mm), written out (a simulated reading's curve): the same operations."""
    return 29.04 / (d_mm / 10.0 + 2.19) + 0.0716


def curve(ch: Characteristic) -> Callable[[float], float]:
    """:func:`output_volts` of ``ch`` as a function of the distance (mm) alone, its kind chosen once."""
    if ch.kind == "gp2d12":
        return gp2d12_mm
    return functools.partial(output_volts, ch)


def adc_counts(volts: npt.ArrayLike, bits: int = 10, reference: float = 5.0) -> npt.NDArray[np.float64]:
    """An ideal ADC's reading of ``volts`` (rounded, clipped to 0 … 2^bits − 1)."""
    import numpy as np

    top = 2**bits - 1
    counts: npt.NDArray[np.float64] = np.clip(np.rint(np.asarray(volts, dtype=float) / reference * top), 0, top)
    return counts


def output_volts(ch: Characteristic, distance_mm: float) -> float:
    """A characteristic's output (V) at ``distance_mm``: the GP2D12 curve, a line, or a table interpolated."""
    if ch.kind == "gp2d12":
        return gp2d12_mm(distance_mm)
    if ch.kind == "linear":
        return ch.linear[0] + ch.linear[1] * distance_mm
    points = ch.points
    if distance_mm <= points[0][0]:
        return points[0][1]
    for (d0, v0), (d1, v1) in itertools.pairwise(points):
        if distance_mm <= d1:
            return v0 + (v1 - v0) * (distance_mm - d0) / (d1 - d0)
    return points[-1][1]
