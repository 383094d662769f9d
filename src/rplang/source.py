"""Reading program text: the size limit, and bytes that are not UTF-8.

A source is refused before it is lexed when it is larger than
:data:`MAX_SOURCE_BYTES` (10 MB): no robot program comes near it, and the
limit bounds the time and memory any input can cost the tools. A file that
is not UTF-8 is a bad program (exit 65) with the line and column of its
first bad byte, so an editor can jump there.
"""

from __future__ import annotations

from pathlib import Path

from rplang.errors import (
    ConfigError,
    NoSuchFile,
    ProgramError,
    ProgramIsADirectory,
    RpError,
    Span,
    UsageError,
    read_input,
)

#: The largest source accepted (bytes of UTF-8; characters for text given directly).
MAX_SOURCE_BYTES = 10_000_000


def too_large(size: int, file: str) -> ProgramError:
    """The error for a source of ``size`` bytes over the limit."""
    return ProgramError(
        f"the source is {size:,} bytes; the largest accepted is {MAX_SOURCE_BYTES:,} bytes",
        Span(file, 1, 1, 1, 2),
    )


def decode(data: bytes, file: str) -> str:
    """``data`` as text; not UTF-8 is a :class:`ProgramError` at the first bad byte."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        start = error.start
        line_start = data.rfind(b"\n", 0, start) + 1
        line = data.count(b"\n", 0, start) + 1
        column = len(data[line_start:start].decode("utf-8")) + 1  # the bytes before it on its line are valid
        span = Span(file, line, column, line, column + 1)
        raise ProgramError(
            f"not UTF-8 text: byte 0x{data[start]:02x} cannot start or continue a character", span
        ) from None


def read_text(path: str | Path, what: str = "") -> str:
    """The text of an input file that is not a program (a cell, robot or grid file, a report, a file to
    import): missing or a directory is :func:`~rplang.errors.read_input`'s usage error, unreadable a
    :class:`ConfigError` naming ``what`` it is, and not UTF-8 a ConfigError at its first bad byte (as a
    program's is). One wording and one exit code for every such file."""
    try:
        data = read_input(path, what)
    except OSError as error:
        raise ConfigError(f"{path}: cannot read the {what or 'file'}: {error.strerror or error}") from None
    try:
        return decode(data, str(path))
    except RpError as error:
        raise ConfigError(error.message, error.span) from None


def read_source(path: str | Path) -> str:
    """The text of a ``.rp`` file; a missing file is a usage error, a bad one a program error.

    A folder or a cell file given where a program belongs is a usage error that says what to give instead.
    """
    if str(path).endswith(".toml"):
        raise UsageError(
            f"'{path}' is a cell file, not a program: give the .rp file (a run or a check takes the cell with "
            f"--cell {path})"
        )
    try:
        with open(path, "rb") as handle:
            data = handle.read(MAX_SOURCE_BYTES + 1)
    except FileNotFoundError:
        raise NoSuchFile(path) from None
    except IsADirectoryError:
        raise ProgramIsADirectory(path) from None
    except OSError as error:
        raise UsageError(f"cannot read '{path}': {error}") from None
    if len(data) > MAX_SOURCE_BYTES:
        raise too_large(Path(path).stat().st_size, str(path))
    return decode(data, str(path))
