"""Static checks, run before anything moves; every error is reported at once.

The checker resolves every name (with a "did you mean …?" suggestion), checks
arity, RETURN placement, assignments to constants, duplicate declarations,
mapping rows (against the engine's schema), and the types that are known
without running: ``MOVE 3;`` is an error here, not on the robot.

Scopes: CONST, POSE, MAPPING, PROCEDURE, FUNCTION and PROGRAM names are
global, as are the built-ins and the backend's sensors, actions and taught
poses. A routine's variables are its parameters and every name it assigns
(a variable exists from its first assignment, as in the paper); whether it
is assigned *before* a use is known only at run time.

The checker walks the AST as the interpreter does: tables keyed by node type
(one method per statement and per expression), not ``isinstance`` ladders.
Mapping declarations are checked in :mod:`rplang.mapping_checks`; the
wording shared with the interpreter is in :mod:`rplang.messages`; static
types are :class:`~rplang.values.StaticType`, the kinds of global names
:class:`Kind`.

The result is a :class:`Program`: the module plus what the interpreter needs
(the entry routine, the validated mapping specifications).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from rplang import ast, messages, units
from rplang.backends.base import Taught
from rplang.builtins import Builtin
from rplang.engine.spec import MappingSpec
from rplang.errors import ERROR_KINDS, CheckError, ErrorList, NameNotFound, NoProgram, NoSuchEntry, RpError, Span
from rplang.geometry import COMPONENTS, Pose
from rplang.mapping_checks import check_mapping
from rplang.reaching import ONLY_OWN, OWN, SET, Assigning, assigned, assignments, reaching
from rplang.records import record
from rplang.suggestions import Budget, NameIndex, Suggester, did_you_mean
from rplang.suggestions import suggest as suggest
from rplang.units import DIMENSIONS, component_dimension, dimension_name
from rplang.values import ANY, BOOL, LIST, MAPPING, NONE, NUMBER, POSE, STRING, StaticType

_ARITHMETIC = {"+", "-", "*", "/"}
_ORDERING = {"<", "<=", ">", ">="}


class Kind(StrEnum):
    """What a global name is."""

    CONST = "CONST"
    POSE = "POSE"
    MAPPING = "MAPPING"
    PROCEDURE = "PROCEDURE"
    FUNCTION = "FUNCTION"
    PROGRAM = "PROGRAM"
    BUILTIN = "BUILTIN"
    TAUGHT = "TAUGHT"


_ROUTINES = (Kind.PROCEDURE, Kind.FUNCTION, Kind.PROGRAM)
_CALLABLE = (Kind.PROCEDURE, Kind.FUNCTION, Kind.BUILTIN)


@dataclass
class Program:
    """A checked module, ready to run."""

    module: ast.Module
    entry: ast.Routine
    routines: dict[str, ast.Routine]
    constants: list[ast.Const]  # in declaration order
    mappings: dict[str, MappingSpec]
    taught_poses: dict[str, Taught] = field(default_factory=dict)  # a table of poses is a list
    runtime_units: bool = False  # dimensions the checker could not prove: values carry theirs (rplang.units)

    @property
    def file(self) -> str:
        return self.module.file


@record(slots=True)
class _Each:
    """What ``FOR name IN items`` assigns: an item of ``items``."""

    items: ast.Expr


#: What an assignment gives its name: a value, a FOR (its counter: a number in its bounds' dimension), an item.
_Assigned = ast.Expr | ast.For | StaticType | _Each


@record(slots=True)
class _Flow:
    """A routine's assignments, from one walk of its body (:func:`rplang.reaching.assignments`): the names they
    assign with where, what each gives its name, and id(read of a reassigned parameter) -> the values it may see."""

    names: tuple[tuple[str, Span], ...]
    values: tuple[tuple[str, _Assigned], ...]
    sees: dict[int, frozenset[str]]


@record(slots=True)
class _Global:
    kind: Kind
    type: StaticType
    span: Span | None


def _at(place: Span, beside: Span) -> str:
    """``at 3:19``: where a message about ``beside`` says something else is, as every position reads
    (FILE:LINE:COL), the file named only if it is another (``at lib.rp:3:19``). One wording for a first
    declaration and for the use that gave a parameter its dimension."""
    return f"at {place.line}:{place.column}" if place.file == beside.file else f"at {place}"


def check(
    module: ast.Module,
    builtins: Mapping[str, Builtin],
    taught_poses: Mapping[str, Taught] | None = None,
    entry: str | None = None,
) -> Program:
    """Check ``module``; raise :class:`ErrorList` with every error found."""
    return _Checker(module, builtins, dict(taught_poses or {})).run(entry)


class _Checker:
    def __init__(self, module: ast.Module, builtins: Mapping[str, Builtin], taught: dict[str, Taught]) -> None:
        self.module = module
        self.builtins = builtins
        self.taught = taught
        self.errors: list[RpError] = []  # CheckErrors, and a NoSuchEntry (the command line's)
        self.globals: dict[str, _Global] = {}
        self.routines: dict[str, ast.Routine] = {}
        self.constants: list[ast.Const] = []
        self.mappings: dict[str, MappingSpec] = {}
        self.order: dict[str, int] = {}  # each declared name's place among the (linked) declarations
        self.place: dict[int, int] = {}  # id(declaration) -> its place among them, a duplicate's too
        self.const_dims: dict[str, str] = {}  # the dimension of each CONST that has one (units.DIMENSIONS)
        self.const_items: dict[str, StaticType] = {}  # the item type of each CONST list whose items share one
        # dimensions across routines (see units): inferred in a first, quiet pass over every routine
        self.inferring = False  # during that pass
        # routine -> parameter -> (dim, its first use as one, that use as messages show it: "{z: d}")
        self.demands: dict[str, dict[str, tuple[str, Span, str]]] = {}
        self.returns: dict[str, set[str | None]] = {}  # FUNCTION -> the dimensions its RETURNs give
        self.func_dims: dict[str, str] = {}  # FUNCTION -> the one dimension every RETURN gives
        self.param_dims: dict[str, dict[str, str | None]] = {}  # routine -> parameter -> its dimension in the body
        self.arguments: list[tuple[str, int, ast.Expr, str]] = []  # calls passing a dimension: callee, index, arg
        self._flows: dict[int, _Flow] = {}  # id(routine) -> its flow, computed once for both passes
        self.runtime_units = False
        self.quiet = False  # while a routine's local types are inferred: no errors, no suggestions
        self.budget = Budget()  # the comparisons all did-you-mean searches of this check may spend
        self._callables: Suggester | None = None
        self._global_names: NameIndex | None = None

    def flow(self, routine: ast.Routine) -> _Flow:
        """``routine``'s assignments and what each read of a parameter it reassigns may see (:mod:`rplang.reaching`):
        walked once, though both passes check the routine."""
        flow = self._flows.get(id(routine))
        if flow is None:
            statements = tuple(assignments(routine.body))
            names = tuple(map(assigned, statements))
            values = tuple(map(_assigned_value, statements))
            flow = self._flows[id(routine)] = _Flow(names, values, reaching(routine, (name for name, _ in names)))
        return flow

    def unproven(self) -> None:
        """A dimensioned value goes where the checker cannot follow it: the run checks units (rplang.units)."""
        if not self.quiet:
            self.runtime_units = True

    def error(self, message: str, span: Span | None) -> None:
        if not self.quiet:
            self.errors.append(CheckError(message, span))

    def missing(self, message: str, span: Span | None) -> None:
        """A name that neither the program nor the backend declares."""
        if not self.quiet:
            self.errors.append(NameNotFound(message, span))

    # what rplang.mapping_checks asks of the program
    def kind_of(self, name: str) -> str | None:
        g = self.globals.get(name)
        return g.kind if g is not None else None

    def poses(self) -> list[str]:
        return [n for n, g in self.globals.items() if g.kind in (Kind.POSE, Kind.TAUGHT) and g.type == POSE]

    def sensors(self) -> list[str]:
        return [n for n, b in self.builtins.items() if b.sensor]

    def constant(self, name: str) -> float | bool | str | None:
        g = self.globals.get(name)
        if g is None or g.kind != Kind.CONST:
            return None
        decl = next((c for c in self.constants if c.name == name), None)
        return _fold(decl.value, self.constant) if decl is not None else None

    def dimension(self, value: ast.RowValue) -> tuple[str | None, str]:
        """A mapping row's literal or CONST name: its dimension (None: a bare number) and how a message shows it."""
        if isinstance(value, ast.Number):
            return (DIMENSIONS.get(value.unit) if value.unit else None), _show_number(value)
        if isinstance(value, ast.Var):
            return self.const_dims.get(value.name), f"'{value.name}'"
        return None, ""

    def suggest_callable(self, name: str) -> str:
        if self._callables is None:
            names = (n for n, g in self.globals.items() if g.kind in _CALLABLE)
            self._callables = Suggester(names, budget=self.budget)
        return self._callables(name)

    def global_names(self) -> NameIndex:
        """Every global name, indexed once for the did-you-mean of every scope."""
        if self._global_names is None:
            self._global_names = NameIndex(self.globals)
        return self._global_names

    # ---- top level
    def run(self, entry: str | None) -> Program:
        for name, b in self.builtins.items():
            self.globals[name] = _Global(Kind.BUILTIN, StaticType(b.returns), None)
        for name, taught in self.taught.items():
            self.globals[name] = _Global(Kind.TAUGHT, POSE if isinstance(taught, Pose) else LIST, None)
        self._declare()
        for decl in self.module.decls:
            if isinstance(decl, ast.Const):
                self._check_const(decl)
        self._infer_dimensions()
        for decl in self.module.decls:
            if isinstance(decl, ast.Mapping):
                spec = check_mapping(decl, self)
                if spec is not None:
                    self.mappings[decl.name] = spec
            elif isinstance(decl, ast.Routine):
                _RoutineChecker(self, decl).run()
        self._check_arguments()
        chosen = self._entry(entry)
        if self.errors:
            raise ErrorList(self._in_files_order())
        assert chosen is not None
        return Program(
            self.module, chosen, self.routines, self.constants, self.mappings, self.taught, self.runtime_units
        )

    def _in_files_order(self) -> list[RpError]:
        """The errors, file by file in the order the files were read (each library before the file that imports
        it, the program's own last), as :class:`ErrorList` keeps them; the order found within a file."""
        read = dict.fromkeys([*(d.span.file for d in self.module.decls), self.module.file])
        rank = {file: number for number, file in enumerate(read)}
        return sorted(self.errors, key=lambda e: rank.get(e.span.file, len(rank)) if e.span else -1)

    def _infer_dimensions(self) -> None:
        """The quiet first pass: each parameter's dimension from its first use as one, each FUNCTION's from its
        RETURNs (all that give one agree)."""
        routines = [
            d
            for d in self.module.decls
            if isinstance(d, ast.Routine) and self.routines.get(d.name) is d and (d.params or d.kind == "FUNCTION")
        ]
        if not routines:
            return
        self.quiet = self.inferring = True
        try:
            for routine in routines:
                _RoutineChecker(self, routine).run()
        finally:
            self.quiet = self.inferring = False
        for name, dims in self.returns.items():
            known = dims - {None}
            if len(known) == 1:
                self.func_dims[name] = known.pop()  # type: ignore[assignment]

    def _check_arguments(self) -> None:
        """A call passing a dimension to a parameter used as another is an error at the argument; one passing it
        to a parameter whose body does not follow it leaves the check to the run."""
        for callee, i, arg, got in self.arguments:
            param = self.routines[callee].params[i].name
            want = self.demands.get(callee, {}).get(param)
            if want is not None and want[0] != got:
                where = f"{_at(want[1], arg.span)}: {want[2]}"
                self.error(
                    f"argument {i + 1} of '{callee}': {units.is_(got, _show_operand(arg))}, but '{callee}' uses "
                    f"its parameter '{param}' as {dimension_name(want[0])} ({where})",
                    arg.span,
                )
            elif self.param_dims.get(callee, {}).get(param) != got:
                self.unproven()

    def _declare(self) -> None:
        for place, decl in enumerate(self.module.decls):
            self.place[id(decl)] = place
            kind = Kind(decl.kind) if isinstance(decl, ast.Routine | ast.Const) else Kind.MAPPING
            previous = self.globals.get(decl.name)
            if previous is not None:
                if previous.span is None:
                    what = "a taught pose of the cell" if previous.kind == Kind.TAUGHT else "a built-in"
                    self.error(f"'{decl.name}' is already {what}; choose another name", decl.name_span)
                else:
                    where = _at(previous.span, decl.name_span)
                    self.error(f"duplicate declaration of '{decl.name}' (first declared {where})", decl.name_span)
                continue
            self.order[decl.name] = place
            type_ = {Kind.POSE: POSE, Kind.MAPPING: MAPPING, Kind.FUNCTION: ANY}.get(kind, NONE)
            self.globals[decl.name] = _Global(kind, type_, decl.name_span)
            if isinstance(decl, ast.Routine):
                self.routines[decl.name] = decl

    def _entry(self, entry: str | None) -> ast.Routine | None:
        programs = self.module.programs()
        if entry is not None:
            for p in programs:
                if p.name == entry:
                    return p
            names = [p.name for p in programs]
            listed = f"; its programs: {', '.join(names)}" if names else "; it declares none (a library)"
            self.errors.append(
                NoSuchEntry(f"no PROGRAM named '{entry}' in {self.module.file}{_nearest(entry, names)}{listed}")
            )
            return None
        if not programs:  # a library: rp check takes it as checked (NoProgram), rp run refuses it
            self.errors.append(
                NoProgram(
                    "no PROGRAM in this file: nothing to run (a library runs in a program that IMPORTs it; "
                    "`rp check` checks it alone)",
                    Span(self.module.file, 1, 1, 1, 1),
                )
            )
            return None
        return programs[0]

    # ---- CONST and POSE
    def _check_const(self, decl: ast.Const) -> None:
        scope = _ConstScope(self, decl)
        type_ = scope.type_of(decl.value)
        if decl.kind == "POSE" and type_ not in (POSE, ANY):
            hint = f" (a list of poses is a CONST: CONST {decl.name} = [...];)" if type_ == LIST else ""
            self.error(
                f"POSE '{decl.name}' needs a pose such as {{x: 600, z: 150}}, got a {type_}{hint}", decl.value.span
            )
        elif decl.kind == "CONST":
            self.globals[decl.name] = _Global(Kind.CONST, type_, decl.name_span)
            dim = scope.dim(decl.value)
            if dim is not None:
                self.const_dims[decl.name] = dim
            if id(decl.value) in scope.items:
                self.const_items[decl.name] = scope.items[id(decl.value)]
        self.constants.append(decl)


# ---- expressions and statements -----------------------------------------------------


class _Scope:
    """Name resolution and static types of expressions, shared by routines and constants.

    Expressions are typed through :attr:`_types`, a table keyed by node type
    as the interpreter's ``_eval`` is.
    """

    def __init__(self, checker: _Checker) -> None:
        self.c = checker
        self._names: Suggester | None = None
        self.dims: dict[int, str] = {}  # id(expression) -> its dimension, where it has one (units.DIMENSIONS)
        self.items: dict[int, StaticType] = {}  # id(list expression) -> the type all its items have, where known
        self._types: dict[type, Callable[[Any], StaticType]] = {
            ast.Number: self._number,
            ast.String: lambda node: STRING,
            ast.Bool: lambda node: BOOL,
            ast.Here: lambda node: POSE,
            ast.Var: self.lookup_var,
            ast.Call: lambda node: self.call(node, value_needed=True),
            ast.PoseLiteral: self._pose_literal,
            ast.Component: self._component,
            ast.Unary: self._unary,
            ast.Binary: self.binary,
            ast.ListLiteral: self._list,
            ast.Index: self._index,
        }

    def local_names(self) -> set[str]:
        return set()

    def local(self, node: ast.Var) -> StaticType:
        """A local variable's static type (and its dimension, recorded)."""
        return ANY

    def dim(self, node: ast.Expr) -> str | None:
        """The dimension of a typed expression: "length", "angle", "time", or None (bare, or not known)."""
        return self.dims.get(id(node))

    def _set_dim(self, node: ast.Expr, dim: str | None) -> None:
        if dim is not None:
            self.dims[id(node)] = dim
        else:  # a pass of the local inference may have given it one
            self.dims.pop(id(node), None)

    def _set_items(self, node: ast.Expr, item: StaticType | None) -> None:
        if item is not None and item != ANY:
            self.items[id(node)] = item
        else:
            self.items.pop(id(node), None)

    def item_type(self, node: ast.Expr) -> StaticType:
        """The type every item of a typed list expression has (ANY: not known)."""
        return self.items.get(id(node), ANY)

    def suggest_name(self, name: str) -> str:
        """Did-you-mean among this scope's locals and the globals (indexed once per scope)."""
        if self._names is None:
            self._names = Suggester(self.local_names(), self.c.global_names(), budget=self.c.budget)
        return self._names(name)

    def lookup_var(self, node: ast.Var) -> StaticType:
        if node.name in self.local_names():
            return self.local(node)
        g = self.c.globals.get(node.name)
        if g is None:
            if self.c.quiet:
                return ANY
            self.c.missing(f"undefined name '{node.name}'{self.suggest_name(node.name)}", node.span)
            return ANY
        if g.kind in (*_ROUTINES, Kind.BUILTIN):
            what = "built-in" if g.kind == Kind.BUILTIN else g.kind.lower()
            self.c.error(f"'{node.name}' is a {what}: call it as {node.name}(...)", node.span)
            return ANY
        self._set_dim(node, self.c.const_dims.get(node.name))
        self._set_items(node, POSE if g.kind == Kind.TAUGHT and g.type == LIST else self.c.const_items.get(node.name))
        return g.type

    def type_of(self, node: ast.Expr) -> StaticType:
        return self._types[type(node)](node)

    def _number(self, node: ast.Number) -> StaticType:
        if not math.isfinite(node.value):  # 1e309, or 1e306 m in mm: float() gave infinity
            self.c.error(messages.not_finite("this number"), node.span)
        if node.unit is not None:
            self._set_dim(node, DIMENSIONS[node.unit])
        return NUMBER

    def _no_component(self, name: str, span: Span) -> None:
        self.c.error(
            f"{messages.no_component(name)}{suggest(name, COMPONENTS)}; {messages.COMPONENT_LIST}",
            span,
        )

    def _pose_literal(self, node: ast.PoseLiteral) -> StaticType:
        seen: set[str] = set()
        for f in node.fields:
            if f.name not in COMPONENTS:
                self._no_component(f.name, f.span)
            elif f.name in seen:
                self.c.error(f"component '{f.name}' given twice", f.span)
            seen.add(f.name)
            self.expect(f.value, NUMBER, f"component {f.name}")
            if f.name in COMPONENTS:
                self._component_dim(f)
        return POSE

    def _component_dim(self, f: ast.Field) -> None:
        """``{x: 30 deg}``: a component's value in the other dimension (or a duration) is refused."""
        want, got = component_dimension(f.name), self.dim(f.value)
        if got is None:
            self.demand(f.value, want, f)
        elif got != want:
            self.c.error(units.wrong_component(f.name, got, _show_operand(f.value), self.origin(f.value)), f.value.span)

    def _list(self, node: ast.ListLiteral) -> StaticType:
        kinds: set[StaticType] = set()
        for item in node.items:
            if isinstance(item, ast.RowTuple):
                self.c.error("a tuple (a, b) belongs in a mapping row; a list's items are values", item.span)
            else:
                kinds.add(self.type_of(item))
                if self.dim(item) is not None:  # a list's items are not followed: the run checks them (units)
                    self.c.unproven()
        self._set_items(node, kinds.pop() if len(kinds) == 1 else None)
        return LIST

    def _index(self, node: ast.Index) -> StaticType:
        self.expect(node.target, LIST, "'[…]'")
        self.expect(node.index, NUMBER, "a list index")
        if isinstance(node.index, ast.Number) and (not node.index.value.is_integer() or node.index.value < 1):
            self.c.error(f"a list index is a whole number from 1, got {node.index.value:g}", node.index.span)
        return self.item_type(node.target)

    def _component(self, node: ast.Component) -> StaticType:
        self.expect(node.target, POSE, f"'.{node.name}'")
        if node.name not in COMPONENTS:
            self._no_component(node.name, node.name_span)
        else:
            self._set_dim(node, component_dimension(node.name))
        return NUMBER

    def _unary(self, node: ast.Unary) -> StaticType:
        if node.op == "NOT":
            self.expect(node.operand, BOOL, "NOT")
            return BOOL
        t = self.type_of(node.operand)
        if t not in (NUMBER, POSE, ANY):
            self.c.error(messages.cannot_negate(t), node.span)
        self._set_dim(node, self.dim(node.operand))
        return t

    def binary(self, node: ast.Binary) -> StaticType:
        if node.op in ("AND", "OR"):
            self.expect(node.left, BOOL, node.op)
            self.expect(node.right, BOOL, node.op)
            return BOOL
        left, right = self.type_of(node.left), self.type_of(node.right)
        self._binary_dim(node)
        if ANY in (left, right):
            return ANY if node.op in _ARITHMETIC else BOOL
        if node.op in _ARITHMETIC:
            if left == right == NUMBER:
                return NUMBER
            if left == right == POSE and node.op in ("+", "-"):
                return POSE
            if {left, right} == {POSE, NUMBER} and node.op in ("+", "-"):
                number = node.right if left == POSE else node.left
                message = messages.pose_and_number(node.op, _show_number(number), self.dim(number))
                self.c.error(message, number.span)
                return ANY
            if node.op == "+" and STRING in (left, right):
                return STRING
            self.c.error(messages.cannot_apply(node.op, left, right), node.op_span)
            return ANY
        if node.op in _ORDERING:
            if not left == right == NUMBER:
                self.c.error(f"'{node.op}' compares numbers, not a {left} and a {right}", node.op_span)
            return BOOL
        if left != right:
            self.c.error(f"'{node.op}' compares a {left} with a {right}: they are never equal", node.op_span)
        return BOOL

    def _binary_dim(self, node: ast.Binary) -> None:
        """The dimension of ``a op b``; adding or comparing a length and an angle (or a duration) is an error."""
        a, b = self.dim(node.left), self.dim(node.right)
        if units.clash(node.op, a, b):
            assert a is not None and b is not None
            origins = (self.origin(node.left), self.origin(node.right))
            message = units.mixed(node.op, a, _show_operand(node.left), b, _show_operand(node.right), origins)
            self.c.error(message, node.right.span)
            self._set_dim(node, None)
            return
        if node.op not in ("*", "/"):
            if a is None and b is not None:
                self.demand(node.left, b, node)
            elif b is None and a is not None:
                self.demand(node.right, a, node)
        self._set_dim(node, units.result_dim(node.op, a, b))

    def demand(self, node: ast.Expr, dim: str, use: ast.Field | ast.Binary | ast.Wait) -> None:
        """``node`` stands where ``dim`` is meant (in ``use``): a parameter read there takes it (_RoutineChecker)."""

    def operand(self, node: ast.Expr) -> tuple[str, str]:
        """How a unit message shows ``node``, and where its dimension came from (:mod:`rplang.units`)."""
        return _show_operand(node), self.origin(node)

    def origin(self, node: ast.Expr) -> str:
        """Where the dimension of ``node`` came from, if it is a parameter or computed from parameters
        (``at 3:19: {z: d}``; only a routine has parameters: :class:`_RoutineChecker`), else ""."""
        return ""

    def expect(self, node: ast.Expr, wanted: StaticType, what: str) -> None:
        t = self.type_of(node)
        if t not in (wanted, ANY):
            self.c.error(messages.needs(what, wanted, t), node.span)

    def call(self, node: ast.Call, value_needed: bool) -> StaticType:
        g = self.c.globals.get(node.name)
        args = [self.type_of(a) for a in node.args]
        if g is not None and g.kind == Kind.BUILTIN:
            dims = [self.dim(a) for a in node.args]
            result, wrong = units.call_dim(node.name, dims, lambda i: self.operand(node.args[i]))
            if wrong is not None:
                self.c.error(wrong[1], node.args[wrong[0]].span)
            self._set_dim(node, result)
            self._builtin_units(node, args)
        elif g is not None and g.kind == Kind.FUNCTION:
            self._set_dim(node, self.c.func_dims.get(node.name))
        if g is not None and g.kind in (Kind.PROCEDURE, Kind.FUNCTION) and not self.c.quiet:
            for i, arg in enumerate(node.args[: len(self.c.routines[node.name].params)]):
                got = self.dim(arg)
                if got is not None:
                    self.c.arguments.append((node.name, i, arg, got))
        if g is None or g.kind not in (*_CALLABLE, Kind.PROGRAM):
            if self.c.quiet:
                return ANY
            if g is None:  # perhaps a sensor or action of another cell
                self.c.missing(
                    f"undefined procedure or function '{node.name}'{self.c.suggest_callable(node.name)}",
                    node.name_span,
                )
            else:
                self.c.error(f"'{node.name}' is a {g.kind}, not something to call", node.name_span)
            return ANY
        if g.kind == Kind.PROGRAM:
            self.c.error(
                f"'{node.name}' is a PROGRAM (an entry point) and cannot be called; make it a PROCEDURE", node.name_span
            )
            return ANY
        if g.kind == Kind.BUILTIN:
            b = self.c.builtins[node.name]
            self._arity(node, b.min_args, b.max_args)
            for i, (t, want) in enumerate(zip(args, b.params, strict=False)):
                if want != ANY and t not in (want, ANY):
                    self.c.error(messages.argument_type(i + 1, node.name, want, t), node.args[i].span)
            returns = StaticType(b.returns)
        else:
            routine = self.c.routines[node.name]
            n = len(routine.params)
            self._arity(node, n, n)
            returns = ANY if g.kind == Kind.FUNCTION else NONE
        if value_needed and returns == NONE:
            what = "procedure" if g.kind == Kind.PROCEDURE else "built-in"
            self.c.error(f"{what} '{node.name}' returns no value", node.span)
            return ANY
        return returns

    def _builtin_units(self, node: ast.Call, args: list[StaticType]) -> None:
        """``append(items, x)``: its items' type; a dimension put in a list is the run's to check (units)."""
        if node.name == "append" and len(args) == 2:
            if self.dim(node.args[1]) is not None:
                self.c.unproven()
            item = self.item_type(node.args[0])
            self._set_items(node, item if item == args[1] else None)

    def _arity(self, node: ast.Call, low: int, high: int) -> None:
        n = len(node.args)
        if low <= n <= high:
            return
        want = str(low) if low == high else f"{low} to {high}"
        plural, verb = "s" if high != 1 else "", "was" if n == 1 else "were"
        self.c.error(f"'{node.name}' takes {want} argument{plural}, but {n} {verb} given", node.span)


class _ConstScope(_Scope):
    """CONST and POSE values may use only earlier constants and literals."""

    def __init__(self, checker: _Checker, decl: ast.Const) -> None:
        super().__init__(checker)
        self.decl = decl
        self._types[ast.Here] = self._types[ast.Call] = self._not_constant

    def lookup_var(self, node: ast.Var) -> StaticType:
        g = self.c.globals.get(node.name)
        if (
            g is not None
            and g.kind in (Kind.CONST, Kind.POSE)
            and self.c.order.get(node.name, -1) >= self.c.place[id(self.decl)]
        ):
            self.c.error(f"'{node.name}' is used before its declaration", node.span)
            return ANY
        if g is not None and g.kind == Kind.MAPPING:
            self.c.error(f"a {self.decl.kind} cannot hold a mapping", node.span)
            return ANY
        return super().lookup_var(node)

    def _not_constant(self, node: ast.Here | ast.Call) -> StaticType:
        self.c.error(f"a {self.decl.kind} value must be known before the program runs", node.span)
        return ANY


class _RoutineChecker(_Scope):
    """One routine's statements, walked through :attr:`_stmts`, a table keyed by statement type."""

    def __init__(self, checker: _Checker, routine: ast.Routine) -> None:
        super().__init__(checker)
        self.routine = routine
        self.locals: set[str] = set()
        self._stmts: dict[type, Callable[[Any], object]] = {  # what a statement's check returns is unused
            ast.Assign: self._assign,
            ast.Move: self._move,
            ast.If: self._if,
            ast.DoWhile: self._loop,
            ast.While: self._loop,
            ast.For: self._for,
            ast.CallStmt: lambda node: self.call(node.call, value_needed=False),
            ast.Return: self._return,
            ast.Wait: self._wait,
            ast.Print: self._print,
            ast.Halt: lambda node: None,
            ast.ForIn: self._for_in,
            ast.Try: self._try,
            ast.Retry: self._retry,
            ast.Raise: self._raise,
        }
        self.handlers = 0  # how many ON ERROR blocks enclose the statement being checked
        self.local_types: dict[str, StaticType] = {}  # locals whose every assignment has this one type
        self.local_dims: dict[str, str] = {}  # locals whose every assignment has this one dimension (parameters too)
        self.own_dims: dict[str, str] = {}  # parameters -> the dimension of their first use (the caller's value)
        self.sees: dict[int, frozenset[str]] = {}  # id(read of a reassigned parameter) -> the values it may see
        self.local_items: dict[str, StaticType] = {}  # list locals whose every assignment has this item type
        self.params = {p.name for p in routine.params}

    def local_names(self) -> set[str]:
        return self.locals

    def run(self) -> None:
        seen: set[str] = set()
        for p in self.routine.params:
            if p.name in seen:
                self.c.error(f"parameter '{p.name}' appears twice", p.span)
            seen.add(p.name)
            self._declare_local(p.name, p.span, "parameter")
        flow = self.c.flow(self.routine)
        self.sees = flow.sees
        for name, span in flow.names:
            self._declare_local(name, span, "variable")
        self._infer()
        if not self.c.inferring:
            self.c.param_dims[self.routine.name] = {p: self.own_dims.get(p) for p in self.params}
        self.block(self.routine.body)

    def demand(self, node: ast.Expr, dim: str, use: ast.Field | ast.Binary | ast.Wait) -> None:
        """A parameter's first use as a length, an angle or a duration gives it that dimension (the first pass);
        a use that sees only a value the routine assigned to it does not (:mod:`rplang.reaching`)."""
        if self.c.inferring and isinstance(node, ast.Var) and node.name in self.params and OWN in self._sees(node):
            demands = self.c.demands.setdefault(self.routine.name, {})
            first = demands.get(node.name)  # the first in the text: the pass meets assigned values before the body
            if first is None or (node.span.line, node.span.column) < (first[1].line, first[1].column):
                demands[node.name] = (dim, node.span, _code(use))

    def _sees(self, node: ast.Var) -> frozenset[str]:
        """The values of its parameter a read may see: the caller's (OWN), one the routine assigned (SET)."""
        return self.sees.get(id(node), ONLY_OWN)

    def _param_dim(self, node: ast.Var) -> str | None:
        """A parameter read's dimension: its first use's for the caller's value, its assignments' for theirs
        (None for a read no path reaches: nothing to judge)."""
        sees = self._sees(node)
        if not sees:
            return None
        dims = {self.own_dims.get(node.name) if seen == OWN else self.local_dims.get(node.name) for seen in sees}
        if len(dims) == 1:
            return dims.pop()
        self.c.unproven()  # the caller's value and an assigned one differ here: the run checks units
        return None

    def origin(self, node: ast.Expr) -> str:
        """A parameter read's ``at 3:19: {z: d}``; an expression's, for each parameter that is one of its
        operands (``as 't' is, at 2:8: WAIT t``, or ``'t' is a duration, …`` where the expression's dimension
        is another): a message about a dimension says where a parameter's came from, however it is computed with.
        A parameter only passed to a call, or indexed, or whose component is taken, gives the value no dimension:
        it is not named (:func:`_operands`)."""
        if isinstance(node, ast.Var):
            return self._first_use(node)
        dim, said = self.dim(node), {}
        for read in _operands(node):
            if read.name not in said and (first := self._first_use(read)):
                had = self.dim(read)
                if had is not None:
                    said[read.name] = (
                        f"as '{read.name}' is, {first}"
                        if had == dim
                        else f"'{read.name}' is {dimension_name(had)}, {first}"
                    )
        return "; ".join(said.values())

    def _first_use(self, node: ast.Var) -> str:
        """``at 3:19: {z: d}``: the use that gave the parameter ``node`` reads its dimension, if it reads the
        caller's value; else ""."""
        if node.name in self.params and SET not in self._sees(node):
            first = self.c.demands.get(self.routine.name, {}).get(node.name)
            if first is not None:
                return f"{_at(first[1], node.span)}: {first[2]}"
        return ""

    def _assign(self, node: ast.Assign) -> None:
        self.type_of(node.value)
        got = self.dim(node.value)
        if got is not None and self.local_dims.get(node.name) != got:  # another assignment gives another one
            self.c.unproven()

    def _assigned_types(
        self, assigns: list[tuple[str, _Assigned]]
    ) -> Iterator[tuple[str, StaticType, str | None, StaticType | None]]:
        """Each assignment's (name, type, dimension, item type)."""
        for name, value in assigns:
            if isinstance(value, StaticType):
                yield name, value, None, None
            elif isinstance(value, ast.For):  # the counter: a number in its bounds' dimension
                yield name, NUMBER, self._counter_dim(value), None
            elif isinstance(value, _Each):  # FOR name IN items: the items' type
                self.type_of(value.items)
                yield name, self.item_type(value.items), None, None
            else:
                yield name, self.type_of(value), self.dim(value), self.items.get(id(value))

    def local(self, node: ast.Var) -> StaticType:
        self._set_dim(node, self._param_dim(node) if node.name in self.params else self.local_dims.get(node.name))
        self._set_items(node, self.local_items.get(node.name))
        return self.local_types.get(node.name, ANY)

    def _infer(self) -> None:
        """The static type, dimension and item type of each local that every assignment gives the same one.

        Optimistic, then checked: first passes take the types the assignments give with what is known so far
        (a value that reads a local not yet known gives no information; each pass may know more, as a FOR … IN
        item's type once its list's is), and each later pass keeps only the locals whose every assignment still
        gives their type assuming the others': the greatest consistent set, so a loop's ``k = k + 1`` keeps k a
        number. A parameter's own value has its first use's dimension (the first, quiet pass over every routine:
        :meth:`demand`), a value assigned to it its assignments' (:meth:`_param_dim`); its type stays unknown.
        """
        assigns = [a for a in self.c.flow(self.routine).values if a[0] in self.locals]
        if not self.c.inferring:
            self.own_dims = {p: d for p, (d, _, _) in self.c.demands.get(self.routine.name, {}).items()}
        if not assigns:
            return
        was = self.c.quiet
        self.c.quiet = True
        try:
            for _ in range(len(assigns) + 1):
                before = (self.local_types, self.local_dims, self.local_items)
                self._gather(assigns)
                if (self.local_types, self.local_dims, self.local_items) == before:
                    break
            for _ in range(len(assigns) + 1):
                changed = False
                for name, t, d, item in self._assigned_types(assigns):
                    for table, got in ((self.local_types, t), (self.local_dims, d), (self.local_items, item)):
                        if name in table and got != table[name]:
                            del table[name]
                            changed = True
                if not changed:
                    break
        finally:
            self.c.quiet = was
            self.dims.clear()
            self.items.clear()

    def _gather(self, assigns: list[tuple[str, _Assigned]]) -> None:
        """One optimistic pass of :meth:`_infer`: the one type (dimension, item type) each local's assignments give."""
        types: dict[str, set[StaticType]] = {}
        dims: dict[str, set[str | None]] = {}
        items: dict[str, set[StaticType | None]] = {}
        for name, t, d, item in self._assigned_types(assigns):
            types.setdefault(name, set()).add(t)
            dims.setdefault(name, set()).add(d)
            items.setdefault(name, set()).add(item)
        known = {n: t - {ANY} for n, t in types.items()}
        self.local_types = {n: t.pop() for n, t in known.items() if len(t) == 1 and n not in self.params}
        measured = {n: {x for x in d if x is not None} for n, d in dims.items()}
        self.local_dims = {n: d.pop() for n, d in measured.items() if len(d) == 1}
        listed = {n: i - {None, ANY} for n, i in items.items()}
        self.local_items = {n: i.pop() for n, i in listed.items() if len(i) == 1 and n not in self.params}  # type: ignore[misc]

    def _declare_local(self, name: str, span: Span, what: str) -> None:
        g = self.c.globals.get(name)
        if g is not None:
            kind = "built-in" if g.kind == Kind.BUILTIN else g.kind
            self.c.error(
                f"cannot assign to {kind} '{name}'"
                if what == "variable"
                else f"parameter '{name}' shadows the {kind} '{name}'",
                span,
            )
            return
        self.locals.add(name)

    def block(self, body: tuple[ast.Stmt, ...]) -> None:
        for stmt in body:
            self._stmts[type(stmt)](stmt)

    def _move(self, node: ast.Move) -> None:
        self.expect(node.target, POSE, "MOVE")
        if node.until is not None:
            self.expect(node.until, BOOL, "UNTIL")

    def _if(self, node: ast.If) -> None:
        self.expect(node.condition, BOOL, "IF")
        self.block(node.then)
        if node.otherwise is not None:
            self.block(node.otherwise)

    def _loop(self, node: ast.DoWhile | ast.While) -> None:
        self.block(node.body)
        self.expect(node.condition, BOOL, "WHILE")

    def _for(self, node: ast.For) -> None:
        self.expect(node.start, NUMBER, "FOR")
        self.expect(node.stop, NUMBER, "TO")
        if node.step is not None:
            self.expect(node.step, NUMBER, "STEP")
            if isinstance(node.step, ast.Number) and node.step.value == 0:
                self.c.error(messages.STEP_ZERO, node.step.span)
        self._counter_dim(node, report=True)
        self.block(node.body)

    def _counter_dim(self, node: ast.For, report: bool = False) -> str | None:
        """A FOR counter's dimension: its bounds' (and step's), which must agree where they have one."""
        bounds = [b for b in (node.start, node.stop, node.step) if b is not None]
        first: ast.Expr | None = None
        for bound in bounds:
            if not report:  # reporting, _for has typed (and reported on) each bound already
                self.type_of(bound)
            got = self.dim(bound)
            if got is None:
                continue
            if first is None:
                first = bound
            elif got != self.dim(first):
                if report:
                    want = self.dim(first)
                    assert want is not None
                    self.c.error(
                        f"FOR counts in one dimension, but {units.is_(want, _show_operand(first), self.origin(first))} "
                        f"and {units.is_(got, _show_operand(bound), self.origin(bound))}",
                        bound.span,
                    )
                return None
        return None if first is None else self.dim(first)

    def _wait(self, node: ast.Wait) -> None:
        self.expect(node.seconds, NUMBER, "WAIT")
        got = self.dim(node.seconds)
        if got is None:
            self.demand(node.seconds, "time", node)
        elif got != "time":
            hint = f": did you mean {node.seconds.value:g} s?" if isinstance(node.seconds, ast.Number) else ""
            origin = self.origin(node.seconds)
            self.c.error(units.wrong_wait(got, _show_operand(node.seconds), hint, origin), node.seconds.span)

    def _for_in(self, node: ast.ForIn) -> None:
        self.expect(node.items, LIST, "FOR … IN")
        self.block(node.body)

    def _try(self, node: ast.Try) -> None:
        self.block(node.body)
        if node.kind is not None and node.kind not in ERROR_KINDS:
            self.c.error(
                f"no error kind '{node.kind}'{suggest(node.kind, ERROR_KINDS)}; the kinds are {', '.join(ERROR_KINDS)}",
                node.kind_span,
            )
        self.handlers += 1
        try:
            self.block(node.handler)
        finally:
            self.handlers -= 1

    def _raise(self, node: ast.Raise) -> None:
        if node.message is not None:
            self.expect(node.message, STRING, "RAISE")
        elif not self.handlers:
            self.c.error(
                "RAISE; without a message passes on the error being handled, so it belongs in an ON ERROR block; "
                'elsewhere give the error a message: RAISE "the grasp failed";',
                node.span,
            )

    def _retry(self, node: ast.Retry) -> None:
        if not self.handlers:
            self.c.error("RETRY outside an ON ERROR block: it runs a TRY block again, from its handler", node.span)
        if node.limit is not None:
            self.expect(node.limit, NUMBER, "RETRY")
            value = node.limit.value if isinstance(node.limit, ast.Number) else None
            if value is not None and (value < 0 or not value.is_integer()):
                self.c.error(f"RETRY needs a whole number of times, 0 or more, got {value:g}", node.limit.span)

    def call(self, node: ast.Call, value_needed: bool) -> StaticType:
        if node.name in _HANDLER_ONLY and not self.handlers and node.name not in self.locals:
            self.c.error(f"{node.name}() reads the error being handled: it belongs in an ON ERROR block", node.span)
        return super().call(node, value_needed)

    def _print(self, node: ast.Print) -> None:
        for v in node.values:
            self.type_of(v)

    def _return(self, node: ast.Return) -> None:
        kind = self.routine.kind
        if kind == "FUNCTION":
            if node.value is None:
                self.c.error(f"FUNCTION '{self.routine.name}' must RETURN a value", node.span)
            else:
                self.type_of(node.value)
                got = self.dim(node.value)
                if self.c.inferring:
                    self.c.returns.setdefault(self.routine.name, set()).add(got)
                elif got is not None and got != self.c.func_dims.get(self.routine.name):  # RETURNs disagree
                    self.c.unproven()
        elif node.value is not None:
            self.c.error(
                f"RETURN with a value outside a FUNCTION ('{self.routine.name}' is a {kind}); "
                "declare it as FUNCTION to return a value",
                node.span,
            )


_FOLD: dict[str, Callable[[float, float], float]] = {
    "+": lambda a, b: a + b, "-": lambda a, b: a - b, "*": lambda a, b: a * b,
}  # fmt: skip


def _nearest(entry: str, programs: list[str]) -> str:
    """`` (did you mean 'x'?)`` for an entry name: the closest PROGRAM, else the only one that holds its letters in
    order (``pik``: ``pickupRod``, an abbreviation too short to be close as a misspelling is)."""
    holding = [name for name in programs if _holds_in_order(name.lower(), entry.lower())] if entry else []
    return suggest(entry, programs) or did_you_mean(holding[0] if len(holding) == 1 else None)


def _holds_in_order(name: str, letters: str) -> bool:
    rest = iter(name)
    return all(letter in rest for letter in letters)  # each search goes on from the letter found before


def _fold(node: ast.Expr, constant: Callable[[str], float | bool | str | None]) -> float | bool | str | None:
    """A CONST's value where it is known without running: literals, earlier constants, + - * and unary minus."""
    if isinstance(node, ast.Number | ast.Bool | ast.String):
        return node.value
    if isinstance(node, ast.Var):
        return constant(node.name)
    if isinstance(node, ast.Unary) and node.op == "-":
        value = _fold(node.operand, constant)
        return -value if isinstance(value, float) else None
    if isinstance(node, ast.Binary) and node.op in _FOLD:
        left, right = _fold(node.left, constant), _fold(node.right, constant)
        if isinstance(left, float) and isinstance(right, float):
            return _FOLD[node.op](left, right)
    return None


def _assigned_value(stmt: Assigning) -> tuple[str, _Assigned]:
    """(name, value) of an assignment, or what a loop gives its variable (a FOR counter is a number in its bounds'
    dimension, the loop given; a FOR … IN variable an item of its list)."""
    if isinstance(stmt, ast.Assign):
        return stmt.name, stmt.value
    return stmt.var, stmt if isinstance(stmt, ast.For) else _Each(stmt.items)


def _operands(node: ast.Expr) -> Iterator[ast.Var]:
    """The variables ``node`` computes its value from: itself, or through the operands of a unary operator and
    of arithmetic (``-t``, ``t * 2 + d``), in source order; not into a call's arguments, an index or a component,
    whose value has a dimension of its own."""
    stack = [node]
    while stack:
        current = stack.pop()
        if isinstance(current, ast.Var):
            yield current
        elif isinstance(current, ast.Unary):
            stack.append(current.operand)
        elif isinstance(current, ast.Binary) and current.op in _ARITHMETIC:
            stack += (current.right, current.left)


def _show_number(node: ast.Expr) -> str:
    """A literal as the checker shows it (``30 deg``, in its base unit), else ""."""
    if isinstance(node, ast.Number):
        return f"{node.value:g}" + (f" {node.unit}" if node.unit else "")
    return ""


def _code(node: ast.Expr | ast.Field | ast.Wait) -> str:
    """A parameter's use as unit messages show it, rebuilt from the tree (the checker has no text): ``{z: d}``,
    ``d + 3 mm``, ``WAIT d``; its operands as :func:`_show_operand` names them, unquoted, else ``…``."""
    if isinstance(node, ast.Field):
        return f"{{{node.name}: {_code(node.value)}}}"
    if isinstance(node, ast.Wait):
        return f"WAIT {_code(node.seconds)}"
    if isinstance(node, ast.Binary):
        return f"{_code(node.left)} {node.op} {_code(node.right)}"
    return _operand(node) or "…"


def _show_operand(node: ast.Expr) -> str:
    """An operand a unit message names: a literal, a name (``'lift'``), a name's component (``'p.z'``) or a call
    (``distance(…)``), else "" (the caret shows it: "this is a length")."""
    shown = _operand(node)
    return f"'{shown}'" if shown and isinstance(node, ast.Var | ast.Component) else shown


def _operand(node: ast.Expr) -> str:
    """:func:`_show_operand`'s answer before a name is quoted."""
    if isinstance(node, ast.Var):
        return node.name
    if isinstance(node, ast.Call):
        return f"{node.name}(…)"
    if isinstance(node, ast.Component) and isinstance(node.target, ast.Var):
        return f"{node.target.name}.{node.name}"
    return _show_number(node)


#: Built-ins that read the error an ON ERROR block handles.
_HANDLER_ONLY = ("errorMessage", "errorKind")
