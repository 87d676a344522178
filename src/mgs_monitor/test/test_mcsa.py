"""MCSA: current sidebands f_e ± k f_r and i_q lines k f_r against their closed forms."""
import math

import numpy as np
import pytest

from mgs_monitor.mcsa import current_lines, iq_lines

NP = 3                 # pole pairs (Table 1)
RHO = 55 / 75          # gear rate in pinion orders


def record(revs=4, fs=10000.0, fr=25.0):
    t = np.arange(int(revs / fr * fs)) / fs
    return 2 * np.pi * fr * t + 0.4


def test_pinion_and_gear_rate_sidebands_in_phase_currents():
    # I (1 + m_p cos θ + m_g cos ρθ) cos(n_p θ - φ): lines at n_p ± 1 and n_p ± ρ with I·m/2.
    # fit_lines is exact for a signal made only of modelled lines: 1e-6 dB tolerance.
    th = record()
    mp, mg, amp = 0.02, 0.005, 4.0
    env = 1 + mp * np.cos(th) + mg * np.cos(RHO * th)
    i_abc = np.stack([amp * env * np.cos(NP * th - k * 2 * np.pi / 3) for k in range(3)], axis=1)
    out = current_lines(th, i_abc, NP, RHO, sidebands=3, n_revs=4)
    assert out["fe_amp"] == pytest.approx(amp, rel=1e-9)
    for side in ("lower", "upper"):
        assert out[f"sb_{side}1_db"] == pytest.approx(20 * math.log10(mp / 2), abs=1e-6)
        assert out[f"gsb_{side}1_db"] == pytest.approx(20 * math.log10(mg / 2), abs=1e-6)
        assert out[f"sb_{side}2_db"] < -200          # absent lines read (almost) nothing
    # n_p - 3 = 0 is DC: not resolvable from the mean, so not reported
    assert "sb_lower3_db" not in out and "sb_upper3_db" in out


def test_iq_lines_in_db_re_mean():
    # i_q = I_q (1 + m cos θ): the line at f_r is I_q·m -> 20 log10(m) dB re mean
    th = record()
    iq = 6.0 * (1 + 0.01 * np.cos(th) + 0.002 * np.cos(2 * RHO * th + 1.0))
    out = iq_lines(th, iq, RHO, sidebands=3, n_revs=4)
    assert out["mean"] == pytest.approx(6.0, rel=1e-6)    # whole revolutions: the mean of cos θ is ~0
    assert out["fr_db"] == pytest.approx(-40.0, abs=1e-4)
    assert out["gfr2_db"] == pytest.approx(20 * math.log10(0.002), abs=1e-3)
    zero = iq_lines(th, np.zeros_like(th), RHO, 3, 4)
    assert math.isnan(zero["fr_db"])                       # no load: undefined, never a number


def _aliased_record(rpm, fs=10000.0, revs=4):
    """A pinion angle at ``rpm`` with a 0.2 % speed ripple (the alias is no fixed order) and its times."""
    fr = rpm / 60.0
    t = np.arange(int(revs / fr * fs)) / fs
    return 2 * np.pi * fr * t + 0.004 * np.sin(2 * np.pi * 3.3 * t), t


@pytest.mark.parametrize("rpm, k, m", [(1030.0, 1, 1), (1060.0, 2, 2), (1140.0, 1, 1)])
def test_a_mesh_harmonic_aliased_by_the_speed_loop_is_fitted_apart_from_the_shaft_lines(rpm, k, m):
    # i_q carries the k-th mesh harmonic aliased by a 1 kHz speed loop, cos(k z θ - 2π m f_s t),
    # 40 dB above the i_q lines at 3 f_r and 3 f_r,gear and 0.17-0.35 orders from one of them
    # (mcsa.py, "Mesh harmonics aliased ..."; the twin at 7.3 N*m: iq.fr3_db -95 dB at 1060 rpm
    # against -120 to -128 between the aliases). Fitted alone, the Hann mainlobe takes the
    # alias in (> 20 dB error); fitted with it, the lines are exact (1e-6 dB: only modelled
    # lines), except one less than a bin (1/R = 0.25 order) away: left out
    from mgs_monitor.mcsa import aliased_mesh_lines
    th, t = _aliased_record(rpm)
    alias = 5e-4 * np.cos(k * 55 * th - 2 * np.pi * m * 1000.0 * t + 1.0)
    iq = 5.0 + 5e-6 * np.cos(3 * th + 0.3) + 5e-6 * np.cos(3 * RHO * th + 2.0) + alias
    lines = aliased_mesh_lines(th, t, 55, 1000.0, 6, 4.0)
    a = abs(min((o for o, _ in lines), key=lambda o: abs(abs(o) - abs(k * 55 - m * 1000.0 / (rpm / 60.0)))))
    alone, fitted = iq_lines(th, iq, RHO, 3, 4), iq_lines(th, iq, RHO, 3, 4, lines)
    near, sep = min((("fr3_db", abs(a - 3)), ("gfr3_db", abs(a - 3 * RHO))), key=lambda x: x[1])
    assert alone[near] > -120 + 20
    for name in ("fr3_db", "gfr3_db"):
        if name == near and sep < 0.25:
            assert name not in fitted, (a, fitted)
        else:
            assert fitted[name] == pytest.approx(-120.0, abs=1e-6), (a, name)
    # its images n_p·θ ± ψ in the phase currents: the sidebands n_p ± 3 likewise
    i_abc = np.stack([5.0 * (1 + 1e-6 * np.cos(3 * th) + alias / 5.0) * np.cos(NP * th - j * 2 * np.pi / 3)
                      for j in range(3)], axis=1)
    cur = current_lines(th, i_abc, NP, RHO, 3, 4, lines)
    if near == "fr3_db" and sep < 0.25:
        assert "sb_upper3_db" not in cur
    else:
        assert cur["sb_upper3_db"] == pytest.approx(20 * math.log10(0.5e-6), abs=1e-5)


def test_a_shaft_line_an_alias_falls_on_is_left_out_and_no_rate_fits_nothing():
    # 1111 rpm: f_m = 1018 Hz, just above f_s = 1 kHz, so the k-th mesh harmonic aliased by
    # k f_s lies at k x 0.995 orders: 0.005-0.016 from f_r, 2 f_r, 3 f_r, within half a bin:
    # those lines cannot be told apart from the aliases and are not reported (the diagnosis
    # scores the others); the gear-rate lines, 0.26 orders off, are measured: within 1 dB
    # (0.38 and 0.72 dB measured: the alias, 40 dB up and left to the 3 f_r regressor, leaks;
    # on the twin the aliases are 25-30 dB above the healthy lines)
    from mgs_monitor.mcsa import aliased_mesh_lines
    th, t = _aliased_record(1111.0)
    iq = (5.0 + 5e-6 * np.cos(RHO * th) + 5e-6 * np.cos(2 * RHO * th)
          + 5e-4 * np.cos(3 * 55 * th - 2 * np.pi * 3 * 1000.0 * t))
    lines = aliased_mesh_lines(th, t, 55, 1000.0, 6, 4.0)
    out = iq_lines(th, iq, RHO, 3, 4, lines)
    assert not {"fr_db", "fr2_db", "fr3_db"} & set(out), out
    assert out["gfr_db"] == pytest.approx(-120.0, abs=1.0) and out["gfr2_db"] == pytest.approx(-120.0, abs=1.0)
    # the rate unknown (0): nothing fitted, nothing left out
    assert aliased_mesh_lines(th, t, 55, 0.0, 6, 4.0) == []
    assert {"fr_db", "fr2_db", "fr3_db"} <= set(iq_lines(th, iq, RHO, 3, 4, []))
