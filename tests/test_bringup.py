"""Bring-up files (mgs_twin/bringup): refused with the field named, started by `mgs up` and
by the fixture with the same file, torn down in order."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mgs_twin.bringup import BringupError, load_bringup

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "bringup_pi.yaml"


@pytest.mark.parametrize("text, pattern", [
    ("scenario: default\nnodez: []\n", r"unknown key\(s\) \['nodez'\]"),
    ("nodes:\n  - {name: a, command: [x], replaces: brake}\n", r"node 'a': field 'replaces' must be one of"),
    ("nodes:\n  - {name: a, command: []}\n", r"node 'a': field 'command' must be a command line"),
    ("nodes:\n  - {name: a, command: [x]}\n", r"node 'a': a node out of the loop needs field 'node'"),
    ("nodes:\n  - {name: a, command: [x], replaces: controller, cwd: nowhere}\n", r"field 'cwd': no such folder"),
    ("nodes:\n  - {name: a, command: [x], replaces: controller}\n  - {name: a, command: [y], node: n}\n",
     r"node 'a': the name is used twice"),
    ("startup_timeout_s: -1\n", r"field 'startup_timeout_s' must be a number > 0"),
])
def test_a_bad_bringup_file_is_refused_naming_the_field(tmp_path, text, pattern):
    f = tmp_path / "up.yaml"
    f.write_text(text)
    with pytest.raises(BringupError, match=pattern) as err:
        load_bringup(f)
    assert str(f) in str(err.value)


def test_the_command_line_of_a_node():
    b = load_bringup(EXAMPLE)
    pi, obs = b.nodes
    assert pi.argv() == ["python3", "sim_time_pi_timer.py", "--ros-args", "-p", "crossover:=20.0",
                         "-p", "use_sim_time:=true"]
    assert obs.argv()[-2:] == ["-r", "/mgs/controller/command:=/observer/command"]
    assert pi.cwd == EXAMPLE.parent
    assert set(b.replace()) == {"controller"}


@pytest.mark.ros
def test_the_fixture_takes_the_bringup_file(mgs_twin):
    twin = mgs_twin(bringup=EXAMPLE, record=False, ports=("drivetrain",))
    d = twin.collect("drivetrain", 0.0, 1.0)
    rpm = d["motor_speed"] * 60 / (2 * np.pi)
    assert np.abs(rpm[d["t"] >= 0.6] - 1000.0).max() < 10.0
    procs = twin.bringup_procs
    assert all(p.poll() is None for p in procs.values())
    from mgs_twin.bringup.up import stop
    stop(twin)
    assert {n: p.returncode for n, p in procs.items()} == {"pi": 0, "observer": 0}   # SIGINT: clean exits


@pytest.mark.ros
def test_mgs_up_streams_prefixed_output_and_tears_down(tmp_path):
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "log"))
    r = subprocess.run([sys.executable, "-m", "mgs_twin.cli", "up", str(EXAMPLE), "--until", "0.3",
                        "--bag", str(tmp_path / "run")], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    out = r.stdout
    assert "[pi] " in out and "PI speed loop: K_P = 1.6000 A s/rad" in out, out
    assert "[observer] " in out, out
    assert "mgs up: 2 node(s) ready" in out and "reached t = 0.3 s" in out, out
    assert (tmp_path / "run" / "bag" / "metadata.yaml").is_file()
    bad = tmp_path / "bad.yaml"
    bad.write_text("nodes: 3\n")
    r = subprocess.run([sys.executable, "-m", "mgs_twin.cli", "up", str(bad)], env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "field 'nodes' must be a list" in r.stderr, r.stderr
