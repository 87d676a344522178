"""``mgs``: the twin's command line (thin over :mod:`mgs_twin.api`).

    mgs run [SCENARIO] [--speed RPM] [--load NM] [--crack RATIO] [--duration S]
            [--step US] [--seed N] [--controller pi|smc] [--bag DIR | --no-bag]
            [--processes] [--rate X] [--domain N] [--topics T ...] [--exclude-topics T ...]
    mgs diagnose BAG [--out DIR] [--no-figures] [--baseline FILE] [--from S] [--to S]
    mgs bag info BAG
    mgs bag recover BAG
    mgs replay BAG [--rate X] [--clock [HZ]] [--clock-topics-all] [--topics T ...]
               [--remap OLD:=NEW ...] [--loop] [--start-offset S] [--playback-duration S]
               [--playback-until-sec S] [--start-paused] [--wait-for-subscribers S] [--domain N]
    mgs rerun BAG
    mgs sweep [--out DIR] [--duration S]
    mgs scenarios

Exit codes: 0 success, 1 the run or the command failed, 2 bad input (named).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import List, Optional


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="mgs", description="MGS Twin: electromechanical digital twin "
                                 "of a PMSM-driven spur gearbox (ROS 2 Jazzy)")
    sub = ap.add_subparsers(dest="verb", required=True)

    r = sub.add_parser("run", help="run a scenario over ROS 2, record a bag, print a diagnosis")
    r.add_argument("scenario", nargs="?", default="default", help="shipped scenario name or YAML file")
    r.add_argument("--speed", type=float, metavar="RPM", help="motor speed reference [rpm]")
    r.add_argument("--load", type=float, metavar="NM", help="brake torque [N*m]")
    r.add_argument("--crack", type=float, metavar="RATIO", help="pinion crack depth ratio (0 = healthy)")
    r.add_argument("--duration", type=float, metavar="S", help="simulated seconds")
    r.add_argument("--step", type=float, metavar="US", help="exchange step [us] (default 1000)")
    r.add_argument("--seed", type=int, metavar="N", help="measurement-noise seed")
    r.add_argument("--controller", choices=("pi", "smc", "torque"),
                   help="speed loop (torque: the drive follows the scenario's torque_nm)")
    r.add_argument("--params", type=Path, metavar="FILE",
                   help="parameter set: ROS parameter YAML overriding the models' defaults")
    r.add_argument("--bag", type=Path, metavar="DIR", help="bag folder (default: a new folder in bags/)")
    r.add_argument("--no-bag", action="store_true", help="do not record")
    r.add_argument("--topics", nargs="+", metavar="T",
                   help="record only these topics (ros2 bag record --topics; default: all the twin publishes)")
    r.add_argument("--exclude-topics", "--exclude", nargs="+", metavar="T", dest="exclude",
                   help="record all but these topics (ros2 bag record --exclude-topics)")
    r.add_argument("--compression", choices=("none", "zstd", "lz4"), default="none")
    r.add_argument("--processes", action="store_true", help="one process per node")
    r.add_argument("--rate", type=float, metavar="X", help="pace to the wall clock times X (default: as fast as possible)")
    r.add_argument("--domain", type=int, metavar="N", help="ROS domain id (default: ROS_DOMAIN_ID)")

    d = sub.add_parser("diagnose", help="run the monitor over a bag offline and write a report")
    d.add_argument("bag", type=Path)
    d.add_argument("--out", type=Path, help="report folder (default: the bag folder)")
    d.add_argument("--no-figures", action="store_true")
    d.add_argument("--baseline", type=Path, metavar="FILE",
                   help="reference table (default for a twin bag: the twin's healthy prediction at each "
                        "measured operating point)")
    d.add_argument("--from", type=float, metavar="S", dest="t_from", help="windows from S s of the recording on")
    d.add_argument("--to", type=float, metavar="S", dest="t_to", help="windows up to S s of the recording")

    b = sub.add_parser("bag", help="bag tools")
    bsub = b.add_subparsers(dest="bag_verb", required=True)
    bi = bsub.add_parser("info", help="topics, types, counts, duration, the stored scenario")
    bi.add_argument("bag", type=Path)
    br = bsub.add_parser("recover", help="make a bag whose writer was killed readable again")
    br.add_argument("bag", type=Path)

    rp = sub.add_parser("replay", help="republish a bag with /clock (ros2 bag play conventions)")
    rp.add_argument("bag", type=Path)
    rp.add_argument("-r", "--rate", type=float, default=1.0, metavar="X", help="playback speed factor")
    rp.add_argument("--clock", type=float, nargs="?", const=40.0, default=None, metavar="HZ",
                    help="publish /clock from a wall timer at HZ (default 40 Hz)")
    rp.add_argument("--clock-topics-all", action="store_true",
                    help="publish /clock before every message, stamped with its log time")
    rp.add_argument("--topics", nargs="+", metavar="T", help="only these topics")
    rp.add_argument("-m", "--remap", nargs="+", metavar="OLD:=NEW",
                    help="publish topic OLD under the name NEW")
    rp.add_argument("-l", "--loop", action="store_true", help="play again from the start at the end")
    rp.add_argument("--start-offset", type=float, default=0.0, metavar="S", help="skip the first S s")
    rp.add_argument("--playback-duration", type=float, metavar="S", help="play S s of bag time")
    rp.add_argument("--playback-until-sec", "--playback-until", type=float, metavar="S",
                    dest="playback_until", help="stop at bag time S [s]")
    rp.add_argument("--start-paused", action="store_true",
                    help="start paused (services ~/resume, ~/play_next of /mgs_player)")
    rp.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                    help="wait up to S s for a subscriber on every played topic")
    rp.add_argument("--domain", type=int, metavar="N", help="ROS domain id (default: ROS_DOMAIN_ID)")

    rr = sub.add_parser("rerun", help="re-run a bag's stored scenario (batch) and compare with it")
    rr.add_argument("bag", type=Path)

    s = sub.add_parser("sweep", help="run the healthy and crack sweeps; write the baseline tables")
    s.add_argument("--out", type=Path, help="folder (default: ros2_ws/baselines)")
    s.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run")

    sub.add_parser("scenarios", help="list the shipped scenarios")
    from .live_cli import add_live_parsers
    add_live_parsers(sub)
    return ap


def _run(a) -> int:
    from .api import run_twin
    from .bag import BagError
    from .monitoring import summarize
    from .config import ParameterError, check_parameter_file
    from .scenario import ScenarioError, load_scenario
    try:
        scenario = load_scenario(a.scenario).with_overrides(
            speed_rpm=a.speed, load_nm=a.load, crack=a.crack, duration_s=a.duration, step_us=a.step,
            seed=a.seed, controller=a.controller)
        if a.rate is not None and not a.rate > 0:
            raise ScenarioError(f"--rate must be positive, got {a.rate}")
        parameters = check_parameter_file(a.params, scenario) if a.params else None
    except (ScenarioError, ParameterError) as exc:
        print(f"mgs run: {exc}", file=sys.stderr)
        return 2
    try:
        rep = run_twin(scenario, bag_dir=a.bag, record=not a.no_bag, processes=a.processes, rate=a.rate,
                       domain_id=a.domain, compression=a.compression, parameters=parameters,
                       topics=a.topics, exclude_topics=a.exclude)
    except (FileExistsError, NotADirectoryError, ValueError, BagError) as exc:
        print(f"mgs run: {exc}", file=sys.stderr)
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
    if rep.bag_dir is not None:
        n = sum(rep.counts.values())
        print(f"bag: {rep.bag_dir} ({n} messages on {len(rep.counts)} topics); "
              f"`mgs diagnose {rep.bag_dir}` writes its report")
    return 0 if rep.ok else 1


def main(argv: Optional[List[str]] = None) -> int:
    a = _parser().parse_args(argv)
    if a.verb == "run":
        return _run(a)
    if a.verb in ("live", "rig-emulator"):
        from .live_cli import main_live
        return main_live(a)
    if a.verb == "scenarios":
        from .scenario import available_scenarios, load_scenario
        for name in available_scenarios():
            print(f"{name:16s} {load_scenario(name).description}")
        return 0
    from .bag import BagError
    try:
        if a.verb == "diagnose":
            from .api import diagnose_bag
            diagnose_bag(a.bag, a.out, figures=not a.no_figures, baseline=a.baseline, t_from=a.t_from,
                         t_to=a.t_to)
            return 0
        if a.verb == "bag" and a.bag_verb == "info":
            from .bag import format_info, info
            bag = info(a.bag)
            print(format_info(bag))
            stored = bag.mgs_twin or {}
            if stored:
                print(f"Software version:  {stored.get('software_version', 'unknown')}")
                print(f"Scenario ({stored.get('scenario_source', '?')}):")
                print("  " + stored.get("scenario", "").strip().replace("\n", "\n  "))
            return 0
        if a.verb == "bag" and a.bag_verb == "recover":
            from .bag import recover
            rep = recover(a.bag)
            print(f"recovered {rep.messages_recovered} messages into {a.bag}"
                  f"{' (' + ', '.join(map(str, rep.repaired)) + ' repaired)' if rep.repaired else ' (nothing to repair)'}")
            return 0
        if a.verb == "replay":
            from .replay import PlayOptions, format_report, replay_bag
            opts = PlayOptions(rate=a.rate, clock_hz=a.clock, clock_each_message=a.clock_topics_all,
                               topics=a.topics, remap=a.remap, loop=a.loop,
                               start_offset_s=a.start_offset, playback_duration_s=a.playback_duration,
                               playback_until_s=a.playback_until, start_paused=a.start_paused,
                               wait_for_subscribers_s=a.wait_for_subscribers)
            print(format_report(replay_bag(a.bag, opts, domain_id=a.domain)), flush=True)
            return 0
        if a.verb == "rerun":
            from .rerun import format_rerun, rerun_bag
            rep = rerun_bag(a.bag)
            print(format_rerun(rep))
            return 0 if rep.agrees else 1
        if a.verb == "sweep":
            from .baselines import shipped_dir, sweep
            sweep(a.out or shipped_dir(), duration_s=a.duration)
            return 0
    except (BagError, ValueError, FileNotFoundError) as exc:
        print(f"mgs {a.verb}: {exc}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
