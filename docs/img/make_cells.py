"""Draw the PNG of each shipped cell that docs/cell.md and docs/tasks.md embed: ``python docs/img/make_cells.py``."""

from __future__ import annotations

from pathlib import Path

from PIL import Image  # matplotlib's own dependency

from rplang.view import scene_for, write

ROOT = Path(__file__).resolve().parents[2]
CELLS = {"pickup_rod": "programs/pickup_rod.rp", "corrective_loop": "programs/corrective_loop.rp",
         "workbench": "tests/cells/workbench.cell.toml"}  # fmt: skip
#: docs/tasks.md: the three tasks of issue 11, each framed on its task (rp view --zoom): small parts in a big cell.
#: Kept under 200 kB by dropping the alpha channel (the sheet is opaque): lossless.
TASKS = {"box_height": "programs/box_height.rp", "pocket_centre": "programs/pocket_centre.rp",
         "peg_in_hole": "programs/peg_in_hole.rp"}  # fmt: skip


def small(path: Path) -> Path:
    """The PNG as RGB rather than RGBA, compressed as far as PNG goes."""
    with Image.open(path) as image:
        opaque = image.convert("RGB")
    opaque.save(path, optimize=True)
    return path


if __name__ == "__main__":
    for name, source in CELLS.items():
        print(write(scene_for(str(ROOT / source)), str(ROOT / "docs/img" / f"cell-{name}.png")))
    for name, source in TASKS.items():
        print(small(write(scene_for(str(ROOT / source)), str(ROOT / "docs/img" / f"cell-{name}.png"), zoom=True)))
