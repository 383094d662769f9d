"""rp lsp over real stdio, driven by pygls's client: diagnostics, the features on pickup_rod.rp, robustness."""

from __future__ import annotations

import asyncio
import re
import shutil
import subprocess
import sys
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("pygls")
from lsprotocol import types as lsp
from pygls.lsp.client import LanguageClient

from rplang.api import load_source
from rplang.errors import RpError

ROOT = Path(__file__).resolve().parent.parent
WAIT_S = 60.0  # generous: the machine is shared; nothing here measures speed (benchmarks/lsp.py does)


class Session:
    """A client talking to ``rp lsp``; keeps every diagnostics notification."""

    def __init__(self, client: LanguageClient) -> None:
        self.client = client
        self.published: dict[str, list[lsp.PublishDiagnosticsParams]] = {}
        self.arrived = asyncio.Condition()

    async def diagnostics(
        self, uri: str, until: Callable[[lsp.PublishDiagnosticsParams], bool]
    ) -> list[lsp.Diagnostic]:
        """The first diagnostics for ``uri`` (published so far or later) that satisfy ``until``."""
        async with self.arrived:
            found = await asyncio.wait_for(
                self.arrived.wait_for(lambda: next((p for p in self.published.get(uri, []) if until(p)), None)),
                WAIT_S,
            )
        return list(found.diagnostics)

    def open(self, path: Path, text: str | None = None, version: int = 1) -> str:
        uri = path.resolve().as_uri()
        content = text if text is not None else path.read_text(encoding="utf-8")
        item = lsp.TextDocumentItem(uri=uri, language_id="rp", version=version, text=content)
        self.client.text_document_did_open(lsp.DidOpenTextDocumentParams(text_document=item))
        return uri

    def change(self, uri: str, version: int, start: tuple[int, int], end: tuple[int, int], text: str) -> None:
        where = lsp.Range(
            start=lsp.Position(line=start[0], character=start[1]), end=lsp.Position(line=end[0], character=end[1])
        )
        change = lsp.TextDocumentContentChangePartial(range=where, text=text)
        document = lsp.VersionedTextDocumentIdentifier(uri=uri, version=version)
        self.client.text_document_did_change(
            lsp.DidChangeTextDocumentParams(text_document=document, content_changes=[change])
        )


@asynccontextmanager
async def session(stderr: Path | None = None) -> AsyncIterator[Session]:
    client = LanguageClient("rplang-test", "1")
    s = Session(client)

    @client.feature(lsp.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS)
    async def published(params: lsp.PublishDiagnosticsParams) -> None:
        async with s.arrived:
            s.published.setdefault(params.uri, []).append(params)
            s.arrived.notify_all()

    if stderr is None:
        await client.start_io(sys.executable, "-m", "rplang", "lsp")
    else:  # what the server logs, kept to look at
        await client.start_io("sh", "-c", f'exec "{sys.executable}" -m rplang lsp 2>"{stderr}"')
    await asyncio.wait_for(
        client.initialize_async(lsp.InitializeParams(capabilities=lsp.ClientCapabilities(), process_id=None)), WAIT_S
    )
    client.initialized(lsp.InitializedParams())
    try:
        yield s
    finally:
        await asyncio.wait_for(client.shutdown_async(None), WAIT_S)
        client.exit(None)
        await asyncio.wait_for(client.stop(), WAIT_S)


def run(scenario: Callable[[Session], Any], stderr: Path | None = None) -> None:
    async def main() -> None:
        async with session(stderr) as s:
            await scenario(s)

    asyncio.run(main())


def _doc(uri: str) -> lsp.TextDocumentIdentifier:
    return lsp.TextDocumentIdentifier(uri=uri)


# ---- diagnostics -------------------------------------------------------------------------------

THREE_MISTAKES = """PROGRAM main() {
  x = speed;
  MOVE 3;
  y = sqrt(1, 2);
}
"""


def test_three_mistakes_three_diagnostics_then_two_after_an_incremental_fix(tmp_path: Path) -> None:
    path = tmp_path / "three.rp"
    with pytest.raises(RpError) as raised:
        load_source(THREE_MISTAKES, str(path))
    expected = [
        (e.span.line - 1, e.span.column - 1, e.span.end_column - 1, e.message)
        for e in raised.value.diagnostics()
        if e.span
    ]
    assert len(expected) == 3

    async def scenario(s: Session) -> None:
        uri = s.open(path, THREE_MISTAKES)
        found = await s.diagnostics(uri, lambda p: p.version == 1)
        got = [(d.range.start.line, d.range.start.character, d.range.end.character, d.message) for d in found]
        assert got == expected  # rp check's wording and ranges
        assert any(m == "MOVE needs a pose, got a number" for *_, m in got)
        s.change(uri, 2, (2, 7), (2, 8), "HERE")  # MOVE 3; -> MOVE HERE;
        found = await s.diagnostics(uri, lambda p: p.version == 2)
        assert [d.message for d in found] == [expected[0][3], expected[2][3]]

    run(scenario)


def test_a_wrong_cell_beside_the_program_shows_on_the_program(tmp_path: Path) -> None:
    program = tmp_path / "p.rp"
    program.write_text("PROGRAM p() { MOVE HERE; }\n")
    paper = (ROOT / "programs" / "pickup_rod.cell.toml").read_text()
    (tmp_path / "p.cell.toml").write_text(paper.replace("speed = 250 ", "sped = 250 ", 1))  # line 25

    async def scenario(s: Session) -> None:
        uri = s.open(program)
        found = await s.diagnostics(uri, lambda p: p.version == 1)
        assert len(found) == 1
        assert found[0].range.start.line == 0
        assert found[0].message.startswith("the cell beside this program is wrong: ")
        assert "p.cell.toml" in found[0].message
        related = found[0].related_information  # the unknown key itself, underlined in the cell file
        assert related is not None and related[0].location.uri.endswith("/p.cell.toml")
        start, end = related[0].location.range.start, related[0].location.range.end
        assert (start.line, start.character, end.line, end.character) == (24, 0, 24, 4)

    run(scenario)


# ---- the features on programs/pickup_rod.rp ----------------------------------------------------


@pytest.fixture(scope="module")
def pickup(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """programs/pickup_rod.rp and its cell, with a calibration store learnt in 5 executions."""
    folder = tmp_path_factory.mktemp("pickup")
    for name in ("pickup_rod.rp", "pickup_rod.cell.toml"):
        shutil.copy(ROOT / "programs" / name, folder / name)
    program = folder / "pickup_rod.rp"
    subprocess.run([sys.executable, "-m", "rplang", "run", "-q", "-n", "5", str(program)], check=True)
    return program


def _line_of(path: Path, text: str) -> tuple[int, int]:
    """0-based line and column of the first ``text`` in the file."""
    for n, line in enumerate(path.read_text().splitlines()):
        if text in line:
            return n, line.index(text)
    raise AssertionError(text)


def test_hover_completion_definition_references_rename_symbols_on_pickup_rod(pickup: Path) -> None:
    def at(text: str, offset: int = 0) -> lsp.Position:
        line, column = _line_of(pickup, text)
        return lsp.Position(line, column + offset)

    async def scenario(s: Session) -> None:
        uri = s.open(pickup)
        assert await s.diagnostics(uri, lambda p: p.version == 1) == []
        c = s.client

        async def hover(position: lsp.Position) -> str:
            result = await c.text_document_hover_async(lsp.HoverParams(text_document=_doc(uri), position=position))
            assert result is not None and isinstance(result.contents, lsp.MarkupContent)
            return result.contents.value

        builtin = await hover(at("getCorrection(Distance)", 2))
        assert "getCorrection(mapping) -> pose" in builtin and "the corrected pose" in builtin
        mapping = await hover(at("getCorrection(Distance)", len("getCorrection(") + 1))
        assert "MAPPING Distance {" in mapping and "DIMENSION TRANSLATION X;" in mapping
        assert "data tuples, s_ref" in mapping and "pickup_rod.calib.sqlite" in mapping  # learnt in the store
        assert re.search(r"last hit rate: \d+% \(\d of the last 5 executions that used it, the newest execution 5\)",
                         mapping)  # fmt: skip
        pose = await hover(at("MOVE pref;", 6))
        assert "POSE pref = {x: 600, y: 0, z: 170, a: 0, b: 180, c: 0}" in pose
        assert "p_pickup lifted 20 mm" not in pose  # a trailing comment is not the pose's documentation
        action = await hover(at("vacuumOn();", 1))
        assert "switch the vacuum gripper on" in action and "[actions.vacuumOn]" in action
        sensor = await hover(at("ForceZ() < forcecontact", 1))
        assert "sensor `ForceZ`" in sensor and 'kind = "force"' in sensor
        assert "reads N (Fz of a force/torque sensor); contact 20 N; tool [0, 0, 0], axis Fz" in sensor

        async def complete(position: lsp.Position) -> set[str]:
            result = await c.text_document_completion_async(
                lsp.CompletionParams(text_document=_doc(uri), position=position)
            )
            assert isinstance(result, lsp.CompletionList)
            return {item.label for item in result.items}

        assert await complete(at("getCorrection(Distance)", len("getCorrection("))) == {"Distance", "Rotation"}
        rows = await complete(at("DIMENSION TRANSLATION X;"))
        assert {"POSITION", "DIMENSION", "SENSORS", "SNR", "MODIFIES", "RANGE", "ESTIMATOR"} <= rows
        assert "MOVE" not in rows
        sensors = await complete(at("SENSORS   Sensor1;", len("SENSORS   ")))
        assert sensors == {"Sensor1", "Sensor2", "ForceZ"}
        names = await complete(at("MOVE offsetest;"))
        assert {"MOVE", "IF", "searchRod", "forcecontact", "offsetest", "Sensor1", "vacuumOn", "getCorrection"} <= names
        assert "dx" not in names  # a variable of searchRod, not of pickupRod

        definition = await c.text_document_definition_async(
            lsp.DefinitionParams(text_document=_doc(uri), position=at("searchRod();", 1))
        )
        assert isinstance(definition, lsp.Location)
        assert definition.uri == uri and definition.range.start == at("searchRod() {")
        into_cell = await c.text_document_definition_async(
            lsp.DefinitionParams(text_document=_doc(uri), position=at("Sensor1;", 1))
        )
        assert isinstance(into_cell, lsp.Location) and into_cell.uri.endswith("pickup_rod.cell.toml")
        cell_file = pickup.with_name("pickup_rod.cell.toml")
        assert into_cell.range.start.line == _line_of(cell_file, "[sensors.Sensor1]")[0]

        context = lsp.ReferenceContext(include_declaration=True)
        refs = await c.text_document_references_async(
            lsp.ReferenceParams(text_document=_doc(uri), position=at("forcecontact = 5"), context=context)
        )
        assert refs is not None
        text = pickup.read_text()
        assert len(refs) == text.count("forcecontact") == 3

        k = at("k = 1;")
        prepared = await c.text_document_prepare_rename_async(
            lsp.PrepareRenameParams(text_document=_doc(uri), position=k)
        )
        assert prepared is not None
        edit = await c.text_document_rename_async(
            lsp.RenameParams(text_document=_doc(uri), position=k, new_name="probes")
        )
        assert edit is not None and edit.changes is not None
        edits = edit.changes[uri]
        search = text[text.index("PROCEDURE searchRod") : text.index("PROCEDURE graspRod")]
        assert len(edits) == sum(1 for t in search.replace("(", " ").replace(")", " ").split() if t.strip(";") == "k")
        assert all(e.new_text == "probes" and e.range.end.character - e.range.start.character == 1 for e in edits)
        builtin_rename = await c.text_document_prepare_rename_async(
            lsp.PrepareRenameParams(text_document=_doc(uri), position=at("getCorrection(Distance)", 1))
        )
        assert builtin_rename is None  # built-ins are not the program's to rename

        symbols = await c.text_document_document_symbol_async(lsp.DocumentSymbolParams(text_document=_doc(uri)))
        assert symbols is not None
        names_in_outline = [sym.name for sym in symbols]
        assert names_in_outline == [
            "p_pickup", "pref", "pdropoff", "forcecontact", "searchstep", "Distance", "Rotation",
            "pickupRod", "searchRod", "graspRod", "releaseRod",
        ]  # fmt: skip
        distance = symbols[names_in_outline.index("Distance")]
        assert isinstance(distance, lsp.DocumentSymbol) and distance.children is not None
        assert [row.name for row in distance.children][:2] == ["POSITION", "DIMENSION"]

        tokens = await c.text_document_semantic_tokens_full_async(lsp.SemanticTokensParams(text_document=_doc(uri)))
        assert isinstance(tokens, lsp.SemanticTokens)
        decoded = _decode(tokens.data)
        legend = ["keyword", "comment", "string", "number", "operator", "function", "variable", "parameter", "type",
                  "property", "enumMember", "macro"]  # fmt: skip

        def kind(position: lsp.Position) -> str:
            return legend[decoded[(position.line, position.character)][1]]

        assert kind(at("getCorrection(Distance)", len("getCorrection("))) == "type"  # a mapping
        assert kind(at("getCorrection(Distance)")) == "function"
        assert kind(at("MOVE offsetest;")) == "keyword"
        assert kind(at("MOVE offsetest;", 5)) == "variable"
        assert kind(lsp.Position(line=0, character=0)) == "comment"
        assert kind(at("= 20 mm;", 5)) == "macro"  # a unit
        assert kind(at("DIMENSION TRANSLATION X;")) == "property"  # a mapping row's key
        assert kind(at("DIMENSION TRANSLATION X;", 10)) == "enumMember"

    run(scenario)


def _decode(data: list[int]) -> dict[tuple[int, int], tuple[int, int]]:
    """LSP's relative semantic tokens as {(line, column): (length, type)}."""
    out, line, column = {}, 0, 0
    for i in range(0, len(data), 5):
        delta_line, delta_start, length, kind, _modifiers = data[i : i + 5]
        line += delta_line
        column = column + delta_start if delta_line == 0 else delta_start
        out[(line, column)] = (length, kind)
    return out


def test_formatting_request_formats_like_rp_fmt(tmp_path: Path) -> None:
    path = tmp_path / "messy.rp"

    async def scenario(s: Session) -> None:
        uri = s.open(path, "program p() {move  here;}\n")
        await s.diagnostics(uri, lambda p: p.version == 1)
        options = lsp.FormattingOptions(tab_size=2, insert_spaces=True)
        edits = await s.client.text_document_formatting_async(
            lsp.DocumentFormattingParams(text_document=_doc(uri), options=options)
        )
        assert edits is not None and [e.new_text for e in edits] == ["PROGRAM p() { MOVE HERE; }\n"]

    run(scenario)


# ---- robustness: nothing here may stop the server --------------------------------------------------


async def _still_answers(s: Session, path: Path) -> None:
    uri = s.open(path, "PROGRAM p() { MOVE HERE; }\n")
    assert await s.diagnostics(uri, lambda p: p.version == 1) == []
    result = await s.client.text_document_hover_async(
        lsp.HoverParams(text_document=_doc(uri), position=lsp.Position(0, 8))
    )
    assert result is not None


def _raw(s: Session, body: bytes) -> None:
    writer = s.client.protocol.writer
    assert writer is not None
    writer.write(b"Content-Length: %d\r\n\r\n%s" % (len(body), body))


def test_malformed_requests_do_not_stop_the_server(tmp_path: Path) -> None:
    async def scenario(s: Session) -> None:
        _raw(s, b"{this is not json")
        _raw(s, b'{"jsonrpc": "2.0", "id": 99, "method": "textDocument/hover", "params": {"bogus": 1}}')
        where = b'{"textDocument": {"uri": "file:///nowhere.rp"}, "position": {"line": -5, "character": 2}}'
        _raw(s, b'{"jsonrpc": "2.0", "id": 100, "method": "textDocument/hover", "params": %s}' % where)
        unknown = lsp.HoverParams(text_document=_doc("file:///not/open.rp"), position=lsp.Position(line=3, character=3))
        assert await s.client.text_document_hover_async(unknown) is None
        await _still_answers(s, tmp_path / "ok.rp")

    log = tmp_path / "stderr.txt"
    run(scenario, log)
    logged = log.read_text()
    assert "rp lsp: error: Unable to handle message (JSONDecodeError" in logged
    assert "Traceback" not in logged


def test_text_that_is_not_utf8_does_not_stop_the_server(tmp_path: Path) -> None:
    program = tmp_path / "latin.rp"
    program.write_text("PROGRAM p() { MOVE HERE; }\n")
    (tmp_path / "latin.cell.toml").write_bytes(b"# caf\xe9\n[cell]\nname = 'x'\n")

    async def scenario(s: Session) -> None:
        body = (
            b'{"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {"textDocument": {"uri": "file:///x.rp",'
        )
        _raw(s, body + b' "languageId": "rp", "version": 1, "text": "PROGRAM p() { PRINT \xff\xfe; }"}}}')
        uri = s.open(tmp_path / "surrogate.rp", 'PROGRAM p() { PRINT "\udcff"; }\n')  # a lone surrogate: not UTF-8
        assert await s.diagnostics(uri, lambda p: p.version == 1) == []
        cell = await s.diagnostics(s.open(program), lambda p: p.version == 1)
        assert len(cell) == 1 and "latin.cell.toml:1:6: not UTF-8 text: byte 0xe9" in cell[0].message  # its place
        await _still_answers(s, tmp_path / "ok.rp")

    run(scenario)


def test_a_5_mb_document_does_not_stop_the_server(tmp_path: Path) -> None:
    routine = "PROCEDURE p{n}() {{\n  k = 1;\n  WHILE k < 10 {{ k = k + 1; }}\n}}\n"
    big = "".join(routine.format(n=n) for n in range(85_000))
    assert len(big.encode()) > 5_000_000

    async def scenario(s: Session) -> None:
        uri = s.open(tmp_path / "big.rp", big)
        found = await s.diagnostics(uri, lambda p: p.version == 1)
        assert len(found) == 1 and "live checking is off" in found[0].message
        await _still_answers(s, tmp_path / "ok.rp")

    run(scenario)


def test_a_thousand_changes_in_a_second_end_in_the_diagnostics_of_the_last(tmp_path: Path) -> None:
    async def scenario(s: Session) -> None:
        uri = s.open(tmp_path / "typed.rp", "PROGRAM p() {\n  x = 0;\n}\n")
        await s.diagnostics(uri, lambda p: p.version == 1)
        for n in range(1000):  # type a long name, a letter at a time... then an undefined one
            s.change(uri, n + 2, (1, 3 + n), (1, 3 + n), "a")
        s.change(uri, 1002, (1, 1007), (1, 1007), " + nope")
        found = await s.diagnostics(uri, lambda p: p.version == 1002)
        assert [d.message for d in found] == ["undefined name 'nope'"]
        assert found[0].range.start == lsp.Position(1, 1010)
        versions = [p.version for p in s.published[uri]]
        assert len(versions) < 100  # debounced: not one analysis per change

    run(scenario)


def test_rp_lsp_without_the_extra_says_how_to_install_it(tmp_path: Path) -> None:
    blocker = tmp_path / "pygls"
    blocker.mkdir()
    (blocker / "__init__.py").write_text("raise ImportError('blocked for the test', name='pygls')\n")
    env = {"PYTHONPATH": str(tmp_path)}
    import os

    result = subprocess.run(
        [sys.executable, "-m", "rplang", "lsp"],
        capture_output=True,
        text=True,
        env={**os.environ, **env},
        input="",
        check=False,
    )
    assert result.returncode == 70
    assert "pip install 'rplang[lsp]'" in result.stderr
    assert "Traceback" not in result.stderr
