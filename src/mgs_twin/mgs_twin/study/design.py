"""Study files: a design of batch-twin runs, validated before anything runs.

A study file (``ros2_ws/studies/*.yaml``) lists one or more designs; each
expands into runs, one batch twin each::

    name: crack_over_speed
    description: how a 50 % crack shows over speed and load
    duration_s: 2.0            # simulated seconds per run
    step_us: 1000              # exchange step [us] (default 1000)
    settle_s: 0.8              # windows starting before this are not fed to the monitor (default 0)
    diagnosis: table           # table: the shipped healthy table scores each window; none: indicators only
    bag: false                 # true: each run's bag in <out>/bags/ (where the worker runs)
    fixed:                     # every run of every design (a design's own 'fixed' adds to it)
      controller.max_speed: 188.5
    designs:
      - name: ladder
        kind: grid             # grid: every combination, first factor outermost
        factors:
          speed_rpm: [500, 1000, 1500]
          crack: [0.0, 0.5]
          seed: [0, 1, 2]
      - name: spread
        kind: lhs              # lhs: Latin hypercube (scipy.stats.qmc); random: independent uniform
        n: 20                  # number of runs
        seed: 7                # seed of the draw
        factors:
          speed_rpm: {min: 300, max: 1800}   # a range: uniform over [min, max]
          load_nm: {min: 1, max: 9}
          controller: [pi, smc]              # a list: one of its values (equally likely)

Factors (and ``fixed`` keys):

==========================  ======================================================
``speed_rpm``               motor speed reference [rpm] (0-1800)
``load_nm``                 brake torque [N*m] (0-10)
``crack``                   pinion tooth-root crack depth ratio [1] (0 <= c < 1)
``crack_angle``             the crack's position: its angle at the tooth root [rad]
                            (``gearbox.crack_angle``, (0, pi/2]; default 45 deg)
``controller``              speed loop: pi | smc
``seed``                    noise seed (sensor model and drive), integer >= 0
``controller.FIELD``,       any field of the models' parameter dataclasses
``motor.FIELD``,            (``SpeedLoopParams``, ``DriveParams``,
``gearbox.FIELD``           ``DrivetrainParams``; nested fields with dots,
                            ``gearbox.mesh.half_backlash``), in their SI units
``monitor.FIELD``           a field of ``mgs_monitor.monitor.MonitorParams``
==========================  ======================================================

Every run is checked before any runs (:func:`load_study`): an unknown key or
factor, a wrong type, a value outside the range its model's metadata or
dataclass declares, or parameters that contradict each other raise
:class:`StudyError` naming the file, the design, the factor and the value.

Each run has a *key*: a hash of everything that defines it (its parameters,
duration, step, settle time, diagnosis), so a run is the same run whichever
design order, worker or session computes it; the *design hash* covers the
whole list of runs in order (``Study.design_hash``).
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Mapping, Tuple

import numpy as np

from ..guard.inputs import load_yaml, read_text_file, short_repr

#: Runs a study may have without ``--yes`` (``mgs study --max-runs``).
DEFAULT_MAX_RUNS = 500
#: Scenario-level factors and their kinds.
SCENARIO_FACTORS = ("speed_rpm", "load_nm", "crack", "controller", "seed")
#: Factor name -> parameter path it stands for.
ALIASES = {"crack_angle": "gearbox.crack_angle"}
PARAMETER_PREFIXES = ("controller", "motor", "gearbox", "monitor")
KINDS = ("grid", "random", "lhs")
_TOP = {"name", "description", "duration_s", "step_us", "settle_s", "diagnosis", "bag", "fixed", "designs"}
_DESIGN = {"name", "kind", "n", "seed", "factors", "fixed"}
#: Defaults of a run's scenario-level values.
DEFAULTS = {"speed_rpm": 1000.0, "load_nm": 5.0, "crack": 0.0, "controller": "pi", "seed": 0}


class StudyError(ValueError):
    """A study file that cannot be run; names the file, the design, the factor and the value."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a study: everything the batch twin needs, nothing else.

    Attributes
    ----------
    index : position in the study's run list (0-based; the table's ``run``).
    design : the name of the design it comes from.
    values : factor and fixed values, scenario-level (``speed_rpm`` [rpm],
        ``load_nm`` [N*m], ``crack`` [1], ``controller``, ``seed``) and
        parameter paths (``gearbox.mesh.half_backlash`` [m], ...), in column order.
    duration_s, step_us, settle_s : run length [s], exchange step [us],
        monitor start [s].
    diagnosis : "table" or "none"; bag : write the run's bag.
    """

    index: int
    design: str
    values: Tuple[Tuple[str, Any], ...]
    duration_s: float
    step_us: float
    settle_s: float
    diagnosis: str
    bag: bool

    def value(self, name: str) -> Any:
        for k, v in self.values:
            if k == name:
                return v
        return DEFAULTS.get(name)

    def parameters(self) -> Dict[str, Dict[str, Any]]:
        """Per-participant overrides (mgs_twin.config layout), ``monitor`` included."""
        out: Dict[str, Dict[str, Any]] = {}
        for k, v in self.values:
            if "." in k:
                head, rest = k.split(".", 1)
                node = out.setdefault(head, {})
                parts = rest.split(".")
                for p in parts[:-1]:
                    node = node.setdefault(p, {})
                node[parts[-1]] = v
        return out

    def identity(self) -> Dict[str, Any]:
        """What defines the run (its key's input): not its index or design name."""
        return {"values": sorted([k, v] for k, v in self.values), "duration_s": self.duration_s,
                "step_us": self.step_us, "settle_s": self.settle_s, "diagnosis": self.diagnosis,
                "bag": self.bag}

    @property
    def key(self) -> str:
        return _hash(self.identity())[:16]

    def label(self) -> str:
        return ", ".join(f"{k}={v!r}" for k, v in self.values)


@dataclass(frozen=True)
class Study:
    """A validated study: its runs in order, and where it came from."""

    name: str
    description: str
    source: str
    runs: Tuple[RunSpec, ...]
    columns: Tuple[str, ...]             # parameter columns of the table, in order
    text: str = ""

    @property
    def design_hash(self) -> str:
        """sha256 over the runs in order (index, design, identity): equal iff the same study."""
        return _hash([[r.index, r.design, r.identity()] for r in self.runs])


def _hash(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _number(where: str, v: Any, integer: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise StudyError(f"{where}: must be a number, got {short_repr(v)}")
    if not math.isfinite(float(v)):
        raise StudyError(f"{where}: must be finite, got {v!r}")
    if integer and not float(v).is_integer():
        raise StudyError(f"{where}: must be an integer, got {v!r}")
    return int(v) if integer else float(v)


def _canonical(name: str) -> str:
    return ALIASES.get(name, name)


def _check_name(where: str, name: Any) -> str:
    if not isinstance(name, str):
        raise StudyError(f"{where}: a factor is named by a string, got {short_repr(name)}")
    name = _canonical(name)
    if name in SCENARIO_FACTORS:
        return name
    head = name.split(".", 1)[0]
    if "." in name and head in PARAMETER_PREFIXES and all(name.split(".")[1:]):
        return name
    raise StudyError(f"{where}: unknown factor {short_repr(name)}; factors: {list(SCENARIO_FACTORS)}, "
                     f"{sorted(ALIASES)} or a model parameter "
                     f"{' | '.join(p + '.FIELD' for p in PARAMETER_PREFIXES)}")


def _scalar(where: str, name: str, v: Any) -> Any:
    """A factor value, typed as the factor wants it."""
    if name == "controller":
        if v not in ("pi", "smc"):
            raise StudyError(f"{where}: controller must be 'pi' or 'smc', got {short_repr(v)}")
        return v
    if name == "seed":
        v = _number(where, v, integer=True)
        if not 0 <= v < 2 ** 63:
            raise StudyError(f"{where}: seed must be within 0 .. 2^63 - 1, got {v!r}")
        return v
    if name in ("speed_rpm", "load_nm", "crack"):
        return _number(where, v)
    if isinstance(v, bool) or isinstance(v, str):
        return v
    if isinstance(v, int):
        return v                # the dataclass decides whether an int field or a float (config._check_value)
    if isinstance(v, float):
        return _number(where, v)
    raise StudyError(f"{where}: must be a number, true/false or a string, got {short_repr(v)}")


def _levels(where: str, name: str, spec: Any, kind: str) -> Any:
    """A grid factor's list of values, or a random/lhs factor's list or (lo, hi) range."""
    if isinstance(spec, list):
        if not spec:
            raise StudyError(f"{where}: an empty list of values")
        return [_scalar(f"{where}[{i}]", name, v) for i, v in enumerate(spec)]
    if isinstance(spec, dict):
        if kind == "grid":
            raise StudyError(f"{where}: a grid takes a list of values; a range {{min, max}} is for "
                             f"kind random or lhs")
        if set(spec) != {"min", "max"}:
            raise StudyError(f"{where}: a range has exactly the keys min and max, got {sorted(map(str, spec))}")
        if name in ("controller",):
            raise StudyError(f"{where}: controller takes a list of values, not a range")
        integer = name == "seed"
        lo, hi = (_number(f"{where}.{k}", spec[k], integer) for k in ("min", "max"))
        if not lo <= hi:
            raise StudyError(f"{where}: min ({lo!r}) must not exceed max ({hi!r})")
        return (lo, hi)
    if kind == "grid":
        return [_scalar(where, name, spec)]          # one value: a constant
    raise StudyError(f"{where}: give a list of values or a range {{min: A, max: B}}, got {short_repr(spec)}")


def _known_keys(where: str, raw: Mapping[str, Any], keys) -> None:
    """Refuse the first key of ``raw`` that is not one of ``keys``, naming it and them."""
    for key in raw:
        if key not in keys:
            raise StudyError(f"{where}: unknown key {short_repr(key)}; keys: {sorted(keys)}")


def _expand(where: str, design: Mapping[str, Any]) -> Tuple[Dict[str, Tuple[float, float]], List[Dict[str, Any]]]:
    """The ranges (factor -> (min, max)) and the runs (factor -> value, in factor order) of one design."""
    _known_keys(where, design, _DESIGN)
    kind = design.get("kind", "grid")
    if kind not in KINDS:
        raise StudyError(f"{where}: kind must be one of {list(KINDS)}, got {short_repr(kind)}")
    factors = design.get("factors") or {}
    if not isinstance(factors, dict):
        raise StudyError(f"{where}: factors maps factor names to values, got {short_repr(factors)}")
    names, levels = [], []
    for raw_name, spec in factors.items():
        name = _check_name(f"{where}: factors", raw_name)
        if name in names:
            raise StudyError(f"{where}: factor {name!r} given twice")
        names.append(name)
        levels.append(_levels(f"{where}: factors.{raw_name}", name, spec, kind))
    if kind == "grid":
        for k in ("n", "seed"):
            if k in design:
                raise StudyError(f"{where}: key {k!r} is for kind random or lhs (a grid has every combination)")
        return {}, [dict(zip(names, combo)) for combo in itertools.product(*levels)] if names else [{}]
    if "n" not in design:
        raise StudyError(f"{where}: kind {kind} needs n (the number of runs)")
    n = _number(f"{where}: n", design["n"], integer=True)
    if n < 1:
        raise StudyError(f"{where}: n must be at least 1, got {n}")
    seed = _number(f"{where}: seed", design.get("seed", 0), integer=True)
    if not names:
        raise StudyError(f"{where}: kind {kind} needs at least one factor")
    if n > 10_000_000:
        raise StudyError(f"{where}: n = {n} is beyond any study (at most 10,000,000)")
    u = unit_sample(kind, n, len(names), seed)
    runs = []
    for row in u:
        run = {}
        for name, lev, x in zip(names, levels, row):
            if isinstance(lev, tuple):
                lo, hi = lev
                if name == "seed":
                    run[name] = int(min(lo + math.floor(x * (hi - lo + 1)), hi))
                else:
                    run[name] = float(lo + x * (hi - lo))
            else:
                run[name] = lev[min(int(math.floor(x * len(lev))), len(lev) - 1)]
        runs.append(run)
    return {n: lev for n, lev in zip(names, levels) if isinstance(lev, tuple)}, runs


def unit_sample(kind: str, n: int, d: int, seed: int) -> np.ndarray:
    """``n`` points in the unit cube [0, 1)^d, seeded: independent uniform (``random``)
    or a Latin hypercube (``lhs``: each of the n strata of every axis holds one point;
    McKay, Beckman & Conover 1979, through ``scipy.stats.qmc.LatinHypercube``). Shape (n, d)."""
    rng = np.random.default_rng(seed)
    if kind == "random":
        return rng.random((n, d))
    from scipy.stats import qmc
    return qmc.LatinHypercube(d=d, rng=rng).random(n)


def _fixed(where: str, raw: Any) -> Dict[str, Any]:
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise StudyError(f"{where}: fixed maps factor names to one value each, got {short_repr(raw)}")
    out = {}
    for k, v in raw.items():
        name = _check_name(f"{where}: fixed", k)
        out[name] = _scalar(f"{where}: fixed.{k}", name, v)
    return out


def parse_study(text: str, source: str = "<string>") -> Study:
    """Parse and validate a study's YAML text (``source`` names it in errors); every run
    is checked against the models (:func:`validate_run`) before this returns."""
    raw = load_yaml(text, source, StudyError)
    if not isinstance(raw, dict):
        raise StudyError(f"{source}: a study is a mapping with at least 'duration_s' and 'designs' "
                         f"(ros2_ws/studies/baseline.yaml is an example)")
    _known_keys(source, raw, _TOP)
    if "duration_s" not in raw:
        raise StudyError(f"{source}: 'duration_s' (simulated seconds per run) is missing")
    duration = _number(f"{source}: duration_s", raw["duration_s"])
    step_us = _number(f"{source}: step_us", raw.get("step_us", 1000))
    settle = _number(f"{source}: settle_s", raw.get("settle_s", 0.0))
    if not 0 <= settle < duration:
        raise StudyError(f"{source}: settle_s must be within [0, duration_s) = [0, {duration:g}), got {settle!r}")
    diagnosis = raw.get("diagnosis", "table")
    if diagnosis not in ("table", "none"):
        raise StudyError(f"{source}: diagnosis must be 'table' or 'none', got {short_repr(diagnosis)}")
    bag = raw.get("bag", False)
    if not isinstance(bag, bool):
        raise StudyError(f"{source}: bag must be true or false, got {short_repr(bag)}")
    designs = raw.get("designs")
    if not isinstance(designs, list) or not designs:
        raise StudyError(f"{source}: 'designs' must be a non-empty list of designs")
    top_fixed = _fixed(source, raw.get("fixed"))
    runs: List[RunSpec] = []
    columns: List[str] = []
    seen_names = set()
    for i, d in enumerate(designs):
        if not isinstance(d, dict):
            raise StudyError(f"{source}: designs[{i}]: a design is a mapping, got {short_repr(d)}")
        dname = d.get("name", f"design{i}")
        if not isinstance(dname, str) or dname in seen_names:
            raise StudyError(f"{source}: designs[{i}]: name must be a string unique in the study, "
                             f"got {short_repr(dname)}")
        seen_names.add(dname)
        where = f"{source}: design {dname!r}"
        ranges, combos = _expand(where, d)
        fixed = dict(top_fixed)
        fixed.update(_fixed(where, d.get("fixed")))
        for name, bounds in ranges.items():       # a range reaching outside what the model takes
            for end, v in zip(("min", "max"), bounds):
                values = dict(DEFAULTS)
                values.update(fixed)
                values.update(combos[0])
                values[name] = v
                probe = RunSpec(index=len(runs), design=dname, values=tuple(values.items()),
                                duration_s=duration, step_us=step_us, settle_s=settle, diagnosis=diagnosis,
                                bag=bag)
                validate_run(probe, f"{where}: factors.{name}: {end} {v!r}")
        for combo in combos:
            clash = set(combo) & set(d.get("fixed") or {})
            if clash:
                raise StudyError(f"{where}: {sorted(clash)} both a factor and fixed")
            values = dict(DEFAULTS)          # every run's row says its full operating point
            values.update(fixed)
            values.update(combo)
            for name in values:
                if name not in columns:
                    columns.append(name)
            runs.append(RunSpec(index=len(runs), design=dname, values=tuple(values.items()),
                                duration_s=duration, step_us=step_us, settle_s=settle,
                                diagnosis=diagnosis, bag=bag))
    order = [c for c in SCENARIO_FACTORS if c in columns] + [c for c in columns if c not in SCENARIO_FACTORS]
    runs = [dataclasses.replace(r, values=tuple(sorted(r.values, key=lambda kv: order.index(kv[0]))))
            for r in runs]
    study = Study(name=str(raw.get("name", Path(source).stem)), description=str(raw.get("description", "")),
                  source=source, runs=tuple(runs), columns=tuple(order), text=text)
    checked: Dict[str, None] = {}
    for r in study.runs:
        sig = json.dumps(r.identity(), sort_keys=True)
        if sig not in checked:
            validate_run(r, f"{source}: design {r.design!r}, run {r.index} ({r.label()})")
            checked[sig] = None
    return study


def load_study(path: Path) -> Study:
    """Read and validate a study file (:func:`parse_study`)."""
    path = Path(path)
    return parse_study(read_text_file(path, "study file", StudyError), source=str(path))


def scenario_of(run: RunSpec):
    """The run's scenario: a constant operating point from t = 0 (mgs_twin.scenario)."""
    from ..scenario import parse_scenario
    text = (f"name: study_run_{run.index}\nduration_s: {run.duration_s!r}\nstep_us: {run.step_us!r}\n"
            f"seed: {run.value('seed')}\ncontroller: {run.value('controller')}\n"
            f"schedule:\n  - at_s: 0.0\n    speed_rpm: {float(run.value('speed_rpm'))!r}\n"
            f"    load_nm: {float(run.value('load_nm'))!r}\n    crack: {float(run.value('crack'))!r}\n")
    return parse_scenario(text, source=f"run {run.index}")


def monitor_params(run: RunSpec, where: str = "monitor"):
    """The run's ``MonitorParams`` (the twin's at its step, with its ``monitor.*`` values), range-checked."""
    from ..config import apply_overrides
    from ..diagnosis.monitoring import twin_monitor_params
    base = twin_monitor_params(int(round(run.step_us * 1000)))
    ov = run.parameters().get("monitor")
    return apply_overrides(base, ov, where) if ov else base


def validate_run(run: RunSpec, where: str) -> None:
    """Raise StudyError (naming ``where``) unless the run can be built: its scenario
    parses (ranges of speed, load, crack), every parameter path names a field of its
    model's dataclass, every value is of the field's type and within the range its
    dataclass or its metadata declares, and the parameters agree with each other
    (``physics.check_consistency``)."""
    from ..config import ParameterError
    from ..physics import check_consistency, effective_params
    from ..scenario import ScenarioError
    try:
        scenario = scenario_of(run)
        params = run.parameters()
        for name in ("controller", "motor", "gearbox"):
            if name in params:
                effective_params(name, scenario, params[name], name)
        monitor_params(run)
        check_consistency(scenario, {k: v for k, v in params.items() if k != "monitor"}, "parameters")
        if run.settle_s >= run.duration_s:
            raise StudyError(f"settle_s ({run.settle_s:g}) must be shorter than duration_s")
    except (ScenarioError, ParameterError, ValueError) as exc:
        msg = str(exc).replace("run " + str(run.index) + ": ", "")
        raise StudyError(f"{where}: {msg}") from None
