"""The change-function engine: pure numerics, no knowledge of the language.

* :mod:`rplang.engine.spec` — the mapping specification (the paper's Table 1
  plus optional rows) and the one place its rows are validated.
* :mod:`rplang.engine.changefn` — estimates of the change function fitted to
  the data set S, each with its inverse.
* :mod:`rplang.engine.calibration` — one mapping's live state: the reference
  signal, S, Case 1 (search and update) and Case 2 (secant corrections).

The language binds these in :mod:`rplang.builtins`; nothing here imports it.
"""

from rplang.engine.spec import MappingSpec, SpecError

__all__ = ["MappingSpec", "SpecError"]
