"""Units a number may carry in a program, the factor to the project's base units, and their dimensions.

The checker tracks the dimension of an expression where a unit or a pose
component gives it (a length, an angle, a duration) and refuses mixing two;
a bare number has none, so it takes the meaning of where it stands (a
pose's x is in mm, its a in degrees, a WAIT in seconds).

Checked when: statically wherever the checker can follow a dimension (literals,
constants, pose components, locals every assignment of which gives one
dimension, a parameter's dimension inferred from its uses — a call passing
another is a check error at the argument — a FUNCTION whose RETURNs agree).
Where it cannot — a dimensioned value passed to a parameter that does not
use it as one, put in a list, assigned to a local another assignment gives
another dimension, returned where the RETURNs disagree — the checker marks
the program (``Program.runtime_units``) and the interpreter checks at run
time: only then do values carry their dimension, as :class:`Quantity` (a
``float`` that knows it), made where a unit literal, a pose component or a
dimensioned built-in gives one; :func:`combine` is what ``_apply`` asks of
two of them, with the checker's rules and wording (the messages below are
shared). A program the checker proved builds no Quantity, so it runs exactly
as before. Anything that reaches the robot, a WAIT or a built-in is a plain
``float`` again.

Products and quotients keep their dimensions: ``2 mm * 3 mm`` is a length
squared (``length^2``, shown in mm^2), ``d / t`` a length per duration, and
only ``sqrt`` of a square is a length again — so ``sqrt(dx * dx + dy * dy)``
is a length, while ``a * b`` with two lengths stands for no pose component.
A dimension is a string: ``length``, ``angle``, ``time`` or such a compound
(:func:`compound`, canonical, so two are equal when their exponents are).
Built-ins check their arguments' dimensions where it matters
(:func:`call_dim`, shared by the checker and the run): ``sin``, ``cos`` and
``tan`` take an angle (or a bare number of degrees), ``sqrt`` a square,
``min``, ``max`` and ``atan2`` two values of one dimension.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

#: Unit -> (factor, base unit): lengths in mm, angles in degrees, durations in seconds.
UNITS: dict[str, tuple[float, str]] = {
    "mm": (1.0, "mm"),
    "cm": (10.0, "mm"),
    "m": (1000.0, "mm"),
    "deg": (1.0, "deg"),
    "rad": (180.0 / math.pi, "deg"),
    "ms": (0.001, "s"),
    "s": (1.0, "s"),
}

#: Base unit -> its dimension.
DIMENSIONS: dict[str, str] = {"mm": "length", "deg": "angle", "s": "time"}
#: Dimension -> its base unit, as messages name it.
UNIT_OF: dict[str, str] = {dimension: unit for unit, dimension in DIMENSIONS.items()}

#: Built-ins whose result has a dimension of its own, and those whose result has their first argument's.
CALL_DIMS = {"distance": "length", "atan2": "angle", "time": "time"}
SAME_DIM = ("abs", "min", "max", "round", "floor")
#: Built-ins that take an angle (or a bare number of degrees) and give a bare number.
TRIGONOMETRY = ("sin", "cos", "tan")
#: Built-ins whose two arguments must have one dimension (where both have one).
ALIKE = ("min", "max", "atan2")

#: The base dimensions, in the order a compound names them.
BASE = ("length", "angle", "time")
Exponents = tuple[int, int, int]
#: Dimension -> its exponents of BASE; compounds join it as :func:`compound` makes them.
_EXPONENTS: dict[str, Exponents] = {"length": (1, 0, 0), "angle": (0, 1, 0), "time": (0, 0, 1)}


def compound(exponents: Exponents) -> str | None:
    """The dimension with these exponents of :data:`BASE` (None: none, a bare number): ``length^2/time``."""
    if not any(exponents):
        return None
    up = [_power(b, e) for b, e in zip(BASE, exponents, strict=True) if e > 0]
    down = [_power(b, -e) for b, e in zip(BASE, exponents, strict=True) if e < 0]
    name = "*".join(up) or "1"
    if down:
        name += "/" + "/".join(down)
    _EXPONENTS.setdefault(name, exponents)
    return name


def _power(base: str, e: int) -> str:
    return base if e == 1 else f"{base}^{e}"


def component_dimension(component: str) -> str:
    """A pose component's dimension: x, y, z are lengths, a, b, c angles."""
    return "length" if component in ("x", "y", "z") else "angle"


def dimension_name(dimension: str) -> str:
    """``a length``, ``an angle``, ``a duration``; a compound: ``a quantity in mm^2``."""
    base = {"length": "a length", "angle": "an angle", "time": "a duration"}.get(dimension)
    return base if base is not None else f"a quantity in {unit_of(dimension)}"


def unit_of(dimension: str) -> str:
    """The base unit messages name a dimension by: ``mm``; a compound's from its parts: ``mm^2``, ``mm/s``."""
    unit = UNIT_OF.get(dimension)
    if unit is not None:
        return unit
    for base, u in UNIT_OF.items():
        dimension = dimension.replace(base, u)
    return dimension


# ---- the wording the checker and the run share ("shown" is a literal as written, or a value; "" if neither;
# "origin" where a parameter's dimension came from, ``at 3:19: {z: d}``, or "": the checker's to know)


def quantity(dim: str, shown: str, origin: str = "") -> str:
    """``an angle (30 deg)``, ``a length ('d', at 3:19: {z: d})``, or ``a length`` for an expression that is
    not a literal."""
    inner = ", ".join(part for part in (shown, origin) if part)
    return f"{dimension_name(dim)} ({inner})" if inner else dimension_name(dim)


def is_(dim: str, shown: str, origin: str = "") -> str:
    """``30 deg is an angle``, ``'d' is an angle (at 3:19: {c: d})``, or ``this is a length`` (an operand
    shown by no text).

    A compound: ``'a' is in mm^2``, or ``6 mm^2 is not a length, an angle or a duration`` (shown in its unit).
    """
    tail = f" ({origin})" if origin else ""
    if dim in UNIT_OF:
        return f"{shown or 'this'} is {dimension_name(dim)}{tail}"
    unit = unit_of(dim)
    if shown.endswith(unit):
        return f"{shown} is not a length, an angle or a duration"
    return f"{shown or 'this'} is in {unit}{tail}"


def mixed(
    op: str, left: str, left_shown: str, right: str, right_shown: str, origins: tuple[str, str] = ("", "")
) -> str:
    """``length + angle``, or ``length < angle``: the message, at the right operand."""
    first, second = quantity(left, left_shown, origins[0]), quantity(right, right_shown, origins[1])
    if op in ("+", "-"):
        verb, prep = ("add", "to") if op == "+" else ("subtract", "from")
        return f"cannot {verb} {second} {prep} {first}"
    return f"'{op}' compares {first} with {second}"


def wrong_component(component: str, got: str, shown: str, origin: str = "") -> str:
    """``{x: 30 deg}``: the message, at the component's value."""
    want = component_dimension(component)
    hint = f"write it in {UNIT_OF[want]}"
    if got in ("length", "angle"):
        others = ", ".join(c for c in ("x", "y", "z", "a", "b", "c") if component_dimension(c) == got)
        hint += f", or did you mean {dimension_name(got)} component ({others})?"
    return f"component {component} is {dimension_name(want)} ({UNIT_OF[want]}), but {is_(got, shown, origin)}: {hint}"


def wrong_wait(got: str, shown: str, hint: str = "", origin: str = "") -> str:
    """``WAIT 5 mm``: the message, at the duration."""
    return f"WAIT needs a duration (s, ms), but {is_(got, shown, origin)}{hint}"


def result_dim(op: str, a: str | None, b: str | None) -> str | None:
    """The dimension of ``a op b`` (None: bare): a product's or a quotient's exponents add or subtract; a sum's
    is its operands' where they agree (mixing two is :func:`clash`'s); a comparison's none."""
    if op in ("*", "/"):
        if b is None:
            return a
        sign = 1 if op == "*" else -1
        ea, eb = _EXPONENTS[a] if a is not None else (0, 0, 0), _EXPONENTS[b]
        return compound((ea[0] + sign * eb[0], ea[1] + sign * eb[1], ea[2] + sign * eb[2]))
    if op in ("+", "-"):
        return a or b
    return None


#: Argument index -> how a message shows that argument, and where its dimension came from (see above).
Show = Callable[[int], tuple[str, str]]


def call_dim(name: str, dims: list[str | None], show: Show) -> tuple[str | None, tuple[int, str] | None]:
    """A built-in call's result dimension from its arguments' (``show``: asked only for a message).

    Returns ``(dimension, None)``, or ``(dimension, (index, message))`` when argument ``index`` has a dimension
    the built-in cannot take: the checker reports it at that argument, the run raises it.
    """
    first = dims[0] if dims else None
    if name in TRIGONOMETRY:
        if first is not None and first != "angle":
            wrong = f"{name} takes an angle (deg, rad) or a bare number of degrees, but {is_(first, *show(0))}"
            return None, (0, wrong)
        return None, None
    if name == "sqrt":
        if first is None:
            return None, None
        exponents = _EXPONENTS[first]
        if any(e % 2 for e in exponents):
            wrong = (
                f"sqrt of {quantity(first, *show(0))} has no unit: take it of a bare number or of a square, "
                "such as a length times a length"
            )
            return None, (0, wrong)
        return compound((exponents[0] // 2, exponents[1] // 2, exponents[2] // 2)), None
    if name in ALIKE and len(dims) >= 2 and dims[0] is not None and dims[1] is not None and dims[0] != dims[1]:
        wrong = f"{name} takes two values of one dimension, but {is_(dims[0], *show(0))} and {is_(dims[1], *show(1))}"
        return CALL_DIMS.get(name), (1, wrong)
    if name in ("min", "max"):
        return first or (dims[1] if len(dims) > 1 else None), None
    return CALL_DIMS.get(name) or (first if name in SAME_DIM else None), None


def clash(op: str, a: str | None, b: str | None) -> bool:
    """Does ``a op b`` mix two dimensions (adding, subtracting or comparing a length and an angle)?"""
    return a is not None and b is not None and a != b and op not in ("*", "/")


# ---- at run time


class Quantity(float):
    """A number with its dimension, made only in a program the checker could not prove (see above)."""

    __slots__ = ("dim",)
    dim: str

    def __new__(cls, value: float, dim: str) -> Quantity:
        q = super().__new__(cls, value)
        q.dim = dim
        return q

    def __neg__(self) -> Quantity:
        return Quantity(-float(self), self.dim)

    def __repr__(self) -> str:
        return f"Quantity({float(self)!r}, {self.dim!r})"


def dim_of(value: object) -> str | None:
    """A run-time value's dimension (None: a bare number, or not a number)."""
    return value.dim if type(value) is Quantity else None


def tagged(value: float, dim: str | None) -> float:  # a bool (a comparison's) has no dimension
    """``value`` carrying ``dim`` (a plain float if None)."""
    return Quantity(value, dim) if dim is not None else value


def misplaced(where: str, value: Quantity) -> str | None:
    """The message for a run-time quantity where another dimension is meant (``where``: "WAIT" or a component)."""
    if where == "WAIT":
        return None if value.dim == "time" else wrong_wait(value.dim, shown(value, value.dim))
    if value.dim == component_dimension(where):
        return None
    return wrong_component(where, value.dim, shown(value, value.dim))


def builtin_dim(name: str, args: list[Any]) -> str | None:
    """A built-in's result's dimension at run time; its arguments are made plain floats (in place).

    An argument of a dimension the built-in cannot take (:func:`call_dim`) raises
    :class:`~rplang.builtins.BuiltinError` with the checker's message.
    """
    dims = [dim_of(a) for a in args]

    def show(i: int) -> tuple[str, str]:  # formatted only for a message: a call that is fine formats nothing
        dim = dims[i]
        return (shown(args[i], dim) if dim is not None else ""), ""

    result, wrong = call_dim(name, dims, show)
    if wrong is not None:
        from rplang.builtins import BuiltinError

        raise BuiltinError(wrong[1])
    for i, a in enumerate(args):
        if type(a) is Quantity:
            args[i] = float(a)
    return result


def shown(value: float, dim: str) -> str:
    """A run-time quantity as messages show it: ``30 deg`` (in its base unit)."""
    from rplang.values import show

    return f"{show(float(value))} {unit_of(dim)}"
