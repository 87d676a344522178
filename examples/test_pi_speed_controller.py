"""Testing my PI speed controller against the twin (the worked example of docs/testing.md).

The ``mgs_twin`` fixture comes from the plugin that installing mgs_twin
registers.  My controller replaces the twin's own; the twin's drive (PMSM +
FOC), gearbox (spur pair with a crackable pinion) and brake stay.  The run is
lock-stepped, so these numbers are the same on every run and every machine.

Run: ``pytest examples/`` (about 10 s of wall time).
"""
import numpy as np
import pytest

from mgs_twin.diagnosis.monitoring import default_monitor, feed, result_to_dict
from pi_speed_controller import PISpeedController

RPM = 2 * np.pi / 60          # [rad/s per rpm]


def settling_time(t, speed_rpm, target_rpm, band=0.01):
    """First time [s] after which |speed - target| stays within band * target."""
    outside = np.nonzero(np.abs(speed_rpm - target_rpm) > band * target_rpm)[0]
    if len(outside) == 0:
        return t[0]
    if outside[-1] == len(t) - 1:
        return np.inf
    return t[outside[-1] + 1]


def test_step_to_1000_rpm_settles_within_1_percent_in_0_6_s(mgs_twin):
    twin = mgs_twin("default", replace={"controller": PISpeedController()},
                    ports=("drivetrain", "command"), duration_s=1.0)   # 1000 rpm, 5 N*m, from rest
    d = twin.collect("drivetrain", 0.0, 1.0)
    speed = d["motor_speed"] / RPM
    t_s = settling_time(d["t"], speed, 1000.0)
    assert t_s < 0.6, f"settled at {t_s:.3f} s"
    assert speed.max() < 1000.0 * 1.02, f"overshoot to {speed.max():.1f} rpm"
    iq = twin.collect("command", 0.0, 1.0)["iq_ref"]
    assert np.abs(iq).max() <= 25.0                     # my current limit holds


def test_a_50_percent_crack_is_diagnosed_and_speed_holds(mgs_twin):
    twin = mgs_twin("default", replace={"controller": PISpeedController()}, duration_s=2.0)
    twin.run_until(1.2)
    twin.set_crack(0.5)                                  # from t = 1.2 s, exactly
    twin.run_until(2.0)
    # my controller keeps the speed in its 1 % band with the cracked pinion
    d = twin.collect("drivetrain", 1.2, 2.0)
    assert np.abs(d["motor_speed"] / RPM - 1000.0).max() < 10.0
    # the twin's condition monitor, fed what my controlled rig produced
    monitor = default_monitor()
    msgs = sorted((s, i, p, v) for i, p in enumerate(("drivetrain", "drive", "vibration"))
                  for s, v in twin.messages(p))
    for s, _, p, v in msgs:
        feed(monitor, p, s, v)
    windows = [result_to_dict(w) for w in monitor.poll() + monitor.flush()]
    healthy = [w for w in windows if 0.6 <= w["t_start_s"] and w["t_end_s"] <= 1.2]
    cracked = [w for w in windows if w["t_start_s"] >= 1.3]
    assert healthy and cracked, [(w["t_start_s"], w["t_end_s"]) for w in windows]
    ser = lambda ws: np.mean([w["indicators"]["vib.ser_mesh1"] for w in ws])   # noqa: E731
    # the mesh's sideband energy ratio rises by more than a quarter (measured: x1.46 with the
    # crack at the fillet's 30-degree section, the default crack position)
    assert ser(cracked) > 1.25 * ser(healthy), (ser(healthy), ser(cracked))
    assert cracked[-1]["levels"]["gear mesh"] in ("WARN", "ERROR"), cracked[-1]["reasons"]


@pytest.mark.parametrize("rpm", [600, 1200])
def test_set_point_change_at_run_time(mgs_twin, rpm):
    twin = mgs_twin("default", replace={"controller": PISpeedController()},
                    ports=("drivetrain",), duration_s=1.6)
    twin.run_until(0.8)
    t_change = twin.set_speed(rpm)
    d = twin.collect("drivetrain", t_change, 1.6)
    assert settling_time(d["t"], d["motor_speed"] / RPM, rpm) - t_change < 0.6
