"""Parameter sets: ROS parameter YAML files mapped onto the models' dataclasses.

A parameter set overrides any field of the participants' parameter
dataclasses (``SpeedLoopParams``, ``DriveParams``, ``DrivetrainParams`` and
the dataclasses nested in them), in the ROS parameter file layout::

    gearbox:
      ros__parameters:
        mesh:
          half_backlash: 80.0e-6      # [m]
        bearing1:
          clearance: 30.0e-6          # [m]
    motor:
      ros__parameters:
        motor:
          v_dc: 540.0                 # [V]

Units are the SI units the dataclass fields document (``mgs_*/params.py``).
Validation happens once, before any node starts: an unknown participant or
field, a wrong type, or a value the dataclass refuses raises
:class:`ParameterError` naming the field path and the file.  A field whose
default is ``None`` (an optional sub-structure such as ``gear_pair``) takes a
mapping of the fields of its documented type.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Dict, Mapping

from .guard.inputs import load_yaml, number_hint, read_text_file, short_repr

PARTICIPANTS = ("controller", "motor", "gearbox")


class ParameterError(ValueError):
    """A parameter file that cannot be applied; names the field path and the file."""


def _optional_types() -> Dict[str, type]:
    from mgs_gearbox.geometry import GearPairParams
    return {"gear_pair": GearPairParams}


def apply_overrides(params: Any, overrides: Mapping[str, Any], where: str) -> Any:
    """A copy of dataclass ``params`` with ``overrides`` applied recursively."""
    if not isinstance(overrides, Mapping):
        raise ParameterError(f"{where}: expected a mapping of fields, got {short_repr(overrides)}")
    fields = {f.name: f for f in dataclasses.fields(params)}
    changes: Dict[str, Any] = {}
    for key, value in overrides.items():
        path = f"{where}.{key}"
        if key not in fields:
            raise ParameterError(f"{where}.{key if isinstance(key, str) else short_repr(key)}: unknown field; fields of {type(params).__name__}: {sorted(fields)}")
        current = getattr(params, key)
        f = fields[key]
        if dataclasses.is_dataclass(current):
            changes[key] = apply_overrides(current, value, path)
        elif current is None and key in _optional_types():
            changes[key] = apply_overrides(_optional_types()[key](), value, path)
        else:
            changes[key] = _check_value(path, current, value, f)
    try:
        return dataclasses.replace(params, **changes)
    except (ValueError, TypeError) as exc:
        raise ParameterError(f"{where}: {exc}") from None


def _check_value(path: str, current: Any, value: Any, f: dataclasses.Field) -> Any:
    unit = f.metadata.get("unit", "")
    if isinstance(current, bool):
        if not isinstance(value, bool):
            raise ParameterError(f"{path}: must be true or false, got {short_repr(value)}")
        return value
    if isinstance(current, (int, float)) or (current is None and isinstance(value, (int, float))):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"{path}: must be a number in [{unit}], got {short_repr(value)}{number_hint(value)}")
        if abs(value) > 1e300:
            raise ParameterError(f"{path}: out of range, got {short_repr(value)}")
        if isinstance(current, int) and not isinstance(current, bool) and not float(value).is_integer():
            raise ParameterError(f"{path}: must be an integer, got {value!r}")
        if not math.isfinite(float(value)):
            raise ParameterError(f"{path}: must be finite, got {value!r}")
        return type(current)(value) if current is not None else float(value)
    if isinstance(current, str):
        if not isinstance(value, str):
            raise ParameterError(f"{path}: must be a string, got {short_repr(value)}")
        return value
    raise ParameterError(f"{path}: cannot be set from a parameter file (type {type(current).__name__})")


def load_parameter_file(path: Path) -> Dict[str, Dict[str, Any]]:
    """The per-participant overrides of a parameter file (checked for layout)."""
    path = Path(path)
    raw = load_yaml(read_text_file(path, "parameter file", ParameterError), str(path), ParameterError)
    raw = raw or {}
    if not isinstance(raw, dict):
        raise ParameterError(f"{path}: a parameter file maps participants to ros__parameters")
    out = {}
    for name, block in raw.items():
        if name not in PARTICIPANTS:
            raise ParameterError(f"{path}: unknown participant {short_repr(name)}; known: {list(PARTICIPANTS)}")
        if not isinstance(block, dict) or set(block) != {"ros__parameters"}:
            raise ParameterError(f"{path}: {name}: expected exactly one key 'ros__parameters'")
        out[name] = block["ros__parameters"] or {}
    return out


def check_parameter_file(path: Path, scenario) -> Dict[str, Dict[str, Any]]:
    """Load a parameter file and apply it to the default models once, so any error
    shows before a node starts; returns the overrides."""
    from .physics import check_consistency, effective_params
    overrides = load_parameter_file(path)
    for name, ov in overrides.items():
        effective_params(name, scenario, ov, f"{Path(path).name}: {name}")
    try:
        check_consistency(scenario, overrides, Path(path).name)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None
    return overrides
