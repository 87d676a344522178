"""``mgs rerun`` applies the model parameters a run was given (``--params``).

A run of the full twin over ROS (``mgs run --params FILE``, 0.3 s simulated) stores
its overrides in the bag's ``mgs_twin`` metadata (``parameter_overrides``); the
re-run in the batch runner must build its models with them and reproduce the
recording byte for byte.  The same bag with the overrides removed from its
metadata must re-run as DIFFERENT: the overrides change the physics, so the
first assertion cannot pass by ignoring them.
"""
from __future__ import annotations

import warnings

import pytest
import yaml

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)   # lark's sre_parse, via rosidl
    import rosidl_generator_py  # noqa: F401

from mgs_twin import cli
from mgs_twin.bag import BagWriter, info, read_messages

pytestmark = pytest.mark.ros

PARAMS = """\
controller:
  ros__parameters:
    iq_max: 20.0
gearbox:
  ros__parameters:
    mesh:
      half_backlash: 8.0e-5
"""


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """A bag of ``mgs run --params`` (0.3 s, 1500 rpm) in a private domain."""
    from mgs_twin.lockstep.domain import private_domain

    root = tmp_path_factory.mktemp("rerun_params")
    params = root / "params.yaml"
    params.write_text(PARAMS)
    bag_dir = root / "run"
    with private_domain() as d:
        rc = cli.main(["run", "--duration", "0.3", "--speed", "1500", "--params", str(params),
                       "--bag", str(bag_dir), "--domain", str(d)])
    assert rc == 0
    return bag_dir


def test_a_run_with_a_params_file_reruns_identical(bag, capsys):
    stored = yaml.safe_load(info(bag).mgs_twin["parameter_overrides"])
    assert stored == {"controller": {"iq_max": 20.0}, "gearbox": {"mesh": {"half_backlash": 8.0e-5}}}
    capsys.readouterr()
    assert cli.main(["rerun", str(bag)]) == 0
    out = capsys.readouterr().out
    assert ("parameters: the stored overrides applied: controller.iq_max=20.0, "
            "gearbox.mesh.half_backlash=8e-05") in out
    assert "result: IDENTICAL" in out


def _copy_with_overrides(bag, out_bag, overrides_text: str, messages: bool = True):
    """A copy of ``bag`` whose stored ``parameter_overrides`` are ``overrides_text``."""
    bi = info(bag)
    w = BagWriter(out_bag)
    for t in bi.topics.values():
        w.add_topic(t.name, t.type, t.qos)
    w.write_metadata("mgs_twin", {**bi.mgs_twin, "parameter_overrides": overrides_text})
    for m in read_messages(bag) if messages else ():
        w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns)
    w.close()
    return out_bag


def test_the_same_bag_without_its_overrides_reruns_different(bag, tmp_path, capsys):
    out_bag = _copy_with_overrides(bag, tmp_path / "no_overrides", "{}\n")
    capsys.readouterr()
    assert cli.main(["rerun", str(out_bag)]) == 1
    out = capsys.readouterr().out
    assert "parameters: the models' defaults (no overrides stored)" in out
    assert "result: DIFFERENT" in out


def test_stored_overrides_that_are_not_a_mapping_are_refused_naming_the_field(bag, tmp_path, capsys):
    out_bag = _copy_with_overrides(bag, tmp_path / "bad_overrides", "- 1\n- 2\n", messages=False)
    assert cli.main(["rerun", str(out_bag)]) == 2
    err = capsys.readouterr().err
    assert "parameter_overrides" in err and str(out_bag) in err and "Traceback" not in err
