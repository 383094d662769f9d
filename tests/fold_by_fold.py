"""The hybrid's cross-validation as it read its folds before issue 20's batching: the references of its tests.

``_Folds`` reads every fold's held-out tuples at once (``changefn._read_folds``); these read one fold at a
time, as the engine did, and its tests hold the batched figures to them bit for bit.
"""

from __future__ import annotations

import numpy as np


def read_on_knots(t: np.ndarray, ts: np.ndarray, vs: np.ndarray) -> np.ndarray:
    """Piecewise-linear through (ts, vs) at every element of ``t``, extended by the outer segments.

    ``ts`` strictly ascending, at least two knots (an isotonic fit's signals, more than KNOT_RESOLUTION apart),
    so no segment is empty and ``changefn._interp``'s guard against one is left out (the same floats).
    """
    i = np.minimum(np.maximum(np.searchsorted(ts, t, side="right") - 1, 0), len(ts) - 2)
    t0, v0 = ts[i], vs[i]
    read: np.ndarray = v0 + (vs[i + 1] - v0) * (t - t0) / (ts[i + 1] - t0)
    return read
