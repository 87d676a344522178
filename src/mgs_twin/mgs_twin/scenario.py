"""Scenarios: the operating point over time, fault settings, duration, exchange step.

A scenario is a YAML file in ``ros2_ws/scenarios/``::

    name: default
    description: the paper's rig at a mid operating point
    duration_s: 2.0          # simulated seconds
    step_us: 1000            # exchange (macro) step [us]; must divide the duration
    seed: 0                  # measurement-noise seed
    controller: pi           # speed loop: pi | smc | torque (the drive follows torque_nm)
    schedule:                # the operating point; each entry holds from its time on
      - at_s: 0.0
        speed_rpm: 1000      # motor speed reference [rpm]
        load_nm: 5.0         # brake torque [N*m]
        crack: 0.0           # pinion crack depth ratio [1]
        torque_nm: 0.0       # torque reference [N*m], used with controller: torque
      - at_s: 1.0
        speed_rpm: 1500
        ramp_s: 0.2          # optional: reach the new speed linearly over 0.2 s

Every key is checked: an unknown key, a wrong type or unit, a negative
duration or a step that does not divide the duration raises
:class:`ScenarioError` naming the field and the file, before any node starts.

Values are held between entries (a step change) unless the later entry gives
``ramp_s``: then ``speed_rpm`` and ``load_nm`` move linearly from the previous
value to the new one over ``ramp_s`` seconds.  ``crack`` always changes as a
step (a crack does not grow smoothly within a run unless a schedule says so).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import yaml

from .guard.inputs import load_yaml, number_hint, read_text_file, short_repr

RPM_TO_RAD_S = 2.0 * math.pi / 60.0
NS_PER_S = 1_000_000_000

#: Scenario ports the schedule evaluates, with their units.
SCENARIO_PORTS = {"speed_ref": "rad/s", "load_torque": "N*m", "crack_depth": "1", "torque_ref": "N*m"}

RATED_SPEED_RPM = 1500.0   # the rig's rating (paper, Section 3.1)
#: Highest motor speed a scenario may ask for: 1.2 x rated (the usual over-speed margin of a
#: servo motor; the drive has the voltage: 127 V needed at 1500 rpm and rated torque, 152 V at
#: 1800 rpm, 179 V available at 310 V bus, docs/design.md). Issue 12 studies 300-1800 rpm.
MAX_SPEED_RPM = 1.2 * RATED_SPEED_RPM
MAX_BRAKE_NM = 10.0        # powder brake range 0-10 N*m (paper, Section 3.1)
#: Longest run [s]: 10^7 s (116 days; ``mgs live`` until Ctrl-C asks for 7 days).  Stamps
#: are int64 ns and builtin_interfaces/Time counts int32 seconds (68 years).
MAX_DURATION_S = 1e7
#: The drive's control period [ns]: the exchange step is a whole multiple of it.
CONTROL_PERIOD_NS = 100_000


class ScenarioError(ValueError):
    """A scenario file or override that cannot be run; names the field and the file."""


@dataclass(frozen=True)
class OperatingPoint:
    """One schedule entry: what holds from ``at_ns`` on."""

    at_ns: int
    speed_rpm: Optional[float] = None
    load_nm: Optional[float] = None
    crack: Optional[float] = None
    torque_nm: Optional[float] = None
    ramp_ns: int = 0


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (times in integer nanoseconds)."""

    name: str
    duration_ns: int
    step_ns: int
    schedule: Tuple[OperatingPoint, ...]
    seed: int = 0
    controller: str = "pi"
    description: str = ""
    source: str = "<memory>"
    text: str = ""

    @property
    def n_steps(self) -> int:
        return self.duration_ns // self.step_ns

    def port_value(self, port: str, t_ns: int) -> float:
        """The value of a scenario port at ``t_ns`` in SI (see SCENARIO_PORTS)."""
        if port == "speed_ref":
            return self._piecewise("speed_rpm", t_ns) * RPM_TO_RAD_S
        if port == "load_torque":
            return self._piecewise("load_nm", t_ns)
        if port == "crack_depth":
            return self._piecewise("crack", t_ns, ramps=False)
        if port == "torque_ref":
            return self._piecewise("torque_nm", t_ns)
        raise KeyError(f"unknown scenario port {port!r}; known: {sorted(SCENARIO_PORTS)}")

    def _piecewise(self, key: str, t_ns: int, ramps: bool = True) -> float:
        value: Optional[float] = None
        prev, seg_start, ramp = 0.0, 0, 0
        for entry in self.schedule:
            v = getattr(entry, key)
            if v is None:
                continue
            if entry.at_ns > t_ns:
                break
            prev = v if value is None else value
            value, seg_start, ramp = v, entry.at_ns, (entry.ramp_ns if ramps else 0)
        if value is None:
            return 0.0
        if ramp and t_ns < seg_start + ramp:
            return prev + (value - prev) * (t_ns - seg_start) / ramp
        return value

    def with_overrides(self, *, speed_rpm: Optional[float] = None, load_nm: Optional[float] = None,
                       crack: Optional[float] = None, duration_s: Optional[float] = None,
                       step_us: Optional[float] = None, seed: Optional[int] = None,
                       controller: Optional[str] = None) -> "Scenario":
        """The scenario with command-line overrides (constant operating point values)."""
        raw: Dict[str, Any] = yaml.safe_load(self.text) if self.text else {}
        raw = dict(raw or {})
        if duration_s is not None:
            raw["duration_s"] = duration_s
        if step_us is not None:
            raw["step_us"] = step_us
        if seed is not None:
            raw["seed"] = seed
        if controller is not None:
            raw["controller"] = controller
        if any(v is not None for v in (speed_rpm, load_nm, crack)):
            sched = [dict(e) for e in raw.get("schedule", [{"at_s": 0.0}])]
            for e in sched:
                for key, v in (("speed_rpm", speed_rpm), ("load_nm", load_nm), ("crack", crack)):
                    if v is not None:
                        e.pop(key, None)
            first = sched[0] if sched and float(sched[0].get("at_s", 0.0)) == 0.0 else None
            if first is None:
                first = {"at_s": 0.0}
                sched.insert(0, first)
            for key, v in (("speed_rpm", speed_rpm), ("load_nm", load_nm), ("crack", crack)):
                if v is not None:
                    first[key] = v
            raw["schedule"] = sched
        text = yaml.safe_dump(raw, sort_keys=False)
        return parse_scenario(text, source=f"{self.source} (with overrides)")


_TOP_KEYS = {
    "name": str, "description": str, "duration_s": (int, float), "step_us": (int, float),
    "seed": int, "controller": str, "schedule": list,
}
_ENTRY_KEYS = {"at_s": (int, float), "speed_rpm": (int, float), "load_nm": (int, float),
               "crack": (int, float), "torque_nm": (int, float), "ramp_s": (int, float)}
#: Speed loop kinds; "torque" runs the drive in torque mode on the schedule's torque_nm.
CONTROLLERS = ("pi", "smc", "torque")
RATED_TORQUE_NM = 1500.0 / (RATED_SPEED_RPM * 2.0 * math.pi / 60.0)   # 1.5 kW at 1500 rpm: 9.55 N*m


def _check_type(where: str, key: str, value: Any, types) -> None:
    if isinstance(value, int) and not isinstance(value, bool) and float in (types if isinstance(types, tuple) else ()):
        if abs(value) > 1e300:
            raise ScenarioError(f"{where}: field '{key}' is out of range, got {short_repr(value)}")
    if isinstance(value, bool) or not isinstance(value, types):
        want = types.__name__ if isinstance(types, type) else " or ".join(t.__name__ for t in types)
        what = "a plain number in the unit its name gives" if types != str and types != list else \
            ("text" if types == str else "a list")
        raise ScenarioError(f"{where}: field '{key}' must be {want} ({what}), got "
                            f"{short_repr(value)}{number_hint(value)}")


def _seconds_to_ns(where: str, key: str, seconds: float) -> int:
    if not math.isfinite(seconds):
        raise ScenarioError(f"{where}: field '{key}' must be finite, got {seconds!r}")
    if abs(seconds) > MAX_DURATION_S:
        raise ScenarioError(f"{where}: field '{key}' must be at most {MAX_DURATION_S:g} s, got {seconds!r}")
    return int(round(seconds * NS_PER_S))


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate scenario YAML text; ``source`` names the file in errors."""
    raw = load_yaml(text, source, ScenarioError)
    if raw is None:
        raise ScenarioError(f"{source}: the scenario is empty (no fields); give at least 'duration_s' "
                            f"and a 'schedule' (the shipped ros2_ws/scenarios/default.yaml shows every field)")
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: a scenario is a mapping of fields, got {type(raw).__name__}")
    for key, value in raw.items():
        if key not in _TOP_KEYS:
            raise ScenarioError(f"{source}: unknown field {short_repr(key)}; known fields: {sorted(_TOP_KEYS)}")
        _check_type(source, key, value, _TOP_KEYS[key])
    duration_s = float(raw.get("duration_s", 2.0))
    if not duration_s > 0:
        raise ScenarioError(f"{source}: field 'duration_s' must be positive [s], got {duration_s!r}")
    step_us = float(raw.get("step_us", 1000))
    if not (step_us > 0 and math.isfinite(step_us)):
        raise ScenarioError(f"{source}: field 'step_us' must be positive [us], got {step_us!r}")
    if step_us > MAX_DURATION_S * 1e6:
        raise ScenarioError(f"{source}: field 'step_us' must be at most the longest run, got {step_us!r}")
    step_ns = round(step_us * 1000)
    if abs(step_ns - step_us * 1000) > 1e-6 or step_ns % CONTROL_PERIOD_NS != 0 or step_ns == 0:
        raise ScenarioError(f"{source}: field 'step_us' must be a whole multiple of the drive's "
                            f"100 us control period, got {step_us!r}")
    duration_ns = _seconds_to_ns(source, "duration_s", duration_s)
    if duration_ns < step_ns:
        raise ScenarioError(f"{source}: field 'duration_s' ({duration_s:g} s) is shorter than one exchange "
                            f"step ({step_us:g} us)")
    if duration_ns % step_ns != 0:
        raise ScenarioError(f"{source}: field 'step_us' ({step_us:g} us) does not divide "
                            f"field 'duration_s' ({duration_s:g} s)")
    controller = raw.get("controller", "pi")
    if controller not in CONTROLLERS:
        raise ScenarioError(f"{source}: field 'controller' must be one of {list(CONTROLLERS)}, "
                            f"got {short_repr(controller)}")
    seed = int(raw.get("seed", 0))
    if not 0 <= seed < 2 ** 63:
        raise ScenarioError(f"{source}: field 'seed' must be within 0 .. 2^63 - 1, got {short_repr(seed)}")
    entries: List[OperatingPoint] = []
    last_at = -1
    sched = raw.get("schedule", [{"at_s": 0.0, "speed_rpm": 1000.0, "load_nm": 5.0, "crack": 0.0}])
    for i, e in enumerate(sched):
        where = f"{source}: schedule[{i}]"
        if not isinstance(e, dict):
            raise ScenarioError(f"{where}: an entry is a mapping, got {short_repr(e)}")
        for key, value in e.items():
            if key not in _ENTRY_KEYS:
                raise ScenarioError(f"{where}: unknown field {short_repr(key)}; known fields: "
                                    f"{sorted(_ENTRY_KEYS)} (units in the names)")
            _check_type(where, key, value, _ENTRY_KEYS[key])
            if not math.isfinite(float(value)):
                raise ScenarioError(f"{where}: field '{key}' must be finite, got {value!r}")
        if "at_s" not in e:
            raise ScenarioError(f"{where}: field 'at_s' (the time the entry holds from) is missing")
        at_ns = _seconds_to_ns(where, "at_s", float(e["at_s"]))
        if at_ns < 0 or at_ns <= last_at:
            raise ScenarioError(f"{where}: field 'at_s' must be >= 0 and increasing, got {e['at_s']!r}")
        last_at = at_ns
        speed = e.get("speed_rpm")
        if speed is not None and not (0.0 <= speed <= MAX_SPEED_RPM):
            raise ScenarioError(f"{where}: field 'speed_rpm' must be within 0-{MAX_SPEED_RPM:g} rpm (1.2 x the "
                                f"rated {RATED_SPEED_RPM:g} rpm), got {speed!r}")
        load = e.get("load_nm")
        if load is not None and not (0.0 <= load <= MAX_BRAKE_NM):
            raise ScenarioError(f"{where}: field 'load_nm' must be within the brake's 0-{MAX_BRAKE_NM:g} "
                                f"N*m, got {load!r}")
        crack = e.get("crack")
        if crack is not None and not (0.0 <= crack < 1.0):
            raise ScenarioError(f"{where}: field 'crack' is a depth ratio in [0, 1), got {crack!r}")
        torque = e.get("torque_nm")
        if torque is not None and not (abs(torque) <= 2.0 * RATED_TORQUE_NM):
            raise ScenarioError(f"{where}: field 'torque_nm' must be within +-{2 * RATED_TORQUE_NM:.3g} "
                                f"N*m (twice the rated torque), got {torque!r}")
        ramp_s = float(e.get("ramp_s", 0.0))
        if ramp_s < 0:
            raise ScenarioError(f"{where}: field 'ramp_s' must be >= 0 [s], got {ramp_s!r}")
        entries.append(OperatingPoint(
            at_ns=at_ns,
            speed_rpm=None if speed is None else float(speed),
            load_nm=None if load is None else float(load),
            crack=None if crack is None else float(crack),
            torque_nm=None if torque is None else float(torque),
            ramp_ns=_seconds_to_ns(where, "ramp_s", ramp_s)))
    if not entries or entries[0].at_ns != 0:
        raise ScenarioError(f"{source}: the schedule must start with an entry at at_s: 0")
    return Scenario(name=str(raw.get("name", Path(source).stem)), duration_ns=duration_ns,
                    step_ns=step_ns, schedule=tuple(entries), seed=seed, controller=controller,
                    description=str(raw.get("description", "")), source=source, text=text)


def scenario_dir() -> Path:
    """The folder of shipped scenarios (``ros2_ws/scenarios``; package data, :mod:`mgs_twin.shipped`)."""
    from mgs_twin.shipped import shipped_path
    return shipped_path("scenarios")


def available_scenarios() -> List[str]:
    return sorted(p.stem for p in scenario_dir().glob("*.yaml"))


def load_scenario(name_or_path: str = "default") -> Scenario:
    """Load a shipped scenario by name, or a scenario file by path."""
    path = Path(name_or_path)
    if not path.suffix:
        path = scenario_dir() / f"{name_or_path}.yaml"
    if not path.exists():
        raise ScenarioError(f"scenario {name_or_path!r} does not exist (looked for {path.name}); "
                            f"shipped scenarios: {available_scenarios()}")
    shown = str(path.name if path.parent == scenario_dir() else path)
    return parse_scenario(read_text_file(path, "scenario", ScenarioError, shown), source=shown)
