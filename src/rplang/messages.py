"""Wording shared by the checker and the interpreter, written once.

The checker says before a run what the interpreter would say during it
(``MOVE 3;`` is "MOVE needs a pose, got a number" in both), so a message
reads the same whichever of the two finds the mistake.
"""

from __future__ import annotations

#: FOR … STEP 0, found by the checker on a literal and by the interpreter on a value.
STEP_ZERO = "STEP 0 would never reach the end of the loop"
#: The components a pose literal and ``pose.x`` may name.
COMPONENT_LIST = "components are x, y, z, a, b, c"


def counted(n: int, what: str) -> str:
    """``1 PNG``, ``2 PNGs``: a count and its noun, plural unless one."""
    return f"{n} {what}{'s' if n != 1 else ''}"


def needs(what: str, wanted: str, got: str) -> str:
    """``MOVE needs a pose, got a number``."""
    return f"{what} needs a {wanted}, got a {got}"


def argument_type(index: int, name: str, wanted: str, got: str) -> str:
    """``argument 1 of sqrt must be a number, got a pose`` (``index`` from 1)."""
    return f"argument {index} of {name} must be a {wanted}, got a {got}"


def cannot_apply(op: str, left: str, right: str) -> str:
    return f"cannot apply '{op}' to a {left} and a {right}"


def pose_and_number(op: str, shown: str, dim: str | None) -> str:
    """``p + 20``: which component the number was meant for cannot be known; say how to write it.

    ``shown`` is the number as written or its value ("" if neither is known), ``dim`` its dimension if it has one.
    """
    example = "c" if dim == "angle" else "z"
    verb, prep = ("add", "to") if op == "+" else ("subtract", "from")
    return f"cannot {verb} a number {prep} a pose: name the component, as in {op} {{{example}: {shown or '…'}}}"


def cannot_negate(got: str) -> str:
    return f"cannot negate a {got}"


def no_component(name: str) -> str:
    """The start of the message for ``pose.w``: a pose has no such component."""
    return f"a pose has no component '{name}'"


#: The largest double, as messages about numbers beyond it say.
LARGEST_NUMBER = "±1.8e308"


def not_finite(what: str) -> str:
    """``1e+308 * 10 is beyond the range of numbers (±1.8e308)``: a number literal or a result out of range."""
    return f"{what} is beyond the range of numbers ({LARGEST_NUMBER})"


def out_of_range(index: str, length: int) -> str:
    """``index 4 is beyond the list's 3 items (indexes run from 1 to 3)``."""
    if length == 0:
        return f"index {index} of an empty list: it has no items"
    return f"index {index} is beyond the list's {counted(length, 'item')} (indexes run from 1 to {length})"
