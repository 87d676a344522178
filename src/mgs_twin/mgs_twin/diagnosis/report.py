"""The report figure of a run or a bag (matplotlib, PNG), as the paper's Figs. 11-17 show it:
spectra of the bearing-housing acceleration, the DTE and a phase current with
f_r, the mesh harmonics and the sidebands marked, and the indicators over time.

The tooth count, the pole pairs and the channel come from the monitor's
parameters (``MonitorParams``, which follow the rig description,
``RigConfig.monitor_params``); sample rates from the messages.  A rig bag's
figure (:func:`write_rig_figure`) is drawn in the order domain of its
reference shaft, with the described stages' mesh harmonics and the
described shafts' sideband families marked.
"""
from __future__ import annotations

from pathlib import Path
from typing import List

import numpy as np


def _spectrum(x: np.ndarray, fs: float):
    x = np.asarray(x, dtype=float) - np.mean(x)
    w = np.hanning(x.size)
    X = np.abs(np.fft.rfft(x * w)) * 2.0 / np.sum(w)
    return np.fft.rfftfreq(x.size, 1.0 / fs), X


def write_figure(bag_dir: Path, results: List, out_png: Path, last_s: float = 1.0, params=None) -> None:
    """The twin bag's figure; ``params``: MonitorParams (default: the twin's own rig)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mgs_twin.bag import read_messages
    from mgs_twin.diagnosis.monitoring import twin_monitor_params
    from mgs_twin.wire.conversions import PORTS
    p = params if params is not None else twin_monitor_params()

    # spectra over the steady tail only: from the start of the last run of non-transient
    # windows (a start-up ramp smears every line), at most last_s seconds
    t_from = 0
    for r in results:
        if r.valid and any(v.startswith("transient") for v in r.diagnosis.reasons.values()):
            t_from = r.t_end_ns
    vib, cur, speeds, speed_t = [], [], [], []
    fs_v = fs_c = None
    channels = None
    for m in read_messages(bag_dir):
        if m.topic.endswith("/gearbox/vibration"):
            _, v = PORTS["vibration"].decode(m.data)
            if v.t0_ns >= t_from:
                vib.append(v.samples)
            fs_v, channels = v.sample_rate, v.channels
        elif m.topic.endswith("/motor/state"):
            _, d = PORTS["drive"].decode(m.data)
            if d.t0_ns >= t_from:
                cur.append(d.i_a)
            fs_c = 1e9 / d.sample_period_ns
        elif m.topic.endswith("/gearbox/state"):
            st, s = PORTS["drivetrain"].decode(m.data)
            if st >= t_from:
                speeds.append(s.pinion_speed)
                speed_t.append(st)
    fig, axes = plt.subplots(2, 2, figsize=(13, 8))
    tail = [w for w, t in zip(speeds, speed_t) if t >= speed_t[-1] - last_s * 1e9] if speeds else []
    f_r = float(np.mean(tail)) / (2 * np.pi) if tail else 0.0
    f_m = p.z_pinion * f_r
    if vib:
        V = np.concatenate(vib, axis=1)
        n = min(V.shape[1], int(last_s * fs_v))
        for ax, name, title in ((axes[0, 0], p.vibration_channel, f"{p.vibration_channel} [{p.vibration_unit}]"),
                                (axes[0, 1], "dte", "dynamic transmission error")):
            if name in channels:
                f, X = _spectrum(V[channels.index(name), -n:], fs_v)
                ax.semilogy(f, X + 1e-30, lw=0.6)
                ax.set_xlim(0, 4 * f_m if f_m else fs_v / 2)
                ax.set_xlabel("frequency [Hz]")
                for k in (1, 2, 3):
                    ax.axvline(k * f_m, color="r", ls="--", lw=0.7)
                    for j in (1, 2, 3):      # pinion-rate sidebands k f_m ± j f_r (Figs. 11-14)
                        for sgn in (-1, 1):
                            ax.axvline(k * f_m + sgn * j * f_r, color="orange", ls=":", lw=0.5)
                ax.axvline(f_r, color="g", ls=":", lw=0.9)
                ax.set_title(f"{title}: last {n / fs_v:.2f} s (steady)\n"
                             f"f_r green, k f_m red, k f_m ± j f_r orange", fontsize=9)
    if cur:
        I = np.concatenate(cur)
        n = min(I.size, int(last_s * fs_c))
        f, X = _spectrum(I[-n:], fs_c)
        ax = axes[1, 0]
        f_e = p.pole_pairs * f_r
        ax.semilogy(f, X + 1e-30, lw=0.6)
        ax.set_xlim(0, max(10 * f_e, 1.0))
        ax.axvline(f_e, color="r", ls="--", lw=0.7)
        for k in (1, 2, 3):
            for sgn in (-1, 1):
                ax.axvline(f_e + sgn * k * f_r, color="g", ls=":", lw=0.7)
        ax.set_title("phase current i_a: f_e (red) and f_e ± k f_r (green)")
        ax.set_xlabel("frequency [Hz]")
    ax = axes[1, 1]
    if results:
        t = [r.t_end_ns * 1e-9 for r in results]
        for name in ("vib.fm4", "vib.na4", "vib.kurtosis", "vib.ser_mesh1"):
            vals = [r.indicators.get(name, np.nan) for r in results]
            ax.plot(t, vals, marker="o", ms=3, label=name)
        ax.legend()
        ax.set_xlabel("simulated time [s]")
        levels = results[-1].diagnosis.levels
        ax.set_title("indicators; last diagnosis: " + ", ".join(f"{k} {v}" for k, v in levels.items()),
                     fontsize=9)
    fig.suptitle(f"MGS Twin report: {Path(bag_dir).name} (f_r = {f_r:.2f} Hz, f_m = {f_m:.1f} Hz)")
    fig.tight_layout()
    fig.savefig(out_png, dpi=90)
    plt.close(fig)


def write_rig_figure(rec, rig, channel: str, track, verdicts, out_png: Path) -> None:
    """A rig bag's figure: the order spectrum of ``channel`` on the reference shaft's
    angle (the whole record), the described meshes' harmonics (red) and the shafts'
    sideband families (orange), and the largest fault-evidence score per window
    with its WARN limit."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mgs_monitor.signals import resample_to_angle

    x = rec.channel(channel)
    th = track.theta
    ok = np.flatnonzero(track.valid)
    b0 = 2 * np.pi * np.ceil(th[ok[0] + 4] / (2 * np.pi))
    R = int((th[ok[-1] - 4] - b0) // (2 * np.pi))
    fig, axes = plt.subplots(2, 1, figsize=(13, 8))
    meshes = rig.gearbox.mesh_orders()
    shafts = rig.gearbox.shaft_orders()
    if R >= 1:
        xa = resample_to_angle(th, x, b0, R, 512)
        o = np.arange(xa.size // 2 + 1) / R
        a = 2 * np.abs(np.fft.rfft(xa - xa.mean())) / xa.size
        ax = axes[0]
        top = 3.5 * max(meshes.values()) if meshes else 100.0
        sel = (o > 0) & (o <= min(top, o[-1]))
        for name, z in meshes.items():
            for h in (1, 2, 3):
                ax.axvline(h * z, color="r", ls="--", lw=0.6, alpha=0.5, zorder=1)
                for so in shafts.values():
                    for k in (1, 2, 3):
                        for sgn in (-1, 1):
                            ax.axvline(h * z + sgn * k * so, color="orange", ls=":", lw=0.5, alpha=0.6, zorder=1)
        ax.semilogy(o[sel], a[sel], lw=0.5, zorder=2)
        ax.set_xlim(0, min(top, o[-1]))
        ax.set_ylim(np.percentile(a[sel], 1), 2 * a[sel].max())
        ax.set_xlabel(f"order [1/rev of shaft {rig.gearbox.reference_shaft}]")
        ax.set_title(f"{rec.bag}, channel {channel} [{rec.units[rec.channels.index(channel)]}]: order spectrum "
                     f"over {R} revolutions; mesh harmonics red, shaft sidebands orange\n{track.note}", fontsize=8)
    ax = axes[1]
    if verdicts:
        t = [0.5 * (v.t_start_s + v.t_end_s) for v in verdicts]
        ax.plot(t, [v.score for v in verdicts], marker="o", ms=3, label="largest fault-evidence score [σ]")
        ax.plot(t, [v.limit_warn for v in verdicts], color="orange", label="WARN limit (Šidák)")
        ax.set_xlabel(f"time [s] at {rec.fs:g} Hz")
        ax.legend(fontsize=8)
        n = len(verdicts)
        flagged = sum(v.level in ("WARN", "ERROR") for v in verdicts)
        ax.set_title(f"gear mesh: {flagged} of {n} windows WARN/ERROR", fontsize=9)
    fig.tight_layout()
    fig.savefig(out_png, dpi=90)
    plt.close(fig)
