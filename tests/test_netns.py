"""The ordinary controller node on another host: two network namespaces joined by a veth pair.

Issue 13, item 6.  Each "host" is a network namespace of its own (``ip netns``;
needs root, as CI runs), with only its loopback and one end of a veth pair
(10.<a>.<b>.1/24 and .2/24), a route for multicast (Fast DDS's SPDP discovery,
``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``) and nothing else.  The twin runs in
one (tests/nodes/netns_twin.py), the timer-driven PI example
(examples/sim_time_pi_timer.py) in the other.  Fast DDS is told to use UDPv4
only (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``): its shared-memory transport does
not cross network namespaces.

The lock-step makes the run independent of the transport's timing, so the
drivetrain and command topics must be byte-identical to the same run on one
host (same SHA-256), and the veth must have carried the run (its byte
counters).  Skipped, saying why, where namespaces cannot be made.
"""
import itertools
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

RUNNER = Path(__file__).resolve().parent / "nodes" / "netns_twin.py"
_COUNT = itertools.count()


def _ip(*args, check=True):
    r = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)
    if check and r.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip() or r.returncode}")
    return r


@pytest.fixture
def two_hosts():
    """(namespace of the twin, namespace of the node, veth of the twin's side); removed after the test."""
    if shutil.which("ip") is None:
        pytest.skip("no `ip` command (iproute2): network namespaces cannot be made here")
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (ip netns add); run as root, as CI does")
    n = next(_COUNT)
    tag = f"{os.getpid() % 100000}{n}"
    a, b = f"mgsA{tag}", f"mgsB{tag}"
    va, vb = f"vmA{tag}"[:15], f"vmB{tag}"[:15]
    net = f"10.{200 + (os.getpid() % 50)}.{(os.getpid() // 50 + n) % 250}"
    made = []
    try:
        for ns in (a, b):
            r = _ip("netns", "add", ns, check=False)
            if r.returncode != 0:
                pytest.skip(f"cannot make a network namespace here (ip netns add: {r.stderr.strip()})")
            made.append(ns)
        _ip("link", "add", va, "type", "veth", "peer", "name", vb)
        _ip("link", "set", va, "netns", a)
        _ip("link", "set", vb, "netns", b)
        for ns, dev, host in ((a, va, 1), (b, vb, 2)):
            _ip("-n", ns, "addr", "add", f"{net}.{host}/24", "dev", dev)
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "link", "set", dev, "up")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)     # SPDP multicast goes out the veth
        yield a, b, va
    finally:
        for ns in made:                 # deleting a namespace deletes its end of the veth, and so the pair
            _ip("netns", "del", ns, check=False)


def _run(cmd, domain, env_extra, args, tmp_path):
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "ros_log"), **env_extra)
    r = subprocess.run([*cmd, sys.executable, str(RUNNER), "--domain", str(domain), *args],
                       env=env, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, f"{' '.join(cmd)} runner failed:\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
    return json.loads(r.stdout.strip().splitlines()[-1])


def _rx_bytes(ns, dev):
    out = _ip("-n", ns, "-j", "-s", "link", "show", dev).stdout
    st = json.loads(out)[0]["stats64"]
    return st["rx"]["bytes"], st["tx"]["bytes"]


@pytest.mark.slow
def test_the_controller_in_another_namespace_gives_the_same_run(two_hosts, domain_id, tmp_path):
    a, b, va = two_hosts
    here = _run([], domain_id, {}, [], tmp_path)
    assert here["counts"] == {"command": 301, "drivetrain": 301}, here
    assert here["released"] == 299, here
    rx0, tx0 = _rx_bytes(a, va)
    apart = _run(["ip", "netns", "exec", a], domain_id,
                 {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
                 }, ["--node-netns", b], tmp_path)
    rx1, tx1 = _rx_bytes(a, va)
    # 299 commands in, 299 drivetrain states and /clock ticks out (each > 100 bytes on the wire)
    assert rx1 - rx0 > 299 * 100 and tx1 - tx0 > 2 * 299 * 100, (rx1 - rx0, tx1 - tx0)
    assert apart == here, f"across the veth {apart} != on one host {here}"
