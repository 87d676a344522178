"""The ``mgs live`` and ``mgs rig-emulator`` verbs (argument parsing only; the
logic is :func:`mgs_twin.live.bridge.run_live` and :func:`mgs_twin.rig.emulator.run_emulator`).

    mgs live [--rig CONFIG] [--bag DIR | --no-bag] [--duration S] [--domain N]
             [--wait S] [--lag-warn S] [--rig-timeout S]
    mgs rig-emulator --from-bag BAG [--rate R] [--loop] [--drop-rate P] [--from S] [--no-noise]
             [--clock-offset S] [--duration S] [--seed N] [--domain N]
    mgs rig-emulator [--crack RATIO] [--speed RPM] [--load NM] [--drop P]
             [--clock-offset S] [--duration S] [--pause-at S --pause-for S]
             [--bad-values P] [--speed-step AT:RPM] [--load-step AT:NM] [--seed N] [--domain N]

Exit codes: 0 success, 1 the run failed (``mgs live``: also a rig lost, silent for
``--rig-timeout``), 2 bad input (named).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _step(text: str):
    try:
        at, value = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected AT:VALUE (seconds:value), e.g. 3:8") from None
    return at, value


def _domain(text: str) -> int:
    from mgs_twin.cli import _domain as domain
    return domain(text)


def add_live_parsers(sub) -> None:
    lv = sub.add_parser("live", help="run the twin beside a test rig in real time (default rig: the emulator)")
    lv.add_argument("--rig", metavar="CONFIG", help="rig configuration YAML (default ros2_ws/rigs/emulator.yaml)")
    lv.add_argument("--bag", type=Path, metavar="DIR", help="bag folder (default: a new folder in bags/)")
    lv.add_argument("--no-bag", action="store_true", help="do not record")
    lv.add_argument("--duration", type=float, metavar="S", default=0.0,
                    help="wall seconds to run (default: until Ctrl-C)")
    lv.add_argument("--domain", type=_domain, metavar="N", help="ROS domain id 0-232 (default: ROS_DOMAIN_ID)")
    lv.add_argument("--wait", type=float, metavar="S", default=15.0,
                    help="how long to wait for the rig's topics at start-up [s]")
    lv.add_argument("--lag-warn", type=float, metavar="S", default=0.25,
                    help="lag behind the rig reported as WARN [s] (4x: ERROR)")
    lv.add_argument("--rig-timeout", type=float, metavar="S", default=5.0,
                    help="silence of the rig's shaft or brake signal that ends the run as failed [s]")
    from mgs_twin.viewer.cli import add_foxglove_option
    add_foxglove_option(lv)                 # --foxglove [PORT] (issue 16)

    em = sub.add_parser("rig-emulator", help="publish an emulated rig (the twin's physics with a hidden crack)")
    em.add_argument("--crack", type=float, default=0.0, metavar="RATIO", help="hidden pinion crack depth ratio")
    em.add_argument("--speed", type=float, default=1000.0, metavar="RPM", help="speed reference [rpm]")
    em.add_argument("--load", type=float, default=5.0, metavar="NM", help="brake torque [N*m]")
    em.add_argument("--drop", "--drop-rate", dest="drop", type=float, default=0.0, metavar="P",
                    help="frame loss probability (seeded)")
    em.add_argument("--clock-offset", type=float, default=0.0, metavar="S", help="rig clock offset [s]")
    em.add_argument("--duration", type=float, default=0.0, metavar="S", help="wall seconds (default: forever)")
    em.add_argument("--pause-at", type=float, default=-1.0, metavar="S", help="stop publishing at S [s]")
    em.add_argument("--pause-for", type=float, default=0.0, metavar="S", help="... for S seconds")
    em.add_argument("--bad-values", type=float, default=0.0, metavar="P",
                    help="probability of a NaN / 1e6 rpm encoder message")
    em.add_argument("--speed-step", type=_step, action="append", default=[], metavar="AT:RPM",
                    help="change the speed reference AT wall seconds after the start (repeatable)")
    em.add_argument("--load-step", type=_step, action="append", default=[], metavar="AT:NM",
                    help="change the brake torque AT wall seconds after the start (repeatable)")
    em.add_argument("--warmup", type=float, default=1.0, metavar="S", help="physics warm-up before publishing [s]")
    em.add_argument("--seed", type=int, default=1, metavar="N", help="noise and drop seed")
    em.add_argument("--domain", type=_domain, metavar="N", help="ROS domain id 0-232 (default: ROS_DOMAIN_ID)")
    fb = em.add_argument_group("publishing a recorded run instead of the physics (mgs_twin.rig.from_bag)")
    fb.add_argument("--from-bag", type=Path, metavar="BAG",
                    help="publish this twin bag (mgs run) or rig recording (mgs bag import) as the rig's drivers "
                         "would; no physics runs (default: none, the physics emulator)")
    fb.add_argument("--rate", type=float, default=1.0, metavar="R", help="playback rate (1: real time)")
    fb.add_argument("--loop", action="store_true", help="loop the bag (default: stop at its end)")
    fb.add_argument("--from", dest="from_s", type=float, default=1.0, metavar="S",
                    help="skip the twin bag's first S seconds (its start-up) [s]")
    fb.add_argument("--no-noise", action="store_true",
                    help="a twin bag's data as recorded (default: the sensors' noise added once at load)")


#: physics-emulator options that mean nothing for a recorded run, with their defaults
_PHYSICS_ONLY = {"crack": 0.0, "speed": 1000.0, "load": 5.0, "pause_at": -1.0, "pause_for": 0.0,
                 "bad_values": 0.0, "speed_step": [], "load_step": [], "warmup": 1.0}


def _from_bag(a) -> int:
    from mgs_twin.rig.from_bag import FromBagError, FromBagOptions, run_from_bag
    given = [k for k, d in _PHYSICS_ONLY.items() if getattr(a, k) != d]
    try:
        if given:
            raise ValueError(f"--{given[0].replace('_', '-')} is an option of the physics emulator: a recorded "
                             f"run (--from-bag) is published as recorded")
        opts = FromBagOptions(rate=a.rate, loop=a.loop, drop_rate=a.drop, noise=not a.no_noise,
                              start_s=a.from_s, duration_s=a.duration, clock_offset_s=a.clock_offset,
                              seed=a.seed)
        run_from_bag(a.from_bag, opts, domain_id=a.domain)
    except (FromBagError, ValueError) as exc:
        print(f"mgs rig-emulator: {exc}", file=sys.stderr)
        return 2
    return 0


def main_live(a) -> int:
    if a.verb == "rig-emulator" and a.from_bag is not None:
        return _from_bag(a)
    if a.verb == "rig-emulator":
        from mgs_twin.rig.emulator import EmulatorOptions, run_emulator
        try:
            opts = EmulatorOptions(crack=a.crack, speed_rpm=a.speed, load_nm=a.load, drop=a.drop,
                                   clock_offset_s=a.clock_offset, duration_s=a.duration,
                                   warmup_s=a.warmup, pause_at_s=a.pause_at, pause_for_s=a.pause_for,
                                   bad_values=a.bad_values, seed=a.seed,
                                   speed_steps=tuple(a.speed_step), load_steps=tuple(a.load_step))
        except ValueError as exc:
            print(f"mgs rig-emulator: {exc}", file=sys.stderr)
            return 2
        return run_emulator(opts, domain_id=a.domain)
    from mgs_twin.guard.domain_lock import DomainInUseError
    from mgs_twin.live.bridge import LiveError, run_live
    from mgs_twin.rig.config import RigConfigError, load_rig_config
    try:
        config = load_rig_config(a.rig)
        if not a.duration >= 0:
            raise RigConfigError(f"--duration must be >= 0, got {a.duration}")
        from mgs_twin.viewer.cli import foxglove_bridge
        with foxglove_bridge(a.foxglove, a.domain):
            rep = run_live(config, bag_dir=a.bag, record=not a.no_bag, duration_s=a.duration,
                           domain_id=a.domain, wait_s=a.wait, lag_warn_s=a.lag_warn,
                           rig_timeout_s=a.rig_timeout, ros_args=getattr(a, "ros_args", None))
    except (RigConfigError, LiveError, FileExistsError, DomainInUseError, OSError) as exc:
        print(f"mgs live: {exc}", file=sys.stderr)
        return 2
    print(rep.summary())
    return 0 if rep.ok else 1
