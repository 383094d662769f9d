"""Frozen records made cheaply: what ``@dataclass(frozen=True)`` makes, for a sixth of its import-time cost.

Why: every ``rp`` start-up defines some eighty frozen dataclasses (the AST's nodes, the simulator's cell
model, the view's scene), and :func:`dataclasses.dataclass` compiles three to six functions for each
(``__init__``, ``__setattr__``, ``__delattr__``, ``__eq__``, ``__hash__``, ``__repr__``; ~80 µs an
``exec``), then, for ``slots=True``, builds the class a second time: ~0.6 ms a class, ~50 ms of
``rp check``'s CPU time under load.

Design:

* :func:`record` compiles one function per class, its ``__init__`` (positional or keyword arguments,
  defaults and ``field(default_factory=…)`` as a dataclass's, ``__post_init__`` called last); everything
  else is shared by every record: ``==``, ``hash`` and ``repr`` over the fields in order (a dataclass's:
  equal only to the same class), ``__setattr__``/``__delattr__`` raising
  :class:`dataclasses.FrozenInstanceError`, and for ``slots=True`` the ``__getstate__``/``__setstate__``
  that pickle and :mod:`copy` need.
* A record is still a dataclass to :mod:`dataclasses`: ``__dataclass_fields__`` holds a
  :class:`dataclasses.Field` per field and ``__dataclass_params__`` a frozen dataclass's, so
  :func:`~dataclasses.fields`, :func:`~dataclasses.replace`, :func:`~dataclasses.asdict` and
  :func:`~dataclasses.is_dataclass` treat it as one, and type checkers see one (``dataclass_transform``).
* Only what the project's records use: ``field()`` with ``default`` or ``default_factory``; anything else
  (``kw_only``, ``compare=False``, ``repr=False``, ``order``) is refused when the class is made, so a record
  never silently differs from the dataclass it stands for. tests/test_records.py compares the two.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from types import MemberDescriptorType
from typing import Any, TypeVar, dataclass_transform, overload

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class _Reference:  # the one dataclass made the slow way: its params and its field's kind are every record's
    field: int


_PARAMS = _Reference.__dataclass_params__  # type: ignore[attr-defined]
_KIND = _Reference.__dataclass_fields__["field"]._field_type  # type: ignore[attr-defined]
_NO_DEFAULT = dataclasses.MISSING
_FACTORY = object()  # an argument left to its default_factory
_PLAIN = {(True, True, None, True, False), (True, True, None, True, _NO_DEFAULT)}  # init, repr, hash, compare, kw_only


def _fields(self: Any) -> tuple[Any, ...]:
    return tuple([getattr(self, name) for name in self.__match_args__])


def _eq(self: Any, other: object) -> Any:  # bool, or NotImplemented
    if other.__class__ is self.__class__:
        return _fields(self) == _fields(other)
    return NotImplemented


def _hash(self: Any) -> int:
    return hash(_fields(self))


def _repr(self: Any) -> str:
    inner = ", ".join(f"{name}={getattr(self, name)!r}" for name in self.__match_args__)
    return f"{self.__class__.__qualname__}({inner})"


def _setattr(self: Any, name: str, value: object) -> None:
    raise dataclasses.FrozenInstanceError(f"cannot assign to field {name!r}")


def _delattr(self: Any, name: str) -> None:
    raise dataclasses.FrozenInstanceError(f"cannot delete field {name!r}")


def _getstate(self: Any) -> list[Any]:
    return [getattr(self, name) for name in self.__match_args__]


def _setstate(self: Any, state: list[Any]) -> None:
    for name, value in zip(self.__match_args__, state, strict=True):
        object.__setattr__(self, name, value)


@overload
def record(cls: type[T], /) -> type[T]: ...
@overload
def record(*, slots: bool = False) -> Callable[[type[T]], type[T]]: ...


@dataclass_transform(frozen_default=True, field_specifiers=(dataclasses.field, dataclasses.Field))
def record(cls: type[T] | None = None, /, *, slots: bool = False) -> Any:
    """``@record`` or ``@record(slots=True)``: the class as ``@dataclass(frozen=True[, slots=True])`` makes it."""
    if cls is None:
        return lambda c: _make(c, slots)
    return _make(cls, slots)


def _make(cls: type[T], slots: bool) -> type[T]:
    inherited: dict[str, dataclasses.Field[Any]] = {}
    for base in reversed(cls.__mro__[1:]):
        inherited.update(getattr(base, "__dataclass_fields__", {}))
    namespace = dict(cls.__dict__)
    own = [name for name, annotation in namespace.get("__annotations__", {}).items() if not _is_classvar(annotation)]
    fields = dict(inherited)
    for name in own:
        fields[name] = _field(cls, name, namespace)
    if slots:
        namespace["__slots__"] = tuple(own)
        namespace["__qualname__"] = cls.__qualname__
        namespace.pop("__dict__", None)
        namespace.pop("__weakref__", None)
        for name in own:  # a slot and a class attribute of one name cannot both be
            namespace.pop(name, None)
        namespace["__getstate__"], namespace["__setstate__"] = _getstate, _setstate
        made: Any = type(cls)(cls.__name__, cls.__bases__, namespace)  # type: ignore[misc]
    else:
        made = cls
    written = cls.__dict__  # as a dataclass: a method the class writes itself stays
    for name, value in (
        ("__dataclass_fields__", fields),
        ("__dataclass_params__", _PARAMS),
        ("__match_args__", tuple(fields)),
        ("__setattr__", _setattr),
        ("__delattr__", _delattr),
    ):
        type.__setattr__(made, name, value)  # fmt: skip
    if "__init__" not in written:
        type.__setattr__(made, "__init__", _init(made, fields))
    for name, value in (("__eq__", _eq), ("__repr__", _repr)):
        if name not in written:
            type.__setattr__(made, name, value)
    if "__hash__" not in written or (written["__hash__"] is None and "__eq__" in written):  # only __eq__ dropped it
        type.__setattr__(made, "__hash__", _hash)
    return made  # type: ignore[no-any-return]


def _is_classvar(annotation: Any) -> bool:
    """``ClassVar[…]``, written as text (``from __future__ import annotations``) or not: not a field."""
    text = annotation if isinstance(annotation, str) else repr(annotation)
    return text.startswith(("ClassVar", "typing.ClassVar"))


def _field(cls: type, name: str, namespace: dict[str, Any]) -> dataclasses.Field[Any]:
    annotation = namespace["__annotations__"][name]
    given = namespace.get(name, _NO_DEFAULT)
    if isinstance(given, dataclasses.Field):
        if (given.init, given.repr, given.hash, given.compare, given.kw_only) not in _PLAIN:
            raise TypeError(f"{cls.__qualname__}.{name}: a record's field takes only a default or default_factory")
        field = given
        if given.default is _NO_DEFAULT:  # as a dataclass: the class attribute is the default, or none
            namespace.pop(name)
            type.__delattr__(cls, name)
        else:
            namespace[name] = given.default
            type.__setattr__(cls, name, given.default)
    else:
        field = dataclasses.field(default=given)
    field.name, field.type, field._field_type = name, annotation, _KIND  # type: ignore[attr-defined]
    return field


def _slot(cls: type, name: str) -> MemberDescriptorType | None:
    """Field ``name``'s slot descriptor, where the class or a base keeps the field in a slot, else None."""
    for klass in cls.__mro__:
        if name in klass.__dict__:
            found = klass.__dict__[name]
            return found if isinstance(found, MemberDescriptorType) else None
    return None


def _init(cls: type, fields: dict[str, dataclasses.Field[Any]]) -> Callable[..., None]:
    """The class's ``__init__``, compiled once: a dataclass's, each field set past the frozen ``__setattr__``
    through its slot's descriptor (``_slot_NAME(self, value)``, ~40 % cheaper a record than a dataclass's
    ``object.__setattr__``), or with ``object.__setattr__`` where it has no slot."""
    scope: dict[str, Any] = {"_set": object.__setattr__, "_FACTORY": _FACTORY}
    params, body = ["self"], []
    for name, field in fields.items():
        slot = _slot(cls, name)
        if slot is not None:
            scope[f"_slot_{name}"] = slot.__set__
        setter = f"_slot_{name}(self, " if slot is not None else f"_set(self, {name!r}, "
        if field.default_factory is not _NO_DEFAULT:
            scope[f"_factory_{name}"] = field.default_factory
            params.append(f"{name}=_FACTORY")
            body.append(f"{setter}_factory_{name}() if {name} is _FACTORY else {name})")
        elif field.default is not _NO_DEFAULT:
            scope[f"_default_{name}"] = field.default
            params.append(f"{name}=_default_{name}")
            body.append(f"{setter}{name})")
        else:
            if len(params) > 1 and params[-1].count("="):
                raise TypeError(f"{cls.__qualname__}: non-default argument {name!r} follows default argument")
            params.append(name)
            body.append(f"{setter}{name})")
    if hasattr(cls, "__post_init__"):
        body.append("self.__post_init__()")
    source = f"def __init__({', '.join(params)}):\n    " + ("\n    ".join(body) or "pass") + "\n"
    exec(source, scope)  # our own text, made from the class's field names
    init: Callable[..., None] = scope["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"
    return init
