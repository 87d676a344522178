"""Parameter sets (DESIGN.md, Configuration): ROS parameter YAML onto the models'
dataclasses, validated before anything runs, errors naming the field and the file."""
from __future__ import annotations

import pytest

from mgs_twin import cli
from mgs_twin.config import ParameterError, check_parameter_file
from mgs_twin.lockstep.participants import build_models
from mgs_twin.scenario import load_scenario


def _write(tmp_path, text):
    p = tmp_path / "rig.yaml"
    p.write_text(text)
    return p


def test_overrides_reach_the_models(tmp_path):
    path = _write(tmp_path, """
gearbox:
  ros__parameters:
    brake:
      J: 0.01
    gear_pair:
      bore_pinion: 0.012
motor:
  ros__parameters:
    encoder_counts: 4096
controller:
  ros__parameters:
    bandwidth: 20.0
""")
    scenario = load_scenario("default")
    overrides = check_parameter_file(path, scenario)
    ctl, drive, gb = build_models(("controller", "motor", "gearbox"), scenario, "full", overrides)
    assert ctl.params.bandwidth == 20.0
    assert drive.params.encoder_counts == 4096
    assert gb.params.brake.J == 0.01
    assert gb.params.gear_pair.bore_pinion == 0.012


@pytest.mark.parametrize("text, named", [
    ("gearbox:\n  ros__parameters:\n    mesh:\n      backlash_typo: 1.0\n", "gearbox.mesh.backlash_typo"),
    ("gearbox:\n  ros__parameters:\n    brake:\n      inertia: '5 g m2'\n", "gearbox.brake.inertia"),
    ("gearbox:\n  ros__parameters:\n    brake:\n      J: -1.0\n", "J"),
    ("motor:\n  ros__parameters:\n    encoder_counts: 10.5\n", "motor.encoder_counts"),
    ("pump:\n  ros__parameters: {}\n", "pump"),
    ("motor:\n  speed: 3\n", "ros__parameters"),
])
def test_bad_parameter_files_name_the_field_and_file(tmp_path, text, named):
    path = _write(tmp_path, text)
    with pytest.raises(ParameterError) as e:
        check_parameter_file(path, load_scenario("default"))
    assert "rig.yaml" in str(e.value) and named in str(e.value)


def test_cli_refuses_a_bad_parameter_file(tmp_path, capsys):
    path = _write(tmp_path, "gearbox:\n  ros__parameters:\n    nonsense: 1\n")
    assert cli.main(["run", "--params", str(path), "--no-bag"]) == 2
    assert "gearbox.nonsense" in capsys.readouterr().err


def test_speed_loop_limit_above_the_drive_limit_is_refused(tmp_path):
    # the drive rejects commands beyond its i_max and holds the last accepted one: a speed
    # loop allowed to ask for more would stall the motor once saturated (measured: 30 A
    # against 25 A kept the motor at 0 rad/s) -> refused before anything runs, naming both
    path = _write(tmp_path, """
controller:
  ros__parameters:
    iq_max: 30.0
""")
    with pytest.raises(ParameterError, match=r"rig.yaml: controller iq_max = 30.0 A exceeds .*current.i_max = 25.0 A"):
        check_parameter_file(path, load_scenario("default"))
    with pytest.raises(ValueError, match="iq_max"):
        build_models(("controller", "motor"), load_scenario("default"), parameters={"controller": {"iq_max": 30.0}})
    # equal limits (the defaults) and a lower speed-loop limit are fine
    build_models(("controller",), load_scenario("default"), parameters={"controller": {"iq_max": 20.0}})
