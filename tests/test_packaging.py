"""The wheel ships the grammar; the installed command starts without the checkout."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(not (ROOT / "pyproject.toml").is_file(), reason="needs the source checkout")
def test_wheel_contains_the_grammar_the_paper_cell_and_the_plugin(tmp_path: Path) -> None:
    pytest.importorskip("hatchling")
    pip = [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation"]
    subprocess.run(
        [*pip, "-w", str(tmp_path), str(ROOT)],
        check=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("rplang-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        shipped = archive.read("rplang/grammar/rp.lark").decode()
        cell = archive.read("rplang/cells/paper.cell.toml").decode()
        entry_points = next(archive.read(n).decode() for n in archive.namelist() if n.endswith("entry_points.txt"))
        names = archive.namelist()
    assert shipped == (ROOT / "grammar" / "rp.lark").read_text()
    assert cell == (ROOT / "programs" / "pickup_rod.cell.toml").read_text()
    assert "[pytest11]" in entry_points and "rplang = rplang.testing" in entry_points
    assert "rplang/py.typed" in names


def test_python_dash_m_is_the_rp_command() -> None:
    result = subprocess.run([sys.executable, "-m", "rplang", "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0
    assert "check" in result.stdout and "run" in result.stdout
