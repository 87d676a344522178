"""``mgs``: the twin's command line (thin over :mod:`mgs_twin.api`).

    mgs run [SCENARIO] [--speed RPM] [--load NM] [--crack RATIO] [--duration S]
            [--step US] [--seed N] [--controller pi|smc] [--bag DIR | --no-bag]
            [--processes] [--rate X] [--domain N] [--topics T ...] [--exclude-topics T ...]
            [-o DIR] [-s mcap] [-e RE] [-x RE] [-b BYTES] [-d S] [--compression-mode none|file|message]
            [--compression-format zstd] [--foxglove [PORT]]      (ros2 bag record's names: recording/options.py)
    mgs diagnose BAG [--out DIR] [--no-figures] [--baseline FILE] [--rig CONFIG] [--channel NAME] [--from S] [--to S]
                 (a live bag, `mgs live`: the rig diagnosed, the twin's residuals apart)
    mgs bag info BAG        (MCAP or sqlite3; says whether metadata.yaml agrees with the files)
    mgs bag recover BAG [--no-keep-original]
    mgs bag import FILE... --rig CONFIG -o BAG [--sample-rate HZ] [--load L]
    mgs baseline learn BAG... [--rig CONFIG] -o FILE [--channel NAME] [--from S] [--to S]
    mgs replay BAG [--rate X] [--clock [HZ]] [--clock-topics-all] [--topics T ...]
               [--remap OLD:=NEW ...] [--loop] [--start-offset S] [--playback-duration S]
               [--playback-until-sec S] [--start-paused] [--wait-for-subscribers S]
               [--wait-for-all-acked MS] [--domain N] [-e RE] [-x RE] [--exclude-topics T ...]
               [-d/--delay S] [-p] [--qos-profile-overrides-path FILE] [--foxglove [PORT]]
               (services: rosbag2_interfaces, as ros2 bag play's; a .db3 bag too)
    mgs rerun BAG
    mgs sweep [--out DIR] [--duration S] [--force] [--serial]   (runs the study ros2_ws/studies/baseline.yaml)
    mgs study FILE.yaml [--out DIR] [--workers N | --scheduler ADDRESS | --serial] [--yes] ...
    mgs study plot TABLE --x PARAM --y INDICATOR [--color PARAM] [-o PNG]
    mgs study baselines TABLE --out DIR
    mgs paper [--out DIR] [--quick] [--duration S]      (mgs_twin/paper: the paper's study)
    mgs detectability [--out DIR] [--quick] [--table FILE]
    mgs scenarios
    mgs up FILE.yaml [--until S] [--bag DIR | --no-bag] [--domain N]

Exit codes (README.md, "Exit codes"): 0 success, 1 the run or the command failed
(named), 2 bad input or a run refused before it started (named: the file, field or
option; the domain's holder), 130 interrupted (SIGINT, Ctrl-C), 143 terminated
(SIGTERM).  No command ends in a traceback: an unexpected error is one line naming
its type and exits 1 (``MGS_DEBUG=1`` shows the traceback).
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from pathlib import Path
from typing import List, Optional


EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_SIGINT, EXIT_SIGTERM = 0, 1, 2, 130, 143
EXIT_BROKEN_PIPE = 141          # 128 + SIGPIPE, what a shell tool killed by it returns
#: ``mgs sweep --duration``: simulated seconds per run that made the shipped baselines
#: (``ros2_ws/baselines/crack_calibration.json`` records it; a test checks they agree).
SWEEP_DURATION_S = 3.0
#: ``mgs run --rate``: pacing factors accepted (a finite factor; 0.01x makes 1 s last 100 s).
RATE_RANGE = (0.01, 100.0)


def _domain(text: str) -> int:
    """argparse type of ``--domain``: a ROS domain id (0-232), named when it is not."""
    from .guard.inputs import domain_id
    try:
        return domain_id(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).replace("--domain must be", "must be")) from None


#: ``mgs replay --wait-for-all-acked``: its default [ms] (rosbag2 0.26.5 counts this option in
#: milliseconds, ``check_not_negative_int``; it does not wait by default, the twin waits 10 s).
ACKED_TIMEOUT_MS = 10_000


def _acked_timeout_ms(text: str) -> int:
    """argparse type of ``--wait-for-all-acked``: a non-negative integer [ms], as rosbag2's."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be a whole number of milliseconds (as ros2 bag play's), got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0 ms, got {v}")
    return v


#: The exit codes, as ``mgs --help`` lists them (README.md, "Exit codes and faults").
EXIT_CODES_HELP = """exit codes:
  0        success
  1        the run or the command failed, named (a participant gone or stalled, a rig
           lost, a re-run that disagrees, an unexpected error: one line naming it)
  2        bad input or a run refused before it started, named: the file, field or
           option, or the ROS domain's holder
  3        (a participant process of --processes only) its coordinator is gone
  130/143  interrupted by SIGINT (Ctrl-C) / SIGTERM: the run stops, its bag is closed
           and kept
  141      the reader of the output left (mgs bag info BAG | head): stopped quietly
MGS_DEBUG=1 shows where an unexpected error came from."""


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Every option's help ends with its default, unless the help already says it:
    ``(default: X)``; ``off`` for a flag; options whose default is None say in their
    own words what applies (``tests/test_cli_manners.py`` checks every verb)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default is argparse.SUPPRESS or not action.option_strings:
            return text
        if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
            return f"{text} (default: {'off' if isinstance(action, argparse._StoreTrueAction) else 'on'})".lstrip()
        if action.default is None:
            return text
        return f"{text} (default: %(default)s)".lstrip()


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose every sub-command parser uses :class:`_HelpFormatter`."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)


def _version() -> str:
    from .api import software_version
    return f"mgs (mgs_twin) {software_version()}"


class _VersionAction(argparse.Action):
    """``--version``: print it and exit 0 (computed only when asked: git runs in a checkout)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(_version())
        parser.exit(0)


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="mgs", description="MGS Twin: electromechanical digital twin "
                 "of a PMSM-driven spur gearbox (ROS 2 Jazzy)", epilog=EXIT_CODES_HELP)
    ap.add_argument("--version", action=_VersionAction,
                    help="print the version (with the git commit in a checkout) and exit")
    sub = ap.add_subparsers(dest="verb", required=True, parser_class=_Parser)

    r = sub.add_parser("run", help="run a scenario over ROS 2, record a bag, print a diagnosis")
    r.add_argument("scenario", nargs="?", default="default", help="shipped scenario name or YAML file")
    r.add_argument("--speed", type=float, metavar="RPM", help="motor speed reference [rpm] (default: the scenario's)")
    r.add_argument("--load", type=float, metavar="NM", help="brake torque [N*m] (default: the scenario's)")
    r.add_argument("--crack", type=float, metavar="RATIO", help="pinion crack depth ratio, 0 = healthy (default: the scenario's)")
    r.add_argument("--duration", type=float, metavar="S", help="simulated seconds (default: the scenario's)")
    r.add_argument("--step", type=float, metavar="US", help="exchange step [us] (default 1000)")
    r.add_argument("--seed", type=int, metavar="N", help="measurement-noise seed (default: the scenario's)")
    r.add_argument("--controller", choices=("pi", "smc", "torque"),
                   help="speed loop; torque: the drive follows the scenario's torque_nm (default: the scenario's)")
    r.add_argument("--params", type=Path, metavar="FILE",
                   help="parameter set: ROS parameter YAML overriding the models' own values (default: none)")
    r.add_argument("--bag", "-o", "--output", type=Path, metavar="DIR", dest="bag",
                   help="bag folder (ros2 bag record -o; default: a new folder in bags/)")
    r.add_argument("--no-bag", action="store_true", help="do not record")
    r.add_argument("--no-verify", action="store_true",
                   help="do not check the run's verdict against the twin's own healthy prediction "
                        f"at the run's operating point over the bag's last {VERIFY_S:g} s (mgs diagnose; "
                        "default: checked when a bag was recorded)")
    r.add_argument("--topics", nargs="+", metavar="T",
                   help="record only these topics (ros2 bag record --topics; default: all the twin publishes)")
    r.add_argument("--exclude-topics", "--exclude", nargs="+", metavar="T", dest="exclude",
                   help="record all but these topics (ros2 bag record --exclude-topics; default: none excluded)")
    r.add_argument("--compression", choices=("none", "zstd", "lz4"), default="none",
                   help="MCAP chunk compression (rosbag2's mcap storage presets: zstd_fast, zstd_small; "
                   "default none)")
    from mgs_twin.recording.options import add_record_options
    from mgs_twin.viewer.cli import add_foxglove_option
    add_record_options(r)
    add_foxglove_option(r)
    r.add_argument("--processes", action="store_true", help="one process per node")
    r.add_argument("--rate", type=float, metavar="X", help="pace to the wall clock times X (default: as fast as possible)")
    r.add_argument("--domain", type=_domain, metavar="N", help="ROS domain id 0-232 (default: ROS_DOMAIN_ID)")
    r.add_argument("--discovery", choices=("localhost", "subnet"), default=None,
                   help="ROS_AUTOMATIC_DISCOVERY_RANGE of the twin's nodes (default: localhost, unless the "
                        "environment sets it; subnet lets nodes on other hosts join)")

    u = sub.add_parser("up", help="start the twin and your nodes from a bring-up file (mgs_twin/bringup)")
    u.add_argument("file", type=Path, help="bring-up YAML (mgs_twin/bringup/config.py documents it)")
    u.add_argument("--until", type=float, metavar="S", help="simulated time to run to (default: the scenario's end)")
    u.add_argument("--bag", type=Path, metavar="DIR", help="folder for the run's bag (default: a new folder in bags/)")
    u.add_argument("--no-bag", action="store_true", help="do not record")
    u.add_argument("--domain", type=_domain, metavar="N", help="ROS domain id 0-232 (default: a free private one)")

    d = sub.add_parser("diagnose", help="run the monitor over a bag offline and write a report")
    d.add_argument("bag", type=Path)
    d.add_argument("--out", type=Path, help="report folder (default: the bag folder)")
    d.add_argument("--no-figures", action="store_true", help="write report.json only, no report.png")
    from .rig.cli import add_baseline_parser, add_diagnose_options, add_import_parser
    add_diagnose_options(d)

    b = sub.add_parser("bag", help="bag tools")
    bsub = b.add_subparsers(dest="bag_verb", required=True)
    bi = bsub.add_parser("info", help="topics, types, counts, duration, the stored scenario")
    bi.add_argument("bag", type=Path)
    br = bsub.add_parser("recover", help="make a damaged bag (killed writer, cut or flipped "
                         "bytes, bad metadata.yaml) readable again; never while it is written")
    br.add_argument("bag", type=Path)
    br.add_argument("--no-keep-original", dest="keep_original", action="store_false",
                    help="delete the damaged originals (default: kept as <file>.broken)")
    add_import_parser(bsub)
    add_baseline_parser(sub)

    rp = sub.add_parser("replay", help="republish a bag with /clock (ros2 bag play conventions)")
    rp.add_argument("bag", type=Path)
    rp.add_argument("-r", "--rate", type=float, default=1.0, metavar="X", help="playback speed factor")
    rp.add_argument("--clock", type=float, nargs="?", const=40.0, default=None, metavar="HZ",
                    help="publish /clock from a wall timer at HZ (default 40 Hz)")
    rp.add_argument("--clock-topics-all", action="store_true",
                    help="publish /clock before every message, stamped with its log time")
    rp.add_argument("--topics", nargs="+", metavar="T", help="only these topics (default: all)")
    rp.add_argument("-s", "--storage", choices=("mcap", "sqlite3"), default=None,
                    help="the bag's storage (ros2 bag play -s; default: found from the bag)")
    rp.add_argument("-e", "--regex", metavar="RE",
                    help="also the topics whose whole name matches RE (ros2 bag play --regex; default: none)")
    rp.add_argument("-x", "--exclude-regex", metavar="RE",
                    help="not the topics whose whole name matches RE (default: none)")
    rp.add_argument("--exclude-topics", nargs="+", metavar="T", help="not these topics (default: none)")
    rp.add_argument("-d", "--delay", type=float, default=0.0, metavar="S",
                    help="sleep S s (wall) before playing, each loop (default 0)")
    rp.add_argument("--qos-profile-overrides-path", type=Path, metavar="FILE",
                    help="YAML topic -> QoS profile to publish with (rosbag2's format; default: none)")
    rp.add_argument("-m", "--remap", nargs="+", metavar="OLD:=NEW",
                    help="publish topic OLD under the name NEW (default: none)")
    rp.add_argument("-l", "--loop", action="store_true", help="play again from the start at the end")
    rp.add_argument("--start-offset", type=float, default=0.0, metavar="S", help="skip the first S s")
    rp.add_argument("--playback-duration", type=float, metavar="S", help="play S s of bag time (default: to the end)")
    rp.add_argument("--playback-until-sec", "--playback-until", type=float, metavar="S",
                    dest="playback_until", help="stop at bag time S [s] (default: the end)")
    rp.add_argument("-p", "--start-paused", action="store_true",
                    help="start paused (rosbag2_interfaces services ~/resume, ~/play_next, "
                    "~/burst, ... of /mgs_player)")
    rp.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                    help="wait up to S s for a subscriber on every played topic")
    rp.add_argument("--wait-for-all-acked", type=_acked_timeout_ms, default=ACKED_TIMEOUT_MS,
                    metavar="MS",
                    help="at the end, wait up to MS milliseconds (an integer, as ros2 bag play's) "
                    f"until every reliable subscriber has acknowledged every message (default "
                    f"{ACKED_TIMEOUT_MS} ms; 0: do not wait, where ros2 bag play waits without a limit)")
    rp.add_argument("--domain", type=_domain, metavar="N", help="ROS domain id 0-232 (default: ROS_DOMAIN_ID)")
    add_foxglove_option(rp)

    rr = sub.add_parser("rerun", help="re-run a bag's stored scenario (batch) and compare with it")
    rr.add_argument("bag", type=Path)

    s = sub.add_parser("sweep", help="run the healthy and crack sweeps; write the baseline tables")
    s.add_argument("-o", "--out", type=Path, help="folder (default: the shipped baselines, ros2_ws/baselines, "
                   "which are kept unless --force)")
    s.add_argument("--duration", type=float, default=SWEEP_DURATION_S, metavar="S",
                   help="simulated seconds per run (the default made the shipped files)")
    s.add_argument("--force", action="store_true", help="overwrite the shipped baselines (no -o given)")
    s.add_argument("--serial", action="store_true", help="every run in this process (default: a local Dask cluster)")

    st = sub.add_parser("study", add_help=False, help="a design of batch-twin runs on Dask -> one Parquet table "
                        "(mgs study --help; plot, baselines)")
    st.add_argument("args", nargs=argparse.REMAINDER)

    sub.add_parser("scenarios", help="list the shipped scenarios")
    from mgs_twin.live.command import add_live_parsers
    add_live_parsers(sub)
    from mgs_twin.paper.command import add_paper_parsers
    add_paper_parsers(sub)
    return ap


#: ``mgs run``'s check of its verdict covers the bag's last VERIFY_S simulated seconds [s]
#: (the twin's healthy prediction costs ~7 s of batch twin per s of bag, 3 noise seeds).
VERIFY_S = 3.0


def _levels_line(verdict, table=None) -> str:
    """``verdict`` (subsystem -> level) on one line; against ``table``'s levels, a table alarm
    the check does not confirm, and a check alarm the table missed, are named."""
    alarm = ("WARN", "ERROR")
    parts = []
    for sub, lv in verdict.items():
        t = (table or {}).get(sub)
        note = ""
        if t in alarm and lv not in alarm:
            note = f" (table {t}: not confirmed)"
        elif t is not None and t not in alarm and lv in alarm:
            note = f" (table {t}: missed between its grid nodes)"
        parts.append(f"{sub} {lv}{note}")
    return ", ".join(parts)


def _unchecked(rep, no_verify: bool) -> Optional[str]:
    """Why ``mgs run`` does not check the run's verdict (:func:`_check_verdict`), or None."""
    return ("--no-verify" if no_verify else "no bag recorded" if rep.bag_dir is None
            else "the bag was not closed" if rep.on_disk is not None
            else "the run did not complete" if not rep.ok else None)


def _check_verdict(rep, no_verify: bool) -> None:
    """The run's verdict checked against the twin's own healthy prediction at the run's
    measured operating point over the bag's last VERIFY_S s, as ``mgs diagnose BAG`` does
    (docs/design.md, "The twin's own prediction checks the run's verdict"), and printed last,
    on one line: the healthy table interpolates between its grid nodes, where a healthy twin
    can be far from it (a pocket at 415 rpm, 2.33 N*m reads ERROR) and a 50 % crack can sit
    inside its widened spread (missed in about 4 runs of 10 off the grid)."""
    from mgs_twin.diagnosis.monitoring import run_verdict
    table = run_verdict(rep.windows)
    if not table:                       # no steady window: no verdict to check
        return
    why = _unchecked(rep, no_verify)
    if why is None:
        t_from = max(0.0, rep.sim_s - VERIFY_S)
        print(f"\nthe run's verdict checked against the twin's own healthy prediction at the run's operating "
              f"point" + (f" over its last {VERIFY_S:g} s" if t_from > 0 else "") +
              " (mgs diagnose; --no-verify skips it):")
        from .api import diagnose_bag
        from mgs_twin.bag import BagError
        from .guard import interrupt
        try:
            with interrupt.raising():    # the bag is closed: Ctrl-C ends the check at once
                report = diagnose_bag(rep.bag_dir, figures=False, log=print, t_from=t_from or None)
        except (ValueError, BagError, OSError) as exc:
            why = f"the check could not be made: {exc}"
        except Exception as exc:  # noqa: BLE001 - the run and its bag stand; the check is named
            why = f"the check failed: {type(exc).__name__}: {exc} (please report it)"
        else:
            if report["run_verdict"]:
                print(f"verdict (the twin's own healthy prediction): {_levels_line(report['run_verdict'], table)}")
                return
            why = "the check found no steady window"
    print(f"verdict (the healthy table, not checked: {why}): {_levels_line(table)}")


def _run(a) -> int:
    from .api import run_twin
    from .bag import BagError
    from mgs_twin.diagnosis.monitoring import summarize
    from .config import ParameterError
    from .scenario import ScenarioError, load_scenario
    try:
        scenario = load_scenario(a.scenario).with_overrides(
            speed_rpm=a.speed, load_nm=a.load, crack=a.crack, duration_s=a.duration, step_us=a.step,
            seed=a.seed, controller=a.controller)
        if a.rate is not None and not RATE_RANGE[0] <= a.rate <= RATE_RANGE[1]:
            raise ScenarioError(f"--rate must be within {RATE_RANGE[0]:g}-{RATE_RANGE[1]:g} (times the wall "
                                f"clock), got {a.rate}")
        from .rosparams.files import load_rcl_file, overrides_from_ros_args
        ros = a.ros_args
        parameters = load_rcl_file(a.params, scenario) if a.params else {}   # --params: the rcl format
        parameters = overrides_from_ros_args(ros, scenario, base=parameters) or None
        if ros.rcl_args() and a.processes:
            raise ScenarioError("--ros-args remaps apply to the twin's process: not with --processes")
    except (ScenarioError, ParameterError) as exc:
        print(f"mgs run: {exc}", file=sys.stderr)
        return 2
    import os
    if a.discovery is not None or "ROS_AUTOMATIC_DISCOVERY_RANGE" not in os.environ:
        # who may talk to the twin: this host only unless asked (inherited by --processes children)
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = (a.discovery or "localhost").upper()
    from .guard.domain_lock import DomainInUseError
    try:
        from mgs_twin.recording.options import record_options
        rec = record_options(a)          # -s, -b, -d, -e, -x, --compression-*: named when wrong
        from mgs_twin.viewer.cli import foxglove_bridge
        with foxglove_bridge(a.foxglove, a.domain):
            rep = run_twin(scenario, bag_dir=a.bag, record=not a.no_bag, processes=a.processes, rate=a.rate,
                           domain_id=a.domain, compression=rec.chunk_compression, parameters=parameters,
                           topics=rec.topics, exclude_topics=rec.exclude_topics,
                           rcl_args=a.ros_args.rcl_args() or None, recorder_options=rec.recorder_options,
                           namespace=(a.ros_args.namespace or "/mgs").strip("/") or "mgs")
    except (FileExistsError, NotADirectoryError, ValueError, BagError, DomainInUseError) as exc:
        print(f"mgs run: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:          # e.g. a bag folder that cannot be created, a --foxglove port in use
        print(f"mgs run: {exc.filename or ''}: {exc.strerror or exc}" if exc.filename else f"mgs run: {exc}",
              file=sys.stderr)
        return 2
    print()
    status = "completed" if rep.ok else "FAILED"
    print(f"run {status}: {rep.sim_s:.3f} s simulated in {rep.wall_s:.1f} s wall "
          f"({rep.sim_s / rep.wall_s if rep.wall_s else 0:.2f}x real time)" + ("" if rep.ok else f": {rep.message}"))
    st = rep.final_state
    if st is not None:
        print(f"final state: motor {st.motor_speed * 60 / 6.283185307179586:.1f} rpm, input torque "
              f"{st.input_torque:.2f} N*m, output torque {st.output_torque:.2f} N*m, mesh force "
              f"{st.mesh_force:.1f} N, mesh stiffness {st.mesh_stiffness:.3g} N/m, DTE {st.dte * 1e6:.2f} um")
    print(summarize(rep.windows))
    from mgs_twin.diagnosis.monitoring import run_verdict
    if _unchecked(rep, a.no_verify) is None and run_verdict(rep.windows):
        print("  (against the healthy table: checked below against the twin's own prediction)")
    if rep.bag_dir is not None and rep.on_disk is not None:
        n = sum(rep.counts.values())
        print(f"bag: {rep.bag_dir} NOT closed: {rep.on_disk} messages on disk of {n} accepted; "
              f"`mgs bag recover {rep.bag_dir}` makes them readable")
    elif rep.bag_dir is not None:
        n = sum(rep.counts.values())
        print(f"bag: {rep.bag_dir} ({n} messages on {len(rep.counts)} topics); "
              f"`mgs diagnose {rep.bag_dir}` writes its report")
    _check_verdict(rep, a.no_verify)
    return 0 if rep.ok else 1


def _up(a) -> int:
    from .bringup import BringupError, load_bringup
    from .bringup.up import up
    from .scenario import ScenarioError
    from .testing import HarnessError, TwinError
    try:
        b = load_bringup(a.file)
        opts = {"record": not a.no_bag}
        if a.domain is not None:
            opts["domain_id"] = a.domain
        if not a.no_bag:
            import time as _time
            stamp = _time.strftime("%Y%m%d_%H%M%S")
            folder = a.bag if a.bag is not None else Path("bags") / f"up_{a.file.stem}_{stamp}"
            if folder.exists():
                raise BringupError(f"--bag {folder}: exists already")
            opts["workdir"] = folder
        return up(b, until_s=a.until, **opts)
    except (BringupError, ScenarioError, HarnessError, TypeError) as exc:
        print(f"mgs up: {exc}", file=sys.stderr)
        return 2
    except TwinError as exc:
        print(f"mgs up: {exc}", file=sys.stderr)
        return 1


def _is_rig_bag(bag: Path) -> bool:
    from .bag import BagError
    from .rig.recording import is_rig_bag
    try:
        return is_rig_bag(bag)
    except (BagError, OSError):
        return False            # the twin's path reports what is wrong with the bag


def _is_live_bag(bag: Path) -> bool:
    from .bag import BagError, info
    from .diagnosis.live_bag import is_live_bag
    try:
        return is_live_bag(info(bag).metadata)
    except (BagError, OSError):
        return False


def _on_sigterm(signum, frame):
    from .guard.interrupt import Terminated
    raise Terminated()


def main(argv: Optional[List[str]] = None) -> int:
    """The ``mgs`` command: parse ``argv``, run the verb, return the exit code (module
    docstring); never raises (argparse's own exits are returned as codes)."""
    from .rosparams import RosArgsError, split_ros_args
    try:
        argv, ros = split_ros_args(sys.argv[1:] if argv is None else argv)
    except RosArgsError as exc:
        print(f"mgs: {exc}", file=sys.stderr)
        return 2
    if argv and argv[0] == "study":     # its own parser (mgs_twin/study/cli.py): pass everything on
        argv = ["study", "--", *argv[1:]]
    try:
        a = _parser().parse_args(argv)
    except SystemExit as exc:        # --help (0) or a usage error argparse has printed (2)
        return exc.code if isinstance(exc.code, int) else 2
    a.ros_args = ros
    if not ros.empty and a.verb not in ("run", "replay", "live"):
        # accepted everywhere (scripts pass them through); applied by mgs run, replay, live, by mgs up per
        # node (its file)
        print(f"mgs {a.verb}: --ros-args accepted but not applied (mgs run, replay and live apply them; "
              f"mgs up takes params and remaps per node in its file)", file=sys.stderr)
    verb = a.verb + (f" {a.bag_verb}" if a.verb == "bag" else "")
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if main_thread else None
    try:
        if a.verb in ("run", "replay", "live", "rig-emulator") and os.environ.get("ROS_DOMAIN_ID", "").strip():
            from .guard.inputs import effective_domain
            try:
                effective_domain(None)
            except ValueError as exc:
                print(f"mgs {verb}: {exc}", file=sys.stderr)
                return EXIT_BAD_INPUT
        if a.verb in ("run", "live"):      # Ctrl-C / SIGTERM stop the run through its protocol
            from .guard import interrupt
            with interrupt.handling():
                rc = _dispatch(a)
                sig = interrupt.requested()
            if sig is not None and a.verb == "run":
                print(f"mgs {verb}: {'interrupted (Ctrl-C)' if sig == 'SIGINT' else 'terminated (SIGTERM)'}",
                      file=sys.stderr)
                return EXIT_SIGINT if sig == "SIGINT" else EXIT_SIGTERM
            return rc
        return _dispatch(a)
    except KeyboardInterrupt as exc:
        from .guard.interrupt import Terminated
        if isinstance(exc, Terminated):
            print(f"\nmgs {verb}: terminated (SIGTERM)", file=sys.stderr)
            return EXIT_SIGTERM
        print(f"\nmgs {verb}: interrupted (Ctrl-C)", file=sys.stderr)
        return EXIT_SIGINT
    except BrokenPipeError:
        # the reader of our output left (`mgs bag info BAG | head`): stop quietly, as the shell's
        # tools do; stdout goes to /dev/null so the interpreter's flush at exit does not fail again
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return EXIT_BROKEN_PIPE
    except Exception as exc:  # noqa: BLE001 - never a traceback: one line naming the error
        if os.environ.get("MGS_DEBUG"):
            raise
        from .guard.inputs import short_repr
        print(f"mgs {verb}: unexpected error {type(exc).__name__}: {short_repr(str(exc), 300)[1:-1]} "
              f"(MGS_DEBUG=1 shows where; please report it)", file=sys.stderr)
        return EXIT_FAILED
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)


def _dispatch(a) -> int:
    if a.verb == "run":
        return _run(a)
    if a.verb == "up":
        return _up(a)
    if a.verb == "study":
        from mgs_twin.study.cli import main_study
        return main_study(a.args)
    if a.verb in ("live", "rig-emulator"):
        from mgs_twin.live.command import main_live
        return main_live(a)
    if a.verb in ("paper", "detectability"):
        from mgs_twin.paper.command import main_paper
        return main_paper(a)
    if a.verb == "scenarios":
        from .scenario import available_scenarios, load_scenario
        for name in available_scenarios():
            print(f"{name:16s} {load_scenario(name).description}")
        return 0
    if (a.verb == "bag" and a.bag_verb == "import") or a.verb == "baseline" or (
            a.verb == "diagnose" and not _is_live_bag(a.bag) and (a.rig is not None or _is_rig_bag(a.bag))):
        # a rig's bag (imported, or named by --rig): the rig path; a twin bag, with or without a table
        # given by --baseline: the twin's path (mgs_twin.diagnosis.twin_bag)
        from .rig.cli import main_rig
        return main_rig(a)
    from .bag import BagError
    try:
        if a.verb == "diagnose":
            from .api import diagnose_bag
            diagnose_bag(a.bag, a.out, figures=not a.no_figures, baseline=a.baseline, t_from=a.t_from,
                         t_to=a.t_to, rig=a.rig)
            return 0
        if a.verb == "bag" and a.bag_verb == "info":
            from .bag import format_info, format_metadata_check, info
            bag = info(a.bag)
            print(format_info(bag))
            print(format_metadata_check(bag))
            stored = bag.mgs_twin or {}
            if stored:
                print(f"Software version:  {stored.get('software_version', 'unknown')}")
                print(f"Scenario ({stored.get('scenario_source', '?')}):")
                print("  " + stored.get("scenario", "").strip().replace("\n", "\n  "))
            return 0
        if a.verb == "bag" and a.bag_verb == "recover":
            from .bag import format_recovery, recover
            print(format_recovery(recover(a.bag, keep_original=a.keep_original)))
            return 0
        if a.verb == "replay":
            from mgs_twin.recording.replay import PlayOptions, format_report, replay_bag
            from mgs_twin.bag.qos_overrides import load_qos_overrides
            if a.storage is not None:
                from mgs_twin.bag.db3 import is_sqlite3_bag
                found = "sqlite3" if is_sqlite3_bag(a.bag) else "mcap"
                if found != a.storage:
                    raise ValueError(f"{a.bag}: -s {a.storage}, but the bag's storage is {found}")
            overrides = (load_qos_overrides(a.qos_profile_overrides_path)
                         if a.qos_profile_overrides_path is not None else None)
            from mgs_twin.rosparams.args import replay_ros_args
            ros_rate, ros_remap, ros_ns, ros_rcl = replay_ros_args(a.ros_args)
            opts = PlayOptions(rate=a.rate if ros_rate is None else ros_rate, clock_hz=a.clock,
                               clock_each_message=a.clock_topics_all,
                               topics=a.topics, remap=[*(a.remap or []), *ros_remap], loop=a.loop, regex=a.regex,
                               exclude_regex=a.exclude_regex, exclude_topics=a.exclude_topics,
                               delay_s=a.delay, qos_overrides=overrides,
                               start_offset_s=a.start_offset, playback_duration_s=a.playback_duration,
                               playback_until_s=a.playback_until, start_paused=a.start_paused,
                               wait_for_subscribers_s=a.wait_for_subscribers,
                               wait_for_all_acked_s=a.wait_for_all_acked / 1000.0)
            from mgs_twin.viewer.cli import foxglove_bridge
            try:
                viewer = foxglove_bridge(a.foxglove, a.domain)
                viewer.__enter__()
            except OSError as exc:                  # a --foxglove port in use
                print(f"mgs replay: {exc}", file=sys.stderr)
                return 2
            try:
                played = replay_bag(a.bag, opts, domain_id=a.domain, namespace=ros_ns, rcl_args=ros_rcl)
            finally:
                viewer.__exit__(None, None, None)
            print(format_report(played), flush=True)
            return 1 if played.unconfirmed else 0
        if a.verb == "rerun":
            from mgs_twin.recording.rerun import format_rerun, rerun_bag
            rep = rerun_bag(a.bag)
            print(format_rerun(rep))
            return 0 if rep.agrees else 1
        if a.verb == "sweep":
            from mgs_twin.diagnosis.baselines import BASELINE_FILE, CALIBRATION_FILE, shipped_dir
            from mgs_twin.study.api import sweep     # the baseline study
            if a.out is None and not a.force:
                there = [f for f in (BASELINE_FILE, CALIBRATION_FILE) if (shipped_dir() / f).exists()]
                if there:
                    print(f"mgs sweep: would overwrite the shipped {', '.join(there)} in {shipped_dir()}: "
                          f"pass --force to regenerate them, or -o DIR to write elsewhere", file=sys.stderr)
                    return EXIT_BAD_INPUT
            sweep(a.out or shipped_dir(), duration_s=a.duration, serial=a.serial)
            return 0
    except (BagError, ValueError, FileNotFoundError) as exc:
        print(f"mgs {a.verb}: {exc}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
