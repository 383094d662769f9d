"""Runtime values of the language and their names for messages.

Numbers are ``float`` (in mm, deg or s where a unit was written), truth
values ``bool``, strings ``str``, poses :class:`~rplang.geometry.Pose`, a
mapping is a :class:`MappingValue`, and a list is a ``tuple`` of values:
immutable, so assigning one never shares changes (``append`` makes a new
list). ``bool`` is kept apart from numbers on
purpose: ``TRUE + 1`` is a type error, not 2.
"""

from __future__ import annotations

import math
from enum import StrEnum

from rplang.engine.spec import MappingSpec
from rplang.geometry import Pose, _fmt
from rplang.records import record


@record(slots=True)
class MappingValue:
    """A reference to a declared MAPPING, with its frame: the pose its POSITION names (None if it names none)."""

    spec: MappingSpec
    frame: Pose | None = None

    @property
    def name(self) -> str:
        return self.spec.name


Value = float | bool | str | Pose | MappingValue | tuple["Value", ...] | None


class StaticType(StrEnum):
    """The type of a value as the checker knows it before the run; ANY where it cannot know.

    A ``StrEnum``: each member is its name in messages ("got a number").
    """

    NUMBER = "number"
    BOOL = "bool"
    STRING = "string"
    POSE = "pose"
    MAPPING = "mapping"
    LIST = "list"
    NONE = "none"
    ANY = "any"


NUMBER, BOOL, STRING, POSE = StaticType.NUMBER, StaticType.BOOL, StaticType.STRING, StaticType.POSE
MAPPING, NONE, ANY, LIST = StaticType.MAPPING, StaticType.NONE, StaticType.ANY, StaticType.LIST


def type_name(value: Value) -> StaticType:
    if isinstance(value, bool):
        return BOOL
    if isinstance(value, float | int):
        return NUMBER
    if isinstance(value, str):
        return STRING
    if isinstance(value, Pose):
        return POSE
    if isinstance(value, MappingValue):
        return MAPPING
    if isinstance(value, tuple):
        return LIST
    return NONE


def show(value: Value) -> str:
    """How PRINT shows a value."""
    if isinstance(value, bool):
        return "TRUE" if value else "FALSE"
    if isinstance(value, float | int):
        if math.isfinite(value) and value == int(value) and abs(value) < 1e15:
            return str(int(value))
        return _fmt(value) if math.isfinite(value) and 1e-3 <= abs(value) < 1e15 else f"{value:g}"
    if isinstance(value, MappingValue):
        return f"MAPPING {value.name}"
    if value is None:
        return "NONE"
    if isinstance(value, tuple):
        return "[" + ", ".join(map(show, value)) + "]"
    return str(value)


def numbers_equal(a: float, b: float) -> bool:
    """Numbers compare equal within a relative 1e-9 (so 0.1 + 0.2 == 0.3)."""
    return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
