"""A wrong key or value of a cell or robot file is reported at its place: FILE:LINE:COL, the line and a caret.

Each case edits the paper's cell and names the text the caret must stand under (the value; an unknown key;
a missing key's table header; a list's entry); the line and column are where that text is in the file.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rplang.backends.sim.cell import cell_from_data, load_cell, read_cell_data
from rplang.backends.tomlplaces import Places, parse_path
from rplang.backends.ur.robot import load_robot
from rplang.errors import ConfigError, format_error
from rplang.lsp.index import analyse

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "programs" / "pickup_rod.cell.toml"
ROBOT = ROOT / "programs" / "pickup_rod.robot.toml"


def place_of(text: str, line_text: str, under: str) -> tuple[int, int]:
    """Line and column of ``under`` on the (first) line that contains ``line_text``."""
    for number, line in enumerate(text.split("\n"), 1):
        if line_text in line:
            return number, line.index(under, line.index(line_text) if under in line_text else 0) + 1
    raise AssertionError(f"no line with {line_text!r}")


CASES = [  # (what, old, new, the key path the message names, the text the caret stands under)
    ("unknown key", "speed = 250 ", "sped = 250 ", "motion.sped", "sped"),
    ("wrong type", "noise = 0.010                      # V", 'noise = "high"  # V', "sensors.Sensor1.noise", '"high"'),
    ("out of range", "adc_bits = 10                      #", "adc_bits = 40  #", "sensors.Sensor1.adc_bits", "40"),
    ("in an inline table", "z = 600, a = 0, b = 180", 'z = "high", a = 0, b = 180', "robot.home.z", '"high"'),
    ("a dotted key", "offsets.a = { uniform", "offsets.q = { uniform", "objects.rod.offsets.q", "q"),
    (
        "a nested table",
        "offsets.x = { uniform = [-240, 240]",
        "offsets.x = { uniform = [240, -240]",
        "objects.rod.offsets.x.uniform",
        "[240, -240]",
    ),
    (
        "a list entry",
        "spike_size = [0.1, 0.2]            # V",
        'spike_size = [0.1, "x"]  # V',
        "sensors.Sensor1.spike_size[1]",
        '"x"',
    ),
    ("a missing key", "[conveyor]\nheight = 110", "[conveyor]", "conveyor.height", "[conveyor]"),
    ("a missing sensor key", 'kind = "force"\n', "", "sensors.ForceZ.kind", "[sensors.ForceZ]"),
]


@pytest.mark.parametrize(("what", "old", "new", "key", "under"), CASES, ids=[c[0] for c in CASES])
def test_a_cell_mistake_points_at_its_key(tmp_path: Path, what: str, old: str, new: str, key: str, under: str) -> None:
    original = PAPER.read_text()
    assert old in original
    text = original.replace(old, new, 1)
    cell = tmp_path / "c.cell.toml"
    cell.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_cell(cell)
    error = info.value
    assert error.exit_code == 65 and error.message.startswith(f"{key}: ")
    line, column = place_of(text, new.split("\n")[-1] or under, under)
    assert error.span is not None and (error.span.file, error.span.line, error.span.column) == (str(cell), line, column)
    assert error.span.end_column - error.span.column == len(under)
    shown = format_error(error).split("\n")
    assert shown[0] == f"{cell}:{line}:{column}: error: {error.message}"
    assert shown[2].index("^") - shown[1].index("|") == column + 1 and shown[2].count("^") == len(under)


def test_a_key_a_cell_inherits_is_found_in_its_base(tmp_path: Path) -> None:
    base = tmp_path / "base.cell.toml"
    base.write_text(PAPER.read_text().replace("speed = 250 ", 'speed = "fast" ', 1))
    over = tmp_path / "over.cell.toml"
    over.write_text('[cell]\nbase = "base.cell.toml"\n\n[motion]\nsettle = 0.2\n')
    with pytest.raises(ConfigError) as info:
        load_cell(over)
    assert info.value.span is not None
    assert (info.value.span.file, info.value.span.line) == (str(base), place_of(base.read_text(), "speed =", "")[0])
    over.write_text('[cell]\nbase = "base.cell.toml"\n\n[motion]\nspeed = 100\nsettle = -1\n')
    with pytest.raises(ConfigError) as info:  # the override's own key: in the override
        load_cell(over)
    assert info.value.span is not None and (info.value.span.file, info.value.span.line, info.value.span.column) == (
        str(over),
        6,
        10,
    )


def test_a_cell_base_that_is_wrong_points_at_cell_base(tmp_path: Path) -> None:
    over = tmp_path / "over.cell.toml"
    over.write_text('[cell]\nbase = "nowhere.cell.toml"\n')
    with pytest.raises(ConfigError, match=r"cell\.base: no such cell file 'nowhere.cell.toml'") as info:
        load_cell(over)
    assert info.value.span is not None and (info.value.span.line, info.value.span.column) == (2, 8)
    over.write_text('[cell]\nbase = "/tmp"\n')  # a directory: said so, not "no such" (it exists)
    with pytest.raises(ConfigError, match=r"cell\.base: '/tmp' is a directory, not a cell file") as info:
        load_cell(over)
    assert info.value.span is not None and (info.value.span.line, info.value.span.column) == (2, 8)


def test_without_a_place_the_message_names_the_file_as_before(tmp_path: Path) -> None:
    data = read_cell_data(PAPER)
    data["motion"]["speed"] = -5  # as a sweep writes it: the file does not hold this value
    with pytest.raises(ConfigError) as info:
        cell_from_data(data, str(PAPER), unplaced=["motion.speed"])
    assert info.value.span is None
    assert str(info.value) == f"{PAPER}: motion.speed: expected a positive number in mm/s, got -5"
    data["motion"]["speed"] = 1e-12  # positive, but below the bound: the bound is said
    with pytest.raises(ConfigError, match=r"expected a positive number in mm/s of at least 1e-09, got 1e-12"):
        cell_from_data(data, str(PAPER), unplaced=["motion.speed"])
    data["motion"]["speed"] = -5
    with pytest.raises(ConfigError) as info:  # tables made in code
        cell_from_data(data, "<cell>")
    assert info.value.span is None and str(info.value).startswith("<cell>: motion.speed: ")


def test_a_robot_file_mistake_points_at_its_key(tmp_path: Path) -> None:
    text = ROBOT.read_text()
    assert 'host = "192.168.0.10"' in text
    robot = tmp_path / "r.robot.toml"
    robot.write_text(text.replace('host = "192.168.0.10"', "host = 10", 1))
    with pytest.raises(ConfigError) as info:
        load_robot(robot)
    line, column = place_of(robot.read_text(), "host = 10", "10")
    assert info.value.span is not None and (info.value.span.line, info.value.span.column) == (line, column)
    assert str(info.value).startswith(f"{robot}:{line}:{column}: robot.host: expected a string, got 10")


def test_rp_check_shows_the_line_and_the_caret_and_exits_65(tmp_path: Path) -> None:
    cell = tmp_path / "c.cell.toml"
    cell.write_text(PAPER.read_text().replace("speed = 250 ", "speed = -5 ", 1))
    result = subprocess.run(
        [sys.executable, "-m", "rplang", "check", str(ROOT / "programs" / "pickup_rod.rp"), "--cell", str(cell)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 65 and "Traceback" not in result.stderr
    assert result.stderr.startswith(f"{cell}:25:9: error: motion.speed: expected a positive number in mm/s")
    assert "\n 25 | speed = -5 " in result.stderr and "\n    |         ^^\n" in result.stderr


def test_the_editor_relates_a_cell_mistake_to_its_key(tmp_path: Path) -> None:
    program = tmp_path / "task.rp"
    program.write_text("PROGRAM p() { MOVE HERE; }\n")
    (tmp_path / "task.cell.toml").write_text(PAPER.read_text().replace("speed = 250 ", "sped = 250 ", 1))
    index = analyse(program.read_text(), str(program))
    assert index.cell_error is not None and index.cell_error.span is not None
    assert (index.cell_error.span.line, index.cell_error.span.column) == (25, 1)


def test_every_value_of_every_shipped_toml_file_has_a_place() -> None:
    """The scan agrees with tomllib on what each file sets (a list of tables by its entries)."""
    import tomllib

    def leaves(node: object, path: tuple[str | int, ...] = ()) -> list[tuple[str | int, ...]]:
        if isinstance(node, dict):
            return [leaf for k, v in node.items() for leaf in leaves(v, (*path, k))]
        if isinstance(node, list) and node and all(isinstance(v, dict) for v in node):
            return [leaf for i, v in enumerate(node) for leaf in leaves(v, (*path, i))]
        return [path]

    files = [*ROOT.glob("programs/*.toml"), *ROOT.glob("tests/**/*.toml"), ROOT / "pyproject.toml"]
    for file in files:
        text = file.read_text()
        places = Places(text, str(file))
        assert [leaf for leaf in leaves(tomllib.loads(text)) if leaf not in places.values] == [], file


@pytest.mark.parametrize(
    ("text", "path", "where"),
    [
        ('a = """x\n"q"\n"""\nb = 1\n', ("b",), (4, 5)),  # a multi-line string with quotes
        ("[[t]]\nx = 1\n[[t]]\nx = 'a\\'\ny = 2\n", ("t", 1, "y"), (5, 5)),  # an array of tables; 'a\\' has no escape
        ('"quoted key" = 2 # c\n', ("quoted key",), (1, 16)),
        ("a = [\n  1, # one\n  [2, 3],\n]\n", ("a", 1, 0), (3, 4)),
        ("t = { u = { v = 1979-05-27 07:32:00 } }\n", ("t", "u", "v"), (1, 17)),
    ],
)
def test_the_scan_follows_the_grammar(text: str, path: tuple[str | int, ...], where: tuple[int, int]) -> None:
    span = Places(text, "f.toml").values[path]
    assert (span.line, span.column) == where


def test_a_key_path_as_messages_write_it() -> None:
    assert parse_path("sensors.Sensor1.characteristic.table[2][0]") == (
        "sensors",
        "Sensor1",
        "characteristic",
        "table",
        2,
        0,
    )


def _skeleton(message: str) -> str:
    """The tables a missing-tables message shows to add, as the TOML text they are."""
    return "\n".join(line.removeprefix("  ") for line in message.split("\n")[1:]) + "\n"


def test_a_missing_top_level_table_says_what_to_add_at_the_file_end(tmp_path: Path) -> None:
    text = PAPER.read_text()
    start, end = text.index("[motion]"), text.index("[robot]")
    cell = tmp_path / "c.cell.toml"
    cell.write_text(text[:start] + text[end:])
    with pytest.raises(ConfigError) as raised:
        load_cell(cell)
    lines = cell.read_text().count("\n")
    assert str(raised.value).split("\n")[0] == f"{cell}:{lines + 1}:1: no [motion] table: add one to the file, e.g.:"
    added = cell.read_text() + _skeleton(raised.value.message)
    cell.write_text(added)
    assert load_cell(cell).motion.speed == 250  # what it shows to add is a valid table


@pytest.mark.parametrize("load", [load_cell, load_robot])
def test_an_empty_cell_or_robot_file_is_told_every_table_it_needs_and_they_load(tmp_path: Path, load: object) -> None:
    file = tmp_path / ("e.cell.toml" if load is load_cell else "e.robot.toml")
    file.write_text("")
    with pytest.raises(ConfigError) as raised:
        load(file)  # type: ignore[operator]
    head = raised.value.message.split("\n")[0]
    assert head.startswith("no [") and head.endswith("tables: add them to the file, e.g.:")
    assert raised.value.span is not None and (raised.value.span.line, raised.value.span.column) == (1, 1)
    file.write_text(_skeleton(raised.value.message))
    load(file)  # type: ignore[operator]


def test_a_place_reads_and_parses_each_file_of_the_chain_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import tomllib

    from rplang.backends import tomlplaces
    from rplang.backends.tomlfile import key_span

    (tmp_path / "base.cell.toml").write_text(PAPER.read_text())
    over = tmp_path / "over.cell.toml"
    over.write_text('[cell]\nbase = "base.cell.toml"\n\n[motion]\nsettle = 0.2\n')
    parsed: list[int] = []
    real = tomllib.loads

    def counting(text: str) -> dict[str, object]:
        if "\n" in text:  # a whole file (a quoted key is parsed alone, on one line)
            parsed.append(len(text))
        return real(text)

    monkeypatch.setattr(tomlplaces.tomllib, "loads", counting)
    span = key_span(str(over), "sensors.Sensor1", "nosuch")  # not a key anywhere: the table's header, in the base
    assert span is not None and span.file == str(tmp_path / "base.cell.toml")
    assert len(parsed) == 2  # the override and its base, once each (were 8: each parsed twice, the chain walked twice)


SHIPPED_TOML = sorted(
    [
        *ROOT.glob("programs/*.toml"),
        *ROOT.glob("tests/**/*.toml"),
        *ROOT.glob("benchmarks/*.toml"),
        ROOT / "pyproject.toml",
    ]
)


def _scans(text: str) -> None:
    """``Places`` ends on ``text`` and raises nothing; every place it keeps lies in the text (a line of it, or the
    line after its last: an empty value at the very end)."""
    places = Places(text, "f.toml", {})
    last = text.count("\n") + 1
    for found in (places.keys, places.whole_keys, places.values, places.tables):
        assert all(1 <= span.line <= span.end_line <= last for span in found.values()), text


def test_a_cell_nested_too_deeply_for_tomllib_is_one_error_at_its_file(tmp_path: Path) -> None:
    cell = tmp_path / "deep.cell.toml"
    cell.write_text("a = " + "[" * 3000 + "]" * 3000 + "\n")
    result = subprocess.run(
        [sys.executable, "-m", "rplang", "check", str(ROOT / "programs" / "pickup_rod.rp"), "--cell", str(cell)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 65 and "Traceback" not in result.stderr and "internal error" not in result.stderr
    assert result.stderr.startswith(f"{cell}:1:1: error: the file is nested too deeply to read")


def test_the_scan_ends_on_a_string_cut_open() -> None:
    """A literal string with no closing quote once looped for ever (the scan looked for the quote past the end)."""
    for text in ("a = 'abc", "a = '''abc\n", 'a = "abc\\', "'key", "a = ['x', 'y", "[t.'u", "a = [}", "a = { b ="):
        _scans(text)
    assert Places("a = 'abc", "f.toml", {}).values[("a",)].column == 5  # the value begins at its quote


def test_the_scan_ends_where_a_prefix_of_a_shipped_file_cuts_a_string_a_list_or_a_line() -> None:
    """The prefixes most likely to trip the scan: cut just before and after every quote (a string cut open) and at
    every line's end (inside a list or an inline table); all prefixes: the slow test below."""
    for file in SHIPPED_TOML:
        text = file.read_text()
        cuts = {i + d for i, char in enumerate(text) if char in "'\"" for d in (0, 1)} | {
            m.start() for m in re.finditer("\n", text)
        }
        for stop in sorted(cuts):
            _scans(text[:stop])


@pytest.mark.slow
@pytest.mark.parametrize("file", SHIPPED_TOML, ids=lambda file: file.name)
def test_the_scan_ends_on_every_prefix_of_a_shipped_file(file: Path) -> None:
    text = file.read_text()
    for stop in range(len(text) + 1):
        _scans(text[:stop])


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(alphabet="[]{}=.,'\"#\\\n\r\t abc01-", max_size=60))
def test_the_scan_ends_on_any_toml_ish_text(text: str) -> None:
    _scans(text)
