"""ROS parameters declared from the configuration dataclasses: one parameter per leaf, with its descriptor.

A leaf ``estimator.pf.n_particles`` becomes a parameter of that dotted name
(nested in the params YAML), with the leaf's description and unit, its range
(a floating point or integer range), its choices, and ``read_only`` unless
the leaf is live. Values are read back into the dataclasses, so the same
validation refuses a bad start value (one line, the node exits) and a bad
live change (the set is refused with the reason).
"""

from __future__ import annotations

import math
import sys

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.parameter import Parameter

from ..errors import ConfigError, QrnavError
from ..settings import Leaf, Settings, leaves, override

_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
          float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING,
          tuple: ParameterType.PARAMETER_DOUBLE_ARRAY}


def descriptor(leaf: Leaf, prefix: str = "") -> ParameterDescriptor:
    doc = leaf.doc + (f" [{leaf.unit}]" if leaf.unit else "")
    if leaf.choices:
        doc += f" (one of {', '.join(leaf.choices)})"
    d = ParameterDescriptor(name=prefix + leaf.path, type=_TYPES.get(leaf.kind, ParameterType.PARAMETER_NOT_SET),
                            description=doc, read_only=not leaf.live)
    if leaf.kind is float and (leaf.lo is not None or leaf.hi is not None):
        lo = leaf.lo if leaf.lo is not None else -sys.float_info.max
        hi = leaf.hi if leaf.hi is not None else sys.float_info.max
        d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    elif leaf.kind is int and (leaf.lo is not None or leaf.hi is not None):
        d.integer_range = [IntegerRange(from_value=int(leaf.lo if leaf.lo is not None else -(2**63)),
                                        to_value=int(leaf.hi if leaf.hi is not None else 2**63 - 1), step=1)]
    if leaf.choices:
        d.additional_constraints = "one of: " + ", ".join(leaf.choices)
    return d


def _ros_value(leaf: Leaf):
    return [float(v) for v in leaf.value] if leaf.kind is tuple else leaf.value


def declare(node, config: Settings, prefix: str = "", skip: tuple[str, ...] = ()) -> list[Leaf]:
    """Declare every leaf of ``config`` (dotted names under ``prefix``) on the node; returns the leaves declared."""
    out = []
    for leaf in leaves(config):
        if any(leaf.path == s or leaf.path.startswith(s + ".") for s in skip):
            continue
        name = prefix + leaf.path
        value = _ros_value(leaf)
        try:
            if leaf.kind is tuple and not value:
                node.declare_parameter(name, Parameter.Type.DOUBLE_ARRAY, descriptor(leaf, prefix))
            else:
                node.declare_parameter(name, value, descriptor(leaf, prefix))
        except Exception as exc:  # noqa: BLE001 (rclpy raises several types for a bad override: one line)
            raise ConfigError(f"parameter {name}", _reason(exc)) from None
        out.append(leaf)
    return out


def _reason(exc: Exception) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return text[:300]


def read(node, config: Settings, declared: list[Leaf], prefix: str = "") -> Settings:
    """The config with every declared parameter's current value (validated by the dataclasses)."""
    values = {}
    for leaf in declared:
        p = node.get_parameter(prefix + leaf.path)
        values[leaf.path] = _python_value(p.value, leaf, prefix)
    try:
        return override(config, values)
    except QrnavError as exc:
        raise ConfigError(f"parameter {prefix}{_field_of(exc)}", exc.what) from None


def _python_value(value, leaf: Leaf, prefix: str):
    if leaf.kind is tuple:
        return tuple(value or ())
    if leaf.kind is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if leaf.kind is float and isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"parameter {prefix}{leaf.path}", f"{value!r} is not a finite number")
    return value


def _field_of(exc: QrnavError) -> str:
    return exc.what.split("=", 1)[0] if "=" in exc.what else exc.where


def check_change(config: Settings, declared: dict[str, Leaf], params, prefix: str = "") -> tuple[Settings | None, str]:
    """A live change: the new config, or None and the reason it is refused."""
    values = {}
    for prm in params:
        path = prm.name.removeprefix(prefix)
        leaf = declared.get(path)
        if leaf is None:
            continue  # not ours (use_sim_time and the like)
        if not leaf.live:
            return None, f"{prm.name} is read at start: restart the node to change it"
        try:
            values[path] = _python_value(prm.value, leaf, prefix)
        except QrnavError as exc:
            return None, str(exc)
    try:
        return override(config, values), ""
    except QrnavError as exc:
        return None, f"{exc.what}"
