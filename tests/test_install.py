"""Install as a package (issue 16 item 1, "Must show"): wheels built from the checkout,
installed NON-editable with their declared dependencies (pinned by
ros2_ws/constraints.txt) into a fresh venv, plus the built mgs_interfaces; from another
working directory, ``mgs run --duration 0.5`` records a bag under ./bags and
``mgs diagnose`` reports on it. Nothing of the checkout or of the test's own venv is
visible to the installed commands (environment scrubbed, the scenario read from the
wheel's package data).

Slow: ~1-3 min (pip resolves and installs the wheel set, from the pip cache when warm).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mgs_controller", "mgs_motor", "mgs_gearbox", "mgs_monitor", "mgs_twin")
INTERFACES_BUILD = ROOT / "build" / "mgs_interfaces"


def _clean_env(venv: Path, tmp: Path) -> dict:
    """The environment of a user of the fresh venv: nothing of this test's venv."""
    dev = str(Path(sys.prefix).resolve())
    env = {k: v for k, v in os.environ.items()
           if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME", "LD_LIBRARY_PATH", "AMENT_PREFIX_PATH",
                        "CMAKE_PREFIX_PATH", "_ROS_WHEELS_BOOTSTRAP_COMPLETE", "PYTEST_ADDOPTS",
                        "PYTEST_CURRENT_TEST", "COLCON_PREFIX_PATH")}
    env["PATH"] = os.pathsep.join([str(venv / "bin")] + [p for p in os.environ.get("PATH", "").split(os.pathsep)
                                                          if p and not str(Path(p).resolve()).startswith(dev)])
    env["ROS_LOG_DIR"] = str(tmp / "ros_log")
    env["NUMBA_CACHE_DIR"] = str(tmp / "numba_cache")
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return env


def _run(cmd, *, cwd, env, timeout, what):
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                         timeout=timeout)
    assert res.returncode == 0, f"{what} failed ({res.returncode}):\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return res


@pytest.mark.slow
@pytest.mark.ros
# above pytest.ini's 600 s: the subprocess timeouts below fail this test with what hung, before
# pytest-timeout's thread method would end the whole run (a cold pip cache downloads ~400 MB)
@pytest.mark.timeout(1800)
def test_non_editable_install_runs_and_diagnoses_from_another_directory(tmp_path, domain_id):
    if not (INTERFACES_BUILD / "cmake_install.cmake").is_file():
        pytest.fail(f"mgs_interfaces is not built ({INTERFACES_BUILD}): run make setup-test")
    # 1. wheels from a copy of the checkout's sources (links to ros2_ws/ kept, the checkout untouched)
    src = tmp_path / "checkout"
    shutil.copytree(ROOT / "src", src / "src", symlinks=True,
                    ignore=shutil.ignore_patterns("*.egg-info", "build", "__pycache__", "test"))
    shutil.copytree(ROOT / "ros2_ws", src / "ros2_ws")
    wheels = tmp_path / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", "-w", wheels,
          *(src / "src" / p for p in PACKAGES)], cwd=tmp_path, env=dict(os.environ), timeout=300,
         what="building the wheels")
    built = sorted(w.name for w in wheels.glob("*.whl"))
    assert [w.split("-")[0] for w in built] == sorted(PACKAGES), built

    # 2. a fresh venv: the wheels and what they declare, pinned by the constraints file
    venv = tmp_path / "venv"
    _run([_base_python(), "-m", "venv", venv],
         cwd=tmp_path, env=_clean_env(venv, tmp_path), timeout=120, what="creating the venv")
    env = _clean_env(venv, tmp_path)
    py = venv / "bin" / "python"
    # --no-compile: a module is byte-compiled when it is first imported instead of all of the
    # dependencies' thousands at install (what is installed is the same): pip install of this
    # wheel set 94 -> 64 s at load 7-8 on the 2-core machine
    _run([py, "-m", "pip", "install", "-q", "--no-compile", "-c", ROOT / "ros2_ws" / "constraints.txt", *sorted(wheels.glob("*.whl"))],
         cwd=tmp_path, env=env, timeout=600, what="pip install of the wheels")
    # 3. the built mgs_interfaces, installed into the venv's prefix as scripts/setup.sh installs it
    _run(["cmake", "--install", INTERFACES_BUILD, "--prefix", venv], cwd=tmp_path, env=env, timeout=120,
         what="installing mgs_interfaces")

    site = venv / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
    shipped = site / "mgs_twin" / "shipped"
    for kind, name in (("scenarios", "default.yaml"), ("baselines", "healthy_baseline.json"),
                       ("rigs", "emulator.yaml")):
        f = shipped / kind / name
        assert f.is_file() and not f.is_symlink() and f.read_bytes() == (ROOT / "ros2_ws" / kind / name).read_bytes()
    assert not list(site.glob("__editable__*")) and not list(site.glob("*mgs*.egg-link"))
    where = _run([py, "-c", "import mgs_twin, mgs_twin.shipped as s, mgs_interfaces.msg; "
                  "print(mgs_twin.__file__); print(s.checkout_root())"], cwd=tmp_path, env=env, timeout=120,
                 what="importing the installed package").stdout.split()
    assert Path(where[0]).resolve().is_relative_to(site.resolve()) and where[1] == "None"

    # 4. from another working directory: run, then diagnose its bag
    work = tmp_path / "elsewhere"
    work.mkdir()
    mgs = venv / "bin" / "mgs"
    version = _run([mgs, "--version"], cwd=work, env=env, timeout=120, what="mgs --version").stdout.strip()
    assert version == "mgs (mgs_twin) 0.1.0"            # no git commit: not a checkout
    run = _run([mgs, "run", "--duration", "0.5", "--domain", domain_id], cwd=work, env=env, timeout=300,
               what="mgs run --duration 0.5")
    assert "run completed: 0.500 s simulated" in run.stdout, run.stdout
    bags = sorted((work / "bags").iterdir())
    assert len(bags) == 1 and bags[0].name.startswith("default_"), bags
    assert (bags[0] / "metadata.yaml").is_file() and list(bags[0].glob("*.mcap"))
    diag = _run([mgs, "diagnose", bags[0]], cwd=work, env=env, timeout=300, what="mgs diagnose")
    report = json.loads((bags[0] / "report.json").read_text())
    assert report["windows"], diag.stdout
    assert all(set(w["levels"]) == {"gear mesh", "shafts", "motor current"} for w in report["windows"])
    assert (bags[0] / "report.png").is_file()
    assert not (ROOT / "bags" / bags[0].name).exists()      # nothing went into the checkout


def _base_python() -> str:
    """The interpreter this test's venv was made from (a fresh venv is made with it)."""
    for cand in (Path(sys.base_prefix) / "bin" / f"python{sys.version_info.major}.{sys.version_info.minor}",
                 Path(sys.base_prefix) / "bin" / "python3"):
        if cand.is_file():
            return str(cand)
    return shutil.which("python3") or sys.executable
