"""A study run's bag (``bag: true``): the batch run's port messages, as ``mgs run`` records them.

The four per-step port topics (``/mgs/controller/command``, ``/mgs/motor/state``,
``/mgs/gearbox/state``, ``/mgs/gearbox/vibration``) with log time = publish
time = the message's simulated stamp, encoded by the one codec
(:mod:`mgs_twin.wire.conversions`), and the ``mgs_twin`` metadata (scenario,
parameter set, software version) that ``mgs bag info``, ``mgs rerun`` and
``mgs diagnose`` read. No ``/clock``, monitor or ``/diagnostics`` topics: the
batch run has no ROS graph (``mgs diagnose`` recomputes the monitor).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional

import yaml

PORT_ORDER = ("command", "drive", "drivetrain", "vibration")


def recorded_batch_run(scenario, monitor, settle_s: float, parameters: Optional[Dict[str, Any]],
                       bag_dir: str) -> List[Any]:
    """``monitored_batch_run`` with every port message also written to the bag ``bag_dir``."""
    from ..api import _params_yaml, software_version
    from ..bag import BagWriter, QosProfileSpec
    from ..diagnosis.baselines import monitored_batch_run
    from ..lockstep.protocol import DEFAULT_WINDOW_STEPS
    from ..wire.conversions import PORTS, type_name

    bag_dir = Path(bag_dir)
    if bag_dir.exists():                       # a run killed half-way: its bag starts again
        import shutil
        shutil.rmtree(bag_dir)
    bag_dir.parent.mkdir(parents=True, exist_ok=True)
    writer = BagWriter(bag_dir)
    qos = QosProfileSpec(depth=4 * DEFAULT_WINDOW_STEPS + 16)
    topics = {p: f"/mgs/{PORTS[p].topic}" for p in PORT_ORDER}
    for p in PORT_ORDER:
        writer.add_topic(topics[p], type_name(PORTS[p].msg_type), qos)
    writer.write_metadata("mgs_twin", {
        "scenario": scenario.text, "scenario_source": scenario.source,
        "parameters": _params_yaml(scenario, parameters),
        "parameter_overrides": yaml.safe_dump(parameters or {}, sort_keys=False),
        "software_version": software_version(), "physics": "full", "layout": "batch (mgs study)"})

    def tap(port, stamp, value):
        writer.write(topics[port], PORTS[port].encode(value, stamp), log_time_ns=stamp, publish_time_ns=stamp)

    try:
        return monitored_batch_run(scenario, monitor, settle_s, parameters=parameters, tap=tap)
    finally:
        writer.close()
