"""What the simulator's world costs per reading and per motion, beside the paper's single fixed ray.

Every figure is the best of several timings of one call on ``tests/cells/workbench.cell.toml`` (a table, a
block with a pocket, a peg, a crate on a lift) and on the paper's cell, measured side by side in one run:

* distance readings, each traced afresh (the tool put back where it is first, a new version of the scene:
  a reading at an unchanged scene reads its kept trace, the last row): the paper's Sensor1 (one ray from the
  world, a box); a tool-mounted ray; a beam of 9 rays (nearest hit) and of 25 (the mean);
* force readings: the paper's switch-like ForceZ; a spring Fz at the tool point; the same holding the peg
  (its 26 surface points against every free solid);
* motions: the paper's cell, and the bench holding the peg (the collision check of its surface points).

Usage: ``python benchmarks/sim_world.py [--quick]``. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import sys
import timeit
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rplang.backends.sim import SimBackend, load_cell, parse_cell  # noqa: E402
from rplang.geometry import Pose  # noqa: E402

BENCH = ROOT / "tests" / "cells" / "workbench.cell.toml"
DOWN = {"a": 0.0, "b": 180.0, "c": 0.0}


def best_us(call: Callable[[], object], number: int, repeat: int) -> float:
    return min(timeit.repeat(call, number=number, repeat=repeat)) / number * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (CI)")
    args = parser.parse_args()
    number, repeat = (300, 3) if args.quick else (2000, 7)

    paper = SimBackend(seed=1)
    paper.reset(1)
    paper.move(Pose(600, 0, 150, **DOWN), "LIN")
    bench = SimBackend(load_cell(BENCH), seed=1)
    bench.reset(1)
    bench.move(Pose(-10, 0, 300, **DOWN), "LIN")
    text = BENCH.read_text(encoding="utf-8").replace(
        "beam = { angle = 6, rays = 9 }", 'beam = { angle = 6, rays = 25, reading = "mean" }'
    )
    wide = SimBackend(parse_cell(text, "wide.cell.toml"), seed=1)
    wide.reset(1)
    wide.move(Pose(-10, 0, 300, **DOWN), "LIN")
    holding = SimBackend(load_cell(BENCH), seed=1)
    holding.reset(1)
    holding.move(Pose(0, 300, 80, **DOWN), "LIN")
    holding.act("grip", [])
    holding.move(Pose(15, 0, 138, **DOWN), "LIN")  # the peg's bottom on the block's rim: contacts to sum
    pressing = SimBackend(load_cell(BENCH), seed=1)
    pressing.reset(1)
    pressing.move(Pose(0, 300, 77, **DOWN), "LIN")

    a, b = Pose(600, 0, 150, **DOWN), Pose(620, 0, 180, **DOWN)
    c, d = Pose(15, 0, 150, **DOWN), Pose(15, 0, 140, **DOWN)

    def paper_moves() -> None:
        paper.move(a, "LIN")
        paper.move(b, "LIN")

    def holding_moves() -> None:
        holding.move(c, "LIN")
        holding.move(d, "LIN")

    def traced(backend: SimBackend, sensor: str) -> Callable[[], object]:
        def call() -> object:
            backend._put_tool(backend.pose())  # the scene moved: the reading traces its rays again
            return backend.read(sensor)

        return call

    rows = [
        ("distance: the paper's Sensor1 (one fixed ray)", traced(paper, "Sensor1")),
        ("distance: a ray on the tool (bench)", traced(bench, "Laser")),
        ("distance: a beam of 9 rays, nearest", traced(bench, "Spot")),
        ("distance: a beam of 25 rays, mean", traced(wide, "Spot")),
        ("distance: Sensor1 again, the scene unchanged (kept)", lambda: paper.read("Sensor1")),
        ("force: the paper's switch-like ForceZ", lambda: paper.read("ForceZ")),
        ("force: spring Fz, the tool point in the peg", lambda: pressing.read("Fz")),
        ("force: spring Tx, holding the peg on the rim", lambda: holding.read("Tx")),
    ]
    base = best_us(rows[0][1], number, repeat)
    print(f"{'call':<50} {'µs':>8} {'× paper ray':>12}")
    for label, call in rows:
        us = best_us(call, number, repeat)
        print(f"{label:<50} {us:>8.1f} {us / base:>12.2f}")
    moves = best_us(paper_moves, number, repeat) / 2
    print(f"{'motion: the paper cell (per move)':<50} {moves:>8.1f} {moves / base:>12.2f}")
    held = best_us(holding_moves, number, repeat) / 2
    print(f"{'motion: bench, holding the peg (per move)':<50} {held:>8.1f} {held / base:>12.2f}")


if __name__ == "__main__":
    main()
