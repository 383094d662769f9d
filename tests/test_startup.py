"""Start-up: what ``rp check`` and ``rp run`` import (issue 20's start-up goals; speed is benchmarks/parse.py's).

Each command runs in a fresh interpreter that prints the modules it ended with; the modules a command does
not use must not be among them. A regression guard, not a timing: an import slipping back onto the path
fails here whatever the machine's load.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
PICKUP = str(ROOT / "programs" / "pickup_rod.rp")

#: Never on the path of rp check or rp run (store off, no --plot, not a terminal): optional extras, plotting,
#: the editor's, the debugger's, the sweep's and the robot's modules.
NEVER = (
    "matplotlib", "plotly", "rich", "pygls", "lsprotocol", "dask", "distributed", "rtde_control", "rtde_receive",
    "rplang.lsp", "rplang.debug", "rplang.plot", "rplang.fmt", "rplang.view.png", "rplang.view.html",
    "rplang.backends.ur", "rplang.sweep.grid", "rplang.sweep.planning", "rplang.sweep.sweeping",
    "rplang.sweep.results", "rplang.sweep.runs", "rplang.sweep.engines", "rplang.sweep.plots",
)  # fmt: skip
#: Not on rp check's path either: numerics (the check runs nothing), the store (it opens none), lark (a
#: correct program is parsed by rplang.lalr on lark's kept tables; lark words errors and makes the tables),
#: json (only some commands' output) and difflib (only a misspelt name's suggestion).
NOT_FOR_CHECK = ("numpy", "scipy", "sqlite3", "rplang.store", "rplang.engine.calibration", "lark", "json", "difflib")

_PROBE = """
import sys
from rplang.cli import main
code = main(sys.argv[1:])
modules = sorted(sys.modules)
import json  # after the command: whether it imported json is asked too
print(json.dumps([code, modules]))
"""


def imported(*argv: str) -> set[str]:
    """The modules ``rp ARGV`` has imported when it ends (it must exit 0)."""
    result = subprocess.run([sys.executable, "-c", _PROBE, *argv], capture_output=True, text=True, check=True)
    code, modules = json.loads(result.stdout.splitlines()[-1])
    assert code == 0, result.stderr
    return set(modules)


def loaded(modules: set[str], names: tuple[str, ...]) -> list[str]:
    """The ``names`` (packages with their submodules) among ``modules``."""
    return sorted(m for m in modules if any(m == n or m.startswith(n + ".") for n in names))


def test_rp_check_imports_neither_numerics_nor_extras() -> None:
    from rplang import lalr, parser

    lalr.keep_tables(parser._runtime_tables())  # as after the first parse on this machine
    modules = imported("check", PICKUP)
    assert "rplang.checker" in modules and "rplang.backends.sim" in modules  # the probe saw a real check
    assert loaded(modules, NEVER + NOT_FOR_CHECK) == []


def test_rp_run_imports_no_extras() -> None:
    modules = imported("run", PICKUP, "-n", "1", "--no-store", "-q")
    assert "rplang.session" in modules and "numpy" in modules  # the simulator's numerics it does need
    assert loaded(modules, NEVER) == []


def test_rplang_sweep_plan_is_the_function_whichever_module_came_first() -> None:
    import inspect

    import rplang.sweep
    import rplang.sweep.planning  # the planning module imported first: the package's name still means the function

    assert inspect.isfunction(rplang.sweep.plan) and rplang.sweep.plan is rplang.sweep.planning.plan
    assert rplang.sweep.run_sweep.__module__ == "rplang.sweep.sweeping"
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        rplang.sweep.nothing  # noqa: B018


def _subparsers(parser: Any) -> dict[str, Any]:
    (action,) = (a for a in parser._actions if a.dest == "command")
    return dict(action.choices)


def test_a_subcommand_built_alone_parses_and_helps_as_among_all() -> None:
    from rplang import cli

    everything = _subparsers(cli._parser())
    assert tuple(everything) == cli.COMMANDS  # each entry of the table adds the parser its name says
    for name in cli.COMMANDS:
        alone = _subparsers(cli._parser(name))
        assert list(alone) == [name]
        assert alone[name].format_help() == everything[name].format_help()


def test_the_subcommand_is_the_first_word_unless_help_comes_first() -> None:
    from rplang.cli import _command_of

    assert _command_of(["run", "p.rp", "-n", "3"]) == "run"
    assert _command_of(["--version"]) is None and _command_of([]) is None
    assert _command_of(["-h", "check"]) is None and _command_of(["nothing", "check"]) is None
