"""``mgs diagnose BAG`` for a bag ``mgs live`` recorded: the rig diagnosed, the twin's
residuals apart (issue 12, item 6).

A live bag (mgs_twin.live.bridge) holds the rig's messages as they came off
the wire (publish time = the rig's own stamp, log time = receive time in twin
time), the twin's ports, the ``mgs_twin`` record of the twin that ran beside
the rig and the ``mgs_live`` record naming the rig config (``rig_config``).

What is diagnosed is the RIG:

1. the rig config: ``--rig CONFIG`` when given, else the one stored in the
   bag's ``mgs_live`` record;
2. the rig's recorded topics, in the order received (log time), are decoded
   by the live bridge's own decoder (:func:`~mgs_twin.live.bridge.decode_rig_message`)
   and converted and checked by the bridge's own handlers
   (:class:`_RigReplay` binds ``RigBridgeNode``'s handler functions to a
   plain object: no ROS node, the same conversion, the same rejections)
   into the condition monitor, from the bag's first rig message; stamps are
   the rig's own (the monitor's time base: rig stamps since the rig epoch,
   the first rig stamp's whole second, as the live monitor's); no sensor
   noise is added (the rig's signals are measured ones);
3. the rig's windows against the twin's healthy prediction at each measured
   operating point, the twin-bag machinery
   (:func:`~mgs_twin.diagnosis.twin_bag.diagnose_twin_windows`, with the
   twin that ran beside the rig as the context: the emulator's rig is the
   twin's own gearbox);
4. apart: the twin's residuals, rig − twin for the bridge's
   ``RESIDUAL_KEYS`` between each valid rig window and the twin's window (the
   twin's ports of the same bag through the twin's monitor and sensor model)
   that holds the rig window's midpoint in twin time.  Rig stamp s maps to
   twin time s − b, b = min over the rig's stamped messages of
   (publish − log time) = clock offset + sim0 wall time + the smallest
   latency (the bridge's minimum-delay estimate, module docstring "Time bases").

``--from`` / ``--to`` [s] are on the rig's time base (since the rig epoch).
"""
from __future__ import annotations

import collections
import math
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional

import numpy as np
from mgs_monitor.monitor import ConditionMonitor, WindowResult

from mgs_twin.live.bridge import RESIDUAL_KEYS, RigBridgeNode, SignalStats, decode_rig_message
from mgs_twin.rig.config import RigConfig, RigConfigError, load_rig_config, parse_rig_config

from .monitoring import SensorNoise, twin_monitor_params
from .reference import ReferenceSettings, TwinReference
from .twin_bag import _monitor_pass, context_from_bag, diagnose_twin_windows, summary, window_dict

#: no noise is added to the rig's (measured) signals
RIG_NOISE = SensorNoise(0.0, 0.0, 0)


class _RigReplay:
    """The live bridge's conversion of rig messages into a monitor, without the ROS node:
    ``RigBridgeNode``'s own handler functions bound to this object (nothing copied)."""

    _check = RigBridgeNode._check
    _reject = RigBridgeNode._reject
    _sequence = RigBridgeNode._sequence
    _shaft_gap = RigBridgeNode._shaft_gap
    _rig_rel = RigBridgeNode._rig_rel
    _push_imu = RigBridgeNode._push_imu
    _push_vibration = RigBridgeNode._push_vibration
    _on_shaft = RigBridgeNode._on_shaft
    _on_speed_ref = RigBridgeNode._on_speed_ref
    _on_brake = RigBridgeNode._on_brake
    _on_vibration = RigBridgeNode._on_vibration
    _on_currents = RigBridgeNode._on_currents

    def __init__(self, config: RigConfig, monitor: ConditionMonitor):
        self.config, self.monitor = config, monitor
        self.stats = {s: SignalStats(s) for s in config.signals}
        self.rig_epoch_ns: Optional[int] = None
        self._float_angle = None
        self._imu: List = []
        self._speeds: collections.deque = collections.deque(maxlen=1)
        self._loads: collections.deque = collections.deque(maxlen=1)
        self._speed_ref = None
        self._last_shaft_speed = math.nan
        self._shaft_n = 0
        self.handlers = {"shaft": self._on_shaft, "speed_ref": self._on_speed_ref,
                         "brake_torque": self._on_brake, "vibration": self._on_vibration,
                         "currents": self._on_currents}

    def _poll(self) -> None:
        """The caller polls the monitor after every message."""

    def _data_arrived(self, end_ns: int) -> None:
        """No wall clock in a replay: nothing to date."""

    def push(self, name: str, stamp: int, value) -> None:
        sig, msg = value
        self.handlers[name](self.stats[name], sig, msg, stamp)


def is_live_bag(metadata: Dict[str, Dict[str, str]]) -> bool:
    """A bag ``mgs live`` recorded (its ``mgs_live`` record) from the bag's metadata records."""
    return "mgs_live" in metadata


def rig_config_of(bag_dir: Path, metadata: Dict[str, Dict[str, str]], rig: Optional[Path]) -> RigConfig:
    """``--rig`` when given, else the rig config stored in the bag (ValueError naming what is missing)."""
    if rig is not None:
        return load_rig_config(rig)
    text = metadata.get("mgs_live", {}).get("rig_config", "")
    if not text:
        raise ValueError(f"{bag_dir}: a live bag without a stored rig config (mgs_live.rig_config; the run "
                         f"did not close its bag?): name the rig with --rig CONFIG")
    try:
        return parse_rig_config(text, source=f"{bag_dir.name}: stored rig config (mgs_live.rig_config)")
    except RigConfigError as exc:
        raise ValueError(str(exc)) from None


def diagnose_live_bag(bag_dir: Path, metadata: Dict[str, Dict[str, str]], twin_ports: Dict[str, str], *,
                      rig: Optional[Path] = None, t_from_s: Optional[float] = None,
                      t_to_s: Optional[float] = None, settings: ReferenceSettings = ReferenceSettings(),
                      cache: Optional[List[TwinReference]] = None,
                      log: Callable[[str], None] = print) -> Dict[str, Any]:
    """Steps 1-4 of the module docstring for the live bag ``bag_dir`` (its metadata
    records ``metadata``; the twin's topic -> monitor port ``twin_ports``); ``cache``:
    twin references made before, reused where they cover (diagnose_twin_windows).

    Returns twin_bag's result (``windows``, ``references``, ``cost``, ...) for the rig,
    plus ``rig`` (its config), ``context``, ``residuals`` (list of dicts) and
    ``rejected`` (rig messages rejected, per signal)."""
    from mgs_twin.bag import message_class, read_messages

    bag_dir = Path(bag_dir)
    config = rig_config_of(bag_dir, metadata, rig)
    ctx, seed = context_from_bag(metadata.get("mgs_twin"), bag_dir.name)
    by_topic = {sig.topic: (name, sig, message_class(sig.type)) for name, sig in config.signals.items()}
    try:
        offset_ns = int(round(float(metadata.get("mgs_live", {}).get("clock_offset_s", "0")) * 1e9))
    except ValueError:
        offset_ns = 0
    seen = {"base": None, "messages": 0, "undecodable": collections.Counter()}

    def values():
        for m in read_messages(bag_dir, topics=list(by_topic)):
            name, sig, cls = by_topic[m.topic]
            try:
                stamp, msg = decode_rig_message(sig, cls, m.data)
            except Exception:  # noqa: BLE001 - garbage as the bridge treats it: counted, skipped
                seen["undecodable"][name] += 1
                continue
            seen["messages"] += 1
            if stamp is not None and stamp > 0:
                if m.log_time_ns > 0:       # not one received before the twin's clock (logged at 0)
                    d = m.publish_time_ns - m.log_time_ns
                    seen["base"] = d if seen["base"] is None else min(seen["base"], d)
            else:
                stamp = m.publish_time_ns + offset_ns     # unstamped: receive time on the rig's clock
            yield name, stamp, (sig, msg)

    replays: List[_RigReplay] = []

    def feeder(mon: ConditionMonitor):
        r = _RigReplay(config, mon)
        replays.append(r)
        return r.push

    params = twin_monitor_params(ctx.step_us * 1000, z_pinion=ctx.geometry["z_pinion"], z_gear=ctx.geometry["z_gear"],
                           require_vibration=config.get("vibration") is not None,
                           require_current=config.get("currents") is not None)
    res = diagnose_twin_windows(values, ctx, RIG_NOISE, settings=settings, params=params, t_from_s=t_from_s,
                                t_to_s=t_to_s, cache=cache, log=log, feeder=feeder)
    if seen["messages"] == 0:
        raise ValueError(f"{bag_dir}: a live bag without any message of the rig's topics "
                         f"({', '.join(sorted(by_topic))}, rig config {config.source})")
    res["rig"], res["context"] = config, ctx
    res["rejected"] = {n: s.rejected for n, s in replays[-1].stats.items()}
    res["undecodable"] = dict(seen["undecodable"])
    res["rig_epoch_ns"] = replays[-1].rig_epoch_ns
    res["residuals"] = _residuals(res["windows"], bag_dir, twin_ports, ctx, SensorNoise(seed=seed),
                                  replays[-1].rig_epoch_ns, seen["base"], t_to_s)
    return res


def _residuals(rig_windows: List[WindowResult], bag_dir: Path, ports: Dict[str, str], ctx, noise: SensorNoise,
               epoch_ns: Optional[int], base_ns: Optional[int], t_to_s: Optional[float]) -> List[Dict[str, Any]]:
    """rig − twin (module docstring, step 4) per valid rig window with a twin window at its midpoint."""
    from mgs_twin.bag import read_messages
    from mgs_twin.wire.conversions import PORTS
    if not ports or epoch_ns is None or base_ns is None:
        return []

    def twin_values():
        for msg in read_messages(bag_dir, topics=list(ports)):
            stamp, value = PORTS[ports[msg.topic]].decode(msg.data)
            yield ports[msg.topic], stamp, value

    params = twin_monitor_params(ctx.step_us * 1000, z_pinion=ctx.geometry["z_pinion"], z_gear=ctx.geometry["z_gear"])
    twin = [w for w in _monitor_pass(twin_values, params, None, noise, None, None) if w.valid]
    out = []
    for r in rig_windows:
        if not r.valid:
            continue
        mid = epoch_ns + (r.t_start_ns + r.t_end_ns) // 2 - base_ns       # twin time [ns]
        tw = next((w for w in twin if w.t_start_ns <= mid <= w.t_end_ns), None)
        if tw is None:
            continue
        out.append({"rig_window_start_s": r.t_start_ns * 1e-9, "twin_window_start_s": tw.t_start_ns * 1e-9,
                    "residual": {k: r.indicators[k] - tw.indicators[k] for k in RESIDUAL_KEYS
                                 if k in r.indicators and k in tw.indicators}})
    return out


def residual_summary(residuals: List[Dict[str, Any]]) -> Dict[str, Any]:
    """Median and spread (MAD) of each residual over the windows."""
    keys = sorted({k for r in residuals for k in r["residual"]})
    med = {}
    for k in keys:
        v = np.array([r["residual"][k] for r in residuals if k in r["residual"]])
        med[k] = {"median": float(np.median(v)), "mad": float(np.median(np.abs(v - np.median(v)))), "n": int(v.size)}
    return {"windows": len(residuals), "per_indicator": med,
            "meaning": "rig - twin (the twin's healthy prediction beside the rig), per window"}


def live_report(res: Dict[str, Any], t_from: Optional[float], t_to: Optional[float], windows_text: str
                ) -> Dict[str, Any]:
    """The report.json fields of a live bag's diagnosis ``res`` (:func:`diagnose_live_bag`);
    ``windows_text``: the monitor's summary of the rig's windows."""
    wins, refs, cfg = res["windows"], res["references"], res["rig"]
    summ = summary(wins, res["cost"])
    lv = summ["gear_mesh_levels"]
    text = (f"rig {cfg.name!r} ({cfg.source}), diagnosed from a live bag\n" + windows_text
            + f"\n  gear mesh over {summ['steady_windows']} steady windows: OK {lv['OK']}, WARN {lv['WARN']}, "
              f"ERROR {lv['ERROR']}, UNKNOWN {lv['UNKNOWN']}"
            + (f"; suspect: {summ['suspect']}" if summ["suspect"] else "")
            + f"\n  severity: {summ['severity']}"
            + f"\n  twin residuals (rig - twin) over {len(res['residuals'])} windows: in report.json")
    return {"diagnosed": {"machine": "rig", "rig": cfg.name, "rig_config": cfg.source,
                          "time_base": "rig stamps since the rig epoch (the first rig stamp's whole second)",
                          "rejected_messages": res["rejected"], "undecodable_messages": res["undecodable"]},
            "reference": "twin's healthy prediction at the rig's measured operating points",
            "window_span_s": [t_from, t_to],
            "windows": [window_dict(r, ref) for r, ref in zip(wins, refs)],
            "diagnosis": summ,
            "twin_residuals": {**residual_summary(res["residuals"]), "per_window": res["residuals"]},
            "summary": text}
