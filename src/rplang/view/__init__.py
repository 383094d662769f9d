"""``rp view``: the cell a program runs in, drawn as a PNG (matplotlib) or an interactive HTML page (plotly).

:func:`scene_for` gathers what to draw (:mod:`rplang.view.scene`): the cell's solids at their nominal pose, or
where execution K placed them; every distance sensor's rays to their first hit; the taught poses and the
mappings' POSITIONs as frames; with an execution, the tool's path through it from the trace.
:func:`write` draws it by the output's suffix.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from rplang.errors import UsageError
from rplang.view.scene import Scene

if TYPE_CHECKING:
    from rplang.api import Loaded

#: The outputs rp view can write, by suffix.
FORMATS = (".png", ".html")


def scene_for(file: str, cell: str | None = None, execution: int | None = None, seed: int | None = None) -> Scene:
    """The scene of ``file``: a program (its cell beside it, or ``cell``) or a cell file itself."""
    from rplang.view.program import program_scene

    return program_scene(file, cell, execution, seed)


def blind_sensors(file: str, cell: str | None = None, loaded: Loaded | None = None) -> list[str]:
    """Warnings for the sensors a mapping of ``file`` reads that see nothing at the reference (a fault when the
    run reads them), each pointing to ``rp view``; none where the backend is not the simulator.

    ``loaded``: the program as ``rp check`` loaded it already, so as not to parse and
    check it, and load its cell, again.
    """
    from rplang.backends.sim.backend import SimBackend
    from rplang.view.program import loaded_scene, mapping_sensors, program_sensors

    if loaded is not None:
        if not isinstance(loaded.backend, SimBackend):
            return []
        scene, used = loaded_scene(loaded, loaded.backend, Path(file).name), program_sensors(loaded.program)
    else:
        try:
            scene = scene_for(file, cell)
        except UsageError:  # not the simulator: nothing to look at
            return []
        used = mapping_sensors(file, cell)
    return [
        f"{file}: {name} sees no object in range at the reference: see `rp view {file}` for where {name} looks"
        for name in scene.misses()
        if name in used
    ]


def write(scene: Scene, out: str, zoom: bool = False) -> Path:
    """Draw ``scene`` into ``out`` (``.png`` or ``.html``); the path written. ``zoom`` frames the PNG's views
    on the task (its objects, beams and poses) rather than the whole workspace."""
    path = Path(out)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise UsageError(f"rp view writes .png or .html, not '{out}'")
    try:
        if suffix == ".png":
            from rplang.view.png import draw_png

            draw_png(scene, path, zoom)
        else:
            from rplang.view.html import draw_html

            draw_html(scene, path)
    except OSError as error:
        raise UsageError(f"cannot write '{out}': {error.strerror or error}") from None
    return path


__all__ = ["FORMATS", "Scene", "blind_sensors", "scene_for", "write"]
