"""The abstract syntax tree: frozen records (dataclasses to :mod:`dataclasses`), each with its :class:`Span`.

The parser builds these from lark's tree; the checker and the interpreter
walk them. Nothing here knows lark. Lists are tuples so that nodes are
hashable and cannot be changed behind the checker's back.

The classes are :func:`rplang.records.record`'s, not ``@dataclass``'s: the
same ``==``, ``hash``, ``repr``, fields and frozenness, for a sixth of what
defining 37 dataclasses costs every ``rp`` start-up.
"""

from __future__ import annotations

from typing import TypeAlias

from rplang.errors import Span
from rplang.records import record


class Node:
    """What every node is: a frozen, slotted record (``==``, ``hash`` and ``repr`` over its fields, in order)."""

    __slots__ = ()


# ---- expressions -------------------------------------------------------------


@record(slots=True)
class Number(Node):
    value: float  # normalised to mm, deg or s where a unit was written
    unit: str | None
    span: Span


@record(slots=True)
class String(Node):
    value: str
    span: Span


@record(slots=True)
class Bool(Node):
    value: bool
    span: Span


@record(slots=True)
class Here(Node):
    """The robot's current pose."""

    span: Span


@record(slots=True)
class Var(Node):
    name: str
    span: Span


@record(slots=True)
class Call(Node):
    name: str
    args: tuple[Expr, ...]
    span: Span
    name_span: Span


@record(slots=True)
class Field(Node):
    name: str
    value: Expr
    span: Span


@record(slots=True)
class PoseLiteral(Node):
    fields: tuple[Field, ...]
    span: Span


@record(slots=True)
class Component(Node):
    """``pose.x``: one component of a pose."""

    target: Expr
    name: str
    span: Span
    name_span: Span


@record(slots=True)
class Unary(Node):
    op: str  # "-" or "NOT"
    operand: Expr
    span: Span


@record(slots=True)
class Binary(Node):
    op: str  # + - * / < <= > >= == != AND OR
    left: Expr
    right: Expr
    span: Span
    op_span: Span


@record(slots=True)
class ListLiteral(Node):
    """``[a, b, c]``: a list value; in a mapping row, the parser makes it a :class:`RowList`.

    An item may be a :class:`RowTuple` only in a mapping row: the checker refuses one elsewhere.
    """

    items: tuple[Expr | RowTuple, ...]
    span: Span


@record(slots=True)
class Index(Node):
    """``items[i]``: the i-th item of a list, counted from 1."""

    target: Expr
    index: Expr
    span: Span


Expr: TypeAlias = (
    Number | String | Bool | Here | Var | Call | PoseLiteral | Component | Unary | Binary | ListLiteral | Index
)

# ---- statements --------------------------------------------------------------


@record(slots=True)
class Assign(Node):
    name: str
    value: Expr
    span: Span
    name_span: Span


@record(slots=True)
class Move(Node):
    """``MOVE [LIN|PTP] target [UNTIL condition];`` — with a condition, a guarded motion."""

    kind: str  # "PTP" (default) or "LIN"
    target: Expr
    span: Span
    until: Expr | None = None


@record(slots=True)
class If(Node):
    condition: Expr
    then: tuple[Stmt, ...]
    otherwise: tuple[Stmt, ...] | None
    span: Span


@record(slots=True)
class DoWhile(Node):
    body: tuple[Stmt, ...]
    condition: Expr
    span: Span


@record(slots=True)
class While(Node):
    condition: Expr
    body: tuple[Stmt, ...]
    span: Span


@record(slots=True)
class For(Node):
    var: str
    start: Expr
    stop: Expr
    step: Expr | None
    body: tuple[Stmt, ...]
    span: Span
    var_span: Span


@record(slots=True)
class CallStmt(Node):
    call: Call
    span: Span


@record(slots=True)
class Return(Node):
    value: Expr | None
    span: Span


@record(slots=True)
class Wait(Node):
    seconds: Expr
    span: Span


@record(slots=True)
class Print(Node):
    values: tuple[Expr, ...]
    span: Span


@record(slots=True)
class Halt(Node):
    span: Span


@record(slots=True)
class ForIn(Node):
    """``FOR item IN items { … }``: the body once per item of a list, in order."""

    var: str
    items: Expr
    body: tuple[Stmt, ...]
    span: Span
    var_span: Span


@record(slots=True)
class Try(Node):
    """``TRY { body } ON ERROR [KIND] { handler }``: a runtime error of the kind in ``body`` runs ``handler``."""

    body: tuple[Stmt, ...]
    kind: str | None  # upper-cased error kind, or None for every kind
    handler: tuple[Stmt, ...]
    span: Span
    kind_span: Span | None = None


@record(slots=True)
class Retry(Node):
    """``RETRY [limit];`` in a handler: run the TRY block again, at most ``limit`` times (default 3)."""

    limit: Expr | None
    span: Span


@record(slots=True)
class Raise(Node):
    """``RAISE "message";``: a runtime error of kind USER; ``RAISE;`` (no message) in a handler: the error on."""

    message: Expr | None
    span: Span


Stmt: TypeAlias = (
    Assign | Move | If | DoWhile | While | For | CallStmt | Return | Wait | Print | Halt | ForIn | Try | Retry | Raise
)
LOOPS = (DoWhile, While, For, ForIn)

# ---- declarations --------------------------------------------------------------


@record(slots=True)
class Param(Node):
    name: str
    span: Span


@record(slots=True)
class Routine(Node):
    """A PROGRAM, PROCEDURE or FUNCTION."""

    kind: str  # "PROGRAM", "PROCEDURE" or "FUNCTION"
    name: str
    params: tuple[Param, ...]
    body: tuple[Stmt, ...]
    span: Span
    name_span: Span


@record(slots=True)
class Const(Node):
    kind: str  # "CONST" or "POSE"
    name: str
    value: Expr
    span: Span
    name_span: Span


@record(slots=True)
class RowList(Node):
    """``[a, b, ...]`` in a mapping row."""

    items: tuple[RowValue, ...]
    span: Span


@record(slots=True)
class RowTuple(Node):
    """``(a, b, ...)`` in a mapping row."""

    items: tuple[RowValue, ...]
    span: Span


RowValue: TypeAlias = Expr | RowList | RowTuple


@record(slots=True)
class MappingRow(Node):
    key: str  # upper-cased
    values: tuple[RowValue, ...]
    span: Span
    key_span: Span
    groups: tuple[int, ...] = ()  # where each value group after a comma starts (an n-D mapping's rows)


@record(slots=True)
class Mapping(Node):
    name: str
    rows: tuple[MappingRow, ...]
    span: Span
    name_span: Span


@record(slots=True)
class Import(Node):
    """``IMPORT "lib/search.rp";``: the path as written, relative to the importing file."""

    path: str
    span: Span
    path_span: Span


Decl: TypeAlias = Routine | Const | Mapping


@record(slots=True)
class Module(Node):
    """One parsed ``.rp`` file."""

    file: str
    decls: tuple[Decl, ...]
    imports: tuple[Import, ...] = ()

    def programs(self) -> list[Routine]:
        return [d for d in self.decls if isinstance(d, Routine) and d.kind == "PROGRAM"]
