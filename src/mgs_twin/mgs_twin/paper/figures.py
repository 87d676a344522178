"""The PNGs of ``mgs paper``: one per figure of the paper's Sections 2.5-4 (matplotlib, Agg).

Each figure shows what the paper's figure of that number shows, from the
twin's noise-free signals over the steady tail (cases.CaseSignals): time
series over the last ``revs`` pinion revolutions and the amplitude spectrum
with f_r, f_m, 2f_m (or f_e ± f_r for the current) marked.
"""
from __future__ import annotations

from pathlib import Path
from typing import Dict, Mapping

import numpy as np

from .cases import CaseSignals, amplitude_spectrum

COLORS = {0.0: "k", 0.25: "tab:blue", 0.5: "tab:orange", 0.75: "tab:red"}


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _tail(t, x, f_r, revs):
    sel = t >= t[-1] - revs / f_r
    return t[sel] - t[sel][0], x[sel]


def _save(fig, path: Path) -> Path:
    """Lay out, write (110 dpi PNG) and close ``fig``; ``path``."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return path


def fig8(k: Mapping[float, np.ndarray], z: int, out: Path) -> Path:
    """Fig. 8/9: TVMS over one pinion revolution and around the cracked tooth's mesh."""
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for d, kk in k.items():
        phi = np.arange(kk.size) * 360.0 / kk.size
        ax[0].plot(phi, kk / 1e8, color=COLORS.get(d, None), lw=0.8, label=f"crack {d:.0%}")
        ax[1].plot(phi, kk / 1e8, color=COLORS.get(d, None), lw=1.0, label=f"crack {d:.0%}")
    ax[0].set(xlabel="pinion angle [deg]", ylabel="mesh stiffness [1e8 N/m]", title="TVMS over one revolution (Fig. 9)")
    ax[1].set(xlim=(-0.5, 2.5 * 360.0 / z), xlabel="pinion angle [deg]",
              title="cracked tooth's mesh (Fig. 8)")
    ax[1].legend(fontsize=8)
    return _save(fig, out / "fig08_tvms.png")


def _series_and_spectrum(cases: Mapping[float, CaseSignals], get, fs_of, t_of, scale, unit, title, marks,
                         fmax_of, out_path: Path, revs: float = 2.0) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(10, 7))
    for d, c in sorted(cases.items(), reverse=True):    # deepest first: the healthy curve stays visible
        t, x = _tail(t_of(c), get(c), c.f_r, revs)
        ax[0].plot(t * 1e3, x * scale, color=COLORS.get(d), lw=0.7, label=f"crack {d:.0%}")
        f, a = amplitude_spectrum(get(c), fs_of(c))
        fmax = fmax_of(c)
        sel = (f > 0) & (f <= fmax)
        ax[1].semilogy(f[sel], np.maximum(a[sel] * scale, 1e-30), color=COLORS.get(d), lw=0.6, label=f"crack {d:.0%}")
    c0 = next(iter(cases.values()))
    for name, fr in marks(c0):
        if fr <= fmax_of(c0):
            ax[1].axvline(fr, color="0.6", ls=":", lw=0.8)
            ax[1].text(fr, ax[1].get_ylim()[1], name, fontsize=7, ha="center", va="bottom")
    ax[0].set(xlabel="time over the last revolutions [ms]", ylabel=unit, title=title + " (time series)")
    ax[1].set(xlabel="frequency [Hz]", ylabel=f"amplitude [{unit}]", title=title + " (spectrum)")
    ax[0].legend(fontsize=8, loc="upper right")
    return _save(fig, out_path)


def _mesh_marks(c: CaseSignals):
    return [("f_r", c.f_r), ("f_m", c.f_m), ("2f_m", 2 * c.f_m)]


def depth_figures(cases: Mapping[float, CaseSignals], out: Path) -> Dict[str, Path]:
    """Figs. 13-17 from the depth cases (depth -> signals)."""
    f = {}
    f["fig13"] = _series_and_spectrum(cases, lambda c: c.y_p, lambda c: c.fs_vib, lambda c: c.t_vib, 1e6, "µm",
                                      "Fig. 13: gear-centre displacement y_p", _mesh_marks,
                                      lambda c: 2.5 * c.f_m, out / "fig13_gear_centre_yp.png")
    f["fig14"] = _series_and_spectrum(cases, lambda c: c.dte, lambda c: c.fs_vib, lambda c: c.t_vib, 1e6, "µm",
                                      "Fig. 14: dynamic transmission error", _mesh_marks,
                                      lambda c: 2.5 * c.f_m, out / "fig14_dte.png")
    f["fig15"] = _series_and_spectrum(cases, lambda c: c.speed * 60 / (2 * np.pi), lambda c: c.fs_state,
                                      lambda c: c.t_state, 1.0, "rpm", "Fig. 15: motor speed (1 ms means)",
                                      lambda c: [("f_r", c.f_r), ("2f_r", 2 * c.f_r)],
                                      lambda c: c.fs_state / 2, out / "fig15_motor_speed.png", revs=4)
    f["fig16"] = _series_and_spectrum(cases, lambda c: c.torque, lambda c: c.fs_drive, lambda c: c.t_drive, 1.0,
                                      "N*m", "Fig. 16: motor torque T_e",
                                      lambda c: [("f_r", c.f_r), ("2f_r", 2 * c.f_r)],
                                      lambda c: 20 * c.f_r, out / "fig16_motor_torque.png", revs=4)
    f["fig17"] = _series_and_spectrum(cases, lambda c: c.i_a, lambda c: c.fs_drive, lambda c: c.t_drive, 1.0, "A",
                                      "Fig. 17: phase current i_a",
                                      lambda c: [("f_e-f_r", c.f_e - c.f_r), ("f_e", c.f_e), ("f_e+f_r", c.f_e + c.f_r)],
                                      lambda c: 3 * c.f_e, out / "fig17_motor_current.png", revs=4)
    return f


def pi_smc_figure(cases: Mapping[str, Mapping[float, CaseSignals]], out: Path) -> Path:
    """PI against SMC: motor speed over the steady tail, healthy and 50 % crack, and its spectrum."""
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(10, 7))
    styles = {"pi": "-", "smc": "--"}
    for kind, by_depth in cases.items():
        for d, c in by_depth.items():
            t, x = _tail(c.t_state, c.speed * 60 / (2 * np.pi), c.f_r, 4)
            ax[0].plot(t * 1e3, x, ls=styles[kind], color=COLORS.get(d), lw=0.8, label=f"{kind.upper()}, crack {d:.0%}")
            f, a = amplitude_spectrum(c.speed * 60 / (2 * np.pi), c.fs_state)
            sel = (f > 0) & (f <= 200)
            ax[1].semilogy(f[sel], np.maximum(a[sel], 1e-30), ls=styles[kind], color=COLORS.get(d), lw=0.7,
                           label=f"{kind.upper()}, crack {d:.0%}")
    ax[0].set(xlabel="time over the last 4 revolutions [ms]", ylabel="rpm", title="motor speed, PI against SMC")
    ax[1].set(xlabel="frequency [Hz]", ylabel="amplitude [rpm]", title="motor speed spectrum")
    ax[0].legend(fontsize=8)
    return _save(fig, out / "pi_vs_smc_speed.png")
