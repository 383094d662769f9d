"""The change-function engine: latency, memory, and which estimator learns best.

Prints, measured side by side in one run, each against the fastest
reasonable alternative (not a straw man):

1. **Case 1 estimate latency** — the median time of ``Calibration.locate``
   (dead band, f_est⁻¹, clamp) with the default estimator at |S| = 10² … 10⁶
   and S unchanged since the last fit, beside ``np.interp`` over sorted
   arrays cached once (the least a lookup can cost in numpy); the ratio; and
   the time of one refit after S changed.
2. **One execution with** ``ESTIMATOR linear`` — record a tuple, then
   estimate for a new signal (``Calibration.add`` + ``locate``), at each
   |S|; beside the batch refit the engine did before (the paper's estimate
   rebuilt from all of S), ``bisect.insort`` into sorted lists +
   ``np.interp``, and ``np.insert`` into cached sorted arrays +
   ``np.interp``. Every tuple has a signal of its own (the most groups the
   estimate can have). Target: flat from 10² to 10⁶.
3. **Recording tuples** — the median time to record one tuple at each size,
   beside ``list.append`` of a Python tuple (the fastest way to keep one);
   the total time to record 10⁵ tuples one by one (target < 2 s); bytes per
   tuple, traced with ``tracemalloc`` (target ≤ 64), beside that list.
4. **A synthetic learning study** — the paper's two tasks on a synthetic
   GP2D12 cell (the reference's curve, each sensor's own gain and offset
   within the datasheet spread, σ = 10 mV, a 10-bit ADC at 5 V, so SNR in
   counts): translation (Case 1, one sensor, SNR 5, ±240 mm) and rotation
   (Case 2, the difference of two sensors 44 cm apart, SNR 10, ±10°). Each
   estimator — and no learning at all, for scale — meets the same sensors and
   the same objects. Printed: hits per execution (all, and the last 20) —
   in Case 1 an estimate within the offsets the SNR hides on the *true*
   curve, one yardstick for all — the mean error of the estimate in the last
   50 executions, corrective motions per execution, sessions that failed.

Usage: ``python benchmarks/engine.py [--quick]``. Nothing is asserted: the
figures go into benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import bisect
import gc
import statistics
import sys
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rplang.backends.sim.characteristics import adc_counts, gp2d12  # noqa: E402
from rplang.engine.calibration import Calibration, CalibrationError  # noqa: E402
from rplang.engine.changefn import fit  # noqa: E402
from rplang.engine.dataset import DataSet  # noqa: E402
from rplang.engine.spec import DEFAULT_ESTIMATOR, LINE_ESTIMATORS, LinearCombination, MappingSpec  # noqa: E402


def spec(estimator: str, **overrides: object) -> MappingSpec:
    fields: dict[str, object] = {
        "name": "Belt",
        "position": "p_ref",
        "kind": "TRANSLATION",
        "axis": "X",
        "sensors": LinearCombination((("Sensor1", 1.0),)),
        "snr": 5.0,
        "modifies": False,
        "range": (-240.0, 240.0),
        "estimator": estimator,
    }
    fields.update(overrides)
    return MappingSpec(**fields)  # type: ignore[arg-type]


def median_ns(call: Callable[[], object], repeat: int) -> float:
    """Median wall time of one call, in ns (each sample times one call)."""
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter_ns()
        call()
        samples.append(time.perf_counter_ns() - t0)
    return statistics.median(samples)


# ---- 1. the Case 1 estimate --------------------------------------------------------


def filled(estimator: str, n: int, rng: np.random.Generator) -> Calibration:
    cal = Calibration(spec(estimator))
    x = rng.uniform(-240, 240, n)
    s = -0.27 * x + rng.normal(0, 2, n)
    for xi, si in zip(x.tolist(), s.tolist(), strict=True):
        cal.data.append(xi, si, 0.0, "update", 1)
    return cal


def estimate_latency(sizes: list[int], estimator: str) -> None:
    print(f"\n1. Case 1 estimate (locate), estimator {estimator}, S unchanged since the last fit")
    print(f"{'|S|':>9} {'engine':>10} {'cached np.interp':>17} {'ratio':>7} {'one refit':>11}")
    rng = np.random.default_rng(1)
    filled(estimator, 10, rng).locate(100.0)  # warm up (outside the dead band): SciPy's import is no refit
    for n in sizes:
        cal = filled(estimator, n, rng)
        signals = iter(rng.uniform(-60, 60, 100_000).tolist())
        t0 = time.perf_counter()
        cal.locate(10.0)  # the lazy fit
        refit_ms = (time.perf_counter() - t0) * 1e3
        view = cal.data.view()
        order = np.argsort(view.s)
        ss, xs = view.s[order].copy(), view.x[order].copy()
        ours = median_ns(lambda c=cal, it=signals: c.locate(next(it)), 2000)
        theirs = median_ns(lambda it=signals, ss=ss, xs=xs: float(np.interp(next(it), ss, xs)), 2000)
        print(f"{n:>9,} {ours / 1e3:>8.1f}µs {theirs / 1e3:>15.1f}µs {theirs / ours:>6.2f}× {refit_ms:>9.2f}ms")


# ---- 2. one execution with the paper's estimate -------------------------------------


def per_execution(sizes: list[int], quick: bool) -> None:
    """Record one tuple and estimate for a new signal, ESTIMATOR linear, at each |S|."""
    print("\n2. One execution, ESTIMATOR linear: record a tuple + estimate a new signal (median)")
    print(
        f"{'|S|':>9} {'engine':>10} {'batch refit':>12} {'insort+interp':>14} {'np.insert+interp':>17}"
        f" {'vs fastest':>11}"
    )
    rng = np.random.default_rng(4)
    for n in sizes:
        ours, times = execution_times(n, rng, 3 if n >= 10**6 or quick else 15)
        row = " ".join(f"{v / 1e3:>{w}.1f}µs" for v, w in zip(times, (10, 12, 15), strict=True))
        print(f"{n:>9,} {ours / 1e3:>8.1f}µs {row} {min(times[1:]) / ours:>10.1f}×")


def execution_times(n: int, rng: np.random.Generator, sparse: int) -> tuple[float, list[float]]:
    """Median ns of one execution: the engine's, then the batch refit's, insort's and np.insert's.

    ``sparse`` samples for the baselines, which cost O(|S|) each.
    """
    cal = filled("linear", n, rng)
    cal.locate(10.0)  # the first fit, before the executions measured
    new_x = iter(rng.uniform(-240, 240, 200_000).tolist())
    new_s = iter(rng.uniform(-70, 70, 200_000).tolist())
    view = cal.data.view()

    def engine() -> None:
        cal.add(next(new_x), next(new_s), 1.0, "update")
        cal.locate(next(new_s))

    xs, ss = view.x.copy(), view.s.copy()

    def batch() -> None:
        fit("linear", np.append(xs, next(new_x)), np.append(ss, next(new_s))).inverse(next(new_s))

    order = np.argsort(view.s)
    keys, values = view.s[order].tolist(), view.x[order].tolist()

    def insort() -> None:
        s = next(new_s)
        i = bisect.bisect_left(keys, s)
        keys.insert(i, s)
        values.insert(i, next(new_x))
        np.interp(next(new_s), keys, values)

    arrays = [view.s[order].copy(), view.x[order].copy()]

    def inserted() -> None:
        s = next(new_s)
        i = int(np.searchsorted(arrays[0], s))
        arrays[0], arrays[1] = np.insert(arrays[0], i, s), np.insert(arrays[1], i, next(new_x))
        np.interp(next(new_s), arrays[0], arrays[1])

    return median_ns(engine, 2000), [median_ns(batch, sparse), median_ns(insort, sparse), median_ns(inserted, sparse)]


# ---- 3. recording tuples --------------------------------------------------------------


def recording(sizes: list[int]) -> None:
    print("\n3. Recording one tuple (Calibration.add); baseline: list.append of a Python tuple")
    print(f"{'|S|':>9} {'engine':>10} {'list.append':>12} {'ratio':>8}")
    rng = np.random.default_rng(2)
    for n in sizes:
        cal = filled("linear", n, rng)
        ours = median_ns(lambda c=cal: c.add(1.0, 2.0, 3.0, "update"), 2000)
        view = cal.data.view()
        rows = [(x, s, 0.0, "update", 1) for x, s in zip(view.x.tolist(), view.s.tolist(), strict=True)]
        theirs = median_ns(lambda rows=rows: rows.append((1.0, 2.0, 3.0, "update", 1)), 2000)
        print(f"{n:>9,} {ours / 1e3:>8.2f}µs {theirs / 1e3:>10.2f}µs {theirs / ours:>7.2f}×")
    cal = Calibration(spec("linear"))
    n = 100_000
    values = rng.uniform(-240, 240, n).tolist()
    t0 = time.perf_counter()
    for v in values:
        cal.add(v, v, 0.0, "update")
    print(f"10⁵ tuples recorded one by one: {time.perf_counter() - t0:.3f} s in all")


def memory(n: int) -> None:
    gc.collect()
    tracemalloc.start()
    data = DataSet()
    for i in range(n):
        data.append(float(i), float(i), float(i), "update", i)
    ours = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    del data
    gc.collect()
    tracemalloc.start()
    rows = [(float(i), float(-i), float(i) + 0.5, "update", i) for i in range(n)]
    theirs = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    del rows
    print(f"memory at |S| = {n:,}: {ours / n:.1f} bytes per tuple (a list of tuples: {theirs / n:.0f})")


# ---- 4. the learning study ---------------------------------------------------------


@dataclass
class Sensor:
    """A GP2D12 with its own gain and offset (the datasheet's spread), read through a 10-bit ADC."""

    gain: float
    offset: float
    rng: np.random.Generator
    sigma: float = 0.010  # V

    def read(self, d_cm: float) -> float:
        volts = self.gain * float(gp2d12(d_cm)) + self.offset + self.rng.normal(0, self.sigma)
        return float(adc_counts(volts))

    @classmethod
    def draw(cls, rng: np.random.Generator) -> Sensor:
        return cls(rng.uniform(0.88, 1.12), rng.uniform(-0.15, 0.15), rng)


REFERENCE_READINGS = 10


@dataclass
class Outcome:
    hits: list[bool]
    errors: list[float]  # |x_est - x| (Case 1) or the final residual (Case 2)
    motions: list[int]
    failures: int


def translation(estimator: str | None, seed: int, executions: int) -> Outcome:
    """Case 1: the rod lies at x along the belt; Sensor1 looks along x from 45 cm (21–69 cm)."""
    rng = np.random.default_rng(seed)
    sensor = Sensor.draw(rng)
    offsets = rng.uniform(-240, 240, executions)
    d_cm = lambda x: 45.0 + x / 10.0  # noqa: E731

    cal = Calibration(spec(estimator or "linear"))
    s_ref = float(np.mean([sensor.read(d_cm(0.0)) for _ in range(REFERENCE_READINGS)]))
    out = Outcome([], [], [], 0)
    for k, x in enumerate(offsets.tolist(), start=1):
        if estimator is None:
            cal.data.clear()  # no learning: the initial guess every time
        cal.start_execution(k)
        x_est = cal.locate(sensor.read(d_cm(x)) - s_ref)
        cal.update(x, time=float(k))  # the search finds the rod where it is
        out.hits.append(abs(x_est - x) <= true_tolerance(sensor, d_cm, x, cal.spec.snr))
        out.errors.append(abs(x_est - x))
    return out


def true_tolerance(sensor: Sensor, d_cm: Callable[[float], float], x: float, snr: float) -> float:
    """The engine's default tolerance, taken on the true curve: the offsets the SNR hides at x.

    Every estimator is judged by this one yardstick (the engine's own hit
    bookkeeping uses f_est, so a wiggly estimate would grade itself leniently).
    """
    counts_per_mm = abs(sensor.gain * float(gp2d12(d_cm(x + 0.5)) - gp2d12(d_cm(x - 0.5)))) / 5.0 * 1023
    return max(1.0, snr / counts_per_mm)


def rotation(estimator: str | None, seed: int, executions: int) -> Outcome:
    """Case 2: two sensors 44 cm apart at 25 cm read the grasped rod's angle as a difference."""
    rng = np.random.default_rng(seed)
    left, right = Sensor.draw(rng), Sensor.draw(rng)
    angles = rng.uniform(-10, 10, executions)
    half = 22.0  # cm, half the baseline

    def signal(theta: float) -> float:
        dd = half * np.tan(np.radians(theta))
        return left.read(25.0 + dd) - right.read(25.0 - dd)

    rot = spec(
        estimator or "linear", kind="ROTATION", axis="Z", snr=10.0, modifies=True, range=(-10.0, 10.0),
        sensors=LinearCombination((("Sensor1", 1.0), ("Sensor2", -1.0))),
    )  # fmt: skip
    cal = Calibration(rot)
    s_ref = float(np.mean([signal(0.0) for _ in range(REFERENCE_READINGS)]))
    out = Outcome([], [], [], 0)
    for k, theta in enumerate(angles.tolist(), start=1):
        if estimator is None:
            cal.data.clear()
        cal.start_execution(k)
        c = 0.0
        try:
            while True:
                step, done = cal.step(signal(theta + c) - s_ref, time=float(k))
                if done:
                    break
                c += step
        except CalibrationError:
            out.failures += 1
        out.hits.append(bool(cal.stats.hit))
        out.motions.append(cal.stats.corrections)
        out.errors.append(abs(theta + c))
    return out


def paired(values: dict[str | None, list[float]], kind: str | None) -> str:
    """The mean per-seed difference from ``linear`` with its standard error (same seeds: paired)."""
    if kind == "linear":
        return "(the paper)"
    diff = np.array(values[kind]) - np.array(values["linear"])
    se = diff.std(ddof=1) / np.sqrt(len(diff)) if len(diff) > 1 else float("nan")
    return f"{diff.mean():+.2f} ± {se:.2f}"


@dataclass
class Summary:
    hits: float  # share of executions that hit
    last: float  # the same over the last executions
    metric: list[float]  # one figure per seed
    failures: int


def summarise(
    task: Callable[[str | None, int, int], Outcome], seeds: int, executions: int, metric: Callable[[Outcome], float]
) -> dict[str | None, Summary]:
    """Run ``task`` for every estimator (and no learning) on the same seeds."""
    tail = min(20, executions)
    table = {}
    for kind in [*LINE_ESTIMATORS, None]:
        runs = [task(kind, seed, executions) for seed in range(seeds)]
        table[kind] = Summary(
            float(np.mean([np.mean(r.hits) for r in runs])),
            float(np.mean([np.mean(r.hits[-tail:]) for r in runs])),
            [metric(r) for r in runs],
            sum(r.failures for r in runs),
        )
    return table


def study(seeds: int, executions: int) -> None:
    print(
        f"\n4. Synthetic learning study: GP2D12 curve, sensor spread, σ = 10 mV, 10-bit ADC; "
        f"{executions} executions × {seeds} seeds, the same sensors and objects for every estimator"
    )
    tail, late = min(20, executions), min(50, executions)
    print("\n   translation (Case 1, SNR 5 counts, RANGE ±240 mm)")
    # Not the report's hit (there is no search here): the estimate error within the true curve's tolerance.
    header = f"   {'estimator':<12} {'in tol.':>7} {'last ' + str(tail):>9} {'|error|, last ' + str(late):>18}"
    print(f"{header} {'vs linear':>16}")
    table = summarise(translation, seeds, executions, lambda r: float(np.mean(r.errors[-late:])))
    for kind, row in table.items():
        versus = paired({k: v.metric for k, v in table.items()}, kind) if kind else ""
        print(
            f"   {kind or 'no learning':<12} {row.hits:>7.1%} {row.last:>9.1%} {np.mean(row.metric):>15.1f} mm"
            f" {versus:>16}"
        )
    print("\n   rotation (Case 2, SNR 10 counts, RANGE ±10°)")
    header = f"   {'estimator':<12} {'one-motion':>11} {'last ' + str(tail):>9} {'motions':>8}"
    print(f"{header} {'vs linear':>13} {'failed':>7}")
    table = summarise(rotation, seeds, executions, lambda r: float(np.mean(r.motions)))
    for kind, row in table.items():
        versus = paired({k: v.metric for k, v in table.items()}, kind) if kind else ""
        print(
            f"   {kind or 'no learning':<12} {row.hits:>11.1%} {row.last:>9.1%} {np.mean(row.metric):>8.2f}"
            f" {versus:>13} {row.failures:>7}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small sizes and few seeds (CI)")
    args = parser.parse_args()
    sizes = [10**2, 10**3, 10**4] if args.quick else [10**2, 10**3, 10**4, 10**5, 10**6]
    estimate_latency(sizes, DEFAULT_ESTIMATOR)
    per_execution(sizes, args.quick)
    recording(sizes)
    memory(10**4 if args.quick else 10**6)
    study(seeds=3 if args.quick else 30, executions=100)


if __name__ == "__main__":
    main()
