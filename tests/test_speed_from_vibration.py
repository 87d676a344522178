"""A twin recording with the encoder left out: the speed from the vibration alone."""
import math

import numpy as np
import pytest

TWO_PI = 2 * math.pi


@pytest.mark.slow
def test_twin_speed_from_the_vibration_without_the_encoder_within_half_a_percent(tmp_path):
    from mgs_monitor.speed import angle_from_vibration
    from mgs_twin.bag import BagWriter, read_messages
    from mgs_twin.wire.conversions import PORTS, type_name
    from mgs_twin.lockstep.participants import build_models
    from mgs_twin.scenario import load_scenario
    from mgs_twin.lockstep.schedule import run_batch

    # off the baseline grid (1200 rpm, 4 N*m); the bag holds the vibration only (no gearbox/state)
    sc = load_scenario("default").with_overrides(duration_s=1.5, speed_rpm=1200, load_nm=4.0)
    w = BagWriter(tmp_path / "no_encoder")
    vib = PORTS["vibration"]
    w.add_topic("/mgs/" + vib.topic, type_name(vib.msg_type))
    truth = []

    def sink(port, stamp, value):
        if port == "vibration":
            w.write("/mgs/" + vib.topic, vib.encode(value, stamp), stamp)
        elif port == "drivetrain":
            truth.append((stamp, value.pinion_angle))

    run_batch(build_models(("controller", "motor", "gearbox"), sc), sc, sink=sink, keep=())
    w.close()
    frames = [vib.decode(m.data)[1] for m in read_messages(tmp_path / "no_encoder")]
    frames = [f for f in frames if f.samples.shape[1]]
    fs = frames[0].sample_rate
    ch = list(frames[0].channels).index("bearing1_y_acc")
    x = np.concatenate([f.samples[ch] for f in frames])
    t = frames[0].t0_ns * 1e-9 + np.arange(x.size) / fs
    steady = t >= 0.7                       # after the start-up ramp
    tr = angle_from_vibration(x[steady], 55)                 # pinion: 55 teeth (the twin's rig)
    ts = t[steady]
    t_true = np.array([s for s, _ in truth]) * 1e-9
    th_true = np.array([a for _, a in truth])
    # per revolution of the estimated angle: its mean speed vs the encoder's
    idx = np.flatnonzero(tr.valid)
    th = tr.theta
    b = TWO_PI * math.ceil(th[idx[0]] / TWO_PI)
    errs = []
    while b + TWO_PI <= th[idx[-1]]:
        ta, tb = np.interp([b, b + TWO_PI], th, ts)
        est = TWO_PI / (tb - ta)
        true = (np.interp(tb, t_true, th_true) - np.interp(ta, t_true, th_true)) / (tb - ta)
        errs.append(est / true - 1)
        b += TWO_PI
    print(f"{len(errs)} revolutions, largest speed error {100 * np.max(np.abs(errs)):.4f} %")
    assert len(errs) >= 5
    assert np.max(np.abs(errs)) < 0.005, errs         # the issue: within 0.5 %
    mean_true = (np.interp(ts[idx[-1]], t_true, th_true) - np.interp(ts[idx[0]], t_true, th_true)) / (
        ts[idx[-1]] - ts[idx[0]])
    assert tr.mean_speed(fs) == pytest.approx(mean_true, rel=5e-4)
