"""Studies at scale: a program run over seeds and over cell and mapping parameters, on all cores or on Dask.

    >>> from rplang.sweep import Axis, Sweep, run_sweep            # doctest: +SKIP
    >>> sweep = Sweep("programs/pickup_rod.rp", executions=100, seeds=20,
    ...               grid=(Axis("mapping.*.ESTIMATOR", ("linear", "isotonic")),))
    >>> result = run_sweep(sweep, output="out.jsonl")             # all local cores
    >>> result.summaries[0].stats["Distance"]["hit_rate"].mean

The definition (:mod:`~rplang.sweep.grid`), the key paths it changes
(:mod:`~rplang.sweep.keys`), the plan (:mod:`~rplang.sweep.planning`), one
run (:mod:`~rplang.sweep.runs`), the engines (:mod:`~rplang.sweep.engines`),
the whole sweep (:mod:`~rplang.sweep.sweeping`), the results file and table
(:mod:`~rplang.sweep.results`) and the plots (:mod:`~rplang.sweep.plots`).
docs/sweeps.md is the guide.

Names are imported on first use, so that ``rp`` builds its ``sweep``
subcommand (:mod:`~rplang.sweep.command`) without loading a sweep's modules:
``rp check`` and ``rp run`` do not pay for them. The planning module is
``planning``, not ``plan``, so that ``rplang.sweep.plan`` is always the
function, whichever module was imported first.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rplang.sweep.grid import Axis, Point, Sample, Sweep, load_grid
    from rplang.sweep.planning import Plan, plan
    from rplang.sweep.results import PointSummary
    from rplang.sweep.sweeping import SweepResult, run_sweep

_LAZY = {
    "Axis": "rplang.sweep.grid",
    "Point": "rplang.sweep.grid",
    "Sample": "rplang.sweep.grid",
    "Sweep": "rplang.sweep.grid",
    "load_grid": "rplang.sweep.grid",
    "Plan": "rplang.sweep.planning",
    "plan": "rplang.sweep.planning",
    "PointSummary": "rplang.sweep.results",
    "SweepResult": "rplang.sweep.sweeping",
    "run_sweep": "rplang.sweep.sweeping",
}

__all__ = ["Axis", "Plan", "Point", "PointSummary", "Sample", "Sweep", "SweepResult", "load_grid", "plan", "run_sweep"]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'rplang.sweep' has no attribute {name!r}")
    from importlib import import_module

    return getattr(import_module(module), name)
