"""The pytest harness for testing ROS software against the twin (issue 8).

What it must show: the worked example (examples/) is deterministic (10 runs
in one process give identical arrays, equal to the batch runner) and passes
under ``pytest -n 2``; twins in parallel processes never see each other;
a participant that is not started or raises fails the test within seconds,
naming it; bad input fails at set-up naming the choices; a failed test keeps
its bag and prints the path.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from mgs_twin.scenario import ScenarioError, load_scenario
from mgs_twin.testing import (HarnessError, TwinError, lockstep_participant)

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
sys.path.insert(0, str(EXAMPLES))
from pi_speed_controller import PISpeedController  # noqa: E402

RPM = 2 * np.pi / 60


def _env():
    env = dict(os.environ)
    env.setdefault("ROS_LOG_DIR", str(ROOT / "build" / "ros_log"))
    return env


# -- determinism ----------------------------------------------------------------------

def test_example_is_deterministic_ten_times_and_equals_the_batch_runner(mgs_twin):
    """Ten runs of the external controller in one process: identical arrays, bit for bit."""
    from mgs_twin.lockstep.participants import build_models
    from mgs_twin.lockstep.schedule import run_batch

    runs = []
    for _ in range(10):
        twin = mgs_twin("default", replace={"controller": PISpeedController()},
                        ports=("command", "drivetrain"), duration_s=0.3, record=False)
        twin.run_until(0.15)
        twin.set_load(8.0)                      # a run-time event, effective at t = 0.15 s
        runs.append((twin.collect("command", 0, 0.3)["iq_ref"],
                     twin.collect("drivetrain", 0, 0.3)["motor_speed"]))
        twin.discard()
    for iq, w in runs[1:]:
        assert np.array_equal(iq, runs[0][0]) and np.array_equal(w, runs[0][1])
    assert len(runs[0][0]) == 301
    # the same schedule without ROS (mgs_twin.lockstep.schedule.run_batch) gives the same numbers
    from mgs_twin.lockstep.schedule import Event
    sc = load_scenario("default").with_overrides(duration_s=0.3)
    models = [PISpeedController(), *build_models(("motor", "gearbox"), sc)]
    batch = run_batch(models, sc, events=[Event(150_000_000, "load_torque", 8.0)], keep=("command",))
    assert np.array_equal(runs[0][0], [v.iq_ref for _, v in batch.outputs["command"]])


def test_example_passes_under_xdist(tmp_path):
    r = subprocess.run([sys.executable, "-m", "pytest", str(EXAMPLES / "test_pi_speed_controller.py"), "-n", "2", "-q",
                        "-p", "no:cacheprovider", "--mgs-keep-bags", str(tmp_path / "kept")],
                       cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "4 passed" in r.stdout, r.stdout[-2000:]
    assert not (tmp_path / "kept").exists()      # nothing failed: no bag kept


# -- isolation ------------------------------------------------------------------------

_ISOLATED = textwrap.dedent("""
    import json, sys, time
    from pathlib import Path
    from mgs_twin.testing import TwinHandle
    rpm, me, other = float(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
    with TwinHandle("default", duration_s=0.3, speed_rpm=rpm, record=False) as twin:
        twin.start()
        me.with_suffix(".ready").write_text("")
        t0 = time.monotonic()
        while not other.with_suffix(".ready").exists() and time.monotonic() - t0 < 60:
            time.sleep(0.02)
        twin.run_until(0.3)
        got = {p: [s for s, _ in twin.probe.received[p]] for p in twin.ports}
        me.with_suffix(".done").write_text("")
        t0 = time.monotonic()
        while not other.with_suffix(".done").exists() and time.monotonic() - t0 < 60:
            twin.twin.executor.spin_once(timeout_sec=0.02)     # still listening while the other runs
        got_after = {p: len(twin.probe.received[p]) for p in twin.ports}
        cmd = twin.latest("command").iq_ref
        ref = twin.collect("drivetrain", 0.29, 0.3)["motor_speed"][-1]
        me.write_text(json.dumps({"domain": twin.domain_id, "stamps": got, "after": got_after,
                                  "iq": cmd, "speed": ref}))
""")


def test_two_twins_in_parallel_processes_never_see_each_other(tmp_path):
    script = tmp_path / "one_twin.py"
    script.write_text(_ISOLATED)
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    procs = [subprocess.Popen([sys.executable, str(script), "400", str(a), str(b)], env=_env()),
             subprocess.Popen([sys.executable, str(script), "1200", str(b), str(a)], env=_env())]
    for p in procs:
        assert p.wait(timeout=120) == 0
    ra, rb = json.loads(a.read_text()), json.loads(b.read_text())
    assert ra["domain"] != rb["domain"]
    for r in (ra, rb):
        for port, stamps in r["stamps"].items():
            # exactly one message per step, stamps 0..0.3 s, none twice: nothing from the other twin
            assert stamps == [k * 1_000_000 for k in range(301)], port
            assert r["after"][port] == 301, port
    # and each saw its own set-point: 400 rpm accelerates less than 1200 rpm
    assert ra["speed"] < rb["speed"], (ra["speed"], rb["speed"])
    assert ra["iq"] != rb["iq"]


# -- bring-your-own node in another process ---------------------------------------------

def test_external_controller_process_gives_the_same_run_as_in_process(mgs_twin):
    local = mgs_twin("default", replace={"controller": PISpeedController()}, ports=("command",),
                     duration_s=0.2, record=False)
    expected = local.collect("command", 0, 0.2)["iq_ref"]
    local.discard()
    twin = mgs_twin("default", replace={"controller": "external"}, ports=("command",), duration_s=0.2)
    proc = twin.spawn("controller", [sys.executable, str(EXAMPLES / "pi_speed_controller.py")])
    got = twin.collect("command", 0, 0.2)["iq_ref"]
    assert np.array_equal(got, expected)
    twin.close()
    assert proc.wait(timeout=10) == 0                      # the stop grant ends the user's process


# -- failures name the participant, fast ------------------------------------------------

def test_forgotten_external_participant_fails_within_seconds_naming_it(mgs_twin):
    twin = mgs_twin("default", replace={"controller": "external"}, duration_s=0.2,
                    startup_timeout_s=3.0, record=False)
    t0 = time.monotonic()
    with pytest.raises(TwinError) as err:
        twin.step(10)
    assert time.monotonic() - t0 < 8.0
    msg = str(err.value)
    assert "external participant 'controller' never joined the run" in msg, msg
    assert "handle.spawn('controller'" in msg and "within 3 s" in msg, msg


def test_external_process_that_dies_is_named(mgs_twin):
    twin = mgs_twin("default", replace={"controller": "external"}, duration_s=0.5, record=False)
    twin.spawn("controller", [sys.executable, "-c", "import sys; sys.exit(3)"])
    t0 = time.monotonic()
    with pytest.raises(TwinError, match="external participant 'controller' exited with code 3"):
        twin.run_until(0.5)
    assert time.monotonic() - t0 < 5.0
    # killed in the middle of the run: the coordinator names it at once
    twin = mgs_twin("default", replace={"controller": "external"}, duration_s=0.5, record=False)
    proc = twin.spawn("controller", [sys.executable, str(EXAMPLES / "pi_speed_controller.py")])
    twin.run_until(0.1)
    proc.kill()
    t0 = time.monotonic()
    with pytest.raises(TwinError, match=r"participant 'controller' is gone: its process exited with code -9"):
        twin.run_until(0.5)
    assert time.monotonic() - t0 < 5.0


def test_callback_that_raises_fails_naming_participant_and_time(mgs_twin):
    from mgs_controller.ports import CurrentCommand

    @lockstep_participant("controller", inputs=("drivetrain", "speed_ref"), outputs=("command",),
                          initial={"command": CurrentCommand(0.0)})
    def broken(inputs, t_s, dt_s):
        if t_s >= 0.05:
            raise ZeroDivisionError("my gain scheduler divided by zero")
        return {"command": CurrentCommand(2.0)}

    twin = mgs_twin("default", replace={"controller": broken}, duration_s=0.2, record=False)
    t0 = time.monotonic()
    with pytest.raises(TwinError) as err:
        twin.run_until(0.2)
    assert time.monotonic() - t0 < 8.0
    msg = str(err.value)
    assert "participant 'controller' failed: ZeroDivisionError: my gain scheduler" in msg, msg
    assert "t = 0.050000 s" in msg, msg


# -- bad input at set-up ----------------------------------------------------------------

def test_bad_input_is_named_at_setup(mgs_twin):
    with pytest.raises(ScenarioError, match=r"'no_such' does not exist.*'default'"):
        mgs_twin("no_such")
    with pytest.raises(HarnessError, match=r"no participant 'brake'.*\['controller', 'motor', 'gearbox'\]"):
        mgs_twin("default", replace={"brake": PISpeedController()})
    with pytest.raises(HarnessError, match=r"no port or topic 'torque'.*'drivetrain' \(/mgs/gearbox/state\)"):
        mgs_twin("default", ports=("torque",))
    twin = mgs_twin("default", ports=("gearbox/state",), record=False)   # a topic is fine too
    assert twin.ports == ("drivetrain",)
    with pytest.raises(HarnessError, match=r"not collected.*\['drivetrain'\]"):
        twin.latest("command")
    with pytest.raises(HarnessError, match="past the end of the run"):
        twin.run_until(5.0)
    with pytest.raises(HarnessError, match="0-1500 rpm"):
        twin.set_speed(3000)


# -- a failed test keeps its bag ---------------------------------------------------------

def test_failed_test_keeps_its_bag_and_prints_the_path(tmp_path):
    (tmp_path / "pytest.ini").write_text("[pytest]\n")
    (tmp_path / "test_user.py").write_text(textwrap.dedent("""
        def test_my_controller(mgs_twin):
            twin = mgs_twin("default", duration_s=0.2)
            twin.run_until(0.1)
            assert twin.latest("drivetrain").motor_speed > 1e6, "deliberately failing"

        def test_passing(mgs_twin):
            mgs_twin("default", duration_s=0.2).run_until(0.1)
    """))
    kept = tmp_path / "kept"
    r = subprocess.run([sys.executable, "-m", "pytest", "test_user.py", "-q", "-p", "no:cacheprovider",
                        "--mgs-keep-bags", str(kept)], cwd=tmp_path, env=_env(),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 1, r.stdout[-3000:]
    assert "1 failed, 1 passed" in r.stdout, r.stdout[-3000:]
    line = next(l for l in r.stdout.splitlines() if l.startswith("twin bag kept: "))
    bag = Path(line.split()[3])
    assert bag.parent.parent == kept and "test_my_controller" in bag.parent.name
    assert (bag / "metadata.yaml").is_file(), list(bag.iterdir())
    from mgs_twin.bag import info
    topics = info(bag).topics                      # a readable, closed bag of the run so far
    assert topics["/mgs/gearbox/state"].message_count >= 101, topics
    assert [p.name for p in kept.iterdir()] == [bag.parent.name]   # the passing test kept nothing
