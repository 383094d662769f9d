"""The editor's index (no LSP needed): rp check's errors, names resolved as the checker does, the cell's places."""

from __future__ import annotations

from pathlib import Path

import pytest

from rplang import backends
from rplang.api import load_source
from rplang.backends.sim.cell import default_cell_path
from rplang.errors import RpError
from rplang.lsp.index import analyse, load_cell_beside

ROOT = Path(__file__).resolve().parent.parent
CORPUS = sorted((ROOT / "tests" / "programs").rglob("*.rp"))


@pytest.mark.parametrize("path", CORPUS, ids=lambda p: p.name)
def test_the_index_reports_what_rp_check_reports(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    try:
        backend = backends.for_program(path)
        load_source(text, str(path), backend=backend)
        expected: list[tuple[object, str]] = []
    except RpError as error:
        expected = [(e.span, e.message) for e in error.diagnostics()]
    index = analyse(text, str(path))
    assert [(e.span, e.message) for e in index.errors] == expected


def test_locals_belong_to_their_routine_and_globals_to_the_file() -> None:
    text = (
        "CONST k0 = 1;\n"
        "PROCEDURE a(n) { k = n + k0; k = k + 1; }\n"
        "PROCEDURE b() { k = 2; a(k); }\n"
        "PROGRAM p() { b(); }\n"
    )
    index = analyse(text, "t.rp")
    assert index.errors == []
    k_in_a = index.locals["a"]["k"]
    k_in_b = index.locals["b"]["k"]
    assert k_in_a != k_in_b
    assert [(s.line, s.column) for s in index.references(k_in_a)] == [(2, 18), (2, 30), (2, 34)]
    assert [(s.line, s.column) for s in index.references(k_in_b)] == [(3, 17), (3, 26)]
    assert index.locals["a"]["n"].kind == "PARAMETER"
    assert [(s.line, s.column) for s in index.references(index.globals["k0"])] == [(1, 7), (2, 26)]
    assert [(s.line, s.column) for s in index.references(index.globals["a"])] == [(2, 11), (3, 24)]


def test_a_taught_pose_a_sensor_and_an_action_are_found_in_the_cell_file(tmp_path: Path) -> None:
    program = tmp_path / "task.rp"
    program.write_text("PROGRAM p() { MOVE station; vacuumOn(); x = Sensor1(); }\n")
    (tmp_path / "task.cell.toml").write_text(
        f'[cell]\nbase = "{default_cell_path()}"\n\n[poses]\n  station = {{ x = 500, z = 300 }}\n'
    )
    index = analyse(program.read_text(), str(program))
    assert index.errors == []
    station = index.globals["station"]
    assert station.kind == "TAUGHT" and station.span is not None
    assert (station.span.file, station.span.line, station.span.column) == (str(tmp_path / "task.cell.toml"), 5, 3)
    vacuum = index.globals["vacuumOn"].span  # defined in the cell this one is based on
    assert vacuum is not None and Path(vacuum.file) == default_cell_path().resolve()
    assert default_cell_path().read_text().splitlines()[vacuum.line - 1] == "[actions.vacuumOn]"
    assert index.globals["Sensor1"].kind == "SENSOR"


def test_a_cell_that_is_wrong_is_an_error_of_its_own_and_the_program_still_parses(tmp_path: Path) -> None:
    program = tmp_path / "task.rp"
    program.write_text("PROGRAM p() { MOVE HERE; }\n")
    (tmp_path / "task.cell.toml").write_text("[workspace\n")
    index = analyse(program.read_text(), str(program))
    assert index.cell_error is not None and "not valid TOML" in str(index.cell_error)
    assert index.module is not None and index.errors == []
    with pytest.raises(RpError):
        load_cell_beside(str(program))


def test_an_imported_library_gives_names_hover_definition_and_its_errors_at_the_import(tmp_path: Path) -> None:
    pytest.importorskip("lsprotocol")
    from lsprotocol import types as lsp

    from rplang.lsp.features import Document, completion, definition, diagnostics, hover

    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "search.rp").write_text("CONST pitch = 20 mm;\nPROCEDURE probe(n) {\n  MOVE n;\n}\n")
    program = tmp_path / "main.rp"
    text = 'IMPORT "lib/search.rp";\nPROGRAM p() {\n  probe(pitch);\n  FOR q IN [1] { PRINT q; }\n}\n'
    program.write_text(text)
    index = analyse(text, str(program))
    assert index.errors == []
    probe = index.globals["probe"]
    assert probe.kind == "PROCEDURE" and probe.span is not None and probe.span.file.endswith("search.rp")
    assert [s.line for s in index.references(probe)] == [3]  # only this file's occurrences are the document's
    assert index.locals["p"]["q"].kind == "VARIABLE"
    doc = Document(program.as_uri(), index)
    shown = hover(doc, lsp.Position(2, 10))  # on 'pitch'
    assert shown is not None and "CONST pitch = 20 mm" in str(shown.contents) and "imported from" in str(shown.contents)
    found = definition(doc, lsp.Position(0, 10))  # on the IMPORT's path
    assert found is not None and found.uri == (tmp_path / "lib" / "search.rp").resolve().as_uri()
    labels = {i.label for i in completion(doc, index.tokens, lsp.Position(3, 0)).items}
    assert {"probe", "pitch", "TRY", "RETRY", "IN", "len", "append"} <= labels  # imported names, new words
    # A mistake inside the library shows at the IMPORT that brings it, with the library's position.
    broken = 'IMPORT "lib/search.rp";\nPROGRAM p() {\n  probe(1);\n  MOVE HERE + {x: 30 deg};\n}\n'
    (tmp_path / "lib" / "search.rp").write_text("PROCEDURE probe(n) {\n  WAIT 5 mm;\n}\n")
    found_errors = diagnostics(Document(program.as_uri(), analyse(broken, str(program))))
    assert [(d.range.start.line, d.range.start.character) for d in found_errors] == [(0, 7), (3, 18)]
    assert "search.rp:2:8: WAIT needs a duration" in found_errors[0].message


def test_the_kinds_of_error_complete_after_on_error() -> None:
    pytest.importorskip("lsprotocol")
    from lsprotocol import types as lsp

    from rplang.lexis import tokenize
    from rplang.lsp.features import Document, completion

    text = "PROGRAM p() {\n  TRY { HALT; } ON ERROR \n}\n"
    doc = Document("file:///t.rp", analyse(text, "t.rp"))
    items = completion(doc, tokenize(text), lsp.Position(1, 25))
    assert [i.label for i in items.items] == ["SENSOR", "ACTION", "MOTION", "CALIBRATION", "USER", "RUNTIME"]


def test_a_library_is_a_note_in_the_editor_not_an_error() -> None:
    from lsprotocol import types as lsp

    from rplang.lsp.features import Document, diagnostics

    index = analyse("PROCEDURE probe(p) {\n  MOVE p;\n}\n", "lib.rp")
    (found,) = diagnostics(Document("file:///lib.rp", index))
    assert found.severity == lsp.DiagnosticSeverity.Information and found.message.startswith("a library")
    index = analyse("PROCEDURE probe(p) {\n  MOVE HERE + 5;\n}\n", "lib.rp")
    severities = sorted(d.severity for d in diagnostics(Document("file:///lib.rp", index)))
    assert severities == [lsp.DiagnosticSeverity.Error, lsp.DiagnosticSeverity.Information]
