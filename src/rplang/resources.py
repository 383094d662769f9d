"""Data files shipped with the package, found in the wheel or, for an editable install, in the checkout.

hatchling's ``force-include`` copies top-level files (the grammar, the
paper's cell) into the wheel; an editable install imports ``src/rplang``,
where they are not, so the checkout's copy is the fallback.

The files are read as files beside the package's modules (as they always
were: the path is handed to ``open``), so :mod:`importlib.resources`, whose
import costs every ``rp`` start-up ~10 ms of zipfile and tempfile, is not
needed.
"""

from __future__ import annotations

from pathlib import Path


def data_path(packaged: str, checkout: str) -> Path:
    """``packaged`` (relative to the package) if installed, else ``checkout`` (relative to the repository)."""
    package = Path(__file__).resolve().parent
    installed = package / packaged
    if installed.is_file():
        return installed
    local = package.parents[1] / checkout
    if local.is_file():
        return local
    raise FileNotFoundError(f"rplang's {Path(packaged).name} is missing: reinstall the package (pip install .)")
