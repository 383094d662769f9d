"""Hostile inputs to the front end: sizes that once stalled the tools (issue 21).

Prints, each measured in a fresh process (time and peak resident memory):

* checking 4,000 lines of ``v{i} = w{i};`` — 4,000 undefined names, each
  with a did-you-mean search (target: < 1 s);
* formatting the errors of 40,000 ``MOVE 3;`` lines as ``rp check`` prints
  them (capped, "… and N more") and all of them (target: < 2 s);
* a 50 MB block comment and a 50 MB string literal (refused: over the
  source size limit; target < 2 GB and < 10 s), and a comment and a string
  just under the limit, lexed;
* the width of the line shown for an error at the end of a 10⁵-deep nesting.

Usage: ``python benchmarks/hostile.py [--quick]`` (quick: the sizes under the
limit are 1 MB instead of 9 MB). Nothing is asserted: figures only.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Each case runs in its own interpreter so that peak memory is its own.
_PRELUDE = f"""
import json, resource, sys, time
sys.path.insert(0, {str(ROOT / "src")!r})
from rplang.api import load_source
from rplang.backends.fake import FakeBackend
from rplang.errors import RpError, format_error
from rplang.parser import parse
parse("PROGRAM p() {{ }}")  # the parser's tables, loaded before the clock starts
def done(seconds, **extra):
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({{"seconds": seconds, "peak_mib": peak, **extra}}))
"""

CASES = {
    "undefined_names": """
source = "PROGRAM p() {\\n" + "".join(f"  v{i} = w{i};\\n" for i in range(4000)) + "}\\n"
start = time.perf_counter()
try:
    load_source(source, "names.rp", backend=FakeBackend())
except RpError as error:
    count = len(error.diagnostics())
done(time.perf_counter() - start, errors=count, kb=len(source) // 1000)
""",
    "format_errors": """
source = "PROGRAM p() {\\n" + "  MOVE 3;\\n" * 40000 + "}\\n"
try:
    load_source(source, "moves.rp", backend=FakeBackend())
except RpError as error:
    failure = error
start = time.perf_counter()
capped = format_error(failure, {"moves.rp": source}, limit=LIMIT)
middle = time.perf_counter()
full = format_error(failure, {"moves.rp": source})
done(middle - start, all_seconds=time.perf_counter() - middle, errors=len(failure.diagnostics()),
     capped_lines=capped.count("\\n") + 1, kb=len(source) // 1000)
""",
    "long_token": """
source = BEFORE + "x" * SIZE + AFTER
start = time.perf_counter()
try:
    parse(source, FILE)
    outcome = "lexed"
except RpError as error:
    outcome = error.message
done(time.perf_counter() - start, outcome=outcome, mb=len(source) / 1e6)
""",
    "deep_nesting": """
depth = 100000
source = "PROGRAM p() { x = " + "(" * depth + "1" + ")" * (depth - 1) + "; }\\n"
start = time.perf_counter()
try:
    parse(source, "deep.rp")
except RpError as error:
    shown = format_error(error, {"deep.rp": source})
done(time.perf_counter() - start, shown_width=max(len(line) for line in shown.splitlines()), kb=len(source) // 1000)
""",
}

#: The long tokens, each as the text before and after its SIZE characters.
LONG_TOKENS = {"comment": ("PROGRAM p() { }\n/*", "*/\n"), "string": ('PROGRAM p() { PRINT "', '"; }\n')}


def measure(case: str, **constants: object) -> dict[str, object]:
    """Run one case in a fresh interpreter; its figures as a dictionary."""
    code = _PRELUDE + "".join(f"{k} = {v!r}\n" for k, v in constants.items()) + textwrap.dedent(CASES[case])
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        return {"failed": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else done.returncode}
    result: dict[str, object] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1 MB instead of 9 MB under the size limit (for CI)")
    args = parser.parse_args()
    under = 1_000_000 if args.quick else 9_000_000

    r = measure("undefined_names")
    print(f"check, 4,000 lines of v{{i}} = w{{i}}; ({r.get('kb')} KB): {_fig(r)}, {r.get('errors')} errors (< 1 s)")
    r = measure("format_errors", LIMIT=50)
    print(
        f"format 40,000 MOVE 3; errors ({r.get('kb')} KB): as rp prints them {_fig(r)} "
        f"({r.get('capped_lines')} lines), all of them {_s(r.get('all_seconds'))} (< 2 s)"
    )
    for case, (before, after) in LONG_TOKENS.items():
        for size in (50_000_000, under):
            r = measure("long_token", SIZE=size, BEFORE=before, AFTER=after, FILE=f"{case}.rp")
            print(f"{case} of {size / 1e6:g} MB: {_fig(r)}: {r.get('outcome', r.get('failed'))} (< 10 s, < 2 GB)")
    r = measure("deep_nesting")
    print(f"10^5-deep nesting error ({r.get('kb')} KB line): {_fig(r)}, widest line shown {r.get('shown_width')} chars")


def _s(seconds: object) -> str:
    return f"{seconds:.2f} s" if isinstance(seconds, float) else "-"


def _fig(r: dict[str, object]) -> str:
    if "failed" in r:
        return f"FAILED ({r['failed']})"
    return f"{_s(r['seconds'])}, peak {r['peak_mib']:.0f} MiB"


if __name__ == "__main__":
    main()
