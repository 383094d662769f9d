"""Every fenced example in README.md and docs/*.md runs, and shows what the code really prints.

Each block runs in a scratch folder holding a copy of ``programs/``, with ``rp`` and ``python`` of this
environment on PATH. By its language:

* ``python`` is run as a script (``<!-- docs-test pytest -->``: as a test file, through pytest);
* ``sh`` runs each command line; every one must succeed;
* ``rp`` is a program that must parse and check;
* ``text``, ``json``, ``toml``, ``csv``, ``lua`` are not run by themselves.

Markers, one HTML comment each on the lines just above the fence (docs/testing.md lists them):

* ``<!-- docs-test skip: REASON -->`` — not run, and the reason says why (a long run, placeholders…);
* ``output: CMD`` — the block is exactly what CMD prints (standard output and error, in one stream);
  ``output-start: CMD`` — the block is how its output begins; ``output-has: CMD`` — the block's lines
  appear together in it;
* ``excerpt: PATH`` — the block's code lines appear in PATH, in order (comments aside);
* ``files: NAME=PATH, …`` — repository files copied in as NAME; ``setup: CMD`` — a shell command run
  next; ``edit: FILE: OLD => NEW`` — then OLD (which must be there) replaced once in the copied FILE.

A block that is neither run nor compared must say ``skip`` with a reason: nothing is left out silently.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RUNNABLE = {"python", "sh", "rp"}
SHOWN = {"text", "json", "toml", "csv", "lua"}
MARKER = re.compile(r"^<!-- docs-test (?P<key>[a-z-]+)(?::\s*(?P<value>.*?))?\s*-->$")
OUTPUT_KEYS = ("output", "output-start", "output-has")


@dataclass
class Block:
    file: Path
    line: int  # of the opening fence, 1-based
    lang: str
    text: str
    marks: dict[str, list[str]] = field(default_factory=dict)

    @property
    def id(self) -> str:
        return f"{self.file.relative_to(ROOT)}:{self.line}"

    def mark(self, key: str) -> str | None:
        values = self.marks.get(key)
        return values[0] if values else None


def blocks(path: Path) -> list[Block]:
    """The fenced blocks of a markdown file, with the docs-test markers just above each."""
    found, lines, i = [], path.read_text(encoding="utf-8").split("\n"), 0
    while i < len(lines):
        fence = re.match(r"^(\s*)```(\S*)\s*$", lines[i])
        if fence is None:
            i += 1
            continue
        indent, marks, j = fence.group(1), {}, i - 1
        while j >= 0 and (m := MARKER.match(lines[j].strip())):
            marks.setdefault(m.group("key"), []).insert(0, m.group("value") or "")
            j -= 1
        end = next(k for k in range(i + 1, len(lines)) if lines[k].strip() == "```")
        body = "\n".join(line.removeprefix(indent) for line in lines[i + 1 : end])
        found.append(Block(path, i + 1, fence.group(2), body + "\n", marks))
        i = end + 1
    return found


ALL = [b for path in DOCS for b in blocks(path)]


#: What runs leave in ``programs/`` (.gitignore's): a user's store there must not make a documented run continue it.
RUN_LEFTOVERS = shutil.ignore_patterns("*.calib.sqlite*", "*.sweep.jsonl", "*.sweep-plots", "__pycache__")


def _scratch(tmp_path: Path, block: Block) -> Path:
    shutil.copytree(ROOT / "programs", tmp_path / "programs", ignore=RUN_LEFTOVERS)
    for pair in filter(None, (p.strip() for p in (block.mark("files") or "").split(","))):
        name, source = pair.split("=", 1)
        shutil.copy(ROOT / source.strip(), tmp_path / name.strip())
    for command in block.marks.get("setup", []):  # before the edits: a run may make the store an edit then changes
        done = _shell(command, tmp_path)
        assert done.returncode == 0, f"{block.id}: setup {command!r} failed:\n{done.stdout}"
    for edit in block.marks.get("edit", []):
        file, change = edit.split(": ", 1)
        old, new = change.split(" => ", 1)
        target = tmp_path / file
        text = target.read_text(encoding="utf-8")
        assert old in text, f"{block.id}: edit: {old!r} is not in {file}"
        target.write_text(text.replace(old, new, 1), encoding="utf-8")
    return tmp_path


def _shell(command: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    env.update(COLUMNS="80", NO_COLOR="1", PYTHONPATH=str(ROOT / "tests"))
    return subprocess.run(
        ["bash", "-c", command], cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        timeout=300,
    )  # fmt: skip


def _lines(text: str) -> list[str]:
    lines = [line.rstrip() for line in text.split("\n")]
    while lines and not lines[-1]:
        lines.pop()
    return lines


def test_every_block_is_run_or_marked_with_a_reason() -> None:
    for block in ALL:
        assert block.lang in RUNNABLE | SHOWN, f"{block.id}: give the block a language ({sorted(RUNNABLE | SHOWN)})"
        if "skip" in block.marks:
            assert block.mark("skip"), f"{block.id}: a skip needs its reason"
        elif block.lang in SHOWN:
            assert any(k in block.marks for k in (*OUTPUT_KEYS, "excerpt")), (
                f"{block.id}: a {block.lang} block is the output of a command (output: CMD), an excerpt of a file"
                " (excerpt: PATH) or skipped with a reason"
            )


CHECKED = [b for b in ALL if "skip" not in b.marks]


@pytest.mark.parametrize("block", CHECKED, ids=[b.id for b in CHECKED])
def test_the_example_runs(block: Block, tmp_path: Path) -> None:
    folder = _scratch(tmp_path, block)
    key = next((k for k in OUTPUT_KEYS if k in block.marks), None)
    if key is not None:
        command = block.mark(key) or ""
        shown, printed = _lines(block.text), _lines(_shell(command, folder).stdout)
        if key == "output":
            assert printed == shown, f"{block.id}: `{command}` prints:\n" + "\n".join(printed)
        elif key == "output-start":
            assert printed[: len(shown)] == shown, f"{block.id}: `{command}` prints:\n" + "\n".join(printed)
        else:
            starts = [i for i in range(len(printed)) if printed[i : i + len(shown)] == shown]
            assert starts, f"{block.id}: `{command}` prints:\n" + "\n".join(printed)
    elif "excerpt" in block.marks:
        _excerpt(block)
    elif block.lang == "python":
        _python(block, folder)
    elif block.lang == "sh":
        for command in _commands(block.text):
            done = _shell(command, folder)
            assert done.returncode == 0, f"{block.id}: `{command}` exits {done.returncode}:\n{done.stdout}"
    elif block.lang == "rp":
        _rp(block, folder)


def _python(block: Block, folder: Path) -> None:
    if "pytest" in block.marks:
        (folder / "test_example.py").write_text(block.text, encoding="utf-8")
        done = _shell(f"{sys.executable} -m pytest -q -p no:cacheprovider test_example.py", folder)
    else:
        (folder / "example.py").write_text(block.text, encoding="utf-8")
        done = _shell(f"{sys.executable} example.py", folder)
    assert done.returncode == 0, f"{block.id}:\n{done.stdout}"


def _commands(text: str) -> list[str]:
    """Each command line, without its trailing ``# comment``."""
    commands = []
    for line in text.split("\n"):
        command = re.sub(r"\s+#\s.*$", "", line).strip()
        if command and not command.startswith("#"):
            commands.append(command)
    return commands


def _excerpt(block: Block) -> None:
    """The block's code lines appear in the file, in order (compared without comments and runs of blanks)."""
    excerpt = block.mark("excerpt") or ""
    whole = iter(_code_lines((ROOT / excerpt).read_text(encoding="utf-8")))
    for line in _code_lines(block.text):
        assert any(line == other for other in whole), f"{block.id}: {line!r} is not in {excerpt} (in order)"
    if excerpt.endswith(".rp"):  # and the file it is cut from checks
        from rplang.api import load

        load(ROOT / excerpt)


def _rp(block: Block, folder: Path) -> None:
    from rplang.api import load_source

    load_source(block.text, block.id)  # raises the program's own errors


def _code_lines(text: str) -> list[str]:
    from rplang.trace import without_comments

    return [c for c in (" ".join(without_comments(line).split()) for line in text.split("\n")) if c]


def test_a_scratch_copy_leaves_out_what_runs_left_behind(tmp_path: Path) -> None:
    # A new user's first command (the README's) leaves programs/pickup_rod.calib.sqlite in the checkout; the
    # documented `rp run ... --fresh` then printed an extra warning and store.md's counts grew.
    made = tmp_path / "made"
    for name in ("task.rp", "task.cell.toml", "task.calib.sqlite", "task.calib.sqlite-wal", "task.sweep.jsonl"):
        (made / name).parent.mkdir(exist_ok=True)
        (made / name).write_text("", encoding="utf-8")
    shutil.copytree(made, tmp_path / "copy", ignore=RUN_LEFTOVERS)
    assert sorted(p.name for p in (tmp_path / "copy").iterdir()) == ["task.cell.toml", "task.rp"]


def _rewritable(block: Block) -> bool:
    return "skip" not in block.marks and ("output" in block.marks or "output-start" in block.marks)


def update() -> None:
    """``python tests/test_docs.py``: rewrite every ``output:`` (and ``output-start:``) block with what its
    command prints now (an ``output-start:`` block keeps its number of lines)."""
    import tempfile

    for path in DOCS:
        lines = path.read_text(encoding="utf-8").split("\n")
        for block in reversed([b for b in blocks(path) if _rewritable(b)]):
            command = block.mark("output") or block.mark("output-start") or ""
            with tempfile.TemporaryDirectory() as scratch:
                printed = _lines(_shell(command, _scratch(Path(scratch), block)).stdout)
            if "output-start" in block.marks:  # as many lines as the block shows now
                printed = printed[: len(_lines(block.text))]
            end = next(k for k in range(block.line, len(lines)) if lines[k].strip() == "```")
            indent = lines[block.line - 1][: len(lines[block.line - 1]) - len(lines[block.line - 1].lstrip())]
            lines[block.line : end] = [indent + line if line else line for line in printed]
        path.write_text("\n".join(lines), encoding="utf-8")
        print(f"{path.relative_to(ROOT)}: output blocks rewritten")


if __name__ == "__main__":
    update()


# ---- docs/cell.md's table of keys against the cell loader --------------------------------------------

PAPER_CELL = ROOT / "programs" / "pickup_rod.cell.toml"
#: Which sections of the paper's cell a row of the table speaks of.
SECTIONS = {
    "[cell]": ["cell"], "[workspace]": ["workspace"], "[motion]": ["motion"], "[robot]": ["robot"],
    "[sensors.NAME]": ["sensors.Sensor1", "sensors.ForceZ"], "distance": ["sensors.Sensor1"],
    "force": ["sensors.ForceZ"], "[actions.NAME]": ["actions.vacuumOn"], "[conveyor]": ["conveyor"],
    "[objects.NAME]": ["objects.rod"],
}  # fmt: skip


def cell_keys() -> list[tuple[str, str, bool]]:
    """(section of the paper's cell, key, required) for every key in docs/cell.md's table."""
    text = (ROOT / "docs" / "cell.md").read_text(encoding="utf-8")
    rows, context = [], ""
    for line in text[text.index("| table | key | required |") :].split("\n")[2:]:
        if not line.startswith("|"):
            break
        table, keys, required = (cell.strip() for cell in line.split("|")[1:4])
        context = table.strip("`") or context
        for key in re.findall(r"`([a-z_]+)`", keys):
            rows.extend((section, key, required == "yes") for section in SECTIONS.get(context, []))
    return rows


def _without(text: str, section: str, key: str) -> str | None:
    """The cell text without ``key`` in ``[section]``, or None if the paper's cell does not set it."""
    lines, inside = text.split("\n"), False
    for i, line in enumerate(lines):
        if line.startswith("["):
            inside = line.strip() == f"[{section}]"
        elif inside and re.match(rf"{key}\s*=", line):
            return "\n".join(lines[:i] + lines[i + 1 :])
    return None


KEYS = cell_keys()


def test_the_table_names_the_keys_the_loader_needs() -> None:
    assert len(KEYS) > 30 and sum(required for *_, required in KEYS) >= 15


@pytest.mark.parametrize(("section", "key", "required"), KEYS, ids=[f"{s}.{k}" for s, k, _ in KEYS])
def test_a_key_is_required_exactly_when_the_table_says(section: str, key: str, required: bool, tmp_path: Path) -> None:
    from rplang.backends.sim.cell import load_cell
    from rplang.errors import ConfigError

    text = _without(PAPER_CELL.read_text(encoding="utf-8"), section, key)
    if text is None:
        assert not required, f"docs/cell.md: {section}.{key} is required, but the paper's cell does not set it"
        return
    cell = tmp_path / "c.cell.toml"
    cell.write_text(text, encoding="utf-8")
    if required:
        # A key with an alternative (contact or stiffness) is missing as "exactly one of".
        missing = rf"{re.escape(section)}\.{key}: missing \(required\)|{re.escape(section)}: expected exactly one of"
        with pytest.raises(ConfigError, match=missing):
            load_cell(cell)
    else:
        load_cell(cell)  # a default stands in
