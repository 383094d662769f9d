"""The scene as a PNG: top, side and perspective views on one sheet, through matplotlib's 3-D axes (Agg).

The views frame everything drawn, the workspace included; ``zoom`` frames the task instead (its objects, rays,
poses and path: :meth:`~rplang.view.scene.Scene.task_box`): lines beyond it are clipped at the axes, solids cut
to it (a table larger than the view ends at its edge), and the beams, frames and path are drawn over the solids,
so that a beam inside a pocket shows.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rplang.backends.sim.world import Vector
from rplang.view import style
from rplang.view.scene import Scene

#: (title, elevation, azimuth) of the three views.
VIEWS = (("top (x right, y up)", 90.0, -90.0), ("side (x right, z up)", 0.0, -90.0), ("perspective", 24.0, -58.0))


def draw_png(scene: Scene, path: Path, zoom: bool = False) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    fig = plt.figure(figsize=(16, 6.2), dpi=110)
    low, high = scene.task_box() if zoom else bounds(scene)
    for k, (title, elev, azim) in enumerate(VIEWS):
        ax: Any = fig.add_subplot(1, 3, k + 1, projection="3d", computed_zorder=not zoom)
        _draw(ax, scene, (low, high) if zoom else None)
        ax.set_title(title, fontsize=10)
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlim(low[0], high[0])
        ax.set_ylim(low[1], high[1])
        ax.set_zlim(low[2], high[2])
        ax.set_box_aspect([high[i] - low[i] for i in range(3)], zoom=1.0 if zoom else 1.15)  # zoomed: often tall
        ax.set_xlabel("x mm", fontsize=8)
        ax.set_ylabel("y mm", fontsize=8)
        ax.set_zlabel("z mm", fontsize=8)
        ax.tick_params(labelsize=7)
        if elev == 90.0:
            ax.set_zticks([])
        if elev == 0.0:
            ax.set_yticks([])
    handles = [
        Line2D([], [], color=style.HIT, label="beam to its first hit"),
        Line2D([], [], color=style.MISS, linestyle="--", label="beam seeing nothing in range"),
        *(Line2D([], [], color=c, label=f"frame {a}") for c, a in zip(style.AXES, "xyz", strict=True)),
    ]
    if scene.path:
        handles += [Line2D([], [], color=c, marker="o", label=m or "motion") for m, c in style.MARKS.items()]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(scene.title + "".join(f"\n{n}" for n in scene.notes), fontsize=11)
    fig.subplots_adjust(left=0.01, right=0.99, top=0.9, bottom=0.08, wspace=0.02)
    fig.savefig(path)
    plt.close(fig)


def bounds(scene: Scene) -> tuple[Vector, Vector]:
    """A box around everything drawn (the workspace, the solids, the rays, the frames and the path)."""
    points: list[Vector] = [p for m in scene.meshes for p in m.points]
    points += [p for r in scene.rays for p in (r.origin, r.end)]
    points += [f.origin for f in scene.frames] + [s.end for s in scene.path]
    ws = scene.workspace
    points += [(ws[0][0], ws[1][0], ws[2][0]), (ws[0][1], ws[1][1], ws[2][1])]
    low = tuple(min(p[i] for p in points) for i in range(3))
    high = tuple(max(max(p[i] for p in points), low[i] + 1.0) for i in range(3))
    return (low[0], low[1], low[2]), (high[0], high[1], high[2])


def _draw(ax: Any, scene: Scene, view: tuple[Vector, Vector] | None) -> None:
    """Every artist of the scene. Zoomed on ``view``, lines beyond it are clipped and the solids' corners held
    inside it (an axis-aligned box becomes its part within the view); the beams go over the frames, a sensor is
    named at its beam's middle (sensors on one tool point start at one point) and labels get a pale ground."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # type: ignore[import-untyped]

    zoom = view is not None
    clip = {"axlim_clip": zoom}
    ground = {"bbox": {"facecolor": "white", "alpha": 0.75, "edgecolor": "none", "pad": 0.5}} if zoom else {}

    _workspace(ax, scene, clip)
    for mesh in scene.meshes:
        points = mesh.points if view is None else [_inside(p, view) for p in mesh.points]
        faces = [[points[i] for i in t] for t in mesh.triangles]
        ax.add_collection3d(
            Poly3DCollection(faces, facecolor=style.SOLID[mesh.role], alpha=style.SOLID_ALPHA[mesh.role],
                             edgecolor="none", zorder=1)
        )  # fmt: skip
    for ray in scene.rays:
        xs, ys, zs = zip(ray.origin, ray.end, strict=True)
        dash = "--" if style.ray_dashed(ray) else "-"
        ax.plot(xs, ys, zs, color=style.ray_colour(ray), linestyle=dash, lw=1.2, zorder=2.5 if zoom else 2, **clip)
        if ray.axis:
            ax.scatter(*ray.origin, color=style.ray_colour(ray), s=14, **clip)
            at = [(a + b) / 2 for a, b in zip(ray.origin, ray.end, strict=True)] if zoom else ray.origin
            ax.text(*at, f" {ray.sensor}", fontsize=7, color="#333333", **clip, **ground)
    for frame in scene.frames:
        for axis, colour in zip(frame.axes, style.AXES, strict=True):
            end = [frame.origin[i] + style.FRAME_MM * axis[i] for i in range(3)]
            ax.plot(*zip(frame.origin, end, strict=True), color=colour, lw=1.4, **clip)
        ax.text(*frame.origin, f" {frame.name}", fontsize=6, color="#555555", **clip, **ground)
    for step in scene.path:
        colour = style.MARKS[step.mark]
        ax.plot(*zip(step.start, step.end, strict=True), color=colour, lw=1.6 if step.mark else 0.9, **clip)
        ax.scatter(*step.end, color=colour, s=12, **clip)
        ax.text(*step.end, f"{step.number}", fontsize=6, color=colour, **clip)


def _inside(p: Vector, view: tuple[Vector, Vector]) -> Vector:
    low, high = view
    x, y, z = (min(max(p[i], low[i]), high[i]) for i in range(3))
    return (x, y, z)


def _workspace(ax: Any, scene: Scene, clip: dict[str, bool]) -> None:
    (x0, x1), (y0, y1), (z0, z1) = scene.workspace
    edge = {"color": style.WORKSPACE, "lw": 0.6, "linestyle": ":", **clip}
    for y in (y0, y1):
        for z in (z0, z1):
            ax.plot([x0, x1], [y, y], [z, z], **edge)
    for x in (x0, x1):
        for z in (z0, z1):
            ax.plot([x, x], [y0, y1], [z, z], **edge)
        for y in (y0, y1):
            ax.plot([x, x], [y, y], [z0, z1], **edge)
