"""Benchmark of the bag writer (the writer half of issue 6's recording bench).

Writes the twin's per-step message mix for N exchange steps of 1 ms and
prints messages/s, MB/s and how many times faster than real time the writer
alone is.  Per step (DESIGN.md, "Topics"):

==========================  =================================  ========
topic                       type                               size [B]
==========================  =================================  ========
/clock                      rosgraph_msgs/msg/Clock            12
/mgs/gearbox/state          mgs_interfaces/msg/DrivetrainState ~200
/mgs/motor/state            mgs_interfaces/msg/DriveFrame      ~1,600
/mgs/gearbox/vibration      mgs_interfaces/msg/VibrationFrame  ~3,000
==========================  =================================  ========

Payloads are CDR-sized byte strings holding float64 samples of a noisy
sinusoid (as compressible as real signals are), so the chunk-compression
rows are meaningful.  The writer does not decode, so the bytes need not
match the types' layouts.  Falls back to std_msgs/msg/Float64MultiArray when
mgs_interfaces is not installed.

The second half measures the recorder's share of a full twin run: the same
short full-twin run (``api.run_twin``, default scenario, one process, as
fast as possible) with and without the recorder, alternated ``--repeats``
times in one process on a private ROS domain; the share is
``(wall_with - wall_without) / wall_with`` of the fastest run of each
(target: < 15 %).  Both runs carry the monitor node, so the difference is
the recorder alone: its four lock-step subscriptions, the extra topics and
the writer.

Usage::

    python bench/record.py [--steps 20000] [--compression none zstd lz4]
                           [--twin-duration 2.0] [--repeats 2] [--no-twin]
"""
from __future__ import annotations

import argparse
import math
import random
import shutil
import struct
import sys
import tempfile
import time
from pathlib import Path

from _machine import print_reference
from mgs_twin.bag import BagWriter, UnknownTypeError, load_schema

DT_NS = 1_000_000          # exchange step [ns]
CDR_HEADER = b"\x00\x01\x00\x00"


def _types() -> dict[str, str]:
    try:
        for t in ("DrivetrainState", "DriveFrame", "VibrationFrame"):
            load_schema(f"mgs_interfaces/msg/{t}")
        pkg = {"state": "mgs_interfaces/msg/DrivetrainState",
               "drive": "mgs_interfaces/msg/DriveFrame",
               "vib": "mgs_interfaces/msg/VibrationFrame"}
    except UnknownTypeError:
        pkg = dict.fromkeys(("state", "drive", "vib"), "std_msgs/msg/Float64MultiArray")
    return {"/clock": "rosgraph_msgs/msg/Clock", "/mgs/gearbox/state": pkg["state"],
            "/mgs/motor/state": pkg["drive"], "/mgs/gearbox/vibration": pkg["vib"]}


def _payloads(steps: int, rng: random.Random) -> list[dict[str, bytes]]:
    """Pre-serialized messages of 64 distinct steps, reused cyclically (not timed)."""
    sizes = {"/mgs/gearbox/state": 200, "/mgs/motor/state": 1600, "/mgs/gearbox/vibration": 3000}
    out = []
    for k in range(min(steps, 64)):
        step = {}
        for topic, size in sizes.items():
            n = (size - 8) // 8
            values = [math.sin(0.01 * (k * n + j)) + 0.01 * rng.gauss(0.0, 1.0) for j in range(n)]
            step[topic] = CDR_HEADER + struct.pack("<I", n) + struct.pack(f"<{n}d", *values)
        out.append(step)
    return out


def bench(steps: int, compression: str, root: Path) -> dict[str, float]:
    """Write ``steps`` steps; return messages/s, payload MB/s, file MB/s, x real time."""
    rng = random.Random(6)
    types = _types()
    payloads = _payloads(steps, rng)
    bag_dir = root / f"bench_{compression}"
    writer = BagWriter(bag_dir, compression=compression)
    for topic, type_name in types.items():
        writer.add_topic(topic, type_name)
    payload_bytes = 0
    t0 = time.perf_counter()
    for k in range(steps):
        t = (k + 1) * DT_NS
        clock = CDR_HEADER + struct.pack("<iI", t // 1_000_000_000, t % 1_000_000_000)
        writer.write("/clock", clock, t)
        payload_bytes += len(clock)
        for topic, data in payloads[k % len(payloads)].items():
            writer.write(topic, data, t, t)
            payload_bytes += len(data)
    bag = writer.close()
    wall = time.perf_counter() - t0
    file_bytes = sum(f.size_bytes for f in bag.files)
    shutil.rmtree(bag_dir)
    return {"messages_per_s": bag.message_count / wall, "payload_MB_per_s": payload_bytes / wall / 1e6,
            "file_MB_per_s": file_bytes / wall / 1e6, "x_real_time": steps * DT_NS / 1e9 / wall,
            "file_MB": file_bytes / 1e6, "wall_s": wall}


def bench_twin(duration_s: float, repeats: int, root: Path, compression: str = "none") -> dict[str, float]:
    """Wall time of the same full-twin run with and without the recorder [s]."""
    from mgs_twin.api import run_twin
    from mgs_twin.lockstep.domain import private_domain
    from mgs_twin.scenario import load_scenario

    scenario = load_scenario("default").with_overrides(duration_s=duration_s)
    walls: dict[str, list[float]] = {"with": [], "without": []}
    messages = 0
    with private_domain() as domain:
        for i in range(repeats):
            for kind in ("without", "with"):
                bag = root / f"twin_{i}" if kind == "with" else None
                rep = run_twin(scenario, bag_dir=bag, record=kind == "with", domain_id=domain,
                               compression=compression, log=lambda s: None, timeout_s=600)
                if not rep.ok:
                    raise RuntimeError(f"twin run failed: {rep.message}")
                walls[kind].append(rep.wall_s)
                if bag is not None:
                    messages = sum(rep.counts.values())
                    shutil.rmtree(bag)
    w, wo = min(walls["with"]), min(walls["without"])
    return {"with_s": w, "without_s": wo, "share": (w - wo) / w, "messages": messages,
            "all_with": walls["with"], "all_without": walls["without"]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="1 ms steps to write")
    parser.add_argument("--compression", nargs="+", default=["none", "zstd", "lz4"])
    parser.add_argument("--dir", type=Path, default=None, help="scratch folder (default: temp)")
    parser.add_argument("--twin-duration", type=float, default=2.0,
                        help="simulated seconds of the full-twin run (recorder share)")
    parser.add_argument("--repeats", type=int, default=2, help="runs of each kind (fastest kept)")
    parser.add_argument("--no-twin", action="store_true", help="skip the full-twin half")
    args = parser.parse_args(argv)
    root = Path(tempfile.mkdtemp(dir=args.dir))
    ref = print_reference("before:")
    try:
        print(f"{args.steps} steps of 1 ms, 4 messages per step ({', '.join(_types().values())})")
        print(f"{'compression':>11} {'msg/s':>10} {'payload MB/s':>13} {'file MB/s':>10} "
              f"{'file MB':>8} {'x real time':>12}")
        for comp in args.compression:
            r = bench(args.steps, comp, root)
            print(f"{comp:>11} {r['messages_per_s']:>10.0f} {r['payload_MB_per_s']:>13.1f} "
                  f"{r['file_MB_per_s']:>10.1f} {r['file_MB']:>8.1f} {r['x_real_time']:>12.1f}"
                  f"  (normalised {ref.norm_rate(r['messages_per_s']):.0f} msg/s, "
                  f"{ref.norm_rate(r['x_real_time']):.2f}x)")
        if not args.no_twin:
            print(f"\nfull twin, default scenario, {args.twin_duration:g} s simulated, one process, "
                  f"fastest of {args.repeats}:")
            t = bench_twin(args.twin_duration, args.repeats, root)
            print(f"  without recorder {t['without_s']:6.2f} s wall  "
                  f"(runs: {', '.join(f'{x:.2f}' for x in t['all_without'])})")
            print(f"  with recorder    {t['with_s']:6.2f} s wall  "
                  f"(runs: {', '.join(f'{x:.2f}' for x in t['all_with'])}; {t['messages']} messages)")
            print(f"  recorder's share of the run: {100 * t['share']:.1f} % (target < 15 %)")
        print_reference("after: ")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
