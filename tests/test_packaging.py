"""Install as a package (issue 16 item 1), the fast checks: each package declares what
it imports (setup.py's install_requires, as installed, and package.xml), the shipped
files are package data found with importlib.resources, the constraints file pins the
whole set, and no code uses mcap-ros2-support's private module.
(The non-editable install into a fresh venv: tests/test_install.py.)"""
from __future__ import annotations

import ast
import importlib.metadata as md
import re
import struct
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mgs_controller", "mgs_motor", "mgs_gearbox", "mgs_monitor", "mgs_twin")
#: Imported but not a pip distribution: built with CMake (scripts/setup.sh); package.xml only.
NOT_ON_PIP = {"mgs_interfaces", "rosbag2_interfaces"}
#: Imported only by the pytest plugin (mgs_twin.testing.plugin): the "test" extra.
EXTRAS = {"mgs_twin": {"pytest": "test"}}


def _canon(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def imported_modules(package: str) -> set[str]:
    """Top-level names of every absolute import in the package's code (also those
    inside functions), less the standard library and the package itself."""
    names = set()
    for path in (ROOT / "src" / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return {n for n in names if n not in sys.stdlib_module_names and n != package and n != "__future__"}


def _requires(package: str) -> tuple[set[str], dict[str, set[str]]]:
    plain, extras = set(), {}
    for r in md.requires(package) or []:
        name = _canon(re.split(r"[\s\[<>=!~;]", r, maxsplit=1)[0])
        m = re.search(r'extra\s*==\s*"([^"]+)"', r)
        (extras.setdefault(m.group(1), set()) if m else plain).add(name)
    return plain, extras


def _exec_depends(package: str) -> set[str]:
    root = ET.parse(ROOT / "src" / package / "package.xml").getroot()
    return {e.text.strip() for tag in ("exec_depend", "depend") for e in root.iter(tag)}


def _rosdep_key(module: str) -> str:
    """The package.xml key of an imported module: ROS packages and ours by name,
    Python libraries as python3-<distribution>."""
    dists = md.packages_distributions().get(module, [])
    if module.startswith("mgs_") or any(d.startswith("ros-") for d in dists):
        return module
    return {"PyYAML": "python3-yaml"}.get(dists[0], "python3-" + _canon(dists[0]))


@pytest.mark.parametrize("package", PACKAGES)
def test_the_package_declares_what_it_imports(package):
    modules = imported_modules(package)
    assert modules, package
    plain, extras = _requires(package)
    pdist = md.packages_distributions()
    undeclared, not_in_xml = [], []
    for module in sorted(modules):
        if module in NOT_ON_PIP:
            assert module in _exec_depends(package), f"{package}: package.xml lacks {module}"
            continue
        if module.startswith("mgs_"):
            want = {_canon(module)}
        else:
            assert module in pdist, f"{package} imports {module}, which no installed distribution provides"
            want = {_canon(d) for d in pdist[module]}
        extra = EXTRAS.get(package, {}).get(module)
        have = extras.get(extra, set()) if extra else plain
        if not want & have:
            undeclared.append(f"{module} ({' or '.join(sorted(want))})")
        if extra is None and _rosdep_key(module) not in _exec_depends(package):
            not_in_xml.append(_rosdep_key(module))
    assert not undeclared, f"{package}'s install_requires lacks: {', '.join(undeclared)}"
    assert not not_in_xml, f"{package}'s package.xml lacks exec_depend {', '.join(not_in_xml)}"
    assert "setuptools" not in plain          # a build tool, not a run-time requirement


def test_the_pure_packages_do_not_declare_ros():
    for package in ("mgs_controller", "mgs_motor", "mgs_gearbox", "mgs_monitor"):
        assert not {"rclpy", "mgs_interfaces"} & imported_modules(package), package
        assert not {"rclpy", "mgs_interfaces"} & _exec_depends(package), package


def test_shipped_files_are_package_data_found_with_importlib_resources():
    from importlib import resources

    from mgs_twin.diagnosis.baselines import shipped_dir
    from mgs_twin.rig.config import rigs_dir
    from mgs_twin.scenario import available_scenarios, scenario_dir
    from mgs_twin.shipped import KINDS, checkout_root, shipped_path

    assert checkout_root() == ROOT                 # the tests run from the checkout (editable)
    from mgs_twin.study.api import baseline_study_file
    for kind, found in zip(KINDS, (scenario_dir(), shipped_dir(), rigs_dir(), baseline_study_file().parent)):
        assert found == shipped_path(kind) == (ROOT / "ros2_ws" / kind).resolve()
        assert Path(str(resources.files("mgs_twin.shipped") / kind)).resolve() == found
    assert {"default", "cracked", "crack_growth"} <= set(available_scenarios())
    # setup.py's package_data takes every shipped file into the wheel
    text = (ROOT / "src" / "mgs_twin" / "setup.py").read_text()
    globs = ast.literal_eval(re.search(r'package_data=(\{"mgs_twin\.shipped": \[.*?\]\})', text).group(1))
    base = ROOT / "src" / "mgs_twin" / "mgs_twin" / "shipped"
    packed = {p.resolve() for g in globs["mgs_twin.shipped"] for p in base.glob(g)}
    shipped = {p.resolve() for k in KINDS for p in (ROOT / "ros2_ws" / k).iterdir() if p.is_file()}
    assert packed == shipped
    with pytest.raises(ValueError, match="choices: scenarios, baselines, rigs, studies"):
        shipped_path("bags")


def test_no_code_locates_shipped_files_from_its_own_path():
    offenders = []
    for path in (ROOT / "src").glob("*/*/**/*.py"):
        if "/test/" in str(path) or path.parent.name == "shipped":
            continue
        text = path.read_text()
        if re.search(r"parents\[\d\]", text) and "__file__" in text:
            offenders.append(str(path.relative_to(ROOT)))
    assert not offenders, offenders


def test_only_the_public_mcap_ros2_api_is_used():
    uses = [str(p.relative_to(ROOT)) for p in (ROOT / "src").glob("*/*/**/*.py")
            if "/test/" not in str(p) and "mcap_ros2._" in p.read_text()]
    assert not uses, uses
    assert any(re.match(r"mcap-ros2-support==", line)
               for line in (ROOT / "ros2_ws" / "requirements.txt").read_text().splitlines())


def test_a_stored_schema_decodes_through_the_public_decoder():
    from mgs_twin.bag.reader import schema_decoder
    dec = schema_decoder("std_msgs/msg/Float64", "float64 data\n")
    # CDR little-endian header, then the double 2.5 at offset 4 (8-aligned in the body)
    assert dec(bytes([0, 1, 0, 0]) + struct.pack("<d", 2.5)).data == 2.5
    from mcap_ros2.decoder import McapROS2DecodeError
    with pytest.raises(McapROS2DecodeError):
        schema_decoder("std_msgs/msg/Float64", "MSG: other/Thing\nint8 x\n")


def _pins(path: Path) -> dict[str, str]:
    out = {}
    for line in path.read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            m = re.fullmatch(r"([A-Za-z0-9_.\-]+)(\[[^\]]*\])?(==([^\s;]+))?", line)
            assert m, f"{path.name}: {line!r}"
            out[_canon(m.group(1))] = m.group(4)
    return out


def test_the_constraints_file_pins_the_whole_set():
    pins = _pins(ROOT / "ros2_ws" / "constraints.txt")
    assert all(v for v in pins.values()), "every constraint is name==version"
    for req in ("requirements.txt", "requirements-test.txt"):
        for name, version in _pins(ROOT / "ros2_ws" / req).items():
            assert name in pins, f"{req}: {name} is not in constraints.txt"
            assert version in (None, pins[name]), f"{req}: {name}=={version}, constraints {pins[name]}"
    # transitive ROS wheels and the build-only packages are pinned too
    assert {"ros-rclpy", "ros-rcl", "ros-fastrtps", "ros-rosidl-generator-py", "setuptools", "wheel"} <= set(pins)
    # and this venv was made with them (scripts/setup.sh installs with -c)
    drift = [f"{n}: {md.version(n)} != {v}" for n, v in pins.items()
             if _installed(n) and md.version(n) != v]
    assert not drift, drift
    assert "-c \"$CONSTRAINTS\"" in (ROOT / "scripts" / "setup.sh").read_text()


def _installed(name: str) -> bool:
    try:
        md.version(name)
        return True
    except md.PackageNotFoundError:
        return False
