"""Ordinary ROS nodes in the loop: what a node that misbehaves is told, and how fast.

The nodes are tests/nodes/misbehaving_controller.py in their own process (an
unmodified rclpy node with use_sim_time), in place of the twin's
controller; docs/external-nodes.md is the contract they break.
"""
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mgs_twin.simtime import OrdinaryNode
from mgs_twin.testing import HarnessError, TwinError

pytestmark = pytest.mark.ros

NODE = Path(__file__).resolve().parent / "nodes" / "misbehaving_controller.py"
SIM = ["--ros-args", "-p", "use_sim_time:=true"]


def start(mgs_twin, mode, after=0.01, trigger="timer", ros_args=SIM, node_args=(), **options):
    decl = OrdinaryNode(node="misbehaving_controller", inputs=("drivetrain",), trigger=trigger)
    options = {"record": False, **options}
    twin = mgs_twin("default", replace={"controller": decl},
                    physics="trivial", ports=("command",), duration_s=0.5, **options)
    twin.spawn("controller", [sys.executable, str(NODE), "--mode", mode, "--after", str(after), *node_args,
                              *ros_args])
    return twin


def test_a_well_behaved_node_steps_on_clock(mgs_twin):
    twin = start(mgs_twin, "ok")
    twin.run_until(0.05)
    cmd = twin.collect("command", 0.0, 0.05)
    assert len(cmd["t"]) == 51
    assert list(cmd["iq_ref"][:3]) == [0.0, 0.0, 1.0]     # initial, initial, the node's first answer
    assert twin.gateway.steps_released == 49              # steps 1..49 (step 0 is the initial output)


@pytest.mark.parametrize("after, count", [(0.001, 1), (0.02, 1), (0.01, 8)],
                         ids=["first step", "one step", "eight steps"])
def test_a_node_slow_for_some_steps_still_answers_each_step_on_its_inputs(mgs_twin, after, count):
    # 0.3 s of wall time in its steps from t = after, every 4th step: the answer after each slow step is
    # still on the inputs of its step.  Before its first answer the twin re-sends /clock (the node's
    # reader may not have matched yet), and the release after a re-sent /clock waits for the inputs to
    # be acknowledged (then 50 ms) before its /clock; after the first answer it never re-sends.  Before,
    # a /clock re-sent to a node slow for one step after its first answer was still unread when it
    # answered, and its next answer was on the slow step's inputs (CI: twice; 2 runs in 3 here with 8
    # slow steps: docs/external-nodes.md)
    twin = start(mgs_twin, "slow", after=after,
                 node_args=["--slow-s", "0.3", "--slow-count", str(count), "--slow-every", "4"])
    twin.run_until(0.06)
    cmd = twin.collect("command", 0.0, 0.06)
    # the command stamped t_{k+1} is the node's answer at t_k: the stamp of the state it held [ms]
    assert list(cmd["iq_ref"][2:]) == pytest.approx([float(k) for k in range(1, 60)], abs=1e-9)
    if after < 0.002:
        assert twin.gateway.resends >= 1
    else:
        assert twin.gateway.resends == 0


@pytest.mark.parametrize("mode, pattern", [
    ("stale", r"misbehaving_controller.*/mgs/controller/command with a stale stamp 0\.015000 s "
              r"while /clock is 0\.020000 s"),
    ("twice", r"misbehaving_controller.*published twice on /mgs/controller/command in the step at t = 0\.020000 s"),
])
def test_a_bad_stamp_is_named_with_node_and_topic(mgs_twin, mode, pattern):
    twin = start(mgs_twin, mode, after=0.02)
    with pytest.raises(TwinError, match=pattern):
        twin.run_until(0.1)


@pytest.mark.parametrize("mode, after", [("silent", 0.03), ("silent", 0.0), ("hang", 0.03), ("die", 0.03)])
def test_a_node_that_stops_is_named_within_5_s(mgs_twin, mode, after):
    twin = start(mgs_twin, mode, after=after)
    twin.start()
    t0 = time.monotonic()
    with pytest.raises(TwinError) as err:
        twin.run_until(0.1)
    waited = time.monotonic() - t0
    msg = str(err.value)
    assert "misbehaving_controller" in msg and "/mgs/controller/command" in msg, msg
    if mode == "die":
        assert "exited with code 3" in msg, msg
    else:
        assert "published nothing on /mgs/controller/command" in msg and "within 2 s" in msg, msg
    assert waited < 5.0, f"named after {waited:.1f} s"


def test_a_node_that_answers_between_its_declared_steps_is_named(mgs_twin):
    # declared a 5-step period, it answers every /clock sample: its first answer off its steps is named.
    # (Was a 1 ms timer: the gateway sends the /clock samples between the node's steps in a burst, so
    # rclpy's depth-1 /clock reader mostly sees only the step's own; on a quiet machine 6 of 6 runs
    # of that node raised nothing.)
    decl = OrdinaryNode(node="misbehaving_controller", inputs=("drivetrain",), period_steps=5)
    twin = mgs_twin("default", replace={"controller": decl}, physics="trivial", ports=("command",), record=False,
                    duration_s=0.5)
    twin.spawn("controller", [sys.executable, str(NODE), "--mode", "every_clock", "--after", "0", *SIM])
    with pytest.raises(TwinError, match=r"misbehaving_controller.*published on /mgs/controller/command at "
                                        r"t = 0\.0\d+ s, which is not one of its steps: declared period_steps=5"):
        twin.run_until(0.05)


def test_the_twin_in_another_namespace_steps_an_ordinary_node_there(mgs_twin):
    # the node's absolute /mgs topics remapped into /twin_c: the gateway, bridge, probe and recorder follow
    remaps = ["-r", "/mgs/gearbox/state:=/twin_c/gearbox/state",
              "-r", "/mgs/controller/command:=/twin_c/controller/command"]
    twin = start(mgs_twin, "ok", ros_args=[*SIM, *remaps], namespace="/twin_c", record=True)
    twin.run_until(0.05)
    assert list(twin.collect("/twin_c/controller/command", 0.0, 0.05)["iq_ref"][:3]) == [0.0, 0.0, 1.0]
    assert twin.gateway.topic("command") == "/twin_c/controller/command"
    twin.close()
    from mgs_twin.bag import info
    topics = set(info(twin.bag_dir).topics)
    assert "/twin_c/controller/command" in topics and not [t for t in topics if t.startswith("/mgs/")], topics
    with pytest.raises(HarnessError, match="namespace must be a ROS namespace"):
        mgs_twin("default", namespace="9lives")


def test_pin_puts_the_twin_and_the_node_on_their_cpus_until_close(mgs_twin):
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one CPU: nothing to pin apart")
    before = os.sched_getaffinity(0)
    cpus = sorted(before)
    twin = start(mgs_twin, "ok")
    twin.pin([cpus[0]], [cpus[1]])
    pid = twin._procs["controller"].pid
    assert {t: os.sched_getaffinity(int(t)) for t in os.listdir(f"/proc/{pid}/task")} == \
        {t: {cpus[1]} for t in os.listdir(f"/proc/{pid}/task")}
    assert os.sched_getaffinity(0) == {cpus[0]}
    twin.run_until(0.05)
    assert len(twin.collect("command", 0.0, 0.05)["t"]) == 51
    twin.close()
    assert os.sched_getaffinity(0) == before
    with pytest.raises(HarnessError, match="are not among this process's"):
        mgs_twin("default").pin([10_000], [cpus[1]])


def test_a_subscription_node_stamping_with_now_needs_the_message_trigger(mgs_twin):
    good = start(mgs_twin, "now", trigger="message")
    good.run_until(0.05)
    assert list(good.collect("command", 0.0, 0.05)["iq_ref"][:3]) == [0.0, 0.0, 1.0]
    good.close()
    # declared as timer-driven, it gets its input before /clock moves: its stamp is one step old
    bad = start(mgs_twin, "now", trigger="timer")
    with pytest.raises(TwinError, match=r"stale stamp 0\.000000 s while /clock is 0\.001000 s"):
        bad.run_until(0.05)


def test_a_node_without_use_sim_time_is_refused_at_start_up(mgs_twin):
    twin = start(mgs_twin, "ok", ros_args=[])
    # named at start-up (the node is not on /clock) or at its first message (a wall-clock stamp)
    with pytest.raises(TwinError, match=r"misbehaving_controller.*(does not subscribe /clock:|wall-clock time\?) "
                                        r"run it with use_sim_time:=true"):
        twin.run_until(0.01)


def test_a_node_that_dies_at_start_up_shows_its_stderr(mgs_twin):
    twin = start(mgs_twin, "bogus", startup_timeout_s=5.0)         # argparse refuses the mode
    with pytest.raises(TwinError) as err:
        twin.run_until(0.01)
    msg = str(err.value)
    assert "exited with code 2" in msg and "invalid choice: 'bogus'" in msg, msg


def test_bad_declarations_are_refused(mgs_twin):
    with pytest.raises(HarnessError, match="trigger must be one of"):
        mgs_twin("default", replace={"controller": OrdinaryNode(trigger="sometimes")})
    with pytest.raises(HarnessError, match="unknown ports"):
        mgs_twin("default", replace={"controller": OrdinaryNode(outputs=("torque",))})
    with pytest.raises(HarnessError, match=r"period_steps must be an integer >= 1 .* got 0"):
        mgs_twin("default", replace={"controller": OrdinaryNode(period_steps=0)})
    with pytest.raises(HarnessError, match=r"period_steps=5 needs trigger='timer'"):
        mgs_twin("default", replace={"controller": OrdinaryNode(period_steps=5, trigger="message")})
    with pytest.raises(HarnessError, match=r"ordinary nodes \['controller', 'motor'\] declare different "
                                           r"period_steps \{'controller': 5, 'motor': 1\}"):
        mgs_twin("default", replace={"controller": OrdinaryNode(period_steps=5), "motor": OrdinaryNode()})
    with pytest.raises(HarnessError, match="cannot be mixed"):
        mgs_twin("default", replace={"controller": "ordinary", "motor": "external"})


@pytest.mark.slow
def test_the_ordinary_node_examples_pass_under_xdist(tmp_path):
    """examples/test_sim_time_pi.py (timer- and subscription-driven PI, hash equality, a 5 ms node) under -n 2."""
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"))
    r = subprocess.run([sys.executable, "-m", "pytest", str(root / "examples" / "test_sim_time_pi.py"), "-n", "2",
                        "-q", "-p", "no:cacheprovider", "--mgs-keep-bags", str(tmp_path / "kept")],
                       cwd=root, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "4 passed" in r.stdout, r.stdout[-2000:]
