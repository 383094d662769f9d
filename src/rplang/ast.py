"""The abstract syntax tree: frozen dataclasses, each with its :class:`Span`.

The parser builds these from lark's tree; the checker and the interpreter
walk them. Nothing here knows lark. Lists are tuples so that nodes are
hashable and cannot be changed behind the checker's back.

Equality, hashing and ``repr`` are :class:`Node`'s, the same as a
dataclass's (the fields' tuple, in order), written once instead of being
generated for every class: that halves what importing this module costs,
which every ``rp`` start-up pays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, TypeAlias

from rplang.errors import Span


class Node:
    """What every node shares: a dataclass's ``==``, ``hash`` and ``repr`` over its fields, in order."""

    __slots__ = ()
    __match_args__: tuple[str, ...] = ()  # the fields, in order (each dataclass sets its own)

    def _values(self) -> tuple[Any, ...]:
        return tuple(getattr(self, name) for name in self.__match_args__)

    def __eq__(self, other: object) -> bool:
        if other.__class__ is self.__class__:
            assert isinstance(other, Node)
            return self._values() == other._values()
        return NotImplemented

    def __hash__(self) -> int:
        return hash(self._values())

    def __repr__(self) -> str:
        fields = ", ".join(f"{name}={getattr(self, name)!r}" for name in self.__match_args__)
        return f"{type(self).__qualname__}({fields})"


# ---- expressions -------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Number(Node):
    value: float  # normalised to mm, deg or s where a unit was written
    unit: str | None
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class String(Node):
    value: str
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Bool(Node):
    value: bool
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Here(Node):
    """The robot's current pose."""

    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Var(Node):
    name: str
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Call(Node):
    name: str
    args: tuple[Expr, ...]
    span: Span
    name_span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Field(Node):
    name: str
    value: Expr
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class PoseLiteral(Node):
    fields: tuple[Field, ...]
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Component(Node):
    """``pose.x``: one component of a pose."""

    target: Expr
    name: str
    span: Span
    name_span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Unary(Node):
    op: str  # "-" or "NOT"
    operand: Expr
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Binary(Node):
    op: str  # + - * / < <= > >= == != AND OR
    left: Expr
    right: Expr
    span: Span
    op_span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class ListLiteral(Node):
    """``[a, b, c]``: a list value; in a mapping row, the parser makes it a :class:`RowList`.

    An item may be a :class:`RowTuple` only in a mapping row: the checker refuses one elsewhere.
    """

    items: tuple[Expr | RowTuple, ...]
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Index(Node):
    """``items[i]``: the i-th item of a list, counted from 1."""

    target: Expr
    index: Expr
    span: Span


Expr: TypeAlias = (
    Number | String | Bool | Here | Var | Call | PoseLiteral | Component | Unary | Binary | ListLiteral | Index
)

# ---- statements --------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Assign(Node):
    name: str
    value: Expr
    span: Span
    name_span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Move(Node):
    """``MOVE [LIN|PTP] target [UNTIL condition];`` — with a condition, a guarded motion."""

    kind: str  # "PTP" (default) or "LIN"
    target: Expr
    span: Span
    until: Expr | None = None


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class If(Node):
    condition: Expr
    then: tuple[Stmt, ...]
    otherwise: tuple[Stmt, ...] | None
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class DoWhile(Node):
    body: tuple[Stmt, ...]
    condition: Expr
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class While(Node):
    condition: Expr
    body: tuple[Stmt, ...]
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class For(Node):
    var: str
    start: Expr
    stop: Expr
    step: Expr | None
    body: tuple[Stmt, ...]
    span: Span
    var_span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class CallStmt(Node):
    call: Call
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Return(Node):
    value: Expr | None
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Wait(Node):
    seconds: Expr
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Print(Node):
    values: tuple[Expr, ...]
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Halt(Node):
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class ForIn(Node):
    """``FOR item IN items { … }``: the body once per item of a list, in order."""

    var: str
    items: Expr
    body: tuple[Stmt, ...]
    span: Span
    var_span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Try(Node):
    """``TRY { body } ON ERROR [KIND] { handler }``: a runtime error of the kind in ``body`` runs ``handler``."""

    body: tuple[Stmt, ...]
    kind: str | None  # upper-cased error kind, or None for every kind
    handler: tuple[Stmt, ...]
    span: Span
    kind_span: Span | None = None


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Retry(Node):
    """``RETRY [limit];`` in a handler: run the TRY block again, at most ``limit`` times (default 3)."""

    limit: Expr | None
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Raise(Node):
    """``RAISE "message";``: a runtime error of kind USER; ``RAISE;`` (no message) in a handler: the error on."""

    message: Expr | None
    span: Span


Stmt: TypeAlias = (
    Assign | Move | If | DoWhile | While | For | CallStmt | Return | Wait | Print | Halt | ForIn | Try | Retry | Raise
)
LOOPS = (DoWhile, While, For, ForIn)

# ---- declarations --------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Param(Node):
    name: str
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Routine(Node):
    """A PROGRAM, PROCEDURE or FUNCTION."""

    kind: str  # "PROGRAM", "PROCEDURE" or "FUNCTION"
    name: str
    params: tuple[Param, ...]
    body: tuple[Stmt, ...]
    span: Span
    name_span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Const(Node):
    kind: str  # "CONST" or "POSE"
    name: str
    value: Expr
    span: Span
    name_span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class RowList(Node):
    """``[a, b, ...]`` in a mapping row."""

    items: tuple[RowValue, ...]
    span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class RowTuple(Node):
    """``(a, b, ...)`` in a mapping row."""

    items: tuple[RowValue, ...]
    span: Span


RowValue: TypeAlias = Expr | RowList | RowTuple


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class MappingRow(Node):
    key: str  # upper-cased
    values: tuple[RowValue, ...]
    span: Span
    key_span: Span
    groups: tuple[int, ...] = ()  # where each value group after a comma starts (an n-D mapping's rows)


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Mapping(Node):
    name: str
    rows: tuple[MappingRow, ...]
    span: Span
    name_span: Span


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Import(Node):
    """``IMPORT "lib/search.rp";``: the path as written, relative to the importing file."""

    path: str
    span: Span
    path_span: Span


Decl: TypeAlias = Routine | Const | Mapping


@dataclass(frozen=True, slots=True, eq=False, repr=False)
class Module(Node):
    """One parsed ``.rp`` file."""

    file: str
    decls: tuple[Decl, ...]
    imports: tuple[Import, ...] = ()

    def programs(self) -> list[Routine]:
        return [d for d in self.decls if isinstance(d, Routine) and d.kind == "PROGRAM"]
