"""rplang.records: a record behaves as the frozen dataclass it stands for (fields, defaults, ==, hash, repr,
frozenness, pickling, dataclasses' own functions)."""

from __future__ import annotations

import copy
import dataclasses
import pickle

import pytest

from rplang import ast
from rplang.records import record


@record
class Shape:
    kind: str = "box"
    size: tuple[float, ...] = (1.0, 1.0, 1.0)


@record
class Body:
    """A body with a shape."""

    name: str
    shape: Shape = dataclasses.field(default_factory=Shape)
    notes: dict[str, str] = dataclasses.field(default_factory=dict)


@record(slots=True)
class Point:
    x: float
    y: float = 0.0

    def norm(self) -> float:
        return float((self.x**2 + self.y**2) ** 0.5)


@dataclasses.dataclass(frozen=True)
class BodyAsDataclass:
    name: str
    shape: Shape = dataclasses.field(default_factory=Shape)
    notes: dict[str, str] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True, slots=True)
class PointAsDataclass:
    x: float
    y: float = 0.0


def test_a_record_is_built_compared_and_shown_as_its_dataclass() -> None:
    point = Point(3.0, y=4.0)
    assert point.norm() == 5.0 and Point(1.0).y == 0.0
    assert point == Point(3.0, 4.0) and point != Point(3.0, 5.0) and point != PointAsDataclass(3.0, 4.0)
    assert hash(point) == hash(PointAsDataclass(3.0, 4.0))  # both: the hash of the fields' tuple
    assert repr(point) == repr(PointAsDataclass(3.0, 4.0)).replace("PointAsDataclass", "Point")
    assert Point.__match_args__ == ("x", "y") and Point.__slots__ == ("x", "y") and not hasattr(point, "__dict__")
    match point:
        case Point(x, y):
            assert (x, y) == (3.0, 4.0)


def test_defaults_and_factories_are_a_dataclass_s() -> None:
    body, twin = Body("cup"), BodyAsDataclass("cup")
    assert body.shape == Shape() and body.notes == {} and body.notes is not Body("cup").notes  # a new one each
    assert repr(body) == repr(twin).replace("BodyAsDataclass", "Body")
    assert "notes" not in Body.__dict__ and Shape.kind == "box"  # as a dataclass leaves its class attributes
    with pytest.raises(TypeError):
        Body()  # type: ignore[call-arg]


def test_dataclasses_functions_see_a_dataclass() -> None:
    body = Body("cup", notes={"a": "b"})
    assert dataclasses.is_dataclass(body) and dataclasses.is_dataclass(Point)
    assert [f.name for f in dataclasses.fields(body)] == ["name", "shape", "notes"]
    assert dataclasses.asdict(body) == dataclasses.asdict(BodyAsDataclass("cup", notes={"a": "b"}))
    assert dataclasses.replace(body, name="bowl") == Body("bowl", notes={"a": "b"})
    assert dataclasses.replace(Point(1.0, 2.0), y=5.0) == Point(1.0, 5.0)


def test_a_record_is_frozen_and_survives_pickle_and_copy() -> None:
    point, body = Point(1.0, 2.0), Body("cup")
    with pytest.raises(dataclasses.FrozenInstanceError):
        point.x = 2.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        del body.name  # type: ignore[misc]
    for value in (point, body):
        assert pickle.loads(pickle.dumps(value)) == value
        assert copy.deepcopy(value) == value and copy.copy(value) == value


def test_a_field_option_a_record_does_not_have_is_refused() -> None:
    with pytest.raises(TypeError, match="only a default or default_factory"):

        @record
        class Hidden:
            secret: str = dataclasses.field(default="", repr=False)


def test_the_ast_s_nodes_are_records() -> None:
    span = ast.Span("f.rp", 1, 1, 1, 2)
    number = ast.Number(1.0, None, span)
    assert number == ast.Number(1.0, None, span) and hash(number) == hash(ast.Number(1.0, None, span))
    assert number != ast.String("1", span)
    assert repr(number) == f"Number(value=1.0, unit=None, span={span!r})"
    assert [f.name for f in dataclasses.fields(ast.Call)] == ["name", "args", "span", "name_span"]


@record(slots=True)
class Point3(Point):
    z: float = 0.0
    tags: tuple[str, ...] = dataclasses.field(default_factory=tuple)


@record(slots=True)
class Labelled(Shape):  # a slotted record on a record without slots: its fields live in the instance's dict
    label: str = ""


def test_a_slotted_record_sets_its_own_and_inherited_fields_past_the_frozen_setattr() -> None:
    point = Point3(1.0, 2.0, z=3.0)
    assert (point.x, point.y, point.z, point.tags) == (1.0, 2.0, 3.0, ())
    assert Point3.__slots__ == ("z", "tags") and not hasattr(point, "__dict__")
    assert point == Point3(1.0, 2.0, 3.0) and point != Point3(1.0, 2.0, 4.0)
    labelled = Labelled("cyl", label="rod")
    assert (labelled.kind, labelled.size, labelled.label) == ("cyl", (1.0, 1.0, 1.0), "rod")
    assert labelled.__dict__ == {"kind": "cyl", "size": (1.0, 1.0, 1.0)}  # the base's fields, not the slot's
    for made in (point, labelled):
        with pytest.raises(dataclasses.FrozenInstanceError):
            made.x = 0.0  # type: ignore[misc,attr-defined]
    assert pickle.loads(pickle.dumps(point)) == point and copy.copy(labelled) == labelled
