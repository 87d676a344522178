"""Scenario files (issue 2, bad input): every error names the field and the file,
before any node starts; schedules evaluate as documented."""
from __future__ import annotations


import pytest

from mgs_twin import cli
from mgs_twin.scenario import (RPM_TO_RAD_S, ScenarioError, available_scenarios, load_scenario,
                               parse_scenario)

GOOD = """
name: t
duration_s: 1.0
step_us: 1000
schedule:
  - at_s: 0.0
    speed_rpm: 1000
    load_nm: 5
    crack: 0.0
"""


def test_shipped_scenarios_load():
    names = available_scenarios()
    assert "default" in names
    for n in names:
        s = load_scenario(n)
        assert s.duration_ns % s.step_ns == 0


def test_default_reproduces_the_rig_at_a_mid_operating_point():
    s = load_scenario("default")
    assert s.port_value("speed_ref", 0) == pytest.approx(1000 * RPM_TO_RAD_S, rel=1e-15)
    assert s.port_value("load_torque", 0) == 5.0
    assert s.port_value("crack_depth", 0) == 0.0


@pytest.mark.parametrize("text, field", [
    (GOOD.replace("name: t", "name: t\nspeed: 3"), "'speed'"),                    # unknown key
    (GOOD.replace("duration_s: 1.0", "duration_s: -1.0"), "'duration_s'"),        # negative duration
    (GOOD.replace("step_us: 1000", "step_us: 300"), "'step_us'"),                 # not a multiple of 100 us
    (GOOD.replace("duration_s: 1.0", "duration_s: 1.0005"), "'step_us'"),         # step does not divide
    (GOOD.replace("speed_rpm: 1000", "speed_rpm: '1000 rpm'"), "'speed_rpm'"),    # wrong type / unit
    (GOOD.replace("speed_rpm: 1000", "speed_rpm: 3000"), "'speed_rpm'"),          # beyond the rating
    (GOOD.replace("load_nm: 5", "load_nm: 12"), "'load_nm'"),                     # beyond the brake
    (GOOD.replace("crack: 0.0", "crack: 1.0"), "'crack'"),                        # outside [0, 1)
    (GOOD.replace("crack: 0.0", "crack: 0.0\n    torque: 3"), "'torque'"),        # unknown entry key
    (GOOD.replace("at_s: 0.0", "at_s: 0.5"), "at_s: 0"),                          # no entry at t = 0
    (GOOD.replace("step_us: 1000", "step_us: .nan"), "'step_us'"),
])
def test_bad_scenarios_name_field_and_file(text, field):
    with pytest.raises(ScenarioError) as e:
        parse_scenario(text, source="my_scenario.yaml")
    assert "my_scenario.yaml" in str(e.value)
    assert field in str(e.value)


def test_ramp_and_steps():
    s = parse_scenario(GOOD + "  - at_s: 0.5\n    speed_rpm: 1500\n    ramp_s: 0.2\n  - at_s: 0.8\n    crack: 0.5\n")
    w = lambda t: s.port_value("speed_ref", int(t * 1e9)) / RPM_TO_RAD_S
    assert w(0.49) == pytest.approx(1000)
    assert w(0.6) == pytest.approx(1250)          # halfway through the 0.2 s ramp
    assert w(0.75) == pytest.approx(1500)
    assert s.port_value("crack_depth", 799_000_000) == 0.0
    assert s.port_value("crack_depth", 800_000_000) == 0.5


def test_overrides_keep_validation():
    s = load_scenario("default").with_overrides(speed_rpm=1500, load_nm=2, crack=0.25, duration_s=0.5)
    assert s.port_value("speed_ref", 0) == pytest.approx(1500 * RPM_TO_RAD_S)
    assert s.port_value("crack_depth", 0) == 0.25
    assert s.n_steps == 500
    with pytest.raises(ScenarioError, match="'crack'"):
        load_scenario("default").with_overrides(crack=1.5)


def test_cli_refuses_bad_input_before_any_node_starts(capsys, tmp_path):
    assert cli.main(["run", "no_such_scenario", "--no-bag"]) == 2
    err = capsys.readouterr().err
    assert "no_such_scenario" in err and "default" in err          # names the choices
    bad = tmp_path / "bad.yaml"
    bad.write_text(GOOD.replace("step_us: 1000", "step_us: 700"))
    assert cli.main(["run", str(bad), "--no-bag"]) == 2
    assert "step_us" in capsys.readouterr().err
    assert cli.main(["run", "--duration", "0.0105", "--no-bag"]) == 2
    assert "does not divide" in capsys.readouterr().err


def test_torque_mode_runs_the_drive_on_the_scheduled_torque():
    """controller: torque follows the schedule's torque_nm: the drive's T_e tracks
    it (Eq. 4 with the current loop's rise time ~1.5 ms) within 1 %."""
    from mgs_twin.lockstep.participants import build_models
    from mgs_twin.lockstep.schedule import run_batch
    s = parse_scenario(GOOD.replace("crack: 0.0", "crack: 0.0\n    torque_nm: 4.0").replace(
        "duration_s: 1.0", "duration_s: 0.05") + "controller: torque\n")
    out = run_batch(build_models(("controller", "motor", "gearbox"), s), s, keep=("drive",))
    torque = out.outputs["drive"][-1][1].torque
    assert abs(torque[-1] - 4.0) < 0.04
