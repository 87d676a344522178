"""ROS-native configuration (mgs_twin/rosparams): --ros-args on the mgs command line,
rcl parameter files with /** and node names, refusals that name the parameter, and the
models' parameters declared read-only on the twin's nodes."""
import pytest

from mgs_twin.config import ParameterError
from mgs_twin.rosparams import RosArgsError, split_ros_args
from mgs_twin.rosparams.files import load_rcl_file, overrides_from_ros_args
from mgs_twin.scenario import load_scenario

SC = load_scenario("default")


def test_ros_args_are_split_off_and_parsed(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters: {}\n")
    rest, ros = split_ros_args(["run", "default", "--ros-args", "-p", "controller:iq_max:=20.0", "-p",
                                "use_sim_time:=true", "--params-file", str(f), "-r", "/clock:=/other_clock",
                                "-r", "__ns:=/twin2", "--", "--duration", "0.1"])
    assert rest == ["run", "default", "--duration", "0.1"]
    assert ros.params == [("controller", "iq_max", 20.0), (None, "use_sim_time", True)]
    assert ros.params_files == [f] and ros.namespace == "/twin2"
    assert ros.remaps == [(None, "/clock", "/other_clock")]
    assert ros.rcl_args() == ["mgs", "--ros-args", "-r", "/clock:=/other_clock"]


@pytest.mark.parametrize("argv, pattern", [
    (["--ros-args", "-x"], r"'-x' is not an argument the twin takes"),
    (["--ros-args", "-p"], r"-p: a value is missing"),
    (["--ros-args", "-p", "iq_max=3"], r"expected \[NODE:\]NAME:=VALUE"),
    (["--ros-args", "--params-file", "/nonexistent.yaml"], r"no such file"),
    (["--ros-args", "-r", "__ns:=relative"], r"a namespace is absolute"),
])
def test_bad_ros_args_are_refused_naming_them(argv, pattern):
    with pytest.raises(RosArgsError, match=pattern):
        split_ros_args(argv)


def test_an_rcl_file_with_wildcard_and_qualified_names(tmp_path):
    f = tmp_path / "params.yaml"
    f.write_text("/**:\n  ros__parameters:\n    iq_max: 20.0\n"
                 "/mgs/gearbox:\n  ros__parameters:\n    mesh.half_backlash: 8.0e-5\n"
                 "motor:\n  ros__parameters:\n    motor:\n      v_dc: 540.0\n")
    ov = load_rcl_file(f, SC)
    assert ov["controller"] == {"iq_max": 20.0}
    assert ov["gearbox"]["mesh"] == {"half_backlash": 8.0e-5}
    assert ov["motor"]["motor"] == {"v_dc": 540.0}
    _, ros = split_ros_args(["--ros-args", "--params-file", str(f), "-p", "gearbox:bearing1.clearance:=3.0e-5"])
    ov = overrides_from_ros_args(ros, SC)
    assert ov["gearbox"]["bearing1"] == {"clearance": 3.0e-5}


@pytest.mark.parametrize("text, pattern", [
    ("/mgs/brake:\n  ros__parameters: {x: 1}\n", r"unknown node '/mgs/brake'"),
    ("/**:\n  ros__parameters: {no_such_gain: 1.0}\n", r"unknown parameter 'no_such_gain' for any of the twin's nodes"),
    ("controller:\n  ros__parameters: {nope: 1.0}\n", r"controller\.nope: unknown field; fields of SpeedLoopParams"),
    ("controller:\n  ros__parameters: {iq_max: fast}\n", r"iq_max: must be a number"),
    ("controller:\n  ros__parameters: {iq_max: -5.0}\n", r"iq_max"),
])
def test_a_bad_parameter_is_refused_naming_it(tmp_path, text, pattern):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    _, ros = split_ros_args(["--ros-args", "--params-file", str(f)])
    with pytest.raises(ParameterError, match=pattern) as err:
        overrides_from_ros_args(ros, SC)
    assert "bad.yaml" in str(err.value)


def test_mgs_run_refuses_bad_ros_args_before_anything_runs(capsys):
    from mgs_twin.cli import main
    assert main(["run", "--duration", "0.01", "--no-bag", "--ros-args", "-p", "gearbox:mesh.nothing:=1.0"]) == 2
    assert "--ros-args -p: gearbox.mesh.nothing: unknown field; fields of" in capsys.readouterr().err
    assert main(["bag", "info", "nowhere", "--ros-args", "-q"]) == 2
    assert "'-q' is not an argument the twin takes" in capsys.readouterr().err


def test_mgs_live_refuses_bad_ros_args_before_waiting_for_the_rig(capsys):
    # no rig runs here: had it waited for one, the error would be that the rig is not there
    from mgs_twin.cli import main
    assert main(["live", "--duration", "1", "--no-bag", "--ros-args", "-p", "gearbox:mesh.nothing:=1.0"]) == 2
    assert "--ros-args -p: gearbox.mesh.nothing: unknown field; fields of" in capsys.readouterr().err
    assert main(["live", "--duration", "1", "--no-bag", "--ros-args", "-r", "__ns:=/elsewhere"]) == 2
    assert "mgs live keeps the twin in /mgs" in capsys.readouterr().err


@pytest.mark.ros
def test_mgs_run_applies_ros_args_and_the_nodes_declare_their_parameters(tmp_path, capsys):
    import os
    import subprocess
    import sys
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "log"))
    r = subprocess.run([sys.executable, "-m", "mgs_twin.cli", "run", "--duration", "0.05", "--no-bag",
                        "--ros-args", "-p", "controller:iq_max:=12.5", "-r", "/diagnostics:=/mgs_diag"],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "run completed" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    import rclpy
    from mgs_twin.lockstep.protocol import ParticipantNode
    from mgs_twin.lockstep.participants import build_models
    from mgs_twin.lockstep.schedule import OperatingSchedule, ParticipantCore
    (m,) = build_models(["controller"], SC, parameters={"controller": {"iq_max": 12.5}})
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = ParticipantNode(ParticipantCore(m, ("drivetrain",), OperatingSchedule(SC), SC.step_ns, SC.duration_ns),
                               {}, context=ctx)
        assert node.get_parameter("iq_max").value == 12.5
        d = node.describe_parameter("iq_max")
        assert d.read_only and "[A]" in d.description
        (res,) = node.set_parameters([rclpy.parameter.Parameter("iq_max", value=3.0)])
        assert not res.successful and "read-only" in res.reason
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


@pytest.mark.ros
def test_mgs_run_keeps_discovery_on_this_host_unless_asked(tmp_path):
    import os
    import subprocess
    import sys
    code = ("import os, sys; from mgs_twin import cli, api\n"
            "api.run_twin = lambda *a, **k: (print('RANGE', os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']), "
            "sys.exit(0))\n"
            "cli.main(sys.argv[1:])\n")
    env = {k: v for k, v in os.environ.items() if k != "ROS_AUTOMATIC_DISCOVERY_RANGE"}
    out = [subprocess.run([sys.executable, "-c", code, "run", "--no-bag", *extra], env=env, capture_output=True,
                          text=True, timeout=120).stdout for extra in ([], ["--discovery", "subnet"])]
    assert "RANGE LOCALHOST" in out[0] and "RANGE SUBNET" in out[1], out


@pytest.mark.ros
def test_mgs_run_puts_the_twin_under_the_namespace_given_by_ns(tmp_path):
    """``--ros-args -r __ns:=/twin_b``: every twin topic under /twin_b (the bag says so), /clock and
    /diagnostics absolute; --topics names the namespace's topics."""
    from mgs_twin.bag import info
    from mgs_twin.cli import main
    bag = tmp_path / "bag"
    assert main(["run", "--duration", "0.05", "--bag", str(bag), "--exclude-topics", "/twin_b/gearbox/vibration",
                 "--ros-args", "-r", "__ns:=/twin_b"]) == 0
    topics = set(info(bag).topics)
    assert {"/twin_b/controller/command", "/twin_b/motor/state", "/twin_b/gearbox/state", "/clock"} <= topics
    assert not [t for t in topics if t.startswith("/mgs/")] and "/twin_b/gearbox/vibration" not in topics, topics
    assert info(bag).topics["/twin_b/gearbox/state"].message_count == 51


@pytest.mark.ros
def test_mgs_run_records_a_remapped_topic_under_its_remapped_name(tmp_path):
    """``--ros-args -r /mgs/gearbox/state:=/rig/state``: the bag names the topic as it was on the wire."""
    from mgs_twin.bag import info
    from mgs_twin.cli import main
    bag = tmp_path / "bag"
    assert main(["run", "--duration", "0.05", "--bag", str(bag),
                 "--ros-args", "-r", "/mgs/gearbox/state:=/rig/state", "-r", "/clock:=/rig/clock"]) == 0
    topics = info(bag).topics
    assert topics["/rig/state"].message_count == 51, sorted(topics)
    assert "/mgs/gearbox/state" not in topics and "/clock" not in topics and "/rig/clock" in topics, sorted(topics)
    assert topics["/mgs/controller/command"].message_count == 51
