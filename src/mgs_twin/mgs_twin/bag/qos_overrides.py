"""``--qos-profile-overrides-path FILE``: rosbag2's QoS override file.

The format of ``ros2 bag play/record --qos-profile-overrides-path`` (rosbag2's
README, "Overriding QoS Profiles"): a YAML mapping from topic name to a profile
whose keys are those of ``rclpy.qos.QoSProfile``::

    /mgs/gearbox/state:
      history: keep_last        # keep_last | keep_all | system_default
      depth: 100
      reliability: reliable     # reliable | best_effort | system_default
      durability: volatile      # volatile | transient_local | system_default
      deadline: {sec: 0, nsec: 0}
      lifespan: {sec: 0, nsec: 0}
      liveliness: automatic     # automatic | manual_by_topic | system_default
      liveliness_lease_duration: {sec: 0, nsec: 0}
      avoid_ros_namespace_conventions: false

Keys left out keep the recorded profile's value.  An unknown key or value, a
negative depth or duration, or a topic that is not a mapping is refused, naming
the file, the topic and the key.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict

import yaml

_CHOICES = {
    "history": ("keep_last", "keep_all", "system_default"),
    "reliability": ("reliable", "best_effort", "system_default"),
    "durability": ("volatile", "transient_local", "system_default"),
    "liveliness": ("automatic", "manual_by_topic", "system_default"),
}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
KEYS = tuple(_CHOICES) + _DURATIONS + ("depth", "avoid_ros_namespace_conventions")


def load_qos_overrides(path) -> Dict[str, Dict[str, Any]]:
    """Topic -> checked override (``{"depth": 100, "deadline_ns": 0, "reliability": "reliable", ...}``:
    choices as lower-case words, durations as ``<key>_ns`` [ns]).

    Raises
    ------
    ValueError
        The file cannot be read or is not of the format above (names file, topic and key).
    """
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise ValueError(f"--qos-profile-overrides-path {p}: cannot read: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"--qos-profile-overrides-path {p}: not YAML: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ValueError(f"{p}: expected a mapping topic -> QoS profile, got {type(data).__name__}")
    out: Dict[str, Dict[str, Any]] = {}
    for topic, prof in data.items():
        where = f"{p}: topic {topic!r}"
        if not isinstance(topic, str) or not topic:
            raise ValueError(f"{where}: a topic name must be a non-empty string")
        if not isinstance(prof, dict):
            raise ValueError(f"{where}: expected a mapping of QoS keys, got {type(prof).__name__}")
        name = topic if topic.startswith("/") else "/" + topic
        spec: Dict[str, Any] = {}
        for key, value in prof.items():
            if key not in KEYS:
                raise ValueError(f"{where}: unknown key {key!r}; allowed: {', '.join(KEYS)}")
            if key in _CHOICES:
                word = str(value).lower()
                if word not in _CHOICES[key]:
                    raise ValueError(f"{where}: {key}: {value!r} is not one of {', '.join(_CHOICES[key])}")
                spec[key] = word
            elif key == "depth":
                if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                    raise ValueError(f"{where}: depth must be an integer >= 0, got {value!r}")
                spec[key] = value
            elif key == "avoid_ros_namespace_conventions":
                if not isinstance(value, bool):
                    raise ValueError(f"{where}: {key} must be true or false, got {value!r}")
                spec[key] = value
            else:
                if not (isinstance(value, dict) and set(value) <= {"sec", "nsec"}
                        and all(isinstance(v, int) and not isinstance(v, bool) and v >= 0
                                for v in value.values())):
                    raise ValueError(f"{where}: {key} must be {{sec: S, nsec: N}} with integers >= 0, "
                                     f"got {value!r}")
                spec[f"{key}_ns"] = int(value.get("sec", 0)) * 10**9 + int(value.get("nsec", 0))
        out[name] = spec
    return out


def apply_overrides(qos, spec: Dict[str, Any]):
    """``qos`` (an ``rclpy.qos.QoSProfile``) with the override ``spec`` of
    :func:`load_qos_overrides` applied (in place; returned)."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, ReliabilityPolicy

    enums = {"history": HistoryPolicy, "reliability": ReliabilityPolicy,
             "durability": DurabilityPolicy, "liveliness": LivelinessPolicy}
    for key, value in spec.items():
        if key in enums:
            setattr(qos, key, getattr(enums[key], value.upper()))
        elif key.endswith("_ns"):
            setattr(qos, key[:-3], Duration(nanoseconds=value))
        else:
            setattr(qos, key, value)
    return qos
