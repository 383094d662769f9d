"""Data files shipped with the package, found in the wheel or, for an editable install, in the checkout.

hatchling's ``force-include`` copies top-level files (the grammar, the
paper's cell) into the wheel; an editable install imports ``src/rplang``,
where they are not, so the checkout's copy is the fallback.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def data_path(packaged: str, checkout: str) -> Path:
    """``packaged`` (relative to the package) if installed, else ``checkout`` (relative to the repository)."""
    installed = resources.files("rplang").joinpath(packaged)
    if installed.is_file():
        return Path(str(installed))
    local = Path(__file__).resolve().parents[2] / checkout
    if local.is_file():
        return local
    raise FileNotFoundError(f"rplang's {Path(packaged).name} is missing: reinstall the package (pip install .)")
