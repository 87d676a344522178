"""The shipped detectability table: the smallest crack the current-only monitor detects, by operating point.

``current_detectability.json`` among the shipped baselines (``ros2_ws/baselines/``,
package data of :mod:`mgs_twin.shipped`) is written by ``mgs detectability``
(:mod:`.detectability_map`, the full grid).  :func:`smallest_crack` reads it
at a measured operating point for one speed-loop tuning and one sensor noise
(the twin's defaults: 25 rad/s, 0.01 A): linear in load between mapped
loads, at the mapped speed within ±5 % (the map has few speeds, so no
interpolation in speed is claimed), and UNKNOWN (None with the reason)
outside the map or when the table is missing.
"""
from __future__ import annotations

import functools
import json
import math
from pathlib import Path
from typing import Optional, Tuple

from ..shipped import shipped_path

TABLE_PATH = shipped_path("baselines") / "current_detectability.json"
#: A measured speed within this fraction of a mapped speed reads that speed's row.
SPEED_TOL = 0.05


@functools.lru_cache(maxsize=4)
def _load(path: str):
    p = Path(path)
    if not p.is_file():
        return None
    return json.loads(p.read_text())


def smallest_crack(speed_rpm: float, load_nm: float, bandwidth: float = 25.0, noise_a: float = 0.01,
                   column: str = "current_min_crack", path: Optional[Path] = None
                   ) -> Tuple[Optional[float], str]:
    """(depth ratio, words) the map gives at (speed [rpm], load [N*m]) for the speed loop
    ``bandwidth`` [rad/s] and current noise ``noise_a`` [A]; (None, reason) when UNKNOWN.
    A depth of ``inf`` means: not detected up to the map's deepest crack."""
    doc = _load(str(path or TABLE_PATH))
    if doc is None:
        return None, "UNKNOWN: no detectability table (run `mgs detectability`)"
    if not (math.isfinite(speed_rpm) and math.isfinite(load_nm)):
        return None, f"UNKNOWN: operating point {speed_rpm!r} rpm, {load_nm!r} N*m is not finite"
    cells = [c for c in doc["cells"] if math.isclose(c["bandwidth"], bandwidth, rel_tol=0.01)
             and math.isclose(c["noise_a"], noise_a, rel_tol=0.01)]
    if not cells:
        return None, f"UNKNOWN: the map has no cells at a {bandwidth:g} rad/s speed loop and {noise_a:g} A noise"
    speeds = sorted({c["speed_rpm"] for c in cells})
    near = min(speeds, key=lambda s: abs(s - speed_rpm))
    top = doc["grid"]["cracks"][-1]
    if abs(near - speed_rpm) > SPEED_TOL * near:
        return None, (f"UNKNOWN: {speed_rpm:.0f} rpm is outside the detectability map's speeds "
                      f"{', '.join(f'{s:g}' for s in speeds)} rpm (±{SPEED_TOL:.0%})")
    row = sorted((c for c in cells if c["speed_rpm"] == near), key=lambda c: c["load_nm"])
    loads = [c["load_nm"] for c in row]
    if not loads[0] <= load_nm <= loads[-1]:
        return None, (f"UNKNOWN: {load_nm:.2f} N*m is outside the detectability map's loads "
                      f"{loads[0]:g}-{loads[-1]:g} N*m")
    vals = [math.inf if c[column] is None else float(c[column]) for c in row]
    j = max(i for i, l in enumerate(loads) if l <= load_nm)
    if j == len(loads) - 1 or loads[j] == load_nm:
        v = vals[j]
    else:
        w = (load_nm - loads[j]) / (loads[j + 1] - loads[j])
        v = math.inf if math.inf in (vals[j], vals[j + 1]) else vals[j] + w * (vals[j + 1] - vals[j])
    where = f"at {near:g} rpm, {load_nm:.2f} N*m, {bandwidth:g} rad/s speed loop, {noise_a:g} A current noise"
    if math.isinf(v):
        return math.inf, f"smallest detectable crack from the current alone {where}: none up to {top:g} (detectability map)"
    return v, f"smallest detectable crack from the current alone {where}: {v:.2f} (detectability map)"
