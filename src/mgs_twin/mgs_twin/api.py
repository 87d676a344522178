"""The library behind the ``mgs`` command line (STYLE.md 12: the CLI is thin).

``run_twin``   bring the twin up over ROS 2, record a bag, diagnose
``diagnose_bag`` run the monitor over a bag offline (no ROS graph) and write a report
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional

import yaml

from . import __version__
from mgs_twin.diagnosis.monitoring import (MONITOR_PORTS, SensorNoise, default_monitor, feed_bytes, result_to_dict,
                                           run_verdict, summarize)
from .scenario import Scenario, parse_scenario
from .shipped import checkout_root, default_bags_root

#: The checkout this code runs from, None for an installed package (mgs_twin.shipped).
REPO_ROOT = checkout_root()
ALL_PORTS = ("command", "drive", "drivetrain", "vibration")


def recordable_topics(namespace: str = "mgs") -> List[str]:
    """Every topic a run of the twin records by default (what ``--topics`` /
    ``--exclude-topics`` choose from): the per-step ports, /clock, the monitor's
    indicators, /diagnostics."""
    from mgs_twin.wire.conversions import PORTS
    from mgs_twin.recording.recorder import EXTRA_TOPICS
    ns = "/" + namespace.strip("/")
    return ([f"{ns}/{PORTS[p].topic}" for p in ALL_PORTS]
            + [t if t.startswith("/") else f"{ns}/{t}" for t in EXTRA_TOPICS])


def select_recorded_topics(topics: Optional[List[str]] = None, exclude: Optional[List[str]] = None,
                           namespace: str = "mgs") -> List[str]:
    """The topics to record for ros2 bag record's ``--topics`` (only these) and
    ``--exclude-topics`` (all but these); both given: the first minus the second.

    Raises
    ------
    ValueError
        A name the twin does not publish (named, with the choices), or nothing left.
    """
    choices = recordable_topics(namespace)
    for option, names in (("--topics", topics), ("--exclude-topics", exclude)):
        if names is not None and not names:
            raise ValueError(f"{option} needs at least one topic; choices: {', '.join(choices)}")
        unknown = [t for t in names or () if t not in choices]
        if unknown:
            raise ValueError(f"{option}: the twin publishes no topic {', '.join(unknown)}; "
                             f"choices: {', '.join(choices)}")
    chosen = [t for t in choices if (topics is None or t in topics) and t not in (exclude or ())]
    if not chosen:
        raise ValueError("--topics / --exclude-topics leave nothing to record "
                         "(use --no-bag to run unrecorded)")
    return chosen


def software_version() -> str:
    """The package version, with the git commit when run from a checkout."""
    if REPO_ROOT is None:
        return __version__
    try:
        commit = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "--short=12", "HEAD"],
                                capture_output=True, text=True, timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO_ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "", ""
    if not commit:
        return __version__
    return f"{__version__}+g{commit}{'.dirty' if dirty else ''}"


def _params_yaml(scenario: Scenario, parameters=None) -> str:
    """The parameter set of every model, as ROS parameter YAML (node: ros__parameters:)."""
    def plain(v):
        if dataclasses.is_dataclass(v):
            return {f.name: plain(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        if isinstance(v, (int, float, str, bool)) or v is None:
            return v
        return repr(v)

    from .physics import effective_params     # the dataclasses only: no model is built twice
    parameters = parameters or {}
    out = {name: {"ros__parameters": plain(effective_params(name, scenario, parameters.get(name)))}
           for name in ("controller", "motor", "gearbox")}
    return yaml.safe_dump(out, sort_keys=False)


def default_bag_dir(scenario: Scenario) -> Path:
    """A new folder under bags/: ``<scenario>_<date>_<time>``, with ``_2``, ``_3``, ...
    when runs start within the same second (the wall clock only names the folder)."""
    stamp = _dt.datetime.now().strftime("%Y%m%d_%H%M%S")
    base = default_bags_root() / f"{scenario.name}_{stamp}"
    base.parent.mkdir(parents=True, exist_ok=True)
    path, n = base, 1
    while True:
        try:
            path.mkdir()           # atomic: two runs never get the same folder
            return path
        except FileExistsError:
            n += 1
            path = base.with_name(f"{base.name}_{n}")


@dataclass
class RunReport:
    ok: bool
    message: str
    wall_s: float
    sim_s: float
    bag_dir: Optional[Path]
    counts: Dict[str, int]
    windows: List[Any]
    final_state: Any = None
    #: messages on disk when the bag could not be closed (what ``mgs bag recover``
    #: gives back); None when it was closed (then ``counts`` are on disk)
    on_disk: Optional[int] = None


def run_twin(scenario: Scenario, *, bag_dir: Optional[Path] = None, record: bool = True,
             processes: bool = False, rate: Optional[float] = None, domain_id: Optional[int] = None,
             compression: str = "none", log: Callable[[str], None] = print,
             timeout_s: Optional[float] = None,
             parameters: Optional[Dict[str, Dict[str, Any]]] = None,
             topics: Optional[List[str]] = None,
             exclude_topics: Optional[List[str]] = None,
             rcl_args: Optional[List[str]] = None, namespace: str = "mgs",
             recorder_options: Optional[Dict[str, Any]] = None) -> RunReport:
    """Run the twin over ROS 2 with recorder and monitor; print progress via ``log``.

    ``namespace``: the twin's nodes and topics live under ``/<namespace>``
    (``--ros-args -r __ns:=/NS``; ``/clock`` and ``/diagnostics`` stay absolute).
    ``recorder_options``: the bag writer's options beside ``compression`` (split size
    and duration, rosbag2 compression: :mod:`mgs_twin.recording.options`).

    ``topics`` / ``exclude_topics``: record only these / all but these
    (:func:`select_recorded_topics`; checked before any node starts).  The
    monitor sees every port either way: it does not read the bag.  The run
    holds its ROS domain (``domain_id``, else ``$ROS_DOMAIN_ID``, else 0) for its
    whole length (:mod:`mgs_twin.guard.domain_lock`).

    Raises
    ------
    ValueError
        Bad input (scenario, topics, bag folder, domain id, an exchange step the
        speed loop does not tolerate: :mod:`mgs_twin.guard.step_bound`).
    mgs_twin.guard.domain_lock.DomainInUseError
        Another run holds the domain ("ROS domain N is in use by run X").
    """
    from .guard.domain_lock import describe_run, domain_lock
    from .guard.inputs import effective_domain
    from .guard.step_bound import check_exchange_step
    check_exchange_step(scenario, parameters)
    namespace = namespace.strip("/") or "mgs"
    selected = None          # bad topic names are refused before the domain is taken (a busy
    if topics is not None or exclude_topics is not None:     # domain must not hide them)
        if not record:
            raise ValueError("--topics / --exclude-topics choose what is recorded: not with --no-bag")
        selected = select_recorded_topics(topics, exclude_topics, namespace)
    if record and bag_dir is not None:
        _check_bag_folder(Path(bag_dir))        # likewise a bag folder in the way
    domain = effective_domain(domain_id)
    run = describe_run(f"run {scenario.name!r} (mgs run)", layout="processes" if processes else "one process",
                       bag=bag_dir if record else "none")
    with domain_lock(domain, run):
        return _run_twin(scenario, bag_dir=bag_dir, record=record, processes=processes, rate=rate,
                         domain_id=domain_id, compression=compression, log=log, timeout_s=timeout_s,
                         parameters=parameters, selected=selected, rcl_args=rcl_args,
                         namespace=namespace, recorder_options=recorder_options)


def _check_bag_folder(bag_dir: Path) -> None:
    """Refuse a bag folder that is a file or holds anything (ros2 bag record's rule)."""
    if bag_dir.exists() and not bag_dir.is_dir():
        raise FileExistsError(f"bag folder {bag_dir} exists and is not a folder: choose another --bag")
    if bag_dir.exists() and any(bag_dir.iterdir()):
        raise FileExistsError(f"bag folder {bag_dir} exists and is not empty: choose another --bag")


def _run_twin(scenario: Scenario, *, bag_dir, record, processes, rate, domain_id, compression, log,
              timeout_s, parameters, selected, rcl_args, namespace="mgs",
              recorder_options=None) -> RunReport:
    """``run_twin`` with the domain held; ``selected``: the topics to record (None: all)."""
    from .guard import interrupt
    from mgs_twin.diagnosis.monitor_node import MonitorNode
    from mgs_twin.lockstep.probe import PortProbe
    from mgs_twin.recording.recorder import RecorderNode
    from mgs_twin.lockstep.runtime import TwinSpec, run_in_process, run_multiprocess

    listeners = {"monitor": MONITOR_PORTS, "state": ("drivetrain",)}
    from mgs_twin.wire.conversions import PORTS
    rec_ports = ALL_PORTS if selected is None else tuple(
        p for p in ALL_PORTS if f"/{namespace}/{PORTS[p].topic}" in selected)
    # a recorder that writes no per-step topic still paces the run on one (it writes none of it)
    rec_listen = rec_ports or ("drivetrain",)
    if record:
        listeners["recorder"] = rec_listen
        bag_dir = Path(bag_dir) if bag_dir is not None else default_bag_dir(scenario)
        _check_bag_folder(bag_dir)
    spec = TwinSpec(scenario=scenario, physics="full", listeners=listeners, parameters=parameters or {},
                    namespace=namespace)
    metadata = {"scenario": scenario.text, "scenario_source": scenario.source,
                "parameters": _params_yaml(scenario, parameters),
                "parameter_overrides": yaml.safe_dump(parameters or {}, sort_keys=False),
                "software_version": software_version(),
                "physics": spec.physics, "layout": "processes" if processes else "one process"}
    if selected is not None:
        metadata["recorded_topics"] = yaml.safe_dump(list(selected), sort_keys=False)
    made: Dict[str, Any] = {}

    def extra_nodes(ctx):
        # the monitor in its own process, fed in batches: off the stepping thread (issue 18)
        nodes = [MonitorNode(context=ctx, dt_ns=scenario.step_ns, noise=SensorNoise(seed=scenario.seed),
                             namespace=namespace, worker=True, end_ns=scenario.duration_ns)]
        made["monitor"] = nodes[0]
        made["state"] = PortProbe(("drivetrain",), context=ctx, name="state_probe", namespace=namespace)
        nodes.append(made["state"])
        if record:
            made["recorder"] = RecorderNode(bag_dir, rec_listen, metadata=metadata, context=ctx,
                                            dt_ns=scenario.step_ns, compression=compression,
                                            topics=selected, namespace=namespace,
                                            **(recorder_options or {}))
            nodes.append(made["recorder"])
        return nodes

    duration = scenario.duration_ns
    next_report = [duration // 10]
    t0 = time.monotonic()

    def on_progress(t_ns: int) -> None:
        if t_ns >= next_report[0]:
            wall = time.monotonic() - t0
            log(f"  t = {t_ns * 1e-9:6.2f} / {duration * 1e-9:.2f} s simulated "
                f"({100 * t_ns / duration:3.0f} %), {wall:6.1f} s wall")
            next_report[0] += duration // 10

    pacing = {"pacing": "realtime", "rate": rate} if rate else {}
    if rcl_args:                    # --ros-args remaps of the twin's process (mgs_twin.rosparams)
        pacing["rcl_args"] = list(rcl_args)
    run = run_multiprocess if processes else run_in_process
    log(f"running scenario {scenario.name!r} ({scenario.source}): {duration * 1e-9:g} s simulated, "
        f"step {scenario.step_ns / 1000:g} us, {'one process per node' if processes else 'one process'}")
    try:
        result = run(spec, domain_id=domain_id, extra_nodes=extra_nodes, on_progress=on_progress,
                     timeout_s=timeout_s, **pacing)
    except KeyboardInterrupt:
        log(f"\ninterrupted at t = {max(made['monitor'].progress_ns, 0) * 1e-9 if 'monitor' in made else 0.0:.3f} s "
            f"simulated" + (f"; the bag {bag_dir} keeps what was recorded" if record else ""))
        raise
    else:
        if interrupt.requested():       # stopped through the protocol (guard.interrupt)
            log(f"\n{interrupt.requested()}: the run stopped at t = {result.end_ns * 1e-9:.3f} s simulated"
                + (f"; the bag {bag_dir} keeps what was recorded" if record else ""))
    finally:
        rec = made.get("recorder")
        if rec is not None:
            rec.close_at_exit(log)
    counts = dict(rec.writer.counts) if record and rec is not None else {}
    on_disk = None
    if record and rec is not None and rec.info is None:     # not closed: count what is there
        from .bag import BagError, messages_on_disk
        try:
            on_disk = messages_on_disk(bag_dir)
        except BagError:
            on_disk = 0
    state = made["state"].latest("drivetrain") if made.get("state") else None
    return RunReport(ok=result.ok, message=result.message, wall_s=result.wall_s, sim_s=result.end_ns * 1e-9,
                     bag_dir=bag_dir if record else None, counts=counts,
                     windows=list(made["monitor"].results) if "monitor" in made else [],
                     final_state=state, on_disk=on_disk)


def diagnose_bag(bag_dir: Path, out_dir: Optional[Path] = None, figures: bool = True,
                 log: Callable[[str], None] = print, baseline: Optional[Path] = None,
                 t_from: Optional[float] = None, t_to: Optional[float] = None,
                 rig: Optional[Path] = None) -> Dict[str, Any]:
    """Run the monitor over a bag offline (no ROS graph) and write ``report.json``
    (and ``report.png``) into ``out_dir`` (default: the bag folder).

    A bag the twin recorded (its stored scenario) is diagnosed against the twin's
    own healthy prediction at each measured operating point, or against the table
    ``baseline`` when given (:mod:`mgs_twin.diagnosis.twin_bag`); ``t_from`` /
    ``t_to`` [s] keep the windows inside that span of the recording.  A bag ``mgs live``
    recorded is diagnosed as the rig (its config: ``rig``, else the stored one), the
    twin's residuals apart (:mod:`mgs_twin.diagnosis.live_bag`)."""
    from .bag import info, read_messages
    from mgs_twin.wire.conversions import PORTS, type_name

    bag_dir = Path(bag_dir)
    bi = info(bag_dir)
    from .rig.importer import METADATA_NAME, VIBRATION_TOPIC
    if VIBRATION_TOPIC in bi.topics or METADATA_NAME in bi.metadata:
        raise ValueError(f"{bag_dir}: a rig's recording (mgs bag import): diagnose it against the rig's own "
                         f"healthy reference: mgs diagnose BAG --baseline FILE [--rig CONFIG] "
                         f"(mgs_twin.rig.reference.diagnose_rig_bag)")
    ns_topics = {}
    for t in bi.topics.values():
        for p in MONITOR_PORTS:
            if t.name.endswith("/" + PORTS[p].topic) and t.type == type_name(PORTS[p].msg_type):
                ns_topics[t.name] = p
    # the monitor needs all three (it waits for vibration and current before a window)
    missing = [p for p in MONITOR_PORTS if p not in ns_topics.values()]
    if missing:
        need = ", ".join(f"/mgs/{PORTS[p].topic} ({type_name(PORTS[p].msg_type)})" for p in missing)
        raise ValueError(f"{bag_dir}: cannot diagnose: the bag has no {need} topic "
                         f"(the monitor needs {', '.join('/mgs/' + PORTS[p].topic for p in MONITOR_PORTS)}, "
                         f"any namespace; the bag has: {', '.join(sorted(bi.topics)) or 'no topics'})")
    stored = bi.metadata.get("mgs_twin", {})
    from .diagnosis.live_bag import is_live_bag
    if is_live_bag(bi.metadata):
        if baseline is not None:
            raise ValueError(f"{bag_dir}: a live bag is diagnosed against the twin's healthy prediction; "
                             f"--baseline {baseline} is not used for it")
        return _diagnose_live_bag(bag_dir, bi.metadata, ns_topics, out_dir, figures, log, rig, t_from, t_to)
    if stored.get("scenario"):
        return _diagnose_twin_bag(bag_dir, stored, ns_topics, out_dir, figures, log, baseline, t_from, t_to)
    monitor = default_monitor()
    # the sensor model's seed is the recorded scenario's (a rig's bag: none stored, seed 0)
    stored = bi.metadata.get("mgs_twin", {}).get("scenario")
    seed = parse_scenario(stored, source=f"{bag_dir.name} (stored scenario)").seed if stored else 0
    noise = SensorNoise(seed=seed)
    results = []
    for msg in read_messages(bag_dir, topics=list(ns_topics)):
        feed_bytes(monitor, ns_topics[msg.topic], msg.data, noise)
        results.extend(monitor.poll())
    report = {"bag": str(bag_dir.name), "software_version": software_version(),
              "windows": [result_to_dict(r) for r in results],
              "summary": summarize(results)}
    out_dir = bag_dir if out_dir is None else Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "report.json").write_text(json.dumps(report, indent=1, default=float))
    if figures:
        from mgs_twin.diagnosis.report import write_figure
        write_figure(bag_dir, results, out_dir / "report.png")
    log(report["summary"])
    log(f"report written to {out_dir / 'report.json'}" + (f" and {out_dir / 'report.png'}" if figures else ""))
    return report


def _diagnose_twin_bag(bag_dir: Path, stored: Dict[str, str], ports: Dict[str, str], out_dir, figures, log,
                       baseline, t_from, t_to) -> Dict[str, Any]:
    """The twin-bag path of :func:`diagnose_bag` (mgs_twin.diagnosis.twin_bag)."""
    from .diagnosis.twin_bag import diagnose_twin_bag, summary, window_dict
    res = diagnose_twin_bag(bag_dir, stored, ports, baseline_path=baseline, t_from_s=t_from, t_to_s=t_to,
                            log=log)
    wins, refs = res["windows"], res["references"]
    summ = summary(wins, res["cost"])
    text = summarize(wins)
    lv = summ["gear_mesh_levels"]
    text += (f"\n  gear mesh over {summ['steady_windows']} steady windows: OK {lv['OK']}, WARN {lv['WARN']}, "
             f"ERROR {lv['ERROR']}, UNKNOWN {lv['UNKNOWN']}"
             + (f"; suspect: {summ['suspect']}" if summ["suspect"] else "")
             + f"\n  severity: {summ['severity']}"
             + f"\n  reference cost: {res['cost']['batch_twin_s']:.1f} s of batch twin "
               f"({res['cost']['batch_twin_s_per_bag_s']:.2g} s per s of bag) in {res['cost']['reference_wall_s']:.1f} s wall")
    report = {"bag": str(bag_dir.name), "software_version": software_version(),
              "reference": ("table " + str(baseline)) if baseline else "twin's healthy prediction at the measured operating points",
              "window_span_s": [t_from, t_to],
              "windows": [window_dict(r, ref) for r, ref in zip(wins, refs)],
              "diagnosis": summ, "run_verdict": run_verdict(wins), "summary": text}
    out_dir = bag_dir if out_dir is None else Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "report.json").write_text(json.dumps(report, indent=1, default=float))
    if figures:
        from mgs_twin.diagnosis.report import write_figure
        write_figure(bag_dir, wins, out_dir / "report.png")
    log(text)
    log(f"report written to {out_dir / 'report.json'}" + (f" and {out_dir / 'report.png'}" if figures else ""))
    return report


def _diagnose_live_bag(bag_dir: Path, metadata, ports: Dict[str, str], out_dir, figures, log, rig, t_from,
                       t_to) -> Dict[str, Any]:
    """The live-bag path of :func:`diagnose_bag` (mgs_twin.diagnosis.live_bag): the rig diagnosed."""
    from .diagnosis.live_bag import diagnose_live_bag, live_report
    res = diagnose_live_bag(bag_dir, metadata, ports, rig=rig, t_from_s=t_from, t_to_s=t_to, log=log)
    report = {"bag": str(bag_dir.name), "software_version": software_version(),
              **live_report(res, t_from, t_to, summarize(res["windows"], current_map=False))}
    out_dir = bag_dir if out_dir is None else Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "report.json").write_text(json.dumps(report, indent=1, default=float))
    if figures:
        from mgs_twin.diagnosis.report import write_figure
        write_figure(bag_dir, res["windows"], out_dir / "report.png")
    log(report["summary"])
    log(f"report written to {out_dir / 'report.json'}" + (f" and {out_dir / 'report.png'}" if figures else ""))
    return report
