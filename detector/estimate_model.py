"""Estimate: the library arranged for matching, and the hypotheses matched against it.

Interpolation weights on the library's grid (:func:`load_weights`), :class:`LibraryModel` (the
library's dynamic signatures on its complete grid, and what the analysis would have seen of
each entry), the fine hypotheses (healthy, scales, flats) as sparse mixes of the native curves
(:func:`_hypotheses`), a grid node's curves laid out for the match kernels (:class:`_NodeCurves`)
and where a measured signature's samples fall in the library's curves (:func:`_alignment`).
Part of :mod:`detector.estimate`, which re-exports the public names.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import least_squares

from detector.estimate_types import EstimateConfig
from detector.weigh import shape
from simulator.library import Library, LibraryError

FloatArray = NDArray[np.float64]


def _bracket(values: FloatArray, x: float) -> tuple[int, int, float]:
    """Linear-interpolation indices and weight of ``x`` on sorted ``values`` (clamped)."""
    if len(values) == 1 or x <= values[0]:
        return 0, 0, 0.0
    if x >= values[-1]:
        n = len(values) - 1
        return n, n, 0.0
    i = int(np.searchsorted(values, x, side="right")) - 1
    w = (x - values[i]) / (values[i + 1] - values[i])
    return i, i + 1, float(w)


def _fine_weights(native: FloatArray, fine: FloatArray, *, extrapolate: bool = False) -> FloatArray:
    """Matrix (fine × native) of linear interpolation from ``native`` points to ``fine`` ones
    (native sorted, starting at 0; beyond the last native point: the last, or with
    ``extrapolate`` the line through the last two)."""
    out = np.zeros((len(fine), len(native)))
    for i, x in enumerate(fine):
        if extrapolate and len(native) > 1 and x > native[-1]:
            w = (float(x) - native[-2]) / (native[-1] - native[-2])
            out[i, -2] += 1 - w
            out[i, -1] += w
            continue
        a, b, w = _bracket(native, float(x))
        out[i, a] += 1 - w
        out[i, b] += w
    return out


def _lagrange(nodes: FloatArray, x: float) -> FloatArray:
    """Lagrange weights of ``x`` on the points ``nodes`` (they sum to 1)."""
    out = np.ones(len(nodes))
    for i, xi in enumerate(nodes):
        for j, xj in enumerate(nodes):
            if i != j:
                out[i] *= (x - xj) / (xi - xj)
    return out


def load_weights(loads: FloatArray, load_kn: float, method: str) -> list[tuple[int, float]]:
    """The grid loads whose posteriors make the wheel's, with their weights (clamped to the
    library's range): see ``EstimateConfig.load_interpolation``."""
    la, lb, wl = _bracket(loads, load_kn)
    if la == lb:
        return [(la, 1.0)]
    if method == "linear":
        return [(la, 1 - wl), (lb, wl)]
    if method == "log":
        w = math.log(load_kn / loads[la]) / math.log(loads[lb] / loads[la])
        return [(la, 1 - w), (lb, w)]
    if method == "quadratic":
        if len(loads) < 3:
            return [(la, 1 - wl), (lb, wl)]
        # the three nearest grid loads: the bracket and the nearer of its neighbours
        lo = (
            la - 1
            if lb + 1 >= len(loads)
            or (la > 0 and load_kn - loads[la - 1] < loads[lb + 1] - load_kn)
            else la
        )
        lo = max(0, min(lo, len(loads) - 3))
        idx = np.arange(lo, lo + 3)
        return [
            (int(i), float(w)) for i, w in zip(idx, _lagrange(loads[idx], load_kn), strict=True)
        ]
    raise ValueError(f"load_interpolation: unknown method {method!r} (linear, quadratic, log)")


class LibraryModel:
    """A library arranged for matching: dynamic signatures (defect − healthy) on the grid.

    Axes: curve (each scale's length × height, each flat's length), radius, load, speed,
    position, sensor, sample. The library must hold every combination of its axes (a complete
    grid, as ``scalewatch library build`` makes).
    """

    def __init__(self, library: Library, config: EstimateConfig | None = None) -> None:
        cfg = config or EstimateConfig()
        self.library = library
        self.config = cfg
        a = library.arrays
        kinds = library.kinds()
        self.version = f"{library.name}@{library.model_hash[:12]}"
        self.spacing = float(library.manifest["layout"]["sleeper_spacing_m"])
        self.xi = np.asarray(a["xi_m"], dtype=float)
        self.dxi = float(self.xi[1] - self.xi[0])
        self.offsets = np.asarray(a["sensor_offset"], dtype=int)
        self.speeds = np.unique(a["speed_kmh"])
        self.loads = np.unique(a["load_kn"])
        self.radii = np.unique(a["radius_m"])
        self.positions = np.unique(a["position"])
        grid = library.manifest.get("grid", {})
        self.flat_shape = str((grid.get("flat") or {}).get("shape", "worn"))
        scale = kinds == "scale"
        flat = kinds == "flat"
        self.scale_lengths = np.unique(a["length_mm"][scale])
        self.scale_heights = np.unique(a["height_mm"][scale])
        self.flat_lengths = np.unique(a["length_mm"][flat])
        if not np.any(kinds == "healthy"):
            raise LibraryError(f"library {library.name} has no healthy entries: cannot match")
        curves: list[tuple[str, float, float]] = [
            ("scale", float(length), float(h))
            for length in self.scale_lengths
            for h in self.scale_heights
        ]
        curves += [("flat", float(length), 0.0) for length in self.flat_lengths]
        self.curves = curves
        shape_ = (len(self.radii), len(self.loads), len(self.speeds), len(self.positions))
        n_sens, n_samp = a["signature_kn"].shape[1:]
        sig = np.asarray(a["signature_kn"], dtype=np.float32)
        ir = np.searchsorted(self.radii, a["radius_m"])
        iw = np.searchsorted(self.loads, a["load_kn"])
        iv = np.searchsorted(self.speeds, a["speed_kmh"])
        ip = np.searchsorted(self.positions, a["position"])
        healthy = np.full((*shape_, n_sens, n_samp), np.nan, dtype=np.float32)
        healthy_force = np.full(shape_, np.nan)
        hm = kinds == "healthy"
        healthy[ir[hm], iw[hm], iv[hm], ip[hm]] = sig[hm]
        healthy_force[ir[hm], iw[hm], iv[hm], ip[hm]] = a["peak_contact_force_kn"][hm]
        if np.isnan(healthy_force).any():
            raise LibraryError(f"library {library.name}: the grid is not complete (healthy)")
        ic = np.full(len(kinds), -1)
        index = {c: i for i, c in enumerate(curves)}
        for i, (k, ln, h) in enumerate(zip(kinds, a["length_mm"], a["height_mm"], strict=True)):
            if k != "healthy":
                ic[i] = index[(str(k), float(ln), float(h) if k == "scale" else 0.0)]
        dyn = np.full((len(curves), *shape_, n_sens, n_samp), np.nan, dtype=np.float32)
        force = np.full((len(curves), *shape_), np.nan)
        m = ic >= 0
        dyn[ic[m], ir[m], iw[m], iv[m], ip[m]] = sig[m] - healthy[ir[m], iw[m], iv[m], ip[m]]
        force[ic[m], ir[m], iw[m], iv[m], ip[m]] = a["peak_contact_force_kn"][m]
        if np.isnan(force).any():
            raise LibraryError(
                f"library {library.name}: the grid is not complete (every defect at every "
                "radius, load, speed and position is needed for matching)"
            )
        self.healthy = healthy
        self.healthy_force = healthy_force  # (r, w, v, p) [kN]
        self.dynamic = dyn  # (c, r, w, v, p, K, S) [kN]
        self.force = force  # (c, r, w, v, p) [kN]
        self.detectable = self._detectable()  # (c, r, w, v, p) [kN]
        self.influence_peak = self._influence_peak()

    # -- what the analysis would have seen of each entry

    def _detectable(self) -> FloatArray:
        """Largest smoothed dynamic pad force at the sensors within reach of the wheel, over
        the window: what the analysis compares with its detection threshold [kN]."""
        cfg = self.config
        out = np.zeros(self.dynamic.shape[:5])
        reach = cfg.reach_bays * self.spacing
        for iv, v in enumerate(self.speeds):
            sigma = v / 3.6 * cfg.smooth_s / self.dxi
            d = self.dynamic[:, :, :, iv]
            d = gaussian_filter1d(d, sigma, axis=-1) if sigma > 0.3 else d
            for ip, p in enumerate(self.positions):
                dist = (self.offsets[:, None] - p) * self.spacing - self.xi[None, :]
                near = np.abs(dist) <= reach
                vals = np.where(near[None, None, None], d[:, :, :, ip], -np.inf)
                out[:, :, :, iv, ip] = np.maximum(vals.max(axis=(-1, -2)), 0.0)
        return out

    def _influence_peak(self) -> float:
        """S(0) of the library's track: the two-parameter influence line (detector.weigh)
        fitted to the healthy entries' pad forces at the lowest speed (quasi-static)."""
        h = self.healthy[0, -1, 0]  # radius 0, heaviest load, lowest speed: (p, K, S)
        load = float(self.loads[-1])
        xs, ys = [], []
        for ip, p in enumerate(self.positions):
            dist = self.xi[None, :] - (self.offsets[:, None] - p) * self.spacing
            xs.append(dist.ravel())
            ys.append((h[ip] / load).ravel())
        x, y = np.concatenate(xs), np.concatenate(ys)
        a = self.spacing

        def resid(q: FloatArray) -> FloatArray:
            return shape(x, q[0], q[1], a, 6.0) - y

        fit = least_squares(resid, x0=[1.3, 1.25], bounds=([0.05, 0.05], [20.0, 20.0]))
        al, be = fit.x
        return float(a * (al * al + be * be) / (4 * al))

    # -- interpolation at one wheel's speed and load

    def at(
        self, speed_kmh: float, load_kn: float, *, signatures: bool = True
    ) -> tuple[FloatArray, ...]:
        """Dynamic signatures (smoothed like the analysis's), peak contact forces and
        detectable forces at this speed and load: (c, r, p, K, S), (c, r, p), (c, r, p), and the
        healthy peak force (r, p)."""
        va, vb, wv = _bracket(self.speeds, speed_kmh)
        la, lb, wl = _bracket(self.loads, load_kn)

        def mix(x: np.ndarray) -> np.ndarray:
            # x has axes (..., r, w, v, p, ...) with w at axis 2 of (c, r, w, v, …)
            return (
                (1 - wl) * (1 - wv) * x[:, :, la, va]
                + (1 - wl) * wv * x[:, :, la, vb]
                + wl * (1 - wv) * x[:, :, lb, va]
                + wl * wv * x[:, :, lb, vb]
            )

        dyn = mix(self.dynamic) if signatures else np.empty(0)
        sigma = speed_kmh / 3.6 * self.config.smooth_s / self.dxi
        if signatures and sigma > 0.3:
            dyn = gaussian_filter1d(dyn, sigma, axis=-1)
        force = mix(self.force)
        det = mix(self.detectable)
        hf = mix(self.healthy_force[None])[0]
        return dyn, force, det, hf

    def at_node(
        self, iv: int, il: int | Sequence[tuple[int, float]], speed_kmh: float
    ) -> tuple[np.ndarray, np.ndarray, FloatArray]:
        """Dynamic signatures (c, r, p, K, S) at grid speed ``iv`` and load ``il`` (or the mix
        of grid loads ``[(il, weight), …]``), smoothed like the analysis's at ``speed_kmh``,
        their peak contact forces (c, r, p) and the healthy peak force (r, p)."""
        mix = [(il, 1.0)] if isinstance(il, int | np.integer) else list(il)
        dyn = sum(w * self.dynamic[:, :, i, iv] for i, w in mix)
        force = sum(w * self.force[:, :, i, iv] for i, w in mix)
        healthy = sum(w * self.healthy_force[:, i, iv] for i, w in mix)
        sigma = speed_kmh / 3.6 * self.config.smooth_s / self.dxi
        if sigma > 0.3:
            dyn = gaussian_filter1d(dyn, sigma, axis=-1)
        return np.asarray(dyn), np.asarray(force), np.asarray(healthy)

    def peak_force_kn(self, load_kn: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The largest peak contact force over lengths, radii and positions at this load, by
        scale height (0 = healthy) and speed: (heights, speeds, forces (h × v)) [mm, km/h, kN]."""
        la, lb, wl = _bracket(self.loads, load_kn)
        f = (1 - wl) * self.force[:, :, la] + wl * self.force[:, :, lb]  # (c, r, v, p)
        hf = (1 - wl) * self.healthy_force[:, la] + wl * self.healthy_force[:, lb]
        heights = np.concatenate([[0.0], self.scale_heights])
        out = np.zeros((len(heights), len(self.speeds)))
        out[0] = hf.max(axis=(0, 2))
        for ih, h in enumerate(self.scale_heights):
            idx = [i for i, c in enumerate(self.curves) if c[0] == "scale" and c[2] == h]
            out[ih + 1] = f[idx].max(axis=(0, 1, 3))
        return heights, self.speeds.astype(float), out

    def flat_peak_force_kn(self, load_kn: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """As :meth:`peak_force_kn` for flats, by flat depth [mm]."""
        la, lb, wl = _bracket(self.loads, load_kn)
        f = (1 - wl) * self.force[:, :, la] + wl * self.force[:, :, lb]
        hf = (1 - wl) * self.healthy_force[:, la] + wl * self.healthy_force[:, lb]
        depths = [0.0]
        rows = [hf.max(axis=(0, 2))]
        for ln in self.flat_lengths:
            i = self.curves.index(("flat", float(ln), 0.0))
            depths.append(self.flat_depth_mm(float(ln)))
            rows.append(f[i].max(axis=(0, 2)))
        return np.array(depths), self.speeds.astype(float), np.array(rows)

    def flat_depth_mm(self, length_mm: float) -> float:
        """Depth of a flat of this length on the library's mean wheel radius [mm]."""
        from simulator.scenario import flat_depth_m

        r = float(np.mean(self.radii))
        return 1e3 * flat_depth_m(length_mm * 1e-3, r, self.flat_shape)


@dataclass
class _Hypotheses:
    """The fine hypotheses: kind, height (scale height or flat depth), prior weight, and how
    each is made of the native curves (a weight row over curves)."""

    kind: list[str]
    height: FloatArray
    length: FloatArray
    log_prior: FloatArray
    mix: FloatArray  # (hypotheses × curves)
    mix_index: NDArray[np.int64] = field(init=False)
    """The native curves each hypothesis mixes (h × m; m: the most any one mixes, padded with
    curve 0 at weight 0): ``mix`` in sparse form, for the match kernel."""
    mix_weight: NDArray[np.float32] = field(init=False)

    def __post_init__(self) -> None:
        nonzero = self.mix != 0
        width = max(1, int(nonzero.sum(axis=1).max()))
        index = np.zeros((len(self.mix), width), dtype=np.int64)
        weight = np.zeros((len(self.mix), width), dtype=np.float32)
        for h, row in enumerate(self.mix):
            cols = np.flatnonzero(row)
            index[h, : len(cols)] = cols
            weight[h, : len(cols)] = row[cols]
        object.__setattr__(self, "mix_index", index)
        object.__setattr__(self, "mix_weight", weight)


def _hypotheses(model: LibraryModel) -> _Hypotheses:
    cfg = model.config
    n_c = len(model.curves)
    kinds: list[str] = ["healthy"]
    heights: list[float] = [0.0]
    lengths: list[float] = [0.0]
    rows: list[FloatArray] = [np.zeros(n_c)]
    priors: list[float] = [cfg.prior_healthy]
    h_max = float(model.scale_heights[-1]) + max(0.0, cfg.height_extension_mm)
    fine_h = np.arange(cfg.height_step_mm, h_max + 1e-9, cfg.height_step_mm)
    native_h = np.concatenate([[0.0], model.scale_heights])
    wh = _fine_weights(native_h, fine_h, extrapolate=True)
    lengths_native = model.scale_lengths
    if len(lengths_native) > 1 and cfg.scale_length_step_mm > 0:
        fine_len = np.arange(lengths_native[0], lengths_native[-1] + 1e-9, cfg.scale_length_step_mm)
    else:
        fine_len = lengths_native.astype(float)
    n_scale = len(fine_h) * len(fine_len)
    p_scale = 1.0 - cfg.prior_healthy - (cfg.prior_flat if len(model.flat_lengths) else 0.0)
    for ln in fine_len:
        la, lb, wl_ = _bracket(lengths_native, float(ln))
        cols_a = [
            model.curves.index(("scale", float(lengths_native[la]), float(h)))
            for h in model.scale_heights
        ]
        cols_b = [
            model.curves.index(("scale", float(lengths_native[lb]), float(h)))
            for h in model.scale_heights
        ]
        for i, h in enumerate(fine_h):
            row = np.zeros(n_c)
            row[cols_a] += (1 - wl_) * wh[i, 1:]
            row[cols_b] += wl_ * wh[i, 1:]
            kinds.append("scale")
            heights.append(float(h))
            lengths.append(float(ln))
            rows.append(row)
            priors.append(p_scale / n_scale)
    if len(model.flat_lengths):
        fine_l = np.arange(
            cfg.flat_length_step_mm, model.flat_lengths[-1] + 1e-9, cfg.flat_length_step_mm
        )
        native_l = np.concatenate([[0.0], model.flat_lengths])
        wl = _fine_weights(native_l, fine_l)
        cols = [model.curves.index(("flat", float(ln), 0.0)) for ln in model.flat_lengths]
        for i, ln in enumerate(fine_l):
            row = np.zeros(n_c)
            row[cols] = wl[i, 1:]
            kinds.append("flat")
            heights.append(model.flat_depth_mm(float(ln)))
            lengths.append(float(ln))
            rows.append(row)
            priors.append(cfg.prior_flat / len(fine_l))
    return _Hypotheses(
        kinds, np.array(heights), np.array(lengths), np.log(np.array(priors)), np.array(rows)
    )


@dataclass(frozen=True)
class _NodeCurves:
    """A grid node's dynamic signatures (c, r, p, K, S) laid out for the match kernels: one
    row per (curve, radius) (``flat``), and transposed, one row per (position, sensor, sample)
    (``flat_t``); made once per wheel and node, used by each of its impacts."""

    shape: tuple[int, ...]
    flat: NDArray[np.float32]
    flat_t: NDArray[np.float32]

    @classmethod
    def of(cls, dyn: np.ndarray) -> _NodeCurves:
        n_c, n_r = dyn.shape[:2]
        flat = np.ascontiguousarray(dyn, dtype=np.float32).reshape(n_c * n_r, -1)
        return cls(tuple(dyn.shape), flat, np.ascontiguousarray(flat.T))


def _alignment(
    model: LibraryModel, d: FloatArray, t: FloatArray, xi0s: FloatArray, v: float
) -> tuple[np.ndarray, ...]:
    """Where a measured signature's samples fall in the library's curves, at every alignment.

    ``d``: each sensor's distance ahead of the wheel at the strike's peak [m]; ``t``: the
    samples' times from the peak [s]; ``xi0s``: the alignments (the wheel's place relative to
    the defect's centre at the peak) [m]; ``v``: speed [m/s]. Each sensor's place ahead of the
    defect centre [bays] gives its sensor offset o and the defect centre's place p in its bay
    (0 … 1); p is interpolated between the library's positions (p = 1 is position 0 of the next
    bay: the sensor one lower). Returns the position and sensor rows of the two positions
    around p (pa, ka, pb, kb: (g, J)), whether both sensors are in the library (ok), the
    position weight wp (g, J), the sample index ia and weight wx in ξ (g, N) and whether ξ is
    inside the library's window (g, N)."""
    pos = model.positions
    ext_pos = np.append(pos, 1.0) if pos[0] == 0.0 else pos
    n_k = len(model.offsets)
    k0 = int(model.offsets[0])
    z = (d[None, :] + xi0s[:, None]) / model.spacing  # (g, J)
    o = np.ceil(z - 1e-9).astype(int)
    p = o - z
    ia_p = np.clip(np.searchsorted(ext_pos, p, side="right") - 1, 0, len(ext_pos) - 1)
    ib_p = np.minimum(ia_p + 1, len(ext_pos) - 1)
    span = ext_pos[ib_p] - ext_pos[ia_p]
    wp = np.where(span > 0, (p - ext_pos[ia_p]) / np.where(span > 0, span, 1.0), 0.0)
    wp = np.clip(wp, 0.0, 1.0)

    def sensor(ip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        wrap = ip >= len(pos)
        k = np.where(wrap, o - 1, o) - k0
        return np.where(wrap, 0, ip), k

    pa, ka = sensor(ia_p)
    pb, kb = sensor(ib_p)
    ok = (ka >= 0) & (ka < n_k) & (kb >= 0) & (kb < n_k)
    ka, kb = np.clip(ka, 0, n_k - 1), np.clip(kb, 0, n_k - 1)
    xi = xi0s[:, None] + v * t[None, :]  # (g, N)
    ia = np.clip(np.searchsorted(model.xi, xi, side="right") - 1, 0, len(model.xi) - 2)
    wx = np.clip((xi - model.xi[ia]) / model.dxi, 0.0, 1.0).astype(np.float32)
    inside = (xi >= model.xi[0]) & (xi <= model.xi[-1])
    return pa, ka, pb, kb, ok, wp, ia, wx, inside
