"""editors/vscode: the TextMate grammar agrees with the language, and passes vscode-tmgrammar-test where node is."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from rplang.builtins import STANDARD
from rplang.engine.spec import ROWS
from rplang.lexis import KEYWORDS, UNITS

VSCODE = Path(__file__).resolve().parent.parent / "editors" / "vscode"
GRAMMAR = VSCODE / "syntaxes" / "rp.tmLanguage.json"


def _words(pattern: str) -> set[str]:
    return {w for group in re.findall(r"\(([A-Za-z0-9_|]+)\)", pattern) for w in group.split("|")}


def _patterns() -> list[str]:
    text = GRAMMAR.read_text(encoding="utf-8")
    return re.findall(r'"(?:match|begin)": "((?:[^"\\]|\\.)*)"', text)


def test_the_grammar_knows_every_keyword_unit_builtin_and_row() -> None:
    words = set().union(*(_words(p) for p in _patterns()))
    assert {w.upper() for w in words} >= KEYWORDS
    assert words >= UNITS
    assert {b.name for b in STANDARD} <= words
    assert set(ROWS) <= words


def test_the_extension_declares_the_language_the_grammar_and_the_server() -> None:
    package = json.loads((VSCODE / "package.json").read_text(encoding="utf-8"))
    contributes = package["contributes"]
    assert contributes["languages"][0]["extensions"] == [".rp"]
    assert contributes["grammars"][0]["scopeName"] == json.loads(GRAMMAR.read_text())["scopeName"] == "source.rp"
    assert contributes["configuration"]["properties"]["rplang.server.command"]["default"] == ["rp", "lsp"]
    config = json.loads((VSCODE / "language-configuration.json").read_text(encoding="utf-8"))
    assert config["comments"] == {"lineComment": "//", "blockComment": ["/*", "*/"]}
    assert "vscode-languageclient/node" in (VSCODE / "extension.js").read_text(encoding="utf-8")


def test_the_debugger_contribution_matches_the_adapter() -> None:
    from rplang.debug.dap import LAUNCH_ARGUMENTS

    package = json.loads((VSCODE / "package.json").read_text(encoding="utf-8"))
    (debugger,) = package["contributes"]["debuggers"]
    assert debugger["type"] == "rp" and package["contributes"]["breakpoints"] == [{"language": "rp"}]
    launch = debugger["configurationAttributes"]["launch"]
    json_types = {str: "string", int: "integer", bool: "boolean"}
    assert {name: p["type"] for name, p in launch["properties"].items()} == {
        name: json_types[kind] for name, kind in LAUNCH_ARGUMENTS.items()
    }
    assert launch["required"] == ["program"]
    default = package["contributes"]["configuration"]["properties"]["rplang.debugger.command"]["default"]
    assert default == ["rp", "debug", "--dap"]
    assert 'registerDebugAdapterDescriptorFactory("rp"' in (VSCODE / "extension.js").read_text(encoding="utf-8")


def test_vscode_tmgrammar_test_on_the_snapshot_files() -> None:
    tools = VSCODE / "node_modules" / ".bin"
    if shutil.which("node") is None or not (tools / "vscode-tmgrammar-test").exists():
        pytest.skip("vscode-tmgrammar-test is not installed: 'npm install' in editors/vscode (CI does where npm is)")
    cases = sorted(str(p.relative_to(VSCODE)) for p in (VSCODE / "test").glob("*.test.rp"))
    assert cases
    for tool in ("vscode-tmgrammar-test", "vscode-tmgrammar-snap"):
        result = subprocess.run(
            [str(tools / tool), "-g", "syntaxes/rp.tmLanguage.json", *cases],
            cwd=VSCODE, capture_output=True, text=True, timeout=300, check=False,
        )  # fmt: skip
        assert result.returncode == 0, result.stdout + result.stderr
