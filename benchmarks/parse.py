"""Parse-and-check speed, and the start-up of ``rp check`` as a whole process.

Prints, measured side by side in one run:

* the time to parse and check a generated 1,000-line program (target: under
  100 ms on the reference machine), and the lines per second;
* the whole-process time of ``rp check programs/pickup_rod.rp`` (target:
  within 0.15 s of ``python -c pass``) and of ``rp run … -n 1`` (target:
  within 0.30 s; it imports numpy, but not SciPy: its first fits are small),
  against ``python -c pass``, as medians of interleaved runs, with bytecode
  caches written as an installed package has them (PYTHONDONTWRITEBYTECODE is
  dropped for these processes) — in wall time (the goal's) and in CPU time
  (user + system of the process), which a loaded machine disturbs less.

Usage: ``python benchmarks/parse.py [--quick]``. Nothing is asserted: the
figures go into benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rplang.api import load_source  # noqa: E402
from rplang.backends.fake import FakeBackend  # noqa: E402

HEADER = """POSE p_ref = {x: 600, y: 0, z: 150, a: 0, b: 180, c: 0};
CONST pitch = 5 mm;
MAPPING Belt {
  POSITION p_ref; DIMENSION TRANSLATION X; SENSORS Sensor1;
  SNR 5.0; MODIFIES FALSE; RANGE [-240, 240];
}
"""

ROUTINE = """PROCEDURE task{i}(n) {{
  pos = getCorrection(Belt);
  MOVE LIN pos + {{z: 10 mm, x: n * pitch}};
  IF (ForceZ() < 5) THEN {{
    k = 0;
    DO
      MOVE HERE + {{x: pitch}};
      k = k + 1;
    WHILE (ForceZ() < 5 AND k < 10)
  }} ELSE PRINT "found", n, pos.x - p_ref.x;
  update(Belt, HERE);
  FOR j = 1 TO 3 STEP 1 {{ WAIT 10 ms; }}
}}
"""


def generated_program(lines: int = 1000) -> str:
    parts = [HEADER]
    i = 0
    while sum(p.count("\n") for p in parts) < lines - 3:
        parts.append(ROUTINE.format(i=i))
        i += 1
    calls = "".join(f"  task{k}({k});\n" for k in range(min(i, 1)))
    parts.append("PROGRAM main() {\n" + calls + "}\n")
    return "".join(parts)


def time_parse_check(source: str, repeats: int) -> float:
    load_source(source, "generated.rp", backend=FakeBackend())  # warm: lark tables, imports
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        load_source(source, "generated.rp", backend=FakeBackend())
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def time_processes(repeats: int) -> dict[str, tuple[float, float]]:
    """Median whole-process times (s) of python -c pass, rp check and rp run -n 1, interleaved: (wall, CPU)."""
    program = str(ROOT / "programs" / "pickup_rod.rp")
    commands = {
        "python -c pass": [sys.executable, "-c", "pass"],
        "rp check programs/pickup_rod.rp": [sys.executable, "-m", "rplang", "check", program],
        "rp run programs/pickup_rod.rp -n 1 --no-store": [
            sys.executable,
            "-m",
            "rplang",
            "run",
            program,
            "-n",
            "1",
            "--no-store",
        ],
    }
    # With bytecode, as an installed rplang starts (pip compiles it): where PYTHONDONTWRITEBYTECODE is set (this
    # machine's shells set it), every process would compile ~40 modules again, 0.15-0.5 s of each start-up.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    # this tree's rplang, as the in-process figure uses: not whichever one is installed (main against a branch)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT / "src"), env.get("PYTHONPATH")) if p)
    for command in commands.values():  # warm the disk cache, lark's table cache and __pycache__
        subprocess.run(command, check=True, capture_output=True, env=env)
    times: dict[str, list[float]] = {name: [] for name in commands}
    cpu: dict[str, list[float]] = {name: [] for name in commands}
    for _ in range(repeats):
        for name, command in commands.items():
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            subprocess.run(command, check=True, capture_output=True, env=env)
            times[name].append(time.perf_counter() - start)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu[name].append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
    return {name: (statistics.median(times[name]), statistics.median(cpu[name])) for name in commands}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (for CI)")
    args = parser.parse_args()
    repeats = 3 if args.quick else 15

    source = generated_program()
    lines = source.count("\n")
    seconds = time_parse_check(source, repeats)
    print(
        f"parse+check of a generated {lines}-line program: {seconds * 1000:.1f} ms "
        f"({lines / seconds:,.0f} lines/s; target < 100 ms)"
    )

    medians = time_processes(repeats)
    bare, bare_cpu = medians.pop("python -c pass")
    print(
        f"start-up, whole processes (median of {repeats}): python -c pass {bare * 1000:.0f} ms "
        f"(CPU {bare_cpu * 1000:.0f} ms)"
    )
    for name, (seconds, cpu) in medians.items():
        target = " (target < 150 ms more)" if "check" in name else " (target < 300 ms more)"
        print(
            f"  {name}: {seconds * 1000:.0f} ms, {1000 * (seconds - bare):.0f} ms more{target}; "
            f"CPU {cpu * 1000:.0f} ms, {1000 * (cpu - bare_cpu):.0f} ms more"
        )


if __name__ == "__main__":
    main()
