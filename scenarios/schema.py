"""Walking the scenario spec's schema and phrasing what a key expects, for one-line errors.

Shared by :mod:`scenarios.loader` (pydantic errors of a whole file) and :mod:`scenarios.shift`
(checks of ``[shift]`` targets), so both say e.g. ``expected a number between 0 and 1``.
"""

from __future__ import annotations

import json
import types
import typing
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any, Literal

import pydantic
from pydantic import BaseModel, TypeAdapter
from pydantic.fields import FieldInfo

Path_ = tuple[str, ...]


@dataclass(frozen=True)
class Node:
    """One place in the schema tree.

    ``kind`` is ``model`` (a section: ``annotation`` is its class), ``dict`` (a table with
    free keys: ``key_type`` and ``annotation`` = the value type) or ``leaf`` (a value:
    ``annotation`` is its type, ``metadata`` its constraints such as ``Ge(ge=0)``).
    """

    kind: Literal["model", "dict", "leaf"]
    annotation: Any
    metadata: tuple[Any, ...] = ()
    key_type: Any = None

    def allowed_keys(self, hidden: frozenset[str] = frozenset()) -> list[str]:
        """The keys allowed below this node (model fields or enum dict keys)."""
        if self.kind == "model":
            return [name for name in self.annotation.model_fields if name not in hidden]
        if (
            self.kind == "dict"
            and isinstance(self.key_type, type)
            and issubclass(self.key_type, Enum)
        ):
            return [member.value for member in self.key_type]
        return []

    def adapter(self) -> TypeAdapter:
        """A validator of one value of this node (finite numbers only, as the spec's models)."""
        annotation = (
            typing.Annotated[self.annotation, *self.metadata] if self.metadata else self.annotation
        )
        config = None if self.kind == "model" else pydantic.ConfigDict(allow_inf_nan=False)
        return TypeAdapter(annotation, config=config)


def _unwrap(annotation: Any) -> tuple[Any, tuple[Any, ...]]:
    """Split ``Annotated[T, Field(ge=...)]`` into ``T`` and its constraints."""
    if typing.get_origin(annotation) is typing.Annotated:
        base, *extras = typing.get_args(annotation)
        metadata: list[Any] = []
        for extra in extras:
            metadata.extend(extra.metadata if isinstance(extra, FieldInfo) else [extra])
        return base, tuple(metadata)
    return annotation, ()


def _node_for(annotation: Any, metadata: tuple[Any, ...]) -> Node:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return Node("model", annotation)
    if typing.get_origin(annotation) is dict:
        key_type, value_type = typing.get_args(annotation) or (str, Any)
        return Node("dict", value_type, key_type=key_type)
    if annotation is dict:
        return Node("dict", Any, key_type=str)
    return Node("leaf", annotation, metadata)


def node_at(model: type[BaseModel], path: typing.Sequence[str | int]) -> Node | None:
    """The schema node at a dotted path of ``model`` (``None`` if no such key)."""
    node = Node("model", model)
    for key in path:
        if node.kind == "model":
            field = node.annotation.model_fields.get(str(key))
            if field is None:
                return None
            node = _node_for(field.annotation, tuple(field.metadata))
        elif node.kind == "dict":
            allowed = node.allowed_keys()
            if allowed and str(key) not in allowed:
                return None
            node = _node_for(*_unwrap(node.annotation))
        else:
            return None
    return node


def leaf_kind(node: Node) -> Literal["int", "float", "categorical"]:
    """How the shift dial moves a leaf: numbers interpolate, everything else switches."""
    if node.annotation is bool:
        return "categorical"
    if node.annotation is int:
        return "int"
    if node.annotation is float:
        return "float"
    return "categorical"


def _num(value: float) -> str:
    return f"{value:g}"


def _bounds_phrase(metadata: tuple[Any, ...]) -> str:
    lower = [(">=", m.ge) for m in metadata if getattr(m, "ge", None) is not None]
    lower += [(">", m.gt) for m in metadata if getattr(m, "gt", None) is not None]
    upper = [("<=", m.le) for m in metadata if getattr(m, "le", None) is not None]
    upper += [("<", m.lt) for m in metadata if getattr(m, "lt", None) is not None]
    if lower and upper and lower[0][0] == ">=" and upper[0][0] == "<=":
        return f" between {_num(lower[0][1])} and {_num(upper[0][1])}"
    parts = [f"{op} {_num(v)}" for op, v in lower + upper]
    return (" " + " and ".join(parts)) if parts else ""


def _type_phrase(annotation: Any) -> str:
    if annotation is bool:
        return "true or false"
    if annotation is int:
        return "an integer"
    if annotation is float:
        return "a number"
    if annotation is str:
        return "a string"
    if isinstance(annotation, type) and issubclass(annotation, Enum):
        return "one of " + ", ".join(f"'{m.value}'" for m in annotation)
    if annotation is Path:
        return "a path (string)"
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(annotation) if a is not type(None)]
        return " or ".join(_type_phrase(a) for a in options)
    if origin is tuple:
        return "a list"
    return f"a {getattr(annotation, '__name__', str(annotation))}"


def expected_phrase(node: Node) -> str:
    """What a key expects, e.g. ``a number between 0 and 1``, ``an integer >= 0``, ``a table``."""
    if node.kind in ("model", "dict"):
        return "a table"
    return _type_phrase(node.annotation) + _bounds_phrase(node.metadata)


def format_value(value: Any) -> str:
    """A value as the user wrote it in TOML terms."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, str):
        return repr(value)
    return str(value)


HIDDEN_TOP_KEYS = frozenset({"shift_level", "shift_axes", "source"})
"""Fields of :class:`Scenario` set by the loader, never written in a file."""


def describe_error(model: type[BaseModel], error: dict[str, Any]) -> str:
    """One pydantic error as ``dotted.key: what was expected, got what``."""
    loc = [str(part) for part in error["loc"]]
    kind = error["type"]
    if loc and loc[-1] == "[key]":  # a bad key of a free table (e.g. demand.flow_scale)
        parent = node_at(model, loc[:-2])
        expected = ", ".join(parent.allowed_keys()) if parent else ""
        return f"{'.'.join(loc[:-1])}: unknown key (expected one of: {expected})"
    where = ".".join(loc)
    if kind == "extra_forbidden":
        parent = node_at(model, loc[:-1])
        hidden = HIDDEN_TOP_KEYS if len(loc) == 1 else frozenset()
        expected = ", ".join(parent.allowed_keys(hidden)) if parent else ""
        return f"{where}: unknown key (expected one of: {expected})"
    if kind == "value_error":
        message = str(error["msg"]).removeprefix("Value error, ")
        return f"{where}: {message}" if where and not message.startswith(where) else message
    if kind == "missing":
        return f"{where}: missing required key"
    node = node_at(model, loc)
    expected = expected_phrase(node) if node else "a valid value"
    return f"{where}: expected {expected}, got {format_value(error.get('input'))}"


def validate_strict(adapter_or_model: Any, data: Any) -> Any:
    """Validate TOML-shaped data strictly (no ``"1.5"`` for a number, no ``1`` for a bool).

    Goes through JSON so that enums, paths and tuples accept their TOML spelling (strings,
    lists) while strict mode still refuses wrong types. TOML dates become strings.
    """
    text = json.dumps(data, default=str)
    if isinstance(adapter_or_model, type) and issubclass(adapter_or_model, BaseModel):
        return adapter_or_model.model_validate_json(text, strict=True)
    return adapter_or_model.validate_json(text, strict=True)


ValidationError = pydantic.ValidationError
