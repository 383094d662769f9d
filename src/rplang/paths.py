"""Where a program's files are: its cell file and its calibration store, beside it.

The one place that knows the naming: ``task.rp`` runs on ``task.cell.toml``
(if it exists), on a UR arm with ``task.robot.toml``, and keeps its
calibration in ``task.calib.sqlite``.
"""

from __future__ import annotations

from pathlib import Path

from rplang.errors import ProgramIsADirectory, named_file


def cell_beside(program: str | Path) -> Path:
    """``<program>.cell.toml`` beside the program, whether it exists or not."""
    return _named(program, ".cell.toml")


def cell_path_for(program: str | Path) -> Path | None:
    """``<program>.cell.toml`` beside the program, if it exists."""
    return _beside(program, ".cell.toml")


def robot_path_for(program: str | Path) -> Path | None:
    """``<program>.robot.toml`` beside the program (the UR backend's robot file), if it exists."""
    return _beside(program, ".robot.toml")


def store_path_for(program: str | Path) -> Path:
    """``<program>.calib.sqlite`` beside the program."""
    return _named(program, ".calib.sqlite")


def _named(program: str | Path, suffix: str) -> Path:
    path = named_file(program)  # '': no file by that name, as rp run says
    if not path.name:  # '.', '/': a directory, and no name to put a file beside it (with_name raised ValueError)
        raise ProgramIsADirectory(program)
    return path.with_name(path.stem + suffix)


def _beside(program: str | Path, suffix: str) -> Path | None:
    candidate = _named(program, suffix)
    return candidate if candidate.is_file() else None
