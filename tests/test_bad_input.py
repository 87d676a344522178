"""Bad input gets a named error, never a traceback, a hang or a wrong run (issue 14, item 10).

Each case was observed before the fix: a YAML alias bomb hung while the error
text was built; binary files and folders gave UnicodeDecodeError /
IsADirectoryError; ``duration_s: .inf`` / ``1e300`` OverflowError; a duration
that rounds to 0 ns ZeroDivisionError; ``--domain -1`` a RuntimeError traceback;
an empty scenario ran the defaults; ``--step 1e6`` "completed" with a motor that
never turned; ``1e9`` was the string '1e9'; readers said ``recover()``.
"""
from __future__ import annotations

import math
import time

import pytest

from mgs_twin import cli
from mgs_twin.guard.inputs import MAX_ALIASES, domain_id, load_yaml, short_repr
from mgs_twin.guard.step_bound import max_exchange_step_s, phase_margin_deg
from mgs_twin.rig.config import RigConfigError, load_rig_config, parse_rig_config, rigs_dir
from mgs_twin.scenario import ScenarioError, load_scenario, parse_scenario

GOOD = """name: t
duration_s: 0.01
step_us: 1000
schedule:
  - {at_s: 0.0, speed_rpm: 1000, load_nm: 5.0, crack: 0.0}
"""


def _bomb(field: str, levels: int = 8, width: int = 10) -> str:
    """A known ``field`` whose value expands to width**levels elements through aliases."""
    rows = [f"&l0 [{', '.join(['1'] * width)}]"]
    rows += [f"&l{k} [{', '.join([f'*l{k - 1}'] * width)}]" for k in range(1, levels)]
    return f"{field}: [" + ", ".join(rows) + "]\nduration_s: 1.0\n"


@pytest.mark.parametrize("field", ["name", "description", "controller", "seed"])
def test_alias_bomb_in_a_known_field_is_a_named_error_within_a_second(field):
    """70 aliases (under the cap), 10^8 elements when expanded: before, building the
    error's repr of the value was still running after 15 s (measured)."""
    t0 = time.monotonic()
    with pytest.raises(ScenarioError, match=f"field '{field}' must be") as exc:
        parse_scenario(_bomb(field), "bomb.yaml")
    assert time.monotonic() - t0 < 1.0
    assert len(str(exc.value)) < 400


def test_alias_bomb_in_a_schedule_entry_is_a_named_error():
    text = "schedule: [{at_s: 0, speed_rpm: " + _bomb("x").split(": ", 1)[1].split("\n")[0] + "}]\n"
    with pytest.raises(ScenarioError, match=r"schedule\[0\]: field 'speed_rpm' must be"):
        parse_scenario(text, "bomb.yaml")


def test_more_aliases_than_any_configuration_needs_are_refused():
    text = "a: &x 1\nb: [" + ", ".join(["*x"] * (MAX_ALIASES + 1)) + "]\n"
    with pytest.raises(ScenarioError, match=f"more than {MAX_ALIASES} aliases"):
        load_yaml(text, "many.yaml", ScenarioError)


def test_short_repr_is_bounded_for_a_self_referencing_value():
    v: list = [1, 2]
    v.append(v)
    assert len(short_repr(v)) <= 120 and len(short_repr("x" * 10_000)) <= 120


@pytest.mark.parametrize("make, words", [
    (lambda p: p.mkdir(), "is a folder"),
    (lambda p: p.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR"), "binary file"),
    (lambda p: p.write_bytes(b"name: \xff\xfe oops\n"), "not UTF-8"),
    (lambda p: p.write_text(""), "empty"),
    (lambda p: p.write_text("# only a comment\n"), "empty"),
])
def test_unreadable_or_empty_scenario_files_are_named(tmp_path, make, words):
    path = tmp_path / "s.yaml"
    make(path)
    with pytest.raises(ScenarioError, match=words) as exc:
        load_scenario(str(path))
    assert "s.yaml" in str(exc.value)


@pytest.mark.parametrize("make, words", [
    (lambda p: p.mkdir(), "is a folder"),
    (lambda p: p.write_bytes(bytes(range(256))), "binary file"),
    (lambda p: p.write_text(""), "empty"),
])
def test_unreadable_rig_configs_are_named(tmp_path, make, words):
    path = tmp_path / "rig.yaml"
    make(path)
    with pytest.raises(RigConfigError, match=words):
        load_rig_config(path)


@pytest.mark.parametrize("duration, words", [
    (".inf", "must be positive|finite"), ("1e300", "at most"), ("1.0e+300", "at most"),
    ("1e-10", "shorter than one exchange step"), ("0.0000000001", "shorter than one exchange step"),
    ("10" + "0" * 400, "out of range"),
])
def test_durations_that_overflowed_or_divided_by_zero_are_named(duration, words):
    with pytest.raises(ScenarioError, match=words):
        parse_scenario(GOOD.replace("duration_s: 0.01", f"duration_s: {duration}"), "d.yaml")


@pytest.mark.parametrize("step", ["1e-300", "0.0001", ".inf", "1e300"])
def test_steps_that_round_to_zero_or_overflow_are_named(step):
    with pytest.raises(ScenarioError, match="step_us"):
        parse_scenario(GOOD.replace("step_us: 1000", f"step_us: {step}"), "s.yaml")


def test_exponent_numbers_are_numbers_as_in_yaml_1_2():
    """PyYAML (YAML 1.1) read 1e9 as the string '1e9'; a scenario with 1e-2 s now runs."""
    s = parse_scenario(GOOD.replace("duration_s: 0.01", "duration_s: 1e-2").replace("step_us: 1000", "step_us: 1e3"),
                       "e.yaml")
    assert s.duration_ns == 10_000_000 and s.step_ns == 1_000_000
    assert load_yaml("a: 1e9\nb: -5E-3\nc: '1e9'\n", "x", ValueError) == {"a": 1e9, "b": -5e-3, "c": "1e9"}


def test_a_quoted_number_is_named_with_how_to_write_it():
    with pytest.raises(ScenarioError, match=r"'1e-2'.*without quotes"):
        parse_scenario(GOOD.replace("duration_s: 0.01", "duration_s: '1e-2'"), "q.yaml")


def test_domain_ids_outside_ros_range_are_named():
    assert domain_id("0") == 0 and domain_id(232) == 232
    for bad in ("-1", "300", "abc", ""):
        with pytest.raises(ValueError, match="ROS domain id"):
            domain_id(bad)


@pytest.mark.parametrize("argv", [["--domain", "-1"], ["--domain", "300"], ["--domain", "x"]])
def test_cli_bad_domain_is_exit_2_without_a_traceback(argv, capsys):
    assert cli.main(["run", "--no-bag", "--duration", "0.01", *argv]) == 2
    err = capsys.readouterr().err
    assert "ROS domain id" in err and "Traceback" not in err


def test_cli_bad_ros_domain_id_environment_is_named(monkeypatch, capsys):
    monkeypatch.setenv("ROS_DOMAIN_ID", "777")
    assert cli.main(["run", "--no-bag", "--duration", "0.01"]) == 2
    assert "ROS_DOMAIN_ID" in capsys.readouterr().err


def test_exchange_step_bound_from_the_speed_loop():
    """Δt_max = ((90° − atan(1/4) − 30°) π/180 / 25 − 1/1500) / 3.5 = 8.98 ms (guard/step_bound.py);
    at the bound the margin is 30°, at 1 ms 70.0° (the exact discrete chain: 71.4°)."""
    dt = max_exchange_step_s(25.0, 4.0, 1500.0)
    assert abs(dt - 8.977e-3) < 5e-6
    assert abs(phase_margin_deg(25.0, 4.0, 1500.0, dt) - 30.0) < 1e-9
    assert abs(phase_margin_deg(25.0, 4.0, 1500.0, 1e-3) - 70.0) < 0.1


def test_mgs_twin_refuses_an_exchange_step_the_speed_loop_cannot_take(capsys):
    """--step 1e6 (1 s) 'completed' with a motor that never turned."""
    assert cli.main(["run", "--no-bag", "--duration", "2", "--step", "1e6"]) == 2
    err = capsys.readouterr().err
    assert "step_us <= 8900" in err and "phase margin" in err
    assert cli.main(["run", "--no-bag", "--duration", "0.018", "--step", "9000"]) == 2
    assert "step_us" in capsys.readouterr().err


def test_torque_mode_has_no_speed_loop_bound():
    from mgs_twin.guard.step_bound import check_exchange_step
    s = parse_scenario(GOOD.replace("step_us: 1000", "step_us: 10000").replace("duration_s: 0.01", "duration_s: 0.02")
                       + "controller: torque\n", "t.yaml")
    check_exchange_step(s)


def test_rig_config_quoted_and_huge_numbers_are_named():
    text = (rigs_dir() / "emulator.yaml").read_text()
    with pytest.raises(RigConfigError, match="without quotes"):
        parse_rig_config(text.replace("stale_after_s: 0.5", "stale_after_s: '5e-1'"), "r.yaml")
    with pytest.raises(RigConfigError, match="finite number"):
        parse_rig_config(text.replace("stale_after_s: 0.5", "stale_after_s: 1" + "0" * 400), "r.yaml")
    assert math.isclose(parse_rig_config(text.replace("stale_after_s: 0.5", "stale_after_s: 5e-1"), "r.yaml")
                        .stale_after_s, 0.5)


def test_bag_errors_name_the_command_not_a_function(tmp_path):
    from mgs_twin.bag import BagError, info
    bag = tmp_path / "b"
    bag.mkdir()
    (bag / "b_0.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 64)
    with pytest.raises(BagError) as exc:
        info(bag)
    assert "recover()" not in str(exc.value)
