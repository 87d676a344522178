"""A model's parameter dataclass as read-only ROS parameters with descriptors.

Each field (nested dataclasses flattened with dots, as rcl names nested
parameters) becomes a parameter of the participant's node, read-only, its
descriptor saying the unit, the source and, where the field declares one,
the allowed range (``metadata={"unit", "source", "range"}``, e.g.
``mgs_monitor._params.param``).  ``ros2 param list / describe`` tools (or
``rclpy`` clients of ``~/describe_parameters``) see the twin's physics.
"""
from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any, Iterable, List, Tuple

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


def flatten(params: Any, prefix: str = "") -> Iterable[Tuple[str, Any, dataclasses.Field]]:
    """(dotted name, value, field) of every settable leaf of a parameter dataclass."""
    for f in dataclasses.fields(params):
        v = getattr(params, f.name)
        name = prefix + f.name
        if dataclasses.is_dataclass(v):
            yield from flatten(v, name + ".")
        elif isinstance(v, (bool, int, float, str)) and not (isinstance(v, float) and not math.isfinite(v)):
            yield name, v, f
        elif isinstance(v, (tuple, list)) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                        for x in v):
            yield name, [float(x) for x in v], f


def declare_parameters(node, params: Any) -> List[str]:
    """Declare ``params`` on ``node`` (read-only, with descriptors); returns the names."""
    names = []
    for name, value, f in flatten(params):
        unit = f.metadata.get("unit", "")
        source = f.metadata.get("source", "")
        desc = ParameterDescriptor(name=name, read_only=True,
                                   description=f"[{unit}] {source}".strip() if (unit or source) else "",
                                   additional_constraints=f"unit: {unit}" if unit else "")
        lo, hi = f.metadata.get("range", (None, None))
        if isinstance(value, float) and (lo is not None or hi is not None):
            big = sys.float_info.max
            desc.floating_point_range = [FloatingPointRange(from_value=float(-big if lo is None else max(lo, -big)),
                                                            to_value=float(big if hi is None else min(hi, big)))]
        elif isinstance(value, int) and not isinstance(value, bool) and lo is not None and hi is not None:
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi))]
        try:
            node.declare_parameter(name, value, desc)
        except Exception:  # noqa: BLE001 - a value outside a range its own default breaks: declare without it
            desc.floating_point_range = []
            desc.integer_range = []
            node.declare_parameter(name, value, desc)
        names.append(name)
    return names
