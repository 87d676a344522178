"""Healthy baselines and the crack-severity calibration (pure, no ROS).

* :class:`Baseline` — indicator mean and spread at one operating point, from
  samples (a baseline recording, or the first windows when asked).
* :class:`BaselineTable` — means and spreads on a speed × load grid,
  bilinearly interpolated (clamped at the grid edges).  Stored as a small
  JSON file (:meth:`BaselineTable.save` / :func:`load_baseline_table`)::

    {"format": "mgs_monitor.baseline_table/1",
     "speeds": [...],            # motor speed reference [rad/s], increasing
     "loads": [...],             # brake torque [N*m], increasing
     "units": {"vib.rms": "m/s^2", ...},
     "rig": {"name": "mgs_twin", "gear_stages": [[55, 75]]},   # optional: where it was made
     "speed_scale": "log",       # optional: interpolate in log speed (default "linear")
     "indicators": {"vib.rms": {"mean": [[...]], "std": [[...]],
                                "n": [[...]]}, ...}}   # [speed][load]

* :class:`RelativeCrackCalibration` — an indicator's change against the
  healthy mean at the same operating point → crack depth ratio, from crack
  ladders at several operating points (interpolated between them).
* :class:`CrackCalibration` — indicator value → crack depth ratio, a
  monotone piecewise-cubic (PCHIP, Fritsch & Carlson, SIAM J. Numer. Anal.
  17 (1980) 238-246) through the depth-averaged samples after the
  pool-adjacent-violators isotonic fit (Barlow et al., *Statistical
  Inference under Order Restrictions*, 1972).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Dict, Iterable, Mapping, Optional, Sequence, Tuple

import numpy as np

__all__ = ["Baseline", "BaselineTable", "load_baseline_table", "CrackCalibration", "RelativeCrackCalibration"]

FORMAT = "mgs_monitor.baseline_table/1"
CAL_FORMAT = "mgs_monitor.crack_calibration/1"
REL_CAL_FORMAT = "mgs_monitor.relative_crack_calibration/1"
SPEED_SCALES = ("linear", "log")


def _finite(v: float) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


@dataclass(frozen=True)
class Baseline:
    """Healthy indicator statistics at one operating point.

    Attributes
    ----------
    mean, std : indicator name -> value [indicator unit] (std: sample
        standard deviation, ddof = 1; 0 for a single sample).
    n : indicator name -> number of samples [1].
    speed, load : the operating point [rad/s], [N*m] (NaN if unknown).
    """

    mean: Dict[str, float]
    std: Dict[str, float]
    n: Dict[str, int]
    speed: float = float("nan")
    load: float = float("nan")

    @classmethod
    def from_samples(cls, samples: Iterable[Mapping[str, float]], speed: float = float("nan"),
                     load: float = float("nan"), exclude_prefixes: Tuple[str, ...] = ("op.",)
                     ) -> "Baseline":
        """Mean and spread of each indicator over the samples (one dict per window).

        ``samples`` may be ``WindowResult.indicators`` dicts as they come:
        names starting with ``exclude_prefixes`` (the informational "op.*")
        and non-finite values are ignored; an indicator with no finite value
        is left out.  Raises ValueError when no sample is given.
        """
        cols: Dict[str, list] = {}
        count = 0
        for s in samples:
            count += 1
            for k, v in s.items():
                if _finite(v) and not k.startswith(exclude_prefixes):
                    cols.setdefault(k, []).append(float(v))
        if count == 0:
            raise ValueError("Baseline.from_samples: samples is empty (need >= 1 window)")
        mean, std, n = {}, {}, {}
        for k, vals in cols.items():
            a = np.asarray(vals)
            mean[k] = float(a.mean())
            std[k] = float(a.std(ddof=1)) if a.size > 1 else 0.0
            n[k] = int(a.size)
        return cls(mean=mean, std=std, n=n, speed=float(speed), load=float(load))


class BaselineTable:
    """Indicator mean and spread on a speed × load grid (bilinear, clamped).

    Parameters
    ----------
    speeds : (S,) increasing motor speeds [rad/s]; loads : (L,) increasing
    brake torques [N*m]; mean, std : name -> (S, L) arrays [indicator unit];
    n : name -> (S, L) sample counts; units : name -> unit string.
    speed_scale : "linear" (default) or "log": interpolate (and measure cells) in
        speed or in log speed (speeds > 0); on a geometric speed grid "log" makes
        every cell the same width, as the indicators' dependence on speed (orders,
        resonances crossed by the mesh harmonics) is closer to uniform in log speed.
    A single speed or load (S = 1 or L = 1) is allowed: that axis is constant.
    """

    def __init__(self, speeds: Sequence[float], loads: Sequence[float],
                 mean: Mapping[str, np.ndarray], std: Mapping[str, np.ndarray],
                 n: Optional[Mapping[str, np.ndarray]] = None,
                 units: Optional[Mapping[str, str]] = None, speed_scale: str = "linear") -> None:
        if speed_scale not in SPEED_SCALES:
            raise ValueError(f"BaselineTable speed_scale = {speed_scale!r}: must be one of {SPEED_SCALES}")
        self.speed_scale = speed_scale
        self.speeds = np.asarray(speeds, dtype=float)
        self.loads = np.asarray(loads, dtype=float)
        for nm, ax in (("speeds", self.speeds), ("loads", self.loads)):
            if ax.ndim != 1 or ax.size < 1 or not np.all(np.isfinite(ax)) or np.any(np.diff(ax) <= 0):
                raise ValueError(f"BaselineTable.{nm} = {ax.tolist()}: must be finite, "
                                 f"strictly increasing, at least one value")
        if speed_scale == "log" and self.speeds[0] <= 0:
            raise ValueError(f"BaselineTable.speeds = {self.speeds.tolist()}: must be > 0 with speed_scale 'log'")
        self._sx = np.log(self.speeds) if speed_scale == "log" else self.speeds
        shape = (self.speeds.size, self.loads.size)
        self.mean: Dict[str, np.ndarray] = {}
        self.std: Dict[str, np.ndarray] = {}
        self.n: Dict[str, np.ndarray] = {}
        for k in mean:
            m = np.asarray(mean[k], dtype=float).reshape(shape)
            s = np.asarray(std[k], dtype=float).reshape(shape)
            if np.any(s < 0):
                raise ValueError(f"BaselineTable std of {k} = {s.tolist()}: must be >= 0")
            self.mean[k], self.std[k] = m, s
            self.n[k] = (np.asarray(n[k], dtype=int).reshape(shape) if n and k in n
                         else np.ones(shape, dtype=int))
        self.units = dict(units or {})
        self._roughness: Optional[Dict[str, Tuple[float, float]]] = None
        #: the rig the table was made on, e.g. {"name": "mgs_twin", "gear_stages": [[55, 75]]}
        #: (teeth in, out per stage); {} when not recorded
        self.rig: Dict = {}

    @property
    def indicators(self) -> Tuple[str, ...]:
        return tuple(self.mean)

    @classmethod
    def from_samples(cls, samples: Mapping[Tuple[float, float], Iterable[Mapping[str, float]]],
                     units: Optional[Mapping[str, str]] = None, speed_scale: str = "linear") -> "BaselineTable":
        """Build the table from indicator samples per operating point.

        samples : {(speed [rad/s], load [N*m]): [indicator dict per window, ...]}.
        The operating points must form a full grid (every speed with every
        load), else ValueError naming the missing point.  An indicator
        missing at some grid point is left out of the table.
        """
        if not samples:
            raise ValueError("BaselineTable.from_samples: no operating points given")
        speeds = sorted({float(k[0]) for k in samples})
        loads = sorted({float(k[1]) for k in samples})
        base = {(float(k[0]), float(k[1])): Baseline.from_samples(v, k[0], k[1])
                for k, v in samples.items()}
        for s in speeds:
            for l in loads:
                if (s, l) not in base:
                    raise ValueError(f"BaselineTable.from_samples: operating point (speed {s} rad/s, "
                                     f"load {l} N*m) missing; the points must form a full grid")
        names = set.intersection(*(set(b.mean) for b in base.values()))
        shape = (len(speeds), len(loads))
        mean, std, n = {}, {}, {}
        for k in sorted(names):
            mean[k] = np.empty(shape)
            std[k] = np.empty(shape)
            n[k] = np.empty(shape, dtype=int)
            for i, s in enumerate(speeds):
                for j, l in enumerate(loads):
                    b = base[(s, l)]
                    mean[k][i, j], std[k][i, j], n[k][i, j] = b.mean[k], b.std[k], b.n[k]
        return cls(speeds, loads, mean, std, n, units, speed_scale)

    @classmethod
    def single(cls, baseline: Baseline, units: Optional[Mapping[str, str]] = None) -> "BaselineTable":
        """A one-point table from a :class:`Baseline` (e.g. a baseline recording)."""
        sp = 0.0 if math.isnan(baseline.speed) else baseline.speed
        ld = 0.0 if math.isnan(baseline.load) else baseline.load
        return cls([sp], [ld], {k: [[v]] for k, v in baseline.mean.items()},
                   {k: [[baseline.std[k]]] for k in baseline.mean},
                   {k: [[baseline.n[k]]] for k in baseline.mean}, units)

    #: A point within this fraction of an axis' span beyond its end is inside the table
    #: (round-off, and the measured operating point's scatter about a grid value: the
    #: speed loop holds a window-mean speed within 0.05 % of the reference).
    EDGE_TOLERANCE = 0.01

    @classmethod
    def _weights(cls, ax: np.ndarray, x: float) -> Tuple[int, int, float, bool]:
        if ax.size == 1:
            return 0, 0, 0.0, False
        tol = cls.EDGE_TOLERANCE * (ax[-1] - ax[0])
        outside = x < ax[0] - tol or x > ax[-1] + tol
        xc = min(max(x, ax[0]), ax[-1])
        i = int(min(np.searchsorted(ax, xc, side="right") - 1, ax.size - 2))
        w = (xc - ax[i]) / (ax[i + 1] - ax[i])
        return i, i + 1, float(w), outside

    def _speed_weights(self, speed: float) -> Tuple[int, int, float, bool]:
        """:meth:`_weights` on the speed axis, in log speed with ``speed_scale`` "log"."""
        if self.speed_scale == "log":
            return self._weights(self._sx, math.log(speed) if speed > 0 else -math.inf)
        return self._weights(self.speeds, speed)

    def lookup(self, speed: float, load: float) -> Tuple[Dict[str, Tuple[float, float]], bool]:
        """Interpolated (mean, std) per indicator at (speed [rad/s], load [N*m]).

        Bilinear in speed (log speed with ``speed_scale`` "log") and load;
        outside the grid the nearest edge value is used, and the second
        return value is True when the point lies beyond an edge by more than
        ``EDGE_TOLERANCE`` of that axis' span.
        """
        i0, i1, wi, out_s = self._speed_weights(speed)
        j0, j1, wj, out_l = self._weights(self.loads, load)
        res = {}
        for k in self.mean:
            vals = []
            for arr in (self.mean[k], self.std[k]):
                v = ((1 - wi) * ((1 - wj) * arr[i0, j0] + wj * arr[i0, j1])
                     + wi * ((1 - wj) * arr[i1, j0] + wj * arr[i1, j1]))
                vals.append(float(v))
            res[k] = (vals[0], vals[1])
        return res, (out_s or out_l)

    def interpolation_error(self, speed: float, load: float) -> Dict[str, float]:
        """The table's own interpolation error per indicator at (speed, load) [indicator unit].

        Estimated by leave-one-out over the grid: on each axis with >= 3
        nodes, an interior node's mean is predicted linearly from its two
        neighbours on that axis; the largest miss at the corners of the
        query's cell (the interior ones among its two nodes on that axis,
        on the grid lines through the cell, so a stencil of two cells around
        the query's cell) is the error scale e: the curvature where the
        query is, not the worst anywhere on the line (on a fine grid a
        resonance at one end of the speed range would otherwise widen the
        spread everywhere; on a 3-node axis the two are the same).  The miss
        of a node predicted over two cells is four times the mid-cell error
        of one cell for a quadratic curve: e errs on the safe side.  On an axis with 2 nodes (no node to leave out) the scale
        is half the difference of the two nodes, the largest deviation of a
        monotone curve from the straight line through them.  A one-node axis
        adds nothing (the indicator is taken as constant along it).  At the
        query the error is e · 4 w (1 − w) per axis, w the position in the
        cell (zero on a node, e at the cell's middle; linear interpolation's
        error grows as w (1 − w) for a smooth curve), and the two axes add
        in quadrature.
        """
        i0, i1, wi, _ = self._speed_weights(speed)
        j0, j1, wj, _ = self._weights(self.loads, load)
        fs, fl = 4.0 * wi * (1.0 - wi), 4.0 * wj * (1.0 - wj)
        rough = self.roughness()
        out: Dict[str, float] = {}
        for k, m in self.mean.items():
            rs, rl = rough[k]
            es = max(self._axis_error(m, self._sx, (j0, j1), axis=0, cell=(i0, i1)), rs) if fs > 0 else 0.0
            el = max(self._axis_error(m, self.loads, (i0, i1), axis=1, cell=(j0, j1)), rl) if fl > 0 else 0.0
            out[k] = math.hypot(fs * es, fl * el)
        return out

    def roughness(self) -> Dict[str, Tuple[float, float]]:
        """Per indicator, the RMS leave-one-out miss over every interior node of the grid,
        along speed and along load [indicator unit]: the floor of the local error scale in
        :meth:`interpolation_error` (cached).

        The local scale reads the curvature at the nodes around the query; a feature narrower
        than a cell (a mesh harmonic crossing a resonance between two speed nodes, an NB4 or
        kurtosis peak) leaves the nodes on a straight line and is not seen there.  How rough an
        indicator is over the whole grid says how far from its nodes' line it can go between
        them: the RMS (not the largest) miss, so one resonance does not set the scale of every
        cell.  (0, 0) on axes of fewer than 3 nodes.
        """
        if self._roughness is None:
            r: Dict[str, Tuple[float, float]] = {}
            for k, m in self.mean.items():
                r[k] = (self._rms_miss(m, self._sx, axis=0), self._rms_miss(m, self.loads, axis=1))
            self._roughness = r
        return self._roughness

    @staticmethod
    def _rms_miss(m: np.ndarray, ax: np.ndarray, axis: int) -> float:
        if ax.size < 3:
            return 0.0
        v = m if axis == 0 else m.T                      # nodes along the first index
        w = ((ax[1:-1] - ax[:-2]) / (ax[2:] - ax[:-2]))[:, None]
        miss = v[1:-1] - ((1 - w) * v[:-2] + w * v[2:])
        return float(np.sqrt(np.mean(miss ** 2)))

    @staticmethod
    def _axis_error(m: np.ndarray, ax: np.ndarray, lines: Tuple[int, int], axis: int,
                    cell: Tuple[int, int]) -> float:
        if ax.size < 2:
            return 0.0
        err = 0.0
        for line in set(lines):
            v = m[:, line] if axis == 0 else m[line, :]
            if ax.size == 2:
                err = max(err, 0.5 * abs(v[1] - v[0]))
                continue
            for i in sorted(set(cell)):
                if not 0 < i < ax.size - 1:
                    continue
                w = (ax[i] - ax[i - 1]) / (ax[i + 1] - ax[i - 1])
                err = max(err, abs(v[i] - ((1 - w) * v[i - 1] + w * v[i + 1])))
        return float(err)

    def covers(self, speed: float, load: float) -> bool:
        """True when (speed [rad/s], load [N*m]) lies inside the grid (``EDGE_TOLERANCE``);
        a one-node axis covers only its node (within 1 % of its value)."""
        for ax, x in ((self.speeds, speed), (self.loads, load)):
            if ax.size == 1:
                if abs(x - ax[0]) > 0.01 * max(abs(ax[0]), 1.0):
                    return False
            elif (self._speed_weights(x) if ax is self.speeds else self._weights(ax, x))[3]:
                return False
        return True

    def reference(self, speed: float, load: float) -> Tuple[Optional[Dict[str, Tuple[float, float]]], str]:
        """The reference at (speed [rad/s], load [N*m]) for the diagnosis, and a note.

        (mean, spread) per indicator: the bilinear mean, and the spread
        sqrt(σ² + e²) of the interpolated healthy spread σ and the table's
        interpolation error e (:meth:`interpolation_error`).  Outside the
        grid (:meth:`covers`) None, and the note says where the point is and
        what the table covers: the verdict is UNKNOWN, never an alarm
        from edge values.
        """
        span = (f"{self.speeds[0]:.4g}..{self.speeds[-1]:.4g} rad/s"
                + (" (log)" if self.speed_scale == "log" else "") + " × "
                f"{self.loads[0]:.4g}..{self.loads[-1]:.4g} N*m")
        if not self.covers(speed, load):
            return None, (f"operating point {speed:.4g} rad/s, {load:.4g} N*m is outside the baseline "
                          f"table's range {span}: not covered by the reference")
        ref, _ = self.lookup(speed, load)
        err = self.interpolation_error(speed, load)
        out = {k: (mu, math.hypot(sd, err.get(k, 0.0))) for k, (mu, sd) in ref.items()}
        return out, (f"table at {speed:.4g} rad/s, {load:.4g} N*m (interpolated over {span}; spread "
                     f"includes the leave-one-out interpolation error)")

    def to_json(self) -> dict:
        return {"format": FORMAT, "speeds": self.speeds.tolist(), "loads": self.loads.tolist(),
                "units": self.units, **({"rig": self.rig} if self.rig else {}),
                **({"speed_scale": self.speed_scale} if self.speed_scale != "linear" else {}),
                "indicators": {k: {"mean": self.mean[k].tolist(), "std": self.std[k].tolist(),
                                   "n": self.n[k].tolist()} for k in self.mean}}

    def save(self, path) -> None:
        """Write the JSON file described in the module docstring."""
        with open(path, "w", encoding="utf-8") as f:
            json.dump(self.to_json(), f, indent=1)

    @classmethod
    def from_json(cls, doc: Mapping) -> "BaselineTable":
        if doc.get("format") != FORMAT:
            raise ValueError(f"baseline table format = {doc.get('format')!r}: expected {FORMAT!r}")
        ind = doc["indicators"]
        t = cls(doc["speeds"], doc["loads"], {k: v["mean"] for k, v in ind.items()},
                {k: v["std"] for k, v in ind.items()},
                {k: v["n"] for k, v in ind.items() if "n" in v}, doc.get("units", {}),
                doc.get("speed_scale", "linear"))
        t.rig = dict(doc.get("rig") or {})
        return t


def load_baseline_table(path) -> BaselineTable:
    """Read a baseline table JSON file (format in the module docstring)."""
    with open(path, "r", encoding="utf-8") as f:
        return BaselineTable.from_json(json.load(f))


def _pava_increasing(y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Pool-adjacent-violators: the weighted least-squares non-decreasing fit."""
    blocks = [[float(v), float(wt), 1] for v, wt in zip(y, w)]
    out: list = []
    for b in blocks:
        out.append(b)
        while len(out) > 1 and out[-2][0] > out[-1][0]:
            v2, w2, n2 = out.pop()
            v1, w1, n1 = out.pop()
            out.append([(v1 * w1 + v2 * w2) / (w1 + w2), w1 + w2, n1 + n2])
    res = []
    for v, _, cnt in out:
        res += [v] * cnt
    return np.array(res)


class CrackCalibration:
    """Indicator → crack depth ratio [1] by monotone interpolation.

    Parameters
    ----------
    indicator : indicator name (e.g. "vib.na4");
    depths : (K,) increasing crack depth ratios [1];
    values : (K,) indicator values at those depths, monotone (increasing or
        decreasing) and strictly so after fitting.
    """

    def __init__(self, indicator: str, depths: Sequence[float], values: Sequence[float]) -> None:
        from scipy.interpolate import PchipInterpolator

        d = np.asarray(depths, dtype=float)
        v = np.asarray(values, dtype=float)
        if d.size < 2 or d.shape != v.shape or np.any(np.diff(d) <= 0):
            raise ValueError(f"CrackCalibration({indicator}): depths = {d.tolist()} must be >= 2 "
                             f"strictly increasing values matching values = {v.tolist()}")
        dv = np.diff(v)
        if not (np.all(dv > 0) or np.all(dv < 0)):
            raise ValueError(f"CrackCalibration({indicator}): values = {v.tolist()} must be strictly "
                             f"monotone in depth (use from_samples to fit noisy data)")
        self.indicator = indicator
        self.depths, self.values = d, v
        order = np.argsort(v)
        self._f = PchipInterpolator(v[order], d[order], extrapolate=False)

    @classmethod
    def from_samples(cls, indicator: str, samples: Iterable[Tuple[float, float]]) -> "CrackCalibration":
        """Fit from (depth [1], indicator value) samples, e.g. a crack sweep.

        Values are averaged per depth, the direction (increasing or
        decreasing with depth) is taken from the end points, and a
        pool-adjacent-violators fit makes the curve monotone; depths pooled
        into one value are merged (the mean depth of the pool).
        """
        by_d: Dict[float, list] = {}
        for depth, val in samples:
            if _finite(depth) and _finite(val):
                by_d.setdefault(float(depth), []).append(float(val))
        d = np.array(sorted(by_d))
        if d.size < 2:
            raise ValueError(f"CrackCalibration.from_samples({indicator}): need samples at >= 2 "
                             f"depths, got {d.tolist()}")
        v = np.array([np.mean(by_d[x]) for x in d])
        w = np.array([len(by_d[x]) for x in d], dtype=float)
        sign = 1.0 if v[-1] >= v[0] else -1.0
        fit = sign * _pava_increasing(sign * v, w)
        dd, vv = [], []
        for val in np.unique(fit):
            sel = fit == val
            dd.append(float(np.average(d[sel], weights=w[sel])))
            vv.append(float(val))
        order = np.argsort(dd)
        dd, vv = np.array(dd)[order], np.array(vv)[order]
        if dd.size < 2:
            raise ValueError(f"CrackCalibration.from_samples({indicator}): the indicator does not "
                             f"change with depth (all depths pool to one value {vv.tolist()})")
        return cls(indicator, dd, vv)

    def to_json(self) -> dict:
        return {"format": CAL_FORMAT, "indicator": self.indicator,
                "depths": self.depths.tolist(), "values": self.values.tolist()}

    @classmethod
    def from_json(cls, doc: Mapping) -> "CrackCalibration":
        if doc.get("format") != CAL_FORMAT:
            raise ValueError(f"crack calibration format = {doc.get('format')!r}: expected {CAL_FORMAT!r}")
        return cls(doc["indicator"], doc["depths"], doc["values"])

    def save(self, path) -> None:
        """Write {"format", "indicator", "depths" [1], "values" [indicator unit]} as JSON."""
        with open(path, "w", encoding="utf-8") as f:
            json.dump(self.to_json(), f, indent=1)

    @classmethod
    def load(cls, path) -> "CrackCalibration":
        """Read a file written by :meth:`save`."""
        with open(path, "r", encoding="utf-8") as f:
            return cls.from_json(json.load(f))

    def estimate(self, value: float) -> float:
        """Crack depth ratio [1] for an indicator value, clamped to the calibrated range."""
        if not _finite(value):
            return float("nan")
        lo, hi = np.min(self.values), np.max(self.values)
        vc = min(max(value, lo), hi)
        return float(self._f(vc))


class RelativeCrackCalibration:
    """Crack depth ratio [1] from an indicator's change against the healthy reference at the
    same operating point, calibrated on crack ladders at several operating points.

    The change of a window's value x against the healthy mean μ at its operating point
    (the reference the diagnosis scores it against) is c = x − μ [dB] for an indicator in
    dB (``kind`` "db") and c = ln(x / μ) [1] otherwise (``kind`` "log_ratio"; x, μ > 0).
    On a ladder at operating point (speed_i, load_j) the change of the depth-mean values
    is c_ij(d_k) (0 at d_0 = 0, the healthy runs at that point), made monotone in depth
    (:meth:`from_ladders`); at a query point the curve c(d) and the healthy spread σ (in
    the change's unit) are the bilinear interpolation of the ladder points' (in log speed
    and load, clamped to the ladder grid's edges), and the estimate is the curve's
    monotone (PCHIP) inverse at the window's c, clamped to the calibrated depths, provided
    the curve's total change exceeds ``min_sigma`` σ there: where the crack changes the
    indicator by less than its healthy scatter the indicator gives no estimate (NaN).

    Assumed: the change a crack makes varies smoothly over the operating envelope, so a
    ladder grid 2-3 times coarser than the healthy table's holds it; an indicator is kept
    only when its change has the same direction at every ladder point (so every
    interpolated curve is monotone).  Invalid: outside the healthy table (no μ: no
    estimate); beyond the ladder grid (clamped: the edge ladders' curves are used, e.g.
    below its lowest load); between depths where the ladder's change is flat (the
    estimate is spread linearly over them: a 25 % crack whose change is below a window's
    scatter reads anywhere in 0-0.25); past the ladder's deepest depth (the estimate
    saturates there); on another gearbox or sensor chain (the twin's own calibration).

    Parameters
    ----------
    indicator : indicator name; kind : "db" or "log_ratio";
    speeds : (S,) increasing ladder speeds [rad/s] (> 0); loads : (L,) increasing loads [N*m];
    depths : (K,) increasing depth ratios [1], the first 0;
    changes : (S, L, K) change c at each ladder point and depth [dB or 1], strictly
        monotone in depth at every point, all in the same direction;
    sigma : (S, L) healthy spread of the indicator at each ladder point in the change's
        unit (None: 0, every curve informative); min_sigma : [1] (class docstring).
    """

    #: the monitor passes the reference mean and the operating point (:meth:`estimate_at`)
    relative = True
    KINDS = ("db", "log_ratio")

    def __init__(self, indicator: str, kind: str, speeds: Sequence[float], loads: Sequence[float],
                 depths: Sequence[float], changes, sigma=None, min_sigma: float = 3.0) -> None:
        self.indicator, self.kind = indicator, kind
        self.speeds = np.asarray(speeds, dtype=float)
        self.loads = np.asarray(loads, dtype=float)
        self.depths = np.asarray(depths, dtype=float)
        self.changes = np.asarray(changes, dtype=float)
        self.min_sigma = float(min_sigma)
        where = f"RelativeCrackCalibration({indicator})"
        if kind not in self.KINDS:
            raise ValueError(f"{where}: kind = {kind!r}, must be one of {self.KINDS}")
        for nm, ax in (("speeds", self.speeds), ("loads", self.loads), ("depths", self.depths)):
            if ax.ndim != 1 or ax.size < 1 or not np.all(np.isfinite(ax)) or np.any(np.diff(ax) <= 0):
                raise ValueError(f"{where}: {nm} = {ax.tolist()} must be finite and strictly increasing")
        if self.speeds[0] <= 0 or self.depths.size < 2:
            raise ValueError(f"{where}: speeds must be > 0 and depths >= 2 values, got "
                             f"{self.speeds.tolist()}, {self.depths.tolist()}")
        shape = (self.speeds.size, self.loads.size, self.depths.size)
        if self.changes.shape != shape or not np.all(np.isfinite(self.changes)):
            raise ValueError(f"{where}: changes must be finite of shape {shape}, got {self.changes.shape}")
        self.sigma = (np.zeros(shape[:2]) if sigma is None else np.asarray(sigma, dtype=float))
        if self.sigma.shape != shape[:2] or not np.all(self.sigma >= 0):
            raise ValueError(f"{where}: sigma must be >= 0 of shape {shape[:2]}")
        dc = np.diff(self.changes, axis=2)
        if not (np.all(dc > 0) or np.all(dc < 0)):
            raise ValueError(f"{where}: changes must be strictly monotone in depth at every ladder point, "
                             f"in one direction")

    def change(self, value: float, mean: float) -> float:
        """The change c of ``value`` against the healthy ``mean`` (class docstring); NaN if undefined."""
        if not (_finite(value) and _finite(mean)):
            return float("nan")
        if self.kind == "db":
            return float(value - mean)
        if value <= 0 or mean <= 0:
            return float("nan")
        return math.log(value / mean)

    @staticmethod
    def _w(ax: np.ndarray, x: float) -> Tuple[int, int, float]:
        if ax.size == 1:
            return 0, 0, 0.0
        xc = min(max(x, ax[0]), ax[-1])
        i = int(min(np.searchsorted(ax, xc, side="right") - 1, ax.size - 2))
        return i, i + 1, float((xc - ax[i]) / (ax[i + 1] - ax[i]))

    def _blend(self, arr: np.ndarray, speed: float, load: float):
        i0, i1, wi = self._w(np.log(self.speeds), math.log(max(speed, 1e-300)))
        j0, j1, wj = self._w(self.loads, load)
        return ((1 - wi) * ((1 - wj) * arr[i0, j0] + wj * arr[i0, j1])
                + wi * ((1 - wj) * arr[i1, j0] + wj * arr[i1, j1]))

    def curve(self, speed: float, load: float) -> np.ndarray:
        """(K,) change against depth at (speed [rad/s], load [N*m]): bilinear in log speed and
        load over the ladder points, clamped to their range."""
        return self._blend(self.changes, speed, load)

    def informative(self, speed: float, load: float) -> bool:
        """True when the curve's total change at the point exceeds ``min_sigma`` healthy spreads."""
        return abs(float(self.curve(speed, load)[-1])) > self.min_sigma * float(self._blend(self.sigma, speed, load))

    def estimate_at(self, value: float, mean: float, speed: float, load: float) -> float:
        """Crack depth ratio [1] of a window's ``value`` against the healthy ``mean`` at its
        operating point (speed [rad/s], load [N*m]); NaN when the change is undefined or the
        indicator is not informative there (:meth:`informative`)."""
        from scipy.interpolate import PchipInterpolator
        c = self.change(value, mean)
        if not math.isfinite(c) or not self.informative(speed, load):
            return float("nan")
        cv = self.curve(speed, load)
        order = np.argsort(cv)
        cc = min(max(c, float(cv.min())), float(cv.max()))
        return float(PchipInterpolator(cv[order], self.depths[order], extrapolate=False)(cc))

    @classmethod
    def from_ladders(cls, indicator: str, kind: str, speeds: Sequence[float], loads: Sequence[float],
                     depths: Sequence[float], values, healthy_sigma, min_sigma: float = 3.0
                     ) -> Optional["RelativeCrackCalibration"]:
        """The calibration from depth-mean values at every ladder point, or None when the
        indicator does not qualify.

        values : (S, L, K) depth-mean indicator values, depth 0 the healthy mean at the point;
        healthy_sigma : (S, L) healthy spread at each point, in the change's unit (dB, or the
        relative spread σ/μ for "log_ratio").  At each point the changes are fitted monotone
        in the direction of the total change (pool-adjacent-violators) and a pooled run of
        depths is made strictly monotone by a ramp of 1e-6 of the total change per step.
        Kept when the total change has the same direction at every ladder point and exceeds
        ``min_sigma`` healthy spreads at one of them at least (elsewhere
        :meth:`informative` decides per query).
        """
        v = np.asarray(values, dtype=float)
        if kind == "log_ratio":
            if np.any(v <= 0) or not np.all(np.isfinite(v)):
                return None
            ch = np.log(v / v[:, :, :1])
        else:
            if not np.all(np.isfinite(v)):
                return None
            ch = v - v[:, :, :1]
        sig = np.asarray(healthy_sigma, dtype=float)
        total = ch[:, :, -1]
        sign = float(np.sign(total.flat[0]))
        if sign == 0 or not np.all(np.sign(total) == sign):
            return None
        if not np.any(np.abs(total) > min_sigma * sig):
            return None
        k = np.arange(ch.shape[2])
        w = np.ones(ch.shape[2])
        for i in range(ch.shape[0]):
            for j in range(ch.shape[1]):
                fit = sign * _pava_increasing(sign * ch[i, j], w)
                ch[i, j] = fit + sign * 1e-6 * abs(total[i, j]) * k
        return cls(indicator, kind, speeds, loads, depths, ch, sig, min_sigma)

    def to_json(self) -> dict:
        return {"indicator": self.indicator, "kind": self.kind, "changes": self.changes.tolist(),
                "sigma": self.sigma.tolist(), "min_sigma": self.min_sigma}

    @classmethod
    def from_json(cls, doc: Mapping, speeds: Sequence[float], loads: Sequence[float],
                  depths: Sequence[float]) -> "RelativeCrackCalibration":
        return cls(doc["indicator"], doc["kind"], speeds, loads, depths, doc["changes"], doc.get("sigma"),
                   doc.get("min_sigma", 3.0))


#: Depth grid of :func:`estimate_relative` [1]: steps of 0.005.
_DEPTH_STEP = 0.005


def estimate_relative(calibrations: Sequence[RelativeCrackCalibration], values: Mapping[str, float],
                      reference: Optional[Mapping[str, Tuple[float, float]]], speed: float,
                      load: float) -> Optional[float]:
    """One window's crack depth ratio [1] from all its relative calibrations at once, or None.

    The depth d that minimises Σ_k |c_k − f_k(d)| / σ_k over the calibrations k
    informative at the operating point (speed [rad/s], load [N*m]; :meth:`~RelativeCrackCalibration.informative`)
    whose indicator the window has and the ``reference`` (name -> (mean, spread)) holds:
    c_k the window's change against the reference mean, f_k the interpolated ladder curve
    (monotone PCHIP in depth), σ_k its healthy spread there; searched on a grid of
    ``_DEPTH_STEP`` over the calibrated depths.  The least-absolute-deviations fit
    (Laplace errors; a median-like estimate, robust to one indicator gone astray) uses
    every indicator for what it tells: one flat between 0 and 25 % (the residual-kurtosis
    family) constrains the deeper cracks only, instead of pulling a median of
    per-indicator inverses to 0.  Indicators of one family (e.g. ``vib.sb_db_mesh3`` and
    ``vib.sbfam_s1_h3_pinion``) are not independent: they count once each.  None when no
    calibration is informative or no reference is given.
    """
    from scipy.interpolate import PchipInterpolator
    if not reference:
        return None
    terms = []
    for c in calibrations:
        name = c.indicator
        if name not in values or name not in reference:
            continue
        ch = c.change(values[name], reference[name][0])
        if not math.isfinite(ch) or not c.informative(speed, load):
            continue
        sig = max(float(c._blend(c.sigma, speed, load)), 1e-12)
        terms.append((ch, c.curve(speed, load), sig, c.depths))
    if not terms:
        return None
    depths = terms[0][3]
    grid = np.arange(depths[0], depths[-1] + 0.5 * _DEPTH_STEP, _DEPTH_STEP)
    cost = np.zeros(grid.size)
    for ch, cv, sig, d in terms:
        cost += np.abs(ch - PchipInterpolator(d, cv)(np.clip(grid, d[0], d[-1]))) / sig
    return float(grid[int(np.argmin(cost))])
