"""The language's built-in functions and their registry.

A :class:`Builtin` carries what the checker needs (arity, parameter and
result types, whether it is a sensor) and what the interpreter calls.
:func:`registry` makes a fresh dictionary per run — standard functions, the
calibration functions (served by :mod:`rplang.calibrations`), and the
sensors and actions the backend declares — so a caller can add or replace
entries without touching module state (a test can swap one sensor for a
script).

A built-in raises :class:`BuiltinError`, the calibrations'
:class:`~rplang.binding.CalibrationUseError` or the backend's
:class:`~rplang.backends.base.BackendError`; the interpreter attaches the
call's position.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

from rplang import messages
from rplang.backends.base import ActionValue, Backend, BackendError
from rplang.calibrations import Calibrations
from rplang.errors import RpRuntimeError
from rplang.geometry import Pose
from rplang.records import record
from rplang.values import ANY, BOOL, LIST, MAPPING, NONE, NUMBER, POSE, STRING, MappingValue, Value, show

#: The most items a list may hold (``append`` refuses more).
MAX_LIST_LENGTH = 1_000_000


class BuiltinError(Exception):
    """A built-in was used wrongly at run time."""


class Runtime(Protocol):
    """What a built-in may use of the running interpreter."""

    backend: Backend
    calibrations: Calibrations

    def guard_outcome(self) -> bool | None:
        """Did the last guarded motion (MOVE … UNTIL) stop early? None: none ran yet. Asking handles it."""
        ...

    def handled_error(self) -> RpRuntimeError | None:
        """The error the innermost running ON ERROR handler handles; None outside a handler."""
        ...


def _handled(rt: Runtime, name: str) -> RpRuntimeError:
    error = rt.handled_error()
    if error is None:
        raise BuiltinError(f"{name}(): no error is being handled here (it belongs in an ON ERROR block)")
    return error


def _append(rt: Runtime, args: Sequence[Value]) -> Value:
    items = args[0]
    assert isinstance(items, tuple)
    if len(items) >= MAX_LIST_LENGTH:
        raise BuiltinError(f"append: a list holds at most {MAX_LIST_LENGTH:,} items")
    return (*items, args[1])


def _len(rt: Runtime, args: Sequence[Value]) -> Value:
    items = args[0]
    assert isinstance(items, tuple)
    return float(len(items))


def _stopped_early(rt: Runtime, args: Sequence[Value]) -> Value:
    outcome = rt.guard_outcome()
    if outcome is None:
        raise BuiltinError("stoppedEarly(): no guarded motion (MOVE ... UNTIL ...) has run in this execution yet")
    return outcome


Impl = Callable[[Runtime, Sequence[Value]], Value]


@record(slots=True)
class Builtin:
    """A callable name: arity, static types, implementation, doc."""

    name: str
    params: tuple[str, ...]  # static type of each parameter (ANY to skip the check)
    returns: str
    impl: Impl
    doc: str = ""
    optional: int = 0  # how many trailing params may be left out
    sensor: bool = False  # one of the sensors the backend declares (a mapping's SENSORS may name it)
    action: bool = False  # one of the actions the backend declares (its failure is an ACTION error)
    pure: bool = False  # computes from its arguments only: no reading, motion or learning (the debugger may call it)
    # For a call whose first argument is known before the run (a mapping the program names): given the runtime
    # and that argument, the call's implementation taking the other arguments, bound once where it is compiled.
    bind: Callable[[Runtime, Any], Callable[..., Value]] | None = None

    @property
    def min_args(self) -> int:
        return len(self.params) - self.optional

    @property
    def max_args(self) -> int:
        return len(self.params)


# ---- implementations ----------------------------------------------------------------


def _num(value: Value) -> float:
    assert isinstance(value, float | int) and not isinstance(value, bool)
    return float(value)


def _mapping(value: Value) -> MappingValue:
    assert isinstance(value, MappingValue)
    return value


def _pose(value: Value) -> Pose:
    assert isinstance(value, Pose)
    return value


# The calibration calls every execution makes: their arguments are as the interpreter checked them (against
# MAPPING and POSE, or known before the run), so they take them as they are, without an assert per argument.
# A call naming its mapping (every shipped program's) runs its ``bind`` instead: the mapping's calls, bound.


def _get_correction(rt: Runtime, args: Sequence[Any]) -> Value:
    return rt.calibrations.get_correction(args[0])


def _update(rt: Runtime, args: Sequence[Any]) -> Value:
    rt.calibrations.update(args[0], args[1])
    return None


def _at_reference(rt: Runtime, args: Sequence[Any]) -> Value:
    return rt.calibrations.at_reference(args[0])


def _sqrt(rt: Runtime, args: Sequence[Value]) -> Value:
    x = _num(args[0])
    if x < 0:
        raise BuiltinError(f"sqrt of a negative number ({x:g})")
    return math.sqrt(x)


def _round(rt: Runtime, args: Sequence[Value]) -> Value:
    x = _num(args[0])
    # Beyond 400 places either side a double is already whole, or rounds to 0: clamping keeps int() finite.
    digits = int(max(-400.0, min(400.0, _num(args[1])))) if len(args) > 1 else 0
    try:
        return float(round(x, digits))
    except OverflowError:  # round(1.7e308, -308) would be 2e308
        raise BuiltinError(messages.not_finite(f"round({show(x)}, {digits})")) from None


def _atan2(rt: Runtime, args: Sequence[Value]) -> Value:
    return math.degrees(math.atan2(_num(args[0]), _num(args[1])))


def _unary(fn: Callable[[float], float]) -> Impl:
    return lambda rt, args: fn(_num(args[0]))


STANDARD: tuple[Builtin, ...] = (
    Builtin("abs", (NUMBER,), NUMBER, _unary(abs), "absolute value", pure=True),
    Builtin("sqrt", (NUMBER,), NUMBER, _sqrt, "square root", pure=True),
    Builtin("min", (NUMBER, NUMBER), NUMBER, lambda rt, a: min(_num(a[0]), _num(a[1])), "the smaller", pure=True),
    Builtin("max", (NUMBER, NUMBER), NUMBER, lambda rt, a: max(_num(a[0]), _num(a[1])), "the larger", pure=True),
    Builtin("round", (NUMBER, NUMBER), NUMBER, _round, "round(x) or round(x, digits)", optional=1, pure=True),
    Builtin("floor", (NUMBER,), NUMBER, _unary(lambda x: float(math.floor(x))), "round down", pure=True),
    Builtin("sin", (NUMBER,), NUMBER, _unary(lambda d: math.sin(math.radians(d))), "sine of degrees", pure=True),
    Builtin("cos", (NUMBER,), NUMBER, _unary(lambda d: math.cos(math.radians(d))), "cosine of degrees", pure=True),
    Builtin("tan", (NUMBER,), NUMBER, _unary(lambda d: math.tan(math.radians(d))), "tangent of degrees", pure=True),
    Builtin("atan2", (NUMBER, NUMBER), NUMBER, _atan2, "angle of (x, y) in degrees: atan2(y, x)", pure=True),
    Builtin(
        "distance",
        (POSE, POSE),
        NUMBER,
        lambda rt, a: _pose(a[0]).distance_to(_pose(a[1])),
        "distance between two poses (mm)",
        pure=True,
    ),
    Builtin("len", (LIST,), NUMBER, _len, "the number of items of a list", pure=True),
    Builtin("append", (LIST, ANY), LIST, _append, "a new list: the list's items, then the value", pure=True),
    Builtin(
        "errorMessage",
        (),
        STRING,
        lambda rt, a: _handled(rt, "errorMessage").message,
        "in an ON ERROR block: the message of the error being handled",
        pure=True,
    ),
    Builtin(
        "errorKind",
        (),
        STRING,
        lambda rt, a: _handled(rt, "errorKind").error_kind,
        "in an ON ERROR block: the kind of the error being handled (SENSOR, ACTION, MOTION, …)",
        pure=True,
    ),
    Builtin("time", (), NUMBER, lambda rt, a: rt.backend.time(), "the cell's clock (s)", pure=True),
    Builtin(
        "stoppedEarly",
        (),
        BOOL,
        _stopped_early,
        "did the last guarded motion (MOVE ... UNTIL) stop because its condition held, before its target?",
    ),
    Builtin(
        "getCorrection",
        (MAPPING,),
        POSE,
        _get_correction,
        "the corrected pose for the mapping's current signal",
        bind=lambda rt, mapping: rt.calibrations.calls(mapping).get_correction,
    ),
    Builtin(
        "update",
        (MAPPING, POSE),
        NONE,
        _update,
        "add a data tuple: the object was found at this pose (MODIFIES FALSE)",
        bind=lambda rt, mapping: rt.calibrations.calls(mapping).update,
    ),
    Builtin(
        "atReference",
        (MAPPING,),
        BOOL,
        _at_reference,
        "is the mapping's signal within SNR of s_ref? (closes a correction sequence)",
        bind=lambda rt, mapping: rt.calibrations.calls(mapping).at_reference,
    ),
    Builtin(
        "reference",
        (MAPPING,),
        NONE,
        lambda rt, a: rt.calibrations.reference(_mapping(a[0])),
        "measure and store the mapping's reference signal s_ref now",
    ),
    Builtin(
        "signal",
        (MAPPING,),
        NUMBER,
        lambda rt, a: rt.calibrations.signal(rt.calibrations.calibration(_mapping(a[0]))),
        "the mapping's current signal relative to s_ref",
    ),
)

_RESULT_TYPES = {"none": NONE, "number": NUMBER, "bool": BOOL, "string": STRING, "pose": POSE}


def _sensor(name: str) -> Impl:
    return lambda rt, args: rt.backend.read(name)


def _action(name: str) -> Impl:
    def call(rt: Runtime, args: Sequence[Value]) -> Value:
        values: list[ActionValue] = []
        for a in args:
            if isinstance(a, tuple):
                raise BuiltinError(f"{name}: an action takes numbers, truth values, strings and poses, not a list")
            if not isinstance(a, MappingValue):
                values.append(a)
        return rt.backend.act(name, values)

    return call


def registry(backend: Backend) -> dict[str, Builtin]:
    """A fresh registry: standard built-ins, then the backend's sensors and actions."""
    table = {b.name: b for b in STANDARD}
    for sensor in backend.sensors().values():
        table[sensor.name] = Builtin(
            sensor.name, (), NUMBER, _sensor(sensor.name), f"read sensor {sensor.name}", sensor=True
        )
    for action in backend.actions().values():
        table[action.name] = Builtin(
            action.name,
            (ANY,) * action.arity,
            _RESULT_TYPES.get(action.returns, ANY),
            _action(action.name),
            action.doc,
            action=True,
        )
    return table


__all__ = ["BackendError", "Builtin", "BuiltinError", "Runtime", "registry"]
