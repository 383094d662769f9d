"""IMPORT: a program and the library files it imports, linked into one module before the check.

Design:

* ``IMPORT "lib/search.rp";`` names a file relative to the importing file
  (an absolute path as it is). Imports come first in a file (the grammar
  says so), and an imported file may import others, relative to itself.
* :func:`link` reads and parses the closure depth first, each file once
  however many files import it (a diamond is no cycle), and returns one
  :class:`~rplang.ast.Module`: every imported file's declarations but its
  PROGRAMs, in import order, then the importing file's own. Spans keep
  their own file, so the checker's and the interpreter's errors inside a
  library point into the library, and the checker (which sees one module)
  checks the closure once; a name declared twice across files is its
  "duplicate declaration", with both files' positions.
* A file that cannot be read is an error at the IMPORT's path; a cycle an
  error at the IMPORT that closes it, naming the IMPORT that began it: both
  are :class:`~rplang.errors.ProgramError` (exit 65). A library's syntax
  error or non-UTF-8 byte is the parser's, at its place in that file.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from rplang import ast
from rplang.errors import ProgramError, UsageError
from rplang.source import read_source

#: How deep imports may nest (a chain of files each importing the next).
MAX_IMPORT_DEPTH = 100


def import_path(importer: str, path: str) -> str:
    """Where ``IMPORT "path"`` in the file ``importer`` points: relative to its folder."""
    if os.path.isabs(path):
        return os.path.normpath(path)
    folder = os.path.dirname(importer) if not importer.startswith("<") else ""
    return os.path.normpath(os.path.join(folder, path))


def link(
    module: ast.Module, read: Callable[[str], str] = read_source, origins: dict[str, ast.Import] | None = None
) -> ast.Module:
    """``module`` with the declarations of every file it imports (not their PROGRAMs) before its own.

    ``origins`` (if given) receives, for each imported file, the importing file's own IMPORT that led to it
    (where an editor shows a library's errors).
    """
    if not module.imports:
        return module
    from rplang.parser import parse  # the parser imports lark: only a program with imports needs it here

    decls: list[ast.Decl] = []
    done: set[str] = {_key(module.file)}
    active: list[tuple[str, ast.Import | None]] = [(_key(module.file), None)]

    def visit(current: ast.Module) -> None:
        for imp in current.imports:
            file = import_path(current.file, imp.path)
            key = _key(file)
            keys = [k for k, _ in active]
            if key in keys:
                raise ProgramError(_cycle(imp, active[keys.index(key) + 1 :]), imp.path_span)
            if key in done:
                continue
            if len(active) > MAX_IMPORT_DEPTH:
                raise ProgramError(f"imports nested more than {MAX_IMPORT_DEPTH} files deep", imp.path_span)
            if imp.path == "" or file.endswith(".toml"):  # read_source's advice (--cell) is for the command line
                what = "an empty path" if imp.path == "" else "a cell file, not a program"
                raise ProgramError(f"cannot import '{imp.path}': {what} (IMPORT takes a .rp file)", imp.path_span)
            if os.path.exists(file) and not os.path.isfile(file) and not os.path.isdir(file):
                raise ProgramError(f"cannot import '{imp.path}': not a regular file (looked for {file})", imp.path_span)
            try:
                text = read(file)
            except UsageError as error:  # no such file, a folder: the mistake is the IMPORT's
                raise ProgramError(
                    f"cannot import '{imp.path}': {_reason(error.message, file)}", imp.path_span
                ) from None
            if origins is not None:
                origins[file] = active[1][1] if len(active) > 1 and active[1][1] is not None else imp
            imported = parse(text, file)
            done.add(key)
            active.append((key, imp))
            visit(imported)
            active.pop()
            decls.extend(d for d in imported.decls if not (isinstance(d, ast.Routine) and d.kind == "PROGRAM"))

    visit(module)
    return ast.Module(module.file, (*decls, *module.decls), module.imports)


def _cycle(closing: ast.Import, chain: list[tuple[str, ast.Import | None]]) -> str:
    """The message for ``closing``, which imports a file that ``chain`` (its imports since) is importing."""
    if not chain:
        return f"import cycle: '{closing.path}' is this file itself"
    imports = [imp for _, imp in chain if imp is not None]  # the start's IMPORT of the next file, and so on
    steps = "".join(f"'{imp.path}', which imports " for imp in imports)
    return (
        f"import cycle: '{closing.path}' imports {steps}'{closing.path}' here "
        f"(the cycle begins at {imports[0].path_span})"
    )


def _key(file: str) -> str:
    """One key per file, however it is reached."""
    return file if file.startswith("<") else str(Path(file).resolve())


def _reason(message: str, file: str) -> str:
    """The reader's message about ``file`` without the file's name, which the IMPORT shows."""
    return message.replace(f"cannot read '{file}': ", "").replace(f"'{file}' ", "the path ") + f" (looked for {file})"
