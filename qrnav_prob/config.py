"""Strict YAML reading: key paths in every error, unknown keys refused with a suggestion.

Everything read from a file is validated once here, at the edge (config
dataclasses check their own fields with ``require``); the core then trusts its
typed records.
"""

from __future__ import annotations

import difflib
import math
import stat
import typing
from pathlib import Path
from typing import Any

import yaml

from .errors import ConfigError, QrnavError

MAX_FILE_BYTES = 4 * 1024 * 1024  # a map or config of a building is a few tens of kB; beyond this, refuse
MAX_NESTING = 64  # mappings and lists inside each other; a real file nests a handful deep


def read_text_file(path: str | Path, error: type[QrnavError] = ConfigError, max_bytes: int = MAX_FILE_BYTES) -> str:
    """A regular UTF-8 text file's contents, or one-line errors: missing, not a regular file, too large, not UTF-8.

    Devices, FIFOs and sockets (or symlinks to them) are refused before they are opened: reading
    /dev/zero never ends, and opening a FIFO blocks until a writer comes.
    """
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise error(str(path), "no such file") from None
    except OSError as exc:
        raise error(str(path), f"cannot read: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise error(str(path), f"{kind}: expected a text file")
    if st.st_size > max_bytes:
        raise error(str(path), f"{st.st_size} bytes: larger than the {max_bytes // (1024 * 1024)} MB accepted")
    try:
        with open(path, "rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as exc:
        raise error(str(path), f"cannot read: {exc.strerror}") from None
    if len(data) > max_bytes:
        raise error(str(path), f"larger than the {max_bytes // (1024 * 1024)} MB accepted")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(str(path), f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})") from None


def load_yaml(path: str | Path, error: type[QrnavError] = ConfigError) -> Any:
    """Read a YAML file, turning I/O and syntax problems into one-line errors."""
    return parse_yaml(read_text_file(path, error), str(path), error)


def parse_yaml(text: str, source: str, error: type[QrnavError] = ConfigError) -> Any:
    """YAML text to plain data: no aliases, bounded nesting, no duplicate keys; one-line errors.

    Aliases are refused outright: a recursive one (``a: &r [*r]``) never ends and ten levels of nine
    aliases (under 1 kB) expand to a billion nodes; nobody needs them in a map or a config file.
    """
    try:
        depth = 0
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, yaml.AliasEvent):
                line = event.start_mark.line + 1
                raise error(source, f"YAML aliases are not accepted (*{event.anchor} at line {line})")
            if isinstance(event, yaml.CollectionStartEvent):
                depth += 1
                if depth > MAX_NESTING:
                    raise error(source, f"nested deeper than {MAX_NESTING} levels (line {event.start_mark.line + 1})")
            elif isinstance(event, yaml.CollectionEndEvent):
                depth -= 1
        loader = yaml.SafeLoader(text)
        try:
            root = loader.get_single_node()
            if root is None:
                return None
            _refuse_duplicate_keys(root, "", source, error)
            return loader.construct_document(root)
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise error(source, f"YAML syntax error{line}: {problem}") from None
    except QrnavError:
        raise
    except (ValueError, OverflowError, RecursionError) as exc:  # e.g. a timestamp PyYAML cannot build
        raise error(source, f"unreadable value: {exc}") from None


def _refuse_duplicate_keys(node: yaml.Node, path: str, file: str, error: type[QrnavError]) -> None:
    """PyYAML silently keeps the last of two equal keys; we refuse the file instead."""
    if isinstance(node, yaml.MappingNode):
        seen = set()
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node)
            child = f"{path}.{key}" if path else str(key)
            if key in seen:
                raise error(f"{file}: {child}", f"duplicate key '{key}' (line {key_node.start_mark.line + 1})")
            seen.add(key)
            _refuse_duplicate_keys(value_node, child, file, error)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _refuse_duplicate_keys(item, f"{path}[{i}]", file, error)


def suggest(key: str, valid: typing.Iterable[str]) -> str:
    """' (did you mean X?)' for the closest valid key, or ''."""
    close = difflib.get_close_matches(str(key), list(valid), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else ""


class Node:
    """A position inside a parsed YAML document, for precise error messages."""

    def __init__(self, value: Any, file: str, path: str, error: type[QrnavError] = ConfigError):
        self.value = value
        self.file = file
        self.path = path
        self.error = error

    def fail(self, what: str) -> typing.NoReturn:
        where = f"{self.file}: {self.path}" if self.path else self.file
        raise self.error(where, what)

    def child(self, key: str | int) -> Node:
        sep = "" if isinstance(key, int) or not self.path else "."
        part = f"[{key}]" if isinstance(key, int) else str(key)
        return Node(None, self.file, f"{self.path}{sep}{part}", self.error)

    # -- structure -------------------------------------------------------
    def mapping(self, required: typing.Iterable[str] = (), optional: typing.Iterable[str] = ()) -> dict:
        """The value as a dict of child Nodes, refusing missing and unknown keys."""
        if not isinstance(self.value, dict):
            self.fail(f"expected a mapping, got {_kind(self.value)}")
        required, optional = list(required), list(optional)
        valid = required + optional
        out = {}
        for key, val in self.value.items():
            if not isinstance(key, str):
                self.fail(f"key {key!r} is not a string")
            if valid and key not in valid:
                self.child(key).fail(f"unknown key '{key}'{suggest(key, valid)}")
            node = self.child(key)
            node.value = val
            out[key] = node
        for key in required:
            if key not in out:
                self.fail(f"missing key '{key}'")
        return out

    def items(self) -> list[tuple[str, Node]]:
        """Free-form mapping (keys are names, e.g. nodes); keys must be strings."""
        if not isinstance(self.value, dict):
            self.fail(f"expected a mapping, got {_kind(self.value)}")
        out = []
        for key, val in self.value.items():
            if not isinstance(key, str):
                self.fail(f"key {key!r} is not a string")
            node = self.child(key)
            node.value = val
            out.append((key, node))
        return out

    def sequence(self, length: int | None = None) -> list[Node]:
        if not isinstance(self.value, list):
            self.fail(f"expected a list, got {_kind(self.value)}")
        if length is not None and len(self.value) != length:
            self.fail(f"expected {length} items, got {len(self.value)}")
        out = []
        for i, val in enumerate(self.value):
            node = self.child(i)
            node.value = val
            out.append(node)
        return out

    # -- scalars ---------------------------------------------------------
    def number(self, minimum: float | None = None, positive: bool = False) -> float:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int | float):
            self.fail(f"expected a number, got {_kind(v)} {v!r}")
        v = float(v)
        if not math.isfinite(v):
            self.fail(f"expected a finite number, got {v!r}")
        if positive and v <= 0:
            self.fail(f"must be > 0, got {v!r}")
        if minimum is not None and v < minimum:
            self.fail(f"must be >= {minimum}, got {v!r}")
        return v

    def integer(self, minimum: int | None = None) -> int:
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(f"expected an integer, got {_kind(v)} {v!r}")
        if minimum is not None and v < minimum:
            self.fail(f"must be >= {minimum}, got {v!r}")
        return int(v)

    def string(self, choices: typing.Iterable[str] | None = None) -> str:
        v = self.value
        if not isinstance(v, str) or not v:
            self.fail(f"expected a non-empty string, got {_kind(v)} {v!r}")
        if choices is not None:
            choices = list(choices)
            if v not in choices:
                self.fail(f"unknown value '{v}'{suggest(v, choices)}; expected one of {', '.join(choices)}")
        return v

    def boolean(self) -> bool:
        if not isinstance(self.value, bool):
            self.fail(f"expected true or false, got {_kind(self.value)} {self.value!r}")
        return self.value

    def point(self) -> tuple[float, float]:
        a, b = self.sequence(2)
        return a.number(), b.number()


def _kind(v: Any) -> str:
    if v is None:
        return "nothing"
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean"}.get(
        type(v), type(v).__name__
    )


def require(owner: str, field: str, value: Any, ok: bool, rule: str) -> None:
    """Raise a one-line ConfigError naming the field, its value and the rule it breaks."""
    if not ok:
        raise ConfigError(owner, f"{field}={value!r}: {rule}")


def picture_path(flag: str, value: str) -> str:
    """Where a --png picture goes: a .png path (one is appended to a name without a suffix), its folder made;
    a one-line QrnavError for another suffix or a folder that cannot be made."""
    path = Path(value)
    if path.suffix == "":
        path = path.with_suffix(".png")
    elif path.suffix.lower() != ".png":
        raise QrnavError(flag, f"'{value}': a picture is written as PNG; name it *.png")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise QrnavError(flag, f"'{value}': cannot make its folder ({exc.strerror})") from None
    if path.is_dir():
        raise QrnavError(flag, f"'{value}' is a folder; give a file name")
    return str(path)
