"""rp view: the scene computed from the simulator, the PNG of every shipped cell, the HTML in a headless browser."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from rplang.backends import BackendError
from rplang.backends.sim.backend import SimBackend
from rplang.backends.sim.cell import load_cell
from rplang.cli import main
from rplang.view import blind_sensors, scene_for, write

ROOT = Path(__file__).resolve().parent.parent
PROGRAMS = ROOT / "programs"
SHIPPED = [*sorted(str(p) for p in PROGRAMS.glob("*.cell.toml")), str(ROOT / "tests/cells/workbench.cell.toml")]

BLIND = (
    """
[cell]
name = "blind"
[workspace]
x = [-500, 1000]
y = [-500, 500]
z = [0, 800]
[motion]
speed = 250
rotation_speed = 60
settle = 0.1
[robot]
home = { x = 300, y = 0, z = 400, a = 0, b = 180, c = 0 }
"""
    + "".join(
        f"""[sensors.{name}]
kind = "distance"
mount = [0, 0, {height}]
direction = {direction}
characteristic = {{ linear = [5.0, -0.005], valid = [10, {reach}] }}
noise = 0
update_period = [10, 0]
"""
        for name, height, direction, reach in (("Side", 40, [0, 1, 0], 400), ("Front", 20, [1, 0, 0], 900))
    )
    + """[objects.box]
size = [40, 40, 40]
pose = { x = 300, y = 0, z = 40 }
grasp_tolerance = [10, 10]
"""
)

BLIND_PROGRAM = """
POSE p = {x: 300, y: 0, z: 40, a: 0, b: 180, c: 0};
MAPPING Where {
  POSITION  p;
  DIMENSION TRANSLATION Y;
  SENSORS   Side;
  SNR       5.0;
  MODIFIES  FALSE;
  RANGE     [-20, 20];
}
PROGRAM go() { MOVE p; }
"""


def _colours(path: Path) -> set[tuple[int, ...]]:
    from PIL import Image

    with Image.open(path) as image:
        return {c for _, c in image.convert("RGB").getcolors(maxcolors=1 << 24) or []}


def test_the_paper_cell_shows_both_beams_hitting_the_rods_near_face_and_its_frames() -> None:
    scene = scene_for(str(PROGRAMS / "pickup_rod.rp"))
    beams = {r.sensor: r for r in scene.rays}
    assert set(beams) == {"Sensor1", "Sensor2"}
    for ray in beams.values():
        assert ray.hit and ray.valid
        assert ray.end[0] == pytest.approx(580.0)  # the rod's near face: x = 600 - 40 / 2
    frames = {f.name: f.role for f in scene.frames}
    assert frames["p_pickup"] == "position" and frames["pdropoff"] == "taught" and "ForceZ (Fz)" in frames
    assert {m.name for m in scene.meshes} == {"rod"} and not scene.misses()


def test_an_execution_adds_the_tool_path_with_its_search_probes_and_the_grasp() -> None:
    scene = scene_for(str(PROGRAMS / "pickup_rod.rp"), execution=4)  # seed 0: execution 4 searches (two probes)
    marks = [s.mark for s in scene.path]
    assert marks.count("probe") >= 2 and marks.count("grasp") == 1 and marks[0] == "correction"
    assert [s.number for s in scene.path] == list(range(1, len(marks) + 1))
    rod = next(m for m in scene.meshes if m.name == "rod")
    nominal = next(m for m in scene_for(str(PROGRAMS / "pickup_rod.rp")).meshes if m.name == "rod")
    assert rod.points != nominal.points  # execution 4's rod, not the reference one


def test_every_shape_and_sensor_kind_of_the_workbench_is_drawn() -> None:
    scene = scene_for(SHIPPED[-1])
    roles = {m.role for m in scene.meshes}
    assert roles == {"object", "support", "cavity"}
    spot = [r for r in scene.rays if r.sensor == "Spot"]
    assert len(spot) == 9 and sum(r.axis for r in spot) == 1
    assert {"Fx (Fx)", "Tz (Tz)"} <= {f.name for f in scene.frames}


@pytest.mark.parametrize("cell", SHIPPED, ids=lambda p: Path(p).name)
def test_the_png_of_each_shipped_cell_is_a_real_picture(cell: str, tmp_path: Path) -> None:
    out = write(scene_for(cell), str(tmp_path / "cell.png"))
    assert out.stat().st_size > 40_000
    colours = _colours(out)
    assert len(colours) > 200
    assert (44, 160, 44) in colours  # a beam's green: some ray hits


def test_a_missed_beam_is_drawn_dashed_named_by_rp_check_and_by_the_fault(tmp_path: Path) -> None:
    cell = tmp_path / "blind.cell.toml"
    cell.write_text(BLIND, encoding="utf-8")
    program = tmp_path / "blind.rp"
    program.write_text(BLIND_PROGRAM, encoding="utf-8")
    scene = scene_for(str(program))
    assert scene.misses() == ["Side"]
    side = next(r for r in scene.rays if r.sensor == "Side")
    assert not side.hit and side.end[1] == pytest.approx(400.0)  # dashed to its range
    [warning] = blind_sensors(str(program))
    assert "Side sees no object" in warning and f"rp view {program}" in warning
    backend = SimBackend(load_cell(cell))
    with pytest.raises(BackendError, match=r"Side: a fault: no object in view within 40 cm \(see `rp view .*blind"):
        backend.read("Side")
    colours = _colours(write(scene, str(tmp_path / "blind.png")))
    assert (255, 127, 14) in colours  # the warning colour


def test_the_command_writes_png_and_html_and_refuses_other_outputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    program = str(PROGRAMS / "pickup_rod.rp")
    assert main(["view", program, "-o", str(tmp_path / "a.png")]) == 0
    assert (tmp_path / "a.png").stat().st_size > 40_000
    assert main(["view", program, "-o", str(tmp_path / "a.svg")]) == 64
    assert main(["view", SHIPPED[0], "--execution", "2", "-o", str(tmp_path / "b.png")]) == 64
    assert main(["view", str(tmp_path / "none.rp")]) != 0
    err = capsys.readouterr().err
    assert "writes .png or .html" in err and "--execution needs a program" in err and "Traceback" not in err


def test_the_html_is_one_self_contained_file(tmp_path: Path) -> None:
    pytest.importorskip("plotly")
    out = write(scene_for(str(PROGRAMS / "pickup_rod.rp"), execution=3), str(tmp_path / "cell.html"))
    text = out.read_text(encoding="utf-8")
    assert "<script src=" not in text and "Plotly.newPlot" in text and "motion: " in text


#: Console errors, and the page's own, written into the page where --dump-dom can read them.
_WATCH = """<script>
window.rpErrors = [];
console.error = function () { window.rpErrors.push(Array.from(arguments).join(" ")); };
window.addEventListener("error", function (e) { window.rpErrors.push(String(e.message)); });
window.addEventListener("load", function () { setTimeout(function () {
  var d = document.createElement("pre"); d.id = "rp-errors";
  d.textContent = "errors:" + JSON.stringify(window.rpErrors);
  document.body.appendChild(d); }, 1500); });
</script>"""


def _chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        pytest.skip("headless Chromium is not installed (Debian: apt-get install chromium; .ci/run installs it)")
    return found


def test_the_html_renders_in_headless_chromium_without_console_errors(tmp_path: Path) -> None:
    pytest.importorskip("plotly")
    browser = _chromium()
    out = write(scene_for(str(PROGRAMS / "pickup_rod.rp"), execution=3), str(tmp_path / "cell.html"))
    watched = tmp_path / "watched.html"
    watched.write_text(out.read_text(encoding="utf-8").replace("<head>", "<head>" + _WATCH, 1), encoding="utf-8")
    flags = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader", "--window-size=1000,700", "--virtual-time-budget=6000",
             f"--user-data-dir={tmp_path / 'profile'}"]  # fmt: skip
    shot = tmp_path / "shot.png"
    subprocess.run([*flags, f"--screenshot={shot}", watched.as_uri()], capture_output=True, timeout=120, check=False)
    dom = subprocess.run([*flags, "--dump-dom", watched.as_uri()], capture_output=True, text=True, timeout=120)
    assert shot.is_file(), "chromium took no screenshot"
    assert "errors:[]" in dom.stdout, dom.stdout[-2000:]
    from PIL import Image

    with Image.open(shot) as image:
        canvas = image.convert("RGB").crop((150, 120, 850, 520))  # the 3-D scene's middle
        colours = {c for _, c in canvas.getcolors(maxcolors=1 << 24) or []}
    assert len(colours) > 50  # WebGL drew the solids and lines, not a blank page
    assert any(abs(r - 76) < 30 and abs(g - 114) < 30 and abs(b - 176) < 30 for r, g, b in colours)  # the rod


def test_a_failed_execution_is_drawn_up_to_its_fault_with_the_message_above(tmp_path: Path) -> None:
    (tmp_path / "f.cell.toml").write_text(BLIND, encoding="utf-8")
    program = tmp_path / "f.rp"
    program.write_text("POSE p = {x: 300, y: 0, z: 80, a: 0, b: 180, c: 0};\nPROGRAM go() { MOVE p; x = Side(); }\n")
    scene = scene_for(str(program), execution=1)
    assert len(scene.path) == 1
    [note] = scene.notes
    assert "execution 1 failed" in note and "f.rp:2:" in note and "rp view" in note


def test_a_bad_cell_is_one_message_and_exit_65(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.cell.toml"
    bad.write_text("[cell\nname = 1\n", encoding="utf-8")
    assert main(["view", str(bad), "-o", str(tmp_path / "x.png")]) == 65
    err = capsys.readouterr().err
    assert "bad.cell.toml" in err and "Traceback" not in err and not (tmp_path / "x.png").exists()


def test_zoom_frames_the_task_and_shows_beams_inside_a_pocket(tmp_path: Path) -> None:
    # pocket_centre: two sensors on the tool, at the tool point 40 mm down in the pocket, look at its walls.
    scene = scene_for(str(PROGRAMS / "pocket_centre.rp"))
    (x0, y0, _z0), (x1, y1, z1) = scene.task_box()
    ws = scene.workspace
    assert x1 - x0 < (ws[0][1] - ws[0][0]) / 2 and y1 - y0 < (ws[1][1] - ws[1][0]) / 2  # not the workspace
    assert x0 < 600 - 130 and x1 > 600 + 130 and z1 > 320  # the fixture (260 mm wide) and the pose above it
    walls = [r for r in scene.rays if r.sensor in ("WallA", "WallB")]
    assert walls and all(r.hit and r.valid for r in walls)
    zoomed = _colours(write(scene, str(tmp_path / "zoomed.png"), zoom=True))
    assert len(zoomed) > 200 and (44, 160, 44) in zoomed  # the beams' green, drawn over the solids when zoomed
    assert main(["view", str(PROGRAMS / "pocket_centre.rp"), "--zoom", "-o", str(tmp_path / "cli.png")]) == 0


@pytest.mark.parametrize("task", ["box_height", "pocket_centre", "peg_in_hole"])
def test_docs_tasks_embeds_a_small_picture_of_each_task_cell(task: str) -> None:
    png = ROOT / "docs" / "img" / f"cell-{task}.png"  # made by docs/img/make_cells.py
    assert f"(img/cell-{task}.png)" in (ROOT / "docs" / "tasks.md").read_text(encoding="utf-8")
    assert 40_000 < png.stat().st_size < 200_000
    assert len(_colours(png)) > 200
