"""Typed configuration trees: dataclasses whose fields carry their documentation, range and liveness.

Every component's configuration is a frozen dataclass deriving from
``Settings``; its fields are declared with ``param`` (a leaf: default, one-line
description, unit, bounds, choices, whether it may change while running) or
``section`` (a nested Settings). From that one declaration come:

- validation on construction (types, finite numbers, bounds, choices; a class
  adds its own cross-field rules in ``check``), one line naming the field;
- ``read_settings``: the strict YAML reading (unknown keys refused with a
  suggestion, key paths and the file in every error);
- ``leaves`` / ``replace_path`` / ``to_dict``: the flat dotted names the ROS
  nodes declare as parameters (with descriptors) and the params YAML they
  are generated into.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import typing
from dataclasses import dataclass, field
from typing import Any

from .config import Node, parse_yaml, read_text_file, require, suggest
from .errors import ConfigError

_SCALARS = (bool, int, float, str)


def param(default, doc: str, *, unit: str = "", lo: float | None = None, hi: float | None = None,
          lo_open: bool = False, hi_open: bool = False, choices: tuple[str, ...] | None = None,
          live: bool = False, empty_ok: bool = False):
    """A configuration leaf: its default, what it is for (one line), unit, bounds and whether it may change live."""
    meta = {"doc": doc, "unit": unit, "lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open,
            "choices": choices, "live": live, "empty_ok": empty_ok}
    if isinstance(default, list | dict | set):
        raise TypeError("settings defaults must be immutable (use a tuple)")
    return field(default=default, metadata=meta)


def section(cls, doc: str):
    """A nested configuration section with its own defaults."""
    return field(default_factory=cls, metadata={"doc": doc, "section": True})


@dataclass(frozen=True)
class Settings:
    """Base of every configuration dataclass: validates its fields from their declarations, then ``check``."""

    def __post_init__(self):
        owner = type(self).__name__
        hints = _hints(type(self))
        for f in dataclasses.fields(self):
            if f.metadata.get("section") or "doc" not in f.metadata:
                continue
            value = _coerce(owner, f.name, getattr(self, f.name), hints[f.name], f.metadata)
            object.__setattr__(self, f.name, value)
        self.check()

    def check(self) -> None:
        """Cross-field rules of a subclass (raise through ``require``)."""


@dataclass(frozen=True)
class Leaf:
    path: str  # dotted, e.g. "estimator.pf.n_particles"
    value: Any
    kind: type  # bool, int, float, str or tuple
    doc: str
    unit: str
    lo: float | None
    hi: float | None
    choices: tuple[str, ...] | None
    live: bool


@functools.cache
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _base_type(hint) -> type:
    """float, int, bool, str or tuple for a field's annotation (``X | None`` counts as X)."""
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    origin = typing.get_origin(hint)
    if origin in (tuple,):
        return tuple
    if args and origin is not None and origin is not tuple:
        return _base_type(args[0])
    return hint if isinstance(hint, type) else object


def _optional(hint) -> bool:
    return type(None) in typing.get_args(hint)


def _coerce(owner: str, name: str, value, hint, meta: dict):
    """The value checked against its declaration (ints become floats for float fields)."""
    kind = _base_type(hint)
    if value is None and _optional(hint):
        return None
    if kind is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        require(owner, name, value, ok, "must be a number")
        value = float(value)
        require(owner, name, value, math.isfinite(value), "must be a finite number")
    elif kind is int:
        require(owner, name, value, isinstance(value, int) and not isinstance(value, bool), "must be an integer")
    elif kind is bool:
        require(owner, name, value, isinstance(value, bool), "must be true or false")
    elif kind is str:
        require(owner, name, value, isinstance(value, str) and (value != "" or meta.get("empty_ok")),
                "must be a non-empty string")
    elif kind is tuple:
        require(owner, name, value, isinstance(value, tuple | list), "must be a list")
        value = tuple(value)
    lo, hi = meta.get("lo"), meta.get("hi")
    if kind in (int, float):
        if lo is not None:
            ok = value > lo if meta.get("lo_open") else value >= lo
            require(owner, name, value, ok, f"must be {'>' if meta.get('lo_open') else '>='} {lo:g}")
        if hi is not None:
            ok = value < hi if meta.get("hi_open") else value <= hi
            require(owner, name, value, ok, f"must be {'<' if meta.get('hi_open') else '<='} {hi:g}")
    choices = meta.get("choices")
    if choices is not None:
        require(owner, name, value, value in choices, f"one of {', '.join(map(str, choices))}")
    return value


# -- walking a tree -------------------------------------------------------------------------
def leaves(obj: Settings, prefix: str = "") -> list[Leaf]:
    """Every leaf of a configuration tree, depth first, with its dotted path."""
    out = []
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        path = f"{prefix}{f.name}"
        value = getattr(obj, f.name)
        if f.metadata.get("section"):
            out.extend(leaves(value, path + "."))
        elif "doc" in f.metadata:
            m = f.metadata
            out.append(Leaf(path, value, _base_type(hints[f.name]), m["doc"], m["unit"], m["lo"], m["hi"],
                            m["choices"], m["live"]))
    return out


def to_dict(obj: Settings) -> dict:
    """The tree as nested plain dicts (tuples as lists): what a YAML file of it holds."""
    out = {}
    for f in dataclasses.fields(obj):
        if "doc" not in f.metadata:
            continue
        value = getattr(obj, f.name)
        out[f.name] = to_dict(value) if f.metadata.get("section") else (list(value) if isinstance(value, tuple)
                                                                         else value)
    return out


def replace_path(obj: Settings, path: str, value) -> Settings:
    """A copy of the tree with the leaf at the dotted ``path`` set to ``value`` (validated)."""
    head, _, rest = path.partition(".")
    names = {f.name: f for f in dataclasses.fields(obj) if "doc" in f.metadata}
    if head not in names:
        raise ConfigError(type(obj).__name__, f"no setting '{head}'{suggest(head, names)}")
    f = names[head]
    if f.metadata.get("section"):
        if not rest:
            raise ConfigError(path, "is a section, not a setting")
        return dataclasses.replace(obj, **{head: replace_path(getattr(obj, head), rest, value)})
    if rest:
        raise ConfigError(path, f"'{head}' is a setting, not a section")
    return dataclasses.replace(obj, **{head: value})


def override(obj: Settings, values: dict[str, Any]) -> Settings:
    """Several dotted-path replacements at once."""
    for path, value in values.items():
        obj = replace_path(obj, path, value)
    return obj


def read_settings(cls: type[Settings], node: Node, base: Settings | None = None) -> Settings:
    """A tree of ``cls`` from a YAML mapping: keys as the field names, missing ones from ``base`` (or the defaults).

    Unknown keys are refused with a suggestion; a bad value fails with the file and key path.
    """
    base = base if base is not None else cls()
    if node.value is None:
        return base
    fields_ = {f.name: f for f in dataclasses.fields(cls) if "doc" in f.metadata}
    children = node.mapping(optional=list(fields_))
    changes = {}
    for name, child in children.items():
        f = fields_[name]
        if f.metadata.get("section"):
            changes[name] = read_settings(type(getattr(base, name)), child, getattr(base, name))
        else:
            changes[name] = _read_leaf(child, _hints(cls)[name])
    try:
        return dataclasses.replace(base, **changes)
    except ConfigError as exc:  # a field's rule: say where in the file
        field_name = exc.what.split("=", 1)[0]
        at = children[field_name] if field_name in children else node
        at.fail(exc.what)


_READ_FILES: dict = {}  # (class, path, text) -> its settings: each content of a file is parsed once per process


def read_settings_file(cls: type[Settings], path: str) -> Settings:
    """``read_settings`` of a YAML file, parsed once per process while its text is the same.

    Every trial of an experiment loads the same profiles (pure-Python YAML:
    ~10 ms each, several per trial); the text is still read each time, so an
    edited file is read anew and a missing one fails as before. The records
    are frozen, so sharing one between callers is safe.
    """
    text = read_text_file(path)
    key = (cls, str(path), text)
    if key not in _READ_FILES:
        _READ_FILES[key] = read_settings(cls, Node(parse_yaml(text, str(path)), str(path), ""))
    return _READ_FILES[key]


def _read_leaf(node: Node, hint):
    kind = _base_type(hint)
    if node.value is None and _optional(hint):
        return None
    if kind is float:
        return node.number()
    if kind is int:
        return node.integer()
    if kind is bool:
        return node.boolean()
    if kind is str:
        return node.string()
    if kind is tuple:
        return tuple(item.value for item in node.sequence())
    return node.value
