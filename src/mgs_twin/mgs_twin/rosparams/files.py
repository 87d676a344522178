"""Standard rcl parameter files (and ``-p``) mapped onto the participants' parameters.

An rcl file maps node names to ``ros__parameters``::

    /**:                       # every node: each parameter goes to the participants that have it
      ros__parameters:
        iq_max: 20.0
    /mgs/gearbox:              # fully qualified (the twin's namespace), or just "gearbox"
      ros__parameters:
        mesh.half_backlash: 80.0e-6     # dotted, as rcl flattens nested keys ...
        bearing1:                       # ... or nested
          clearance: 30.0e-6

Parameter names are the fields of the participants' parameter dataclasses
(``SpeedLoopParams``, ``DriveParams``, ``DrivetrainParams``), nested with
dots.  Everything is checked before a node starts: an unknown node or
parameter, a wrong type or a value out of range raises
:class:`mgs_twin.config.ParameterError` naming it and the file.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Dict, Iterable, Mapping, Optional, Tuple

import yaml

from ..config import PARTICIPANTS, ParameterError


def _nest(flat: Mapping[str, Any]) -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    for key, value in flat.items():
        parts = str(key).split(".")
        d = out
        for p in parts[:-1]:
            d = d.setdefault(p, {})
            if not isinstance(d, dict):
                raise ParameterError(f"parameter {key!r}: {p!r} is both a value and a group")
        if isinstance(value, dict):
            d.setdefault(parts[-1], {}).update(_nest(value))
        else:
            d[parts[-1]] = value
    return out


def _participant(node: str, namespace: str, where: str) -> Optional[str]:
    """The participant a node name in a file or ``-p NODE:`` names; None for ``/**``."""
    ns = "/" + namespace.strip("/")
    if node in ("/**", "**"):
        return None
    name = node
    for prefix in (ns + "/", ns.lstrip("/") + "/", "/**/", "/"):
        if name.startswith(prefix):
            name = name[len(prefix):]
            break
    if name not in PARTICIPANTS:
        raise ParameterError(f"{where}: unknown node {node!r}; the twin's nodes with parameters are "
                             f"{[f'{ns}/{p}' for p in PARTICIPANTS]} (or /**)")
    return name


def _has(params: Any, path: Tuple[str, ...]) -> bool:
    obj = params
    for p in path:
        if not dataclasses.is_dataclass(obj) or p not in {f.name for f in dataclasses.fields(obj)}:
            return False
        obj = getattr(obj, p)
    return True


def _leaves(d: Mapping[str, Any], prefix: Tuple[str, ...] = ()) -> Iterable[Tuple[Tuple[str, ...], Any]]:
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _leaves(v, prefix + (k,))
        else:
            yield prefix + (k,), v


def _put(d: Dict[str, Any], path: Tuple[str, ...], value: Any) -> None:
    for p in path[:-1]:
        d = d.setdefault(p, {})
    d[path[-1]] = value


def merge_into(overrides: Dict[str, Dict[str, Any]], node: Optional[str], params: Mapping[str, Any],
               scenario, where: str) -> None:
    """Add ``params`` (flat dotted or nested) for participant ``node`` (None: every
    participant that has each parameter) to ``overrides``."""
    from ..physics import default_params
    nested = _nest(params)
    for path, value in _leaves(nested):
        if node is not None and not _has(default_params(node, scenario), path):
            from ..config import apply_overrides       # its message names the field and lists the known ones
            ov: Dict[str, Any] = {}
            _put(ov, path, value)
            label = where if where.endswith(node) else f"{where}: {node}"
            apply_overrides(default_params(node, scenario), ov, label)
        names = [node] if node is not None else [p for p in PARTICIPANTS if _has(default_params(p, scenario), path)]
        if not names:
            raise ParameterError(f"{where}: unknown parameter {'.'.join(path)!r} for any of the twin's nodes "
                                 f"{list(PARTICIPANTS)}")
        for n in names:
            _put(overrides.setdefault(n, {}), path, value)


def load_rcl_file(path: Path, scenario, namespace: str = "mgs",
                  overrides: Optional[Dict[str, Dict[str, Any]]] = None) -> Dict[str, Dict[str, Any]]:
    """The participants' overrides from an rcl parameter file (added to ``overrides``)."""
    path = Path(path)
    out = {} if overrides is None else overrides
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read: {exc}") from None
    except yaml.YAMLError as exc:
        raise ParameterError(f"{path}: not valid YAML: {exc}") from None
    if not isinstance(raw, dict):
        raise ParameterError(f"{path}: an rcl parameter file maps node names to ros__parameters")
    for node, block in raw.items():
        where = f"{path}: {node}"
        if not isinstance(block, dict) or set(block) != {"ros__parameters"}:
            raise ParameterError(f"{where}: expected exactly one key 'ros__parameters'")
        merge_into(out, _participant(str(node), namespace, where), block["ros__parameters"] or {}, scenario, where)
    return out


def overrides_from_ros_args(ros, scenario, namespace: str = "mgs",
                            base: Optional[Dict[str, Dict[str, Any]]] = None) -> Dict[str, Dict[str, Any]]:
    """Overrides from ``--ros-args`` (files first, then ``-p`` in order), checked
    against the models (unknown, wrong type, out of range: ParameterError naming it)."""
    from ..physics import check_consistency, effective_params
    out: Dict[str, Dict[str, Any]] = {k: dict(v) for k, v in (base or {}).items()}

    def add(part: Dict[str, Dict[str, Any]], where: str) -> None:
        for name, ov in part.items():
            effective_params(name, scenario, ov, f"{where}: {name}")      # names the source of a bad value
            for path, value in _leaves(ov):
                _put(out.setdefault(name, {}), path, value)

    for f in ros.params_files:
        add(load_rcl_file(f, scenario, namespace), str(f))
    for node, name, value in ros.params:
        if name == "use_sim_time":
            continue                        # every twin node runs on sim time already
        where = "--ros-args -p"
        part: Dict[str, Dict[str, Any]] = {}
        merge_into(part, None if node is None else _participant(node, namespace, where), {name: value},
                   scenario, where)
        add(part, where)
    for name, ov in out.items():
        effective_params(name, scenario, ov, f"--ros-args: {name}")
    try:
        check_consistency(scenario, out, "--ros-args")
    except ValueError as exc:
        raise ParameterError(str(exc)) from None
    return out
