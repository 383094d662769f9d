"""The Python API behind the CLI: load a program, check it, run it.

    >>> loaded = load("programs/pickup_rod.rp")          # doctest: +SKIP
    >>> report = run(loaded, executions=100, seed=1)     # doctest: +SKIP

``load`` parses and checks against a backend's sensors, actions and taught
poses, raising :class:`~rplang.errors.RpError` (with every problem) on a bad
program; ``run`` executes it through a :class:`~rplang.session.Session` and
returns the :class:`Report`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Unpack

from rplang import backends
from rplang.backends.base import Backend
from rplang.builtins import Builtin, registry
from rplang.checker import Program, check
from rplang.errors import too_deep
from rplang.modules import link
from rplang.parser import parse
from rplang.source import read_source as read_source  # the CLI reads programs through the API

if TYPE_CHECKING:  # imported by run: loading and checking a program need neither
    from rplang.report import Report
    from rplang.session import SessionOptions


@dataclass
class Loaded:
    """A checked program with the backend and built-ins it was checked against."""

    program: Program
    backend: Backend
    builtins: dict[str, Builtin]
    source: str


def load_source(
    source: str,
    file: str = "<string>",
    *,
    backend: Backend | None = None,
    entry: str | None = None,
    read: Callable[[str], str] = read_source,
) -> Loaded:
    """Parse and check program text; ``read`` reads the files it imports (a sweep's worker: from its job)."""
    backend = backend if backend is not None else backends.create()
    builtins = registry(backend)
    try:
        program = check(link(parse(source, file), read), builtins, backend.poses(), entry)
    except RecursionError:
        raise too_deep(file) from None
    return Loaded(program, backend, builtins, source)


def load(path: str | Path, *, backend: Backend | None = None, entry: str | None = None) -> Loaded:
    """Read, parse and check a ``.rp`` file.

    Without a ``backend``: the simulator on the program's own cell file beside it, else the paper's cell --
    the choice ``rp run`` makes (:func:`rplang.backends.for_program`).
    """
    text = read_source(path)
    return load_source(text, str(path), backend=backend or backends.for_program(path), entry=entry)


def run(loaded: Loaded, executions: int = 1, **options: Unpack[SessionOptions]) -> Report:
    """Run a loaded program ``executions`` times on its backend, through a :class:`~rplang.session.Session`.

    The keywords are the session's (:class:`~rplang.session.SessionOptions`: ``out``, ``store``, ``tracer``,
    ...). A runtime error inside an execution is recorded in the report and the run goes on
    (``report.failed``), unless ``stop_on_error`` makes it raise.
    """
    from rplang.session import Session

    return Session(loaded.program, loaded.backend, loaded.builtins, **options).run(executions)
