"""Property-based fuzzing of what a user hands the twin (issue 14, "Must show").

Scenario files, rig configurations and command-line options drawn by
Hypothesis (seeded: ``derandomize=True``, bounded example counts): every case
answers within 5 s with the library's named error or a valid result, never
another exception, a traceback or a hang.  Each test prints its figures
(cases tried, valid, named errors); ``pytest -s`` shows them.
"""
from __future__ import annotations

import time
from pathlib import Path

import pytest
import yaml

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from mgs_twin import cli  # noqa: E402
from mgs_twin.config import ParameterError, check_parameter_file  # noqa: E402
from mgs_twin.guard.step_bound import check_exchange_step  # noqa: E402
from mgs_twin.rig.config import RigConfigError, parse_rig_config, rigs_dir  # noqa: E402
from mgs_twin.scenario import ScenarioError, load_scenario  # noqa: E402

ANSWER_S = 5.0
FUZZ = settings(derandomize=True, deadline=None, database=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                                       HealthCheck.data_too_large])

SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(min_value=-10 ** 30, max_value=10 ** 30),
    st.integers(min_value=-2, max_value=3000),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=0.0, max_value=2000.0),
    st.sampled_from(["1e9", "1e-2", "5E-3", ".inf", "-.inf", ".nan", "0x10", "1_000", "pi", "smc", "torque",
                     "", "rpm", "rad/s", "/rig/encoder", "sensor_msgs/msg/JointState", "\x00", "é"]),
    st.text(max_size=12))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.one_of(st.text(max_size=8), st.integers()), inner,
                                                 max_size=4)), max_leaves=12)

TOP = ["name", "description", "duration_s", "step_us", "seed", "controller", "schedule"]
ENTRY = ["at_s", "speed_rpm", "load_nm", "crack", "torque_nm", "ramp_s"]


def _entry():
    return st.dictionaries(st.one_of(st.sampled_from(ENTRY), st.text(max_size=6)), SCALARS, max_size=6)


SCENARIOS = st.dictionaries(
    st.one_of(st.sampled_from(TOP), st.text(max_size=6)),
    st.one_of(SCALARS, VALUES, st.lists(_entry(), max_size=4)), max_size=7)


class Tally:
    def __init__(self, what: str):
        self.what, self.tried, self.valid, self.named = what, 0, 0, 0

    def __str__(self) -> str:
        return (f"fuzz {self.what}: {self.tried} cases tried, {self.valid} valid, {self.named} named errors, "
                f"{self.tried - self.valid - self.named} other (must be 0)")


def _timed(fn, *args):
    t0 = time.monotonic()
    out = fn(*args)
    assert time.monotonic() - t0 < ANSWER_S, f"took {time.monotonic() - t0:.1f} s"
    return out


def _as_text(draw_value) -> str:
    try:
        return yaml.safe_dump(draw_value, allow_unicode=True)
    except yaml.YAMLError:
        return repr(draw_value)


def test_fuzz_scenario_files(tmp_path):
    tally = Tally("scenario files")
    path = tmp_path / "fuzz.yaml"

    @settings(FUZZ, max_examples=300)
    @given(doc=SCENARIOS, raw=st.binary(max_size=64), mode=st.sampled_from(["yaml", "bytes", "mutate"]))
    def case(doc, raw, mode):
        tally.tried += 1
        if mode == "yaml":
            path.write_text(_as_text(doc))
        elif mode == "bytes":
            path.write_bytes(raw)
        else:                           # a shipped scenario with bytes spliced in
            text = (Path(load_scenario("default").source).name, load_scenario("default").text)[1].encode()
            cut = len(raw) % max(1, len(text))
            path.write_bytes(text[:cut] + raw + text[cut:])
        try:
            s = _timed(load_scenario, str(path))
            check_exchange_step(s)
            s.with_overrides(duration_s=0.5)
        except ScenarioError as exc:
            assert str(exc) and "Traceback" not in str(exc)
            tally.named += 1
            return
        assert s.duration_ns > 0 and s.duration_ns % s.step_ns == 0 and s.schedule[0].at_ns == 0
        tally.valid += 1

    case()
    print(tally)
    assert tally.tried >= 300 and tally.valid + tally.named == tally.tried


def test_fuzz_rig_configs():
    tally = Tally("rig configs")
    base = yaml.safe_load((rigs_dir() / "emulator.yaml").read_text())
    keys = ["topic", "type", "unit", "angle_unit", "pinion_joint", "gear_joint", "axis", "channel",
            "sample_rate", "frame_samples", "bogus"]

    @settings(FUZZ, max_examples=300)
    @given(edits=st.lists(st.tuples(st.sampled_from(["shaft", "speed_ref", "brake_torque", "vibration",
                                                     "currents", "other"]),
                                    st.sampled_from(keys), VALUES), max_size=4),
           top=st.lists(st.tuples(st.sampled_from(["name", "limits", "stale_after_s", "signals", "namespace",
                                                   "description", "zzz"]), VALUES), max_size=2),
           drop=st.lists(st.sampled_from(["shaft", "brake_torque", "vibration", "currents"]), max_size=2))
    def case(edits, top, drop):
        tally.tried += 1
        doc = yaml.safe_load(yaml.safe_dump(base))
        for sig, key, value in edits:
            if isinstance(doc.get("signals"), dict):
                entry = doc["signals"].setdefault(sig, {})
                if isinstance(entry, dict):
                    entry[key] = value
        for key, value in top:
            doc[key] = value
        for sig in drop:
            if isinstance(doc.get("signals"), dict):
                doc["signals"].pop(sig, None)
        try:
            cfg = _timed(parse_rig_config, _as_text(doc), "fuzz.yaml")
        except RigConfigError as exc:
            assert "fuzz.yaml" in str(exc)
            tally.named += 1
            return
        assert "shaft" in cfg.signals and "brake_torque" in cfg.signals
        tally.valid += 1

    case()
    print(tally)
    assert tally.valid + tally.named == tally.tried and tally.valid > 0 and tally.named > 0


def test_fuzz_parameter_files(tmp_path):
    tally = Tally("parameter files")
    scenario = load_scenario("default")
    path = tmp_path / "p.yaml"
    fields = {"controller": ["bandwidth", "iq_max", "kind", "inertia", "nope"],
              "motor": ["motor", "current", "seed", "nope"],
              "gearbox": ["mesh", "bearing1", "gear_pair", "initial_crack_depth", "nope"]}

    @settings(FUZZ, max_examples=150)
    @given(who=st.sampled_from(["controller", "motor", "gearbox", "brake"]), data=st.data())
    def case(who, data):
        key = data.draw(st.sampled_from(fields.get(who, ["x"])))
        value = data.draw(VALUES)
        tally.tried += 1
        path.write_text(_as_text({who: {"ros__parameters": {key: value}}}))
        try:
            _timed(check_parameter_file, path, scenario)
        except ParameterError as exc:
            assert "p.yaml" in str(exc)
            tally.named += 1
            return
        tally.valid += 1

    case()
    print(tally)
    assert tally.valid + tally.named == tally.tried


OPTION_VALUES = st.one_of(
    st.sampled_from(["-1", "0", "0.01", "1e6", "1e-300", "nan", "inf", "-inf", "300", "abc", "", "--", "1e9",
                     "1000", "1500", "0.5", "99999999999999999999", "pi", "smc", "torque", "/no/such", "."]),
    st.floats(allow_nan=True).map(repr), st.integers(-10 ** 20, 10 ** 20).map(str), st.text(max_size=6))


def test_fuzz_cli_options(tmp_path, domain_id, capfd):
    """``mgs run`` (short runs on a private domain), ``mgs bag info``, ``diagnose``,
    ``replay``, ``rerun``, ``live`` with options drawn at random: exit 0, 1 or 2
    (130/143 never: nothing interrupts), no traceback, no unexpected error."""
    tally = Tally("CLI options")
    (tmp_path / "empty_dir").mkdir()
    runs = []
    run_opts = ["--speed", "--load", "--crack", "--duration", "--step", "--seed", "--controller", "--rate",
                "--domain", "--topics", "--exclude-topics", "--compression", "--params"]

    @settings(FUZZ, max_examples=60)
    @given(verb=st.sampled_from(["run", "run", "run", "bag info", "bag recover", "diagnose", "replay", "rerun",
                                 "live", "scenarios", "bogus"]),
           opts=st.lists(st.tuples(st.sampled_from(run_opts + ["--rig", "--wait", "--start-offset", "-r",
                                                                "--remap", "--out", "--no-bag"]),
                                   OPTION_VALUES), max_size=4),
           target=st.sampled_from(["", "default", "cracked", "no_such", "empty_dir", "x.yaml"]))
    def case(verb, opts, target):
        tally.tried += 1
        argv = verb.split()
        if target:                  # only files under tmp_path: nothing is written into the checkout
            argv.append(target if target in ("default", "cracked") else str(tmp_path / target))
        for opt, value in opts:
            if opt in ("--out", "--params", "--rig") and value not in ("", "/no/such"):
                value = str(tmp_path / value.replace("/", "_"))
            argv += [opt] if opt == "--no-bag" else [opt, value]
        if verb == "run":           # bounded: short runs, no bag, our private domain (the last one wins)
            argv += ["--no-bag", "--duration", "0.01", "--domain", str(domain_id)]
        if verb == "live":
            argv += ["--no-bag", "--wait", "0.5", "--duration", "0.5", "--domain", str(domain_id)]
        t0 = time.monotonic()
        rc = cli.main(argv)
        took = time.monotonic() - t0
        out = capfd.readouterr()
        assert "Traceback" not in out.err and "unexpected error" not in out.err, (argv, out.err[-2000:])
        assert rc in (0, 1, 2), (argv, rc, out.err[-2000:])
        if rc == 0 and verb == "run":
            runs.append(took)
        else:
            assert took < ANSWER_S or verb in ("live", "run"), (argv, took)
        if rc == 2:
            tally.named += 1
            assert out.err.strip(), argv
        else:
            tally.valid += 1

    case()
    print(tally, f"({len(runs)} of them ran the twin)")
    assert tally.valid + tally.named == tally.tried
