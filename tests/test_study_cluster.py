"""mgs study on Dask: a real scheduler and two workers give the one-process table bit for bit;
a study killed (SIGKILL) half-way resumes without recomputing what it had finished."""
from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

BIN = Path(sys.executable).parent
STUDY = """\
name: small
duration_s: 0.8
settle_s: 0.3
diagnosis: table
designs:
  - name: grid
    kind: grid
    factors:
      speed_rpm: [1500.0]
      load_nm: [3.0, 6.0]
      crack: [0.0, 0.5]
  - name: lhs
    kind: lhs
    n: 2
    seed: 5
    factors:
      load_nm: {min: 2, max: 8}
      speed_rpm: {min: 1300, max: 1500}
      seed: {min: 0, max: 99}
      controller: [pi, smc]
"""
N_RUNS = 6


def _env(run_log: Path | None = None):
    env = dict(os.environ)
    env.pop("MGS_STUDY_RUN_LOG", None)
    if run_log is not None:
        env["MGS_STUDY_RUN_LOG"] = str(run_log)
    return env


def mgs_study(args, run_log=None, timeout=600):
    p = subprocess.run([str(BIN / "mgs"), "study", *args], capture_output=True, text=True,
                       env=_env(run_log), timeout=timeout)
    assert p.returncode == 0, p.stdout + p.stderr
    return p


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """The study file and its one-process table (``--serial``)."""
    d = tmp_path_factory.mktemp("study")
    f = d / "small.yaml"
    f.write_text(STUDY)
    mgs_study([str(f), "--out", str(d / "serial"), "--serial"])
    table = d / "serial" / "table.parquet"
    import pyarrow.parquet as pq
    t = pq.read_table(table)
    assert sorted(set(t.column("run").to_pylist())) == list(range(N_RUNS))
    assert t.num_rows > N_RUNS               # several windows per run
    return f, table


def _stop(procs):
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)


def test_two_dask_workers_give_the_one_process_table_bit_for_bit(small, tmp_path):
    f, serial_table = small
    sched_file = tmp_path / "scheduler.json"
    log = tmp_path / "runs.log"
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(sched_file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_env())]
    try:
        t0 = time.monotonic()
        while not sched_file.is_file() or not sched_file.read_text().strip():
            assert procs[0].poll() is None, "dask scheduler exited"
            assert time.monotonic() - t0 < 60, "dask scheduler wrote no scheduler file"
            time.sleep(0.2)
        time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(subprocess.Popen([str(BIN / "dask"), "worker", address, "--nthreads", "1",
                                           "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1"],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                          env=_env(log)))
        out = tmp_path / "cluster"
        p = mgs_study([str(f), "--out", str(out), "--scheduler", address, "--min-workers", "2",
                       "--connect-timeout", "60"], run_log=log)
        assert "on 2 Dask workers" in p.stdout, p.stdout
        assert digest(out / "table.parquet") == digest(serial_table)
        starts = log.read_text().split("\n")[:-1]
        assert len(starts) == N_RUNS
        assert len({line.split()[3] for line in starts}) == 2, starts   # both workers computed runs
    finally:
        _stop(procs[1:])
        _stop(procs[:1])


def _descendants(pid):
    import psutil
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def test_killed_study_resumes_without_recomputing_finished_runs(small, tmp_path):
    import psutil
    f, serial_table = small
    out, log = tmp_path / "killed", tmp_path / "runs.log"
    p = subprocess.Popen([str(BIN / "mgs"), "study", str(f), "--out", str(out), "--workers", "1"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=_env(log))
    k = 2
    try:
        t0 = time.monotonic()
        children = []
        while len(list(out.glob("parts/run-*.parquet"))) < k:
            assert p.poll() is None, p.stderr.read().decode()
            assert time.monotonic() - t0 < 300, "no runs finished"
            children = _descendants(p.pid) or children
            time.sleep(0.05)
        children = _descendants(p.pid) or children
        p.send_signal(signal.SIGKILL)
        p.wait(10)
    finally:
        if p.poll() is None:
            p.kill()
        p.stderr.close()
    assert p.returncode == -signal.SIGKILL
    done_before = {q.name for q in (out / "parts").glob("run-*.parquet")}
    assert k <= len(done_before) < N_RUNS
    assert not (out / "table.parquet").exists()
    # the cluster's processes end with the study (no orphans left computing)
    gone, alive = psutil.wait_procs(children, timeout=30)
    assert not alive, alive
    started_before = log.read_text().split("\n")[:-1]
    resumed = mgs_study([str(f), "--out", str(out), "--workers", "1"], run_log=log)
    assert f"{len(done_before)} already done" in resumed.stdout, resumed.stdout
    # the progress bar on stderr: runs done of all, rate, time left
    assert f"resuming {out}: {len(done_before)} of {N_RUNS} runs done" in resumed.stderr, resumed.stderr
    last = [line for line in resumed.stderr.splitlines() if "runs/s" in line][-1]
    assert f"] {N_RUNS}/{N_RUNS} runs, " in last and " left, " in last and "elapsed" in last, last
    assert digest(out / "table.parquet") == digest(serial_table)
    starts = log.read_text().split("\n")[:-1]
    after = starts[len(started_before):]
    keys_done = {name.split("-")[2].split(".")[0] for name in done_before}
    assert not [s for s in after if s.split()[2] in keys_done], after      # finished runs not recomputed
    assert len(after) == N_RUNS - len(done_before)
    # a different design in the same folder is refused, and nothing there is lost
    other = tmp_path / "other.yaml"
    other.write_text(STUDY.replace("load_nm: [3.0, 6.0]", "load_nm: [3.0, 7.0]"))
    q = subprocess.run([str(BIN / "mgs"), "study", str(other), "--out", str(out), "--serial"],
                       capture_output=True, text=True, env=_env())
    assert q.returncode == 2 and "another design" in q.stderr, q.stderr
    assert digest(out / "table.parquet") == digest(serial_table)


def test_plot_writes_a_png(small, tmp_path):
    f, serial_table = small
    png = tmp_path / "fm4.png"
    mgs_study(["plot", str(serial_table), "--x", "load_nm", "--y", "vib.fm4", "--color", "crack", "-o", str(png),
               "--all-windows"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    p = subprocess.run([str(BIN / "mgs"), "study", "plot", str(serial_table), "--x", "load_nm", "--y", "vib.nope"],
                       capture_output=True, text=True, env=_env())
    assert p.returncode == 2 and "vib.nope" in p.stderr and "vib.fm4" in p.stderr, p.stderr
