"""The abstract syntax tree: frozen dataclasses, each with its :class:`Span`.

The parser builds these from lark's tree; the checker and the interpreter
walk them. Nothing here knows lark. Lists are tuples so that nodes are
hashable and cannot be changed behind the checker's back.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeAlias

from rplang.errors import Span

# ---- expressions -------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Number:
    value: float  # normalised to mm, deg or s where a unit was written
    unit: str | None
    span: Span


@dataclass(frozen=True, slots=True)
class String:
    value: str
    span: Span


@dataclass(frozen=True, slots=True)
class Bool:
    value: bool
    span: Span


@dataclass(frozen=True, slots=True)
class Here:
    """The robot's current pose."""

    span: Span


@dataclass(frozen=True, slots=True)
class Var:
    name: str
    span: Span


@dataclass(frozen=True, slots=True)
class Call:
    name: str
    args: tuple[Expr, ...]
    span: Span
    name_span: Span


@dataclass(frozen=True, slots=True)
class Field:
    name: str
    value: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class PoseLiteral:
    fields: tuple[Field, ...]
    span: Span


@dataclass(frozen=True, slots=True)
class Component:
    """``pose.x``: one component of a pose."""

    target: Expr
    name: str
    span: Span
    name_span: Span


@dataclass(frozen=True, slots=True)
class Unary:
    op: str  # "-" or "NOT"
    operand: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class Binary:
    op: str  # + - * / < <= > >= == != AND OR
    left: Expr
    right: Expr
    span: Span
    op_span: Span


@dataclass(frozen=True, slots=True)
class ListLiteral:
    """``[a, b, c]``: a list value; in a mapping row, the parser makes it a :class:`RowList`.

    An item may be a :class:`RowTuple` only in a mapping row: the checker refuses one elsewhere.
    """

    items: tuple[Expr | RowTuple, ...]
    span: Span


@dataclass(frozen=True, slots=True)
class Index:
    """``items[i]``: the i-th item of a list, counted from 1."""

    target: Expr
    index: Expr
    span: Span


Expr: TypeAlias = (
    Number | String | Bool | Here | Var | Call | PoseLiteral | Component | Unary | Binary | ListLiteral | Index
)

# ---- statements --------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Assign:
    name: str
    value: Expr
    span: Span
    name_span: Span


@dataclass(frozen=True, slots=True)
class Move:
    """``MOVE [LIN|PTP] target [UNTIL condition];`` — with a condition, a guarded motion."""

    kind: str  # "PTP" (default) or "LIN"
    target: Expr
    span: Span
    until: Expr | None = None


@dataclass(frozen=True, slots=True)
class If:
    condition: Expr
    then: tuple[Stmt, ...]
    otherwise: tuple[Stmt, ...] | None
    span: Span


@dataclass(frozen=True, slots=True)
class DoWhile:
    body: tuple[Stmt, ...]
    condition: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class While:
    condition: Expr
    body: tuple[Stmt, ...]
    span: Span


@dataclass(frozen=True, slots=True)
class For:
    var: str
    start: Expr
    stop: Expr
    step: Expr | None
    body: tuple[Stmt, ...]
    span: Span
    var_span: Span


@dataclass(frozen=True, slots=True)
class CallStmt:
    call: Call
    span: Span


@dataclass(frozen=True, slots=True)
class Return:
    value: Expr | None
    span: Span


@dataclass(frozen=True, slots=True)
class Wait:
    seconds: Expr
    span: Span


@dataclass(frozen=True, slots=True)
class Print:
    values: tuple[Expr, ...]
    span: Span


@dataclass(frozen=True, slots=True)
class Halt:
    span: Span


@dataclass(frozen=True, slots=True)
class ForIn:
    """``FOR item IN items { … }``: the body once per item of a list, in order."""

    var: str
    items: Expr
    body: tuple[Stmt, ...]
    span: Span
    var_span: Span


@dataclass(frozen=True, slots=True)
class Try:
    """``TRY { body } ON ERROR [KIND] { handler }``: a runtime error of the kind in ``body`` runs ``handler``."""

    body: tuple[Stmt, ...]
    kind: str | None  # upper-cased error kind, or None for every kind
    handler: tuple[Stmt, ...]
    span: Span
    kind_span: Span | None = None


@dataclass(frozen=True, slots=True)
class Retry:
    """``RETRY [limit];`` in a handler: run the TRY block again, at most ``limit`` times (default 3)."""

    limit: Expr | None
    span: Span


@dataclass(frozen=True, slots=True)
class Raise:
    """``RAISE "message";``: a runtime error of kind USER."""

    message: Expr
    span: Span


Stmt: TypeAlias = (
    Assign | Move | If | DoWhile | While | For | CallStmt | Return | Wait | Print | Halt | ForIn | Try | Retry | Raise
)
LOOPS = (DoWhile, While, For, ForIn)

# ---- declarations --------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Param:
    name: str
    span: Span


@dataclass(frozen=True, slots=True)
class Routine:
    """A PROGRAM, PROCEDURE or FUNCTION."""

    kind: str  # "PROGRAM", "PROCEDURE" or "FUNCTION"
    name: str
    params: tuple[Param, ...]
    body: tuple[Stmt, ...]
    span: Span
    name_span: Span


@dataclass(frozen=True, slots=True)
class Const:
    kind: str  # "CONST" or "POSE"
    name: str
    value: Expr
    span: Span
    name_span: Span


@dataclass(frozen=True, slots=True)
class RowList:
    """``[a, b, ...]`` in a mapping row."""

    items: tuple[RowValue, ...]
    span: Span


@dataclass(frozen=True, slots=True)
class RowTuple:
    """``(a, b, ...)`` in a mapping row."""

    items: tuple[RowValue, ...]
    span: Span


RowValue: TypeAlias = Expr | RowList | RowTuple


@dataclass(frozen=True, slots=True)
class MappingRow:
    key: str  # upper-cased
    values: tuple[RowValue, ...]
    span: Span
    key_span: Span


@dataclass(frozen=True, slots=True)
class Mapping:
    name: str
    rows: tuple[MappingRow, ...]
    span: Span
    name_span: Span


@dataclass(frozen=True, slots=True)
class Import:
    """``IMPORT "lib/search.rp";``: the path as written, relative to the importing file."""

    path: str
    span: Span
    path_span: Span


Decl: TypeAlias = Routine | Const | Mapping


@dataclass(frozen=True, slots=True)
class Module:
    """One parsed ``.rp`` file."""

    file: str
    decls: tuple[Decl, ...]
    imports: tuple[Import, ...] = ()

    def programs(self) -> list[Routine]:
        return [d for d in self.decls if isinstance(d, Routine) and d.kind == "PROGRAM"]
