"""Two runs' JSON reports (``rp run … --json``) equal in every field, floats allowed to differ in their last bits.

The lead's rule for a change that moves floats (issue 20): every field that
is not a float must be equal — every hit, search, count, warning, error —
and every float within ``--rel`` (default 1e-9) relative of the other's.
Prints how many fields were compared, how many floats differ at all and the
largest relative difference; exits 1 at the first field outside the rule.

Usage: ``python benchmarks/same_decisions.py A.json B.json [--rel 1e-9]``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any


class Differ(Exception):
    """The reports differ beyond the rule, at a path."""


def compare(a: Any, b: Any, rel: float, path: str = "") -> tuple[int, int, float]:
    """(fields compared, floats that differ, largest relative difference) of two parsed JSON values."""
    if isinstance(a, float) and isinstance(b, float):
        if a == b or (math.isnan(a) and math.isnan(b)):
            return 1, 0, 0.0
        difference = abs(a - b) / max(abs(a), abs(b))
        if not difference <= rel:
            raise Differ(f"{path}: {a!r} against {b!r} (relative {difference:.3g})")
        return 1, 1, difference
    if type(a) is not type(b):
        raise Differ(f"{path}: {a!r} against {b!r}")
    if isinstance(a, dict):
        if list(a) != list(b):
            raise Differ(f"{path}: keys {list(a)} against {list(b)}")
        items = [(a[k], b[k], f"{path}.{k}") for k in a]
    elif isinstance(a, list):
        if len(a) != len(b):
            raise Differ(f"{path}: {len(a)} items against {len(b)}")
        items = [(x, y, f"{path}[{i}]") for i, (x, y) in enumerate(zip(a, b, strict=True))]
    else:
        if a != b:
            raise Differ(f"{path}: {a!r} against {b!r}")
        return 1, 0, 0.0
    fields = differing = 0
    largest = 0.0
    for x, y, where in items:
        f, d, r = compare(x, y, rel, where)
        fields, differing, largest = fields + f, differing + d, max(largest, r)
    return fields, differing, largest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a")
    parser.add_argument("b")
    parser.add_argument("--rel", type=float, default=1e-9, help="largest relative difference of a float")
    args = parser.parse_args()
    with open(args.a, encoding="utf-8") as fa, open(args.b, encoding="utf-8") as fb:
        a, b = json.load(fa), json.load(fb)
    try:
        fields, differing, largest = compare(a, b, args.rel)
    except Differ as error:
        print(f"different: {error}")
        sys.exit(1)
    print(f"same decisions: {fields:,} fields; {differing:,} floats differ, by at most {largest:.2g} relative")


if __name__ == "__main__":
    main()
