"""Ordinary rclpy nodes in the loop (docs/external-nodes.md): the two PI examples.

Each node is started as its own process with ``use_sim_time:=true`` and
knows nothing of the lock-step protocol; the twin advances ``/clock`` one
exchange step at a time and waits for the node's command of each step.
The runs are deterministic: the same bytes on every run, whether the node
is timer- or subscription-driven, and equal to the same law stepped in the
test's process.

Run: ``pytest examples/test_sim_time_pi.py`` (about 30 s of wall time).
"""
import hashlib
import sys
from pathlib import Path

import numpy as np
import pytest

from mgs_controller.ports import CurrentCommand
from mgs_twin.simtime import OrdinaryNode

HERE = Path(__file__).resolve().parent
RPM = 2 * np.pi / 60          # [rad/s per rpm]
NODES = {
    "timer": (HERE / "sim_time_pi_timer.py", OrdinaryNode(node="pi_speed_controller")),
    "subscription": (HERE / "sim_time_pi_subscriber.py",
                     OrdinaryNode(node="pi_speed_controller_sub", trigger="message")),
}


def start(mgs_twin, kind, **options):
    script, decl = NODES[kind]
    twin = mgs_twin("default", replace={"controller": decl}, **options)
    twin.spawn("controller", [sys.executable, str(script), "--ros-args", "-p", "use_sim_time:=true"])
    return twin


def settling_time(t, speed_rpm, target_rpm, band=0.01):
    """First time [s] after which |speed - target| stays within band * target."""
    outside = np.nonzero(np.abs(speed_rpm - target_rpm) > band * target_rpm)[0]
    if len(outside) == 0:
        return t[0]
    if outside[-1] == len(t) - 1:
        return np.inf
    return t[outside[-1] + 1]


@pytest.mark.parametrize("kind", sorted(NODES))
def test_settles_to_the_speed_step_and_rides_a_load_step(mgs_twin, kind):
    twin = start(mgs_twin, kind, ports=("drivetrain", "command"), duration_s=1.6)  # 1000 rpm, 5 N*m, from rest
    d = twin.collect("drivetrain", 0.0, 1.0)
    speed = d["motor_speed"] / RPM
    t_s = settling_time(d["t"], speed, 1000.0)
    assert t_s < 0.6, f"settled at {t_s:.3f} s"
    assert speed.max() < 1000.0 * 1.02, f"overshoot to {speed.max():.1f} rpm"
    t_load = twin.set_load(8.0)                      # 5 -> 8 N*m at t = 1 s
    assert t_load == pytest.approx(1.0)
    d = twin.collect("drivetrain", t_load, 1.6)
    speed = d["motor_speed"] / RPM
    assert speed.min() < 1000.0 * 0.995, "the load step should pull the speed down"
    assert settling_time(d["t"], speed, 1000.0) - t_load < 0.45
    iq = twin.collect("command", 0.0, 1.6)
    assert np.abs(iq["iq_ref"]).max() <= 25.0
    # the command the twin applied from t_{k+1} is the node's answer at /clock = t_k
    assert iq["iq_ref"][0] == 0.0 and iq["iq_ref"][1] == 0.0 and iq["iq_ref"][2] != 0.0


class SameLawInProcess:
    """The nodes' PI law as an in-process participant (mgs_twin/lockstep/model.py), with the
    ordinary-node timing: the output of step 0 is the initial command; with ``period_steps``
    = N it computes at the steps k = j N (j >= 1) only, with the period N dt [s] in the
    integral, and holds its last command in between (``OrdinaryNode(period_steps=N)``)."""

    name = "controller"
    inputs = ("drivetrain", "speed_ref")
    outputs = ("command",)

    def __init__(self, period_steps: int = 1):
        wc = 20.0
        self.kp = wc * 0.063 / 0.7875
        self.ki = self.kp * wc / 4.0
        self.n = period_steps

    def initial_state(self):
        return 0.0, 0.0            # integral [A], last command i_q* [A]

    def initial_outputs(self, state):
        return {"command": CurrentCommand(iq_ref=0.0)}

    def step(self, state, inputs, t_ns, dt_ns):
        integral, iq = state
        k = t_ns // dt_ns
        if k == 0 or k % self.n:
            return state, {"command": CurrentCommand(iq_ref=iq)}
        error = inputs["speed_ref"] - inputs["drivetrain"].motor_speed
        unlimited = self.kp * error + integral
        iq = min(max(unlimited, -25.0), 25.0)
        if iq == unlimited or error * (unlimited - iq) < 0.0:
            integral += self.ki * (self.n * dt_ns / 1e9) * error      # the period [s], as the node has it
        return (integral, iq), {"command": CurrentCommand(iq_ref=iq)}


def digest(twin):
    h = hashlib.sha256()
    for port in ("command", "drivetrain"):
        for stamp, data in sorted(twin.probe.received[port]):
            h.update(stamp.to_bytes(8, "little"))
            h.update(data)
    return h.hexdigest()


def test_runs_are_identical_and_equal_the_same_law_in_process(mgs_twin):
    hashes = {}
    for run, kind in enumerate(["timer", "timer", "subscription"]):
        twin = start(mgs_twin, kind, ports=("drivetrain", "command"), duration_s=0.3, record=False)
        twin.run_until(0.15)
        twin.set_speed(1200.0)                       # a run-time change, at the same step every run
        twin.run_until(0.3)
        hashes[f"{kind} #{run}"] = digest(twin)
        twin.close()
    ref = mgs_twin("default", replace={"controller": SameLawInProcess()}, ports=("drivetrain", "command"),
                   duration_s=0.3, record=False)
    ref.run_until(0.15)
    ref.set_speed(1200.0)
    ref.run_until(0.3)
    hashes["in process"] = digest(ref)
    assert len(set(hashes.values())) == 1, hashes


def test_a_5_ms_timer_node_at_the_1_ms_exchange_is_waited_for_every_fifth_step(mgs_twin):
    """OrdinaryNode(period_steps=5): the twin waits for the node only at t = 5, 10, ... ms and
    holds its command in between; the run is byte-equal to the same law computed every fifth
    step in process."""
    decl = OrdinaryNode(node="pi_speed_controller", period_steps=5)
    twin = mgs_twin("default", replace={"controller": decl}, ports=("drivetrain", "command"), duration_s=0.8,
                    record=False)
    twin.spawn("controller", [sys.executable, str(NODES["timer"][0]), "--ros-args", "-p", "use_sim_time:=true",
                              "-p", "period:=0.005"])
    twin.run_until(0.6)
    twin.set_speed(1200.0)
    twin.run_until(0.8)
    iq = twin.collect("command", 0.0, 0.8)["iq_ref"]
    # applied from t_{k+1}: zero over [0, 6 ms), then the node's answer at t_k = 5, 10, ... ms from t_{k+1},
    # held over five steps: the command stamped t_k changes only where k - 1 is one of the node's steps
    assert list(iq[:6]) == [0.0] * 6 and iq[6] != 0.0
    changed = [k for k in range(1, len(iq)) if iq[k] != iq[k - 1]]
    assert all((k - 1) % 5 == 0 for k in changed), changed
    assert len(changed) > 20, changed         # out of saturation, every answer moves it
    assert twin.gateway.wait_s > 0 and twin.gateway.steps_released == 799
    ref = mgs_twin("default", replace={"controller": SameLawInProcess(period_steps=5)},
                   ports=("drivetrain", "command"), duration_s=0.8, record=False)
    ref.run_until(0.6)
    ref.set_speed(1200.0)
    ref.run_until(0.8)
    # byte-equal, under load too: the inputs of the node's step reach it before /clock leaves its
    # previous step (docs/external-nodes.md, "A node slower than the exchange")
    assert digest(twin) == digest(ref)
