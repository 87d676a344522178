"""The full twin (physics on) over ROS 2 equals the batch runner (issue 2).

One process, one process per participant and the batch runner (no ROS, same
schedule) produce the same stamped messages: the bytes are equal, so the
values agree exactly (the issue asks 1e-12 relative).  0.15 s simulated at
the default 1 ms step; the speed loop is accelerating the drivetrain, so
every state is changing.
"""
from __future__ import annotations

import numpy as np
import pytest

from mgs_twin.wire.conversions import PORTS
from mgs_twin.lockstep.participants import build_models
from mgs_twin.lockstep.probe import PortProbe
from mgs_twin.lockstep.runtime import TwinSpec, run_in_process, run_multiprocess
from mgs_twin.scenario import load_scenario
from mgs_twin.lockstep.schedule import run_batch

pytestmark = [pytest.mark.ros, pytest.mark.slow]
PORT_NAMES = ("command", "drive", "drivetrain", "vibration")


def _ros_run(spec, domain_id, multiprocess):
    probes = []

    def extra(ctx):
        probes.append(PortProbe(PORT_NAMES, context=ctx))
        return probes

    run = run_multiprocess if multiprocess else run_in_process
    result = run(spec, domain_id=domain_id, extra_nodes=extra, timeout_s=180)
    assert result.ok, result.message
    return {p: sorted(probes[0].received[p]) for p in PORT_NAMES}


def test_full_twin_ros_equals_batch_in_both_layouts(domain_id):
    scenario = load_scenario("default").with_overrides(duration_s=0.15, crack=0.25)
    spec = TwinSpec(scenario=scenario, physics="full", listeners={"probe": PORT_NAMES})
    one = _ros_run(spec, domain_id, multiprocess=False)
    many = _ros_run(spec, domain_id, multiprocess=True)
    batch = run_batch(build_models(spec.participants, scenario), scenario)
    for p in PORT_NAMES:
        assert len(one[p]) == scenario.n_steps + 1
        assert one[p] == many[p], f"{p}: one-process and multi-process runs differ"
        expected = sorted((s, PORTS[p].encode(v, s)) for s, v in batch.outputs[p])
        assert one[p] == expected, f"{p}: ROS run differs from the batch run"
    # and the run did something: the motor accelerates towards 1000 rpm
    speeds = np.array([v.motor_speed for _, v in batch.outputs["drivetrain"]])
    assert speeds[-1] > 20.0 and np.all(np.diff(speeds[10:]) > -1.0)
