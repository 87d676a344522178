"""``mgs study plot``: an indicator against a parameter, coloured by another, as PNG.

Each steady window (``steady`` column; ``--all-windows``: every valid one) is a
small point; each run's mean over those windows a larger marker. The colour
is categorical (a legend) for a text column or one with at most 10 distinct
values, a colour bar otherwise.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Dict, List, Optional

from .design import StudyError


def _column(table, name: str, what: str) -> List:
    if name not in table.column_names:
        raise StudyError(f"{what} {name!r}: no such column; columns: {', '.join(table.column_names)}")
    return table.column(name).to_pylist()


def plot_table(table, x: str, y: str, color: Optional[str], out: Path, all_windows: bool = False,
               title: Optional[str] = None) -> Path:
    """Write the PNG ``out``; returns its path.

    Raises
    ------
    StudyError
        An unknown column (the choices named), a non-numeric x or y, or no window to plot.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    xs, ys = _column(table, x, "--x"), _column(table, y, "--y")
    cs = _column(table, color, "--color") if color else [None] * len(xs)
    keep = _column(table, "valid" if all_windows else "steady", "window flag")
    runs = _column(table, "run", "run")
    pts = []
    for xv, yv, cv, k, r in zip(xs, ys, cs, keep, runs):
        if not k or xv is None or yv is None:
            continue
        if isinstance(xv, (str, bool)) or isinstance(yv, (str, bool)):
            raise StudyError(f"--x {x!r} and --y {y!r} must be numeric columns, got {xv!r}, {yv!r}")
        if math.isfinite(float(xv)) and math.isfinite(float(yv)):
            pts.append((float(xv), float(yv), cv, r))
    if not pts:
        raise StudyError(f"no {'valid' if all_windows else 'steady'} window with both {x!r} and {y!r} "
                         f"in the table (try --all-windows)")
    unit = table.schema.field(y).metadata.get(b"unit", b"").decode() if table.schema.field(y).metadata else ""
    means: Dict = {}
    for xv, yv, cv, r in pts:
        m = means.setdefault(r, [xv, [], cv])
        m[1].append(yv)
    fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=110)
    colors = [p[2] for p in pts]
    distinct = sorted({c for c in colors if c is not None}, key=lambda c: (str(type(c)), c))
    categorical = color is not None and (any(isinstance(c, str) for c in distinct) or len(distinct) <= 10)
    if color is None:
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=6, alpha=0.35, color="C0", label="windows")
        ax.scatter([m[0] for m in means.values()], [sum(m[1]) / len(m[1]) for m in means.values()], s=40,
                   color="C0", edgecolor="k", label="run mean")
    elif categorical:
        for i, c in enumerate(distinct):
            sel = [p for p in pts if p[2] == c]
            ax.scatter([p[0] for p in sel], [p[1] for p in sel], s=6, alpha=0.35, color=f"C{i % 10}")
            ms = [m for m in means.values() if m[2] == c]
            ax.scatter([m[0] for m in ms], [sum(m[1]) / len(m[1]) for m in ms], s=40, color=f"C{i % 10}",
                       edgecolor="k", label=f"{color} = {c:g}" if isinstance(c, float) else f"{color} = {c}")
    else:
        vals = [float(c) if c is not None else math.nan for c in colors]
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=6, alpha=0.35, c=vals, cmap="viridis")
        ms = list(means.values())
        sc = ax.scatter([m[0] for m in ms], [sum(m[1]) / len(m[1]) for m in ms], s=40,
                        c=[float(m[2]) if m[2] is not None else math.nan for m in ms], cmap="viridis",
                        edgecolor="k")
        fig.colorbar(sc, ax=ax, label=color)
    ax.set_xlabel(x)
    ax.set_ylabel(f"{y} [{unit}]" if unit else y)
    ax.set_title(title or f"{y} against {x}" + (f", by {color}" if color else ""))
    ax.grid(True, alpha=0.3)
    if color is None or categorical:
        ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
