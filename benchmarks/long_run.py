"""A long-lived calibration: the engine's time and memory per execution as S grows from 10³ to 10⁶ tuples.

One *execution* here is what a Case 1 mapping does in each run of the
paper's task: estimate for a new signal (``Calibration.locate``, which refits
lazily because S changed), then record the tuple the update found
(``Calibration.add``). The mapping is ``programs/pickup_rod.rp``'s Distance
(SNR 5, ±240 mm, the default ``FORGET``) with, in turn, the shipped
``ESTIMATOR hybrid``, the language's default ``isotonic`` and the paper's
``linear``; the tuples lie on a GP2D12-like 1/distance curve with noise.

For each estimator and each |S| = 10³, 10⁴, 10⁵, 10⁶ (``--quick``: 10³ and
10⁴), S is filled to that size, then :data:`EXECUTIONS` executions run; printed
side by side: the **mean** CPU time per execution (``time.process_time``:
the shared machine's load does not enter it; mean, not median: the hybrid
cross-validates at a few sizes only, and its cost must be counted where it
falls) and the peak traced memory (``tracemalloc``, a second pass) the
executions allocate beyond S's own columns. Target: both flat in |S|.

Usage: ``python benchmarks/long_run.py [--quick]``. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rplang.engine.calibration import Calibration  # noqa: E402
from rplang.engine.spec import LinearCombination, MappingSpec  # noqa: E402

#: Executions timed at each size (the hybrid decides every 256 tuples at the sizes measured: 8 or more decisions).
EXECUTIONS = 2048


def distance(estimator: str) -> Calibration:
    spec = MappingSpec(
        name="Distance", position="p_pickup", kind="TRANSLATION", axis="X",
        sensors=LinearCombination((("Sensor1", 1.0),)), snr=5.0, modifies=False, range=(-240.0, 240.0),
        estimator=estimator,
    )  # fmt: skip
    return Calibration(spec)


def signal(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Counts relative to s_ref of a 1/distance sensor 360 mm from the rod, with noise."""
    return np.asarray(60000.0 / (360.0 + x) - 60000.0 / 360.0 + rng.normal(0.0, 4.0, len(x)), dtype=float)


def filled(estimator: str, size: int, rng: np.random.Generator) -> Calibration:
    cal = distance(estimator)
    x = rng.uniform(-240.0, 240.0, size)
    for xi, si, t in zip(x.tolist(), signal(x, rng).tolist(), range(size), strict=True):
        cal.data.append(xi, si, float(t), "update", t)
    cal.locate(100.0)  # the fit of S as it stands, before the executions measured
    return cal


def executions(cal: Calibration, count: int, rng: np.random.Generator) -> None:
    x = rng.uniform(-240.0, 240.0, count)
    for xi, si in zip(x.tolist(), signal(x, rng).tolist(), strict=True):
        cal.locate(si)
        cal.add(xi, si, 0.0, "update")


def measure(estimator: str, size: int) -> tuple[float, float]:
    """Mean CPU µs per execution, and peak traced KiB beyond S's columns, at |S| = ``size``."""
    rng = np.random.default_rng(size)
    cal = filled(estimator, size, rng)
    start = time.process_time()
    executions(cal, EXECUTIONS, rng)
    mean_us = (time.process_time() - start) / EXECUTIONS * 1e6
    gc.collect()
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    executions(cal, EXECUTIONS // 4, rng)
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    return mean_us, peak / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="|S| = 10^3 and 10^4 only (CI)")
    args = parser.parse_args()
    sizes = [10**3, 10**4] if args.quick else [10**3, 10**4, 10**5, 10**6]
    print(f"One execution (locate + add), pickup_rod.rp's Distance, mean CPU time of {EXECUTIONS:,}; flat in |S|?")
    print(f"{'|S|':>9}" + "".join(f" {e + ' µs':>12} {'KiB':>6}" for e in ("hybrid", "isotonic", "linear")))
    for size in sizes:
        row = [measure(estimator, size) for estimator in ("hybrid", "isotonic", "linear")]
        print(f"{size:>9,}" + "".join(f" {us:>12.0f} {kib:>6.0f}" for us, kib in row))


if __name__ == "__main__":
    main()
