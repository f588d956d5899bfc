"""Estimate: one wheel matched against one library on its own signatures.

:class:`WheelEstimator` is the base of :class:`detector.estimate.Estimator` (which adds the
joint match of strikes that overlap another wheel's): the track's scale, the impacts judged,
the posterior at the grid nodes around the wheel's speed and load and their combination, the
likelihood of a wheel without an impact (:meth:`WheelEstimator._not_detected`), the
two-stage match of one impact (:meth:`WheelEstimator._impact`) and the summary of the
posterior (:meth:`WheelEstimator._summarise_cdf`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr

from detector.analysis import Impact, PassAnalysis, WheelAnalysis
from detector.estimate_kernels import (
    _bilinear_curves,
    _bilinear_loglik,
    _logsumexp,
    _mixed_loglik,
    _tempered_loglik,
)
from detector.estimate_model import (
    LibraryModel,
    _alignment,
    _bracket,
    _hypotheses,
    _NodeCurves,
    load_weights,
)
from detector.estimate_posterior import _cdf, with_discrepancy
from detector.estimate_types import EstimateConfig, Match, WheelEstimate
from simulator.library import Library

FloatArray = NDArray[np.float64]


class WheelEstimator:
    """Matches one wheel at a time against one library, on its own signatures (the base of
    :class:`~detector.estimate.Estimator`)."""

    def __init__(self, library: Library | LibraryModel, config: EstimateConfig | None = None):
        self.model = library if isinstance(library, LibraryModel) else LibraryModel(library, config)
        self.config = self.model.config
        self.hyp = _hypotheses(self.model)

    @property
    def version(self) -> str:
        return self.model.version

    # -- the track

    def track_scale(self, analysis: PassAnalysis) -> tuple[float, str | None]:
        """Ratio of the pass's influence-line peak S(0) to the library's, and a note when the
        station's track differs from the library's by more than ``track_tolerance``.

        The measured dynamic pad forces are divided by this ratio before matching: the share of
        a strike that reaches the nearest pads grows with the track's stiffness as the static
        share S(0) does (docs/detector.md, "A station whose track differs")."""
        ratio = float(analysis.influence_line.peak) / self.model.influence_peak
        if abs(ratio - 1) <= self.config.track_tolerance:
            return ratio, None
        what = "stiffer" if ratio > 1 else "softer"
        return ratio, (
            f"the station's track is {what} than the library's (influence-line peak "
            f"{analysis.influence_line.peak:.3f} vs {self.model.influence_peak:.3f}): pad "
            f"forces scaled by {1 / ratio:.2f}, larger model error; a library of the matching "
            "track class would be better"
        )

    def judged(self, wheel: WheelAnalysis) -> list[Impact]:
        """The impacts the estimate matches: the wheel's own that enough sensors saw."""
        return [i for i in wheel.wheel_impacts if i.observable]

    def estimate_alone(
        self,
        wheel: WheelAnalysis,
        analysis: PassAnalysis,
        *,
        radius_m: float | None = None,
    ) -> WheelEstimate:
        """The estimate of one wheel on its own signatures (no joint match: for a wheel whose
        strikes overlap no other's, or to compare)."""
        return self._estimate_one(wheel, analysis, radius_m=radius_m)

    def _estimate_one(
        self,
        wheel: WheelAnalysis,
        analysis: PassAnalysis,
        *,
        radius_m: float | None = None,
    ) -> WheelEstimate:
        """The estimate of one wheel on its own signatures."""
        model, cfg, hyp = self.model, self.config, self.hyp
        speed = wheel.speed_m_s * 3.6
        load = wheel.static_load_n / 1e3
        notes: list[str] = []
        if not model.speeds[0] <= speed <= model.speeds[-1]:
            notes.append(
                f"speed {speed:.0f} km/h outside the library's {model.speeds[0]:g}–"
                f"{model.speeds[-1]:g} km/h: its nearest speed is used"
            )
        if not model.loads[0] * 0.97 <= load <= model.loads[-1] * 1.03:
            notes.append(
                f"wheel load {load:.0f} kN outside the library's {model.loads[0]:g}–"
                f"{model.loads[-1]:g} kN: its nearest load is used"
            )
        ratio, track_note = self.track_scale(analysis)
        if track_note:
            notes.append(track_note)
        mismatch = max(0.0, abs(ratio - 1) - cfg.track_tolerance) if track_note else 0.0
        force, det, hforce = model.at(speed, load, signatures=False)[1:]
        r_weights = self._radius_weights(radius_m)
        floor_kn = max(analysis.health.noise_floor_n.get(wheel.rail, 200.0), 1.0) / 1e3
        impacts = self.judged(wheel)
        hf_mean = float((r_weights[:, None] * hforce).sum(axis=0).mean())
        # force of every hypothesis: position-averaged, radius-weighted
        f_curve = np.einsum("r,crp->c", r_weights, force) / force.shape[2]
        f_hyp = hyp.mix @ f_curve + (1 - hyp.mix.sum(axis=1)) * hf_mean
        if not impacts:
            loglik = self._not_detected(det, r_weights, floor_kn)
            return self._summarise(loglik, f_hyp, None, None, notes, speed)
        # the signatures are not interpolated between grid speeds and loads (their sharp
        # features move with speed and load): the posterior is made at each of the grid nodes
        # around the wheel's speed and load (two speeds × two or three loads), and the heights
        # are interpolated between them, quantile by quantile
        nodes = self.node_weights(speed, load)
        ctx = (impacts, r_weights, floor_kn, speed, ratio, mismatch)
        parts = [(weight, *self.node_part(iv, il, *ctx)) for (iv, il), weight in nodes.items()]
        return self._combine(parts, notes, speed)

    def node_weights(self, speed_kmh: float, load_kn: float) -> dict[tuple[int, Any], float]:
        """The nodes (speed index, load index, or for the ``signature*`` load interpolations
        the grid loads' weights in the signatures) whose posteriors make the wheel's, with
        their weights: linear in speed, and in load as ``load_interpolation`` says."""
        model, method = self.model, self.config.load_interpolation
        by_speed = load_weights(model.speeds, speed_kmh, self.config.speed_interpolation)
        corners: dict[tuple[int, Any], float] = {}
        if method.startswith("signature"):
            inner = "log" if method == "signature-log" else "linear"
            mixed = tuple(load_weights(model.loads, load_kn, inner))
            for iv, fv in by_speed:
                if fv != 0:
                    corners[(iv, mixed)] = corners.get((iv, mixed), 0.0) + fv
            return corners
        by_load = load_weights(model.loads, load_kn, method)
        for iv, fv in by_speed:
            for il, fl in by_load:
                if fv != 0 and fl != 0:
                    corners[(iv, il)] = corners.get((iv, il), 0.0) + fv * fl
        return corners

    def node_part(
        self,
        iv: int,
        il: int | Sequence[tuple[int, float]],
        impacts: Sequence[Impact],
        r_weights: FloatArray,
        floor_kn: float,
        speed: float,
        ratio: float,
        mismatch: float,
    ) -> tuple[FloatArray, FloatArray, Match | None]:
        """log-likelihood of every hypothesis at grid node (speed ``iv``, load ``il``) for the
        wheel's impacts, each hypothesis's peak contact force there, and the best match of the
        strongest impact."""
        model, hyp = self.model, self.hyp
        dyn_c, force_c, healthy_c = model.at_node(iv, il, speed)
        curves = _NodeCurves.of(dyn_c)
        hf_c = float((r_weights[:, None] * healthy_c).sum(axis=0).mean())
        f_c = np.einsum("r,crp->c", r_weights, force_c) / force_c.shape[2]
        f_hyp_c = hyp.mix @ f_c + (1 - hyp.mix.sum(axis=1)) * hf_c
        total = np.zeros(len(hyp.kind))
        best: tuple[float, Match | None] = (-math.inf, None)
        for imp in impacts:
            ll, m = self._impact(imp, curves, r_weights, floor_kn, speed, ratio, mismatch)
            total += ll
            if imp.dynamic_pad_force_n > best[0]:
                best = (imp.dynamic_pad_force_n, m)
        return total, f_hyp_c, best[1]

    def _combine(
        self,
        parts: list[tuple[float, FloatArray, FloatArray, Match | None]],
        notes: list[str],
        speed_kmh: float,
    ) -> WheelEstimate:
        """One estimate from the posteriors at several grid nodes (weights sum to 1; with
        quadratic load interpolation some are negative): the quantile functions of the height
        are combined with the weights (geometrically with ``load_interpolation = "log"``)."""
        hyp, cfg = self.hyp, self.config
        levels = np.linspace(0.0, 1.0, 1001)
        quants = []
        weights = []
        p_kind = {"healthy": 0.0, "scale": 0.0, "flat": 0.0}
        force = 0.0
        residual = 0.0
        kinds = np.array(hyp.kind)
        best_w, match = -math.inf, None
        for weight, loglik, f_hyp, m in parts:
            lp = loglik + hyp.log_prior
            w = np.exp(lp - lp.max())
            w /= w.sum()
            for k in p_kind:
                p_kind[k] += weight * float(w[kinds == k].sum())
            edges, cdf = _cdf(hyp.height, w, cfg.height_step_mm)
            quants.append(np.interp(levels, cdf, edges))
            weights.append(weight)
            force += weight * float(w @ f_hyp)
            if m is not None:
                residual += weight * m.residual
                if weight > best_w:
                    best_w, match = weight, m
        q = np.array(quants)
        wts = np.array(weights)[:, None]
        quant = (wts * q).sum(axis=0)
        if cfg.height_combination == "geometric" or cfg.load_interpolation == "log":
            positive = np.all(q > 0, axis=0)
            logq = np.log(np.where(positive, q, 1.0))
            quant = np.where(positive, np.exp((wts * logq).sum(axis=0)), quant)
        p_kind = {k: min(1.0, max(0.0, v)) for k, v in p_kind.items()}
        total = sum(p_kind.values())
        p_kind = {k: v / total for k, v in p_kind.items()} if total > 0 else p_kind
        residual = max(0.0, residual)
        quant = np.maximum(quant, 0.0)
        edges = np.maximum.accumulate(quant)
        cdf = levels
        return self._summarise_cdf(edges, cdf, p_kind, force, match, residual, notes, speed_kmh)

    def _radius_weights(self, radius_m: float | None) -> FloatArray:
        radii = self.model.radii
        w = np.zeros(len(radii))
        if radius_m is None:
            w[:] = 1.0 / len(radii)
        else:
            a, b, t = _bracket(radii, radius_m)
            w[a] += 1 - t
            w[b] += t
        return w

    def _not_detected(self, det: FloatArray, r_weights: FloatArray, floor_kn: float) -> FloatArray:
        """log P(no impact found | hypothesis): its strike stays below the threshold."""
        cfg = self.config
        threshold = max(cfg.detection_min_dynamic_n / 1e3, cfg.detection_threshold_sigma * floor_kn)
        a = np.einsum("hc,crp->hrp", self.hyp.mix, det)  # (h, r, p)
        spread = cfg.detection_spread * a + floor_kn
        p = ndtr((threshold - a) / spread)
        p = np.einsum("r,hrp->h", r_weights, p) / det.shape[2]
        return np.log(np.clip(p, 1e-300, 1.0))

    def _impact(
        self,
        imp: Impact,
        curves: _NodeCurves,
        r_weights: FloatArray,
        floor_kn: float,
        speed_kmh: float,
        ratio: float,
        mismatch: float,
    ) -> tuple[FloatArray, Match]:
        """log-likelihood of every hypothesis for one impact, and the best match."""
        model, cfg, hyp = self.model, self.config, self.hyp
        sig = imp.signature
        measured = np.asarray(sig.dynamic_n, dtype=float) / 1e3 / ratio  # (J, N) kN
        n_s = measured.shape[1]
        t = sig.start_s + np.arange(n_s) / sig.sample_rate_hz
        d = np.asarray(sig.distance_m, dtype=float)
        v = speed_kmh / 3.6
        xi0s = np.arange(cfg.xi0_min_m, cfg.xi0_max_m + 1e-9, cfg.xi0_step_m)
        pa, ka, pb, kb, ok, wp, ia, wx, inside = _alignment(model, d, t, xi0s, v)
        n_k = len(model.offsets)
        # bilinear in (position, ξ), gathered straight from the flattened (p, K, S) axes
        n_c, n_r, _, _, n_x = curves.shape
        flat, flat_t = curves.flat, curves.flat_t
        present = np.any(measured != 0.0, axis=0)  # samples inside the recording
        valid = ok[:, :, None] & inside[:, None, :] & present[None, None, :]
        base_a = ((pa * n_k + ka) * n_x).astype(np.int64)
        base_b = ((pb * n_k + kb) * n_x).astype(np.int64)
        wp32 = wp.astype(np.float32)
        ia64 = ia.astype(np.int64)
        measured32 = measured.astype(np.float32)
        peak = float(np.abs(measured).max())
        var0 = np.float32(floor_kn**2 + (cfg.model_error_peak * peak) ** 2)
        temper = max(1.0, cfg.correlation_s * sig.sample_rate_hz)

        err32 = np.float32(cfg.model_error + mismatch)
        # stage 1: the native curves at every alignment, interpolated and scored in one pass
        # (no curves kept), and a healthy wheel (a zero curve); keep the alignments where some
        # curve fits within 25 log units of the best
        n_g = len(xi0s)
        ll_curves = np.empty((n_c * n_r, n_g))
        _bilinear_loglik(
            flat_t, base_a, base_b, wp32, ia64, wx, valid, measured32, var0, err32,
            float(temper), ll_curves,
        )  # fmt: skip
        ll_healthy = np.empty((1, 1, n_g))
        zero = np.zeros((1, 1, n_g, *measured.shape), dtype=np.float32)
        _tempered_loglik(zero, measured32, valid, var0, err32, float(temper), ll_healthy)
        best_g = np.maximum(ll_curves.max(axis=0), ll_healthy[0, 0])
        keep = np.flatnonzero(best_g >= best_g.max() - 25.0)
        # the native curves (c, r, kept g, J, N) at the kept alignments
        sub = np.empty((n_c * n_r, len(keep), *wp.shape[1:], n_s), dtype=np.float32)
        _bilinear_curves(
            flat, base_a[keep], base_b[keep], wp32[keep], ia64[keep], wx[keep], valid[keep], sub
        )
        sub = sub.reshape(n_c, n_r, *sub.shape[1:])
        # stage 2: every fine hypothesis (a sparse linear mix of the native curves) at the kept
        # alignments, mixed and scored in one pass
        ll = np.empty((len(hyp.kind), n_r, len(keep)))
        _mixed_loglik(
            sub,
            hyp.mix_index,
            hyp.mix_weight,
            np.ascontiguousarray(valid[keep]),
            measured32,
            var0,
            err32,
            float(temper),
            ll,
        )
        # the fit's own quality: where the best match misses by more than the noise model
        # allows (reduced chi-square above 1), every variance is scaled up by it (Birge ratio)
        n_valid = max(1, int(valid[keep].sum(axis=(1, 2)).max()))
        birge = max(1.0, -2.0 * temper * float(ll.max()) / n_valid)
        self.last_birge = birge
        ll = ll / birge
        ll_g = _logsumexp(ll, axis=2) - math.log(len(xi0s))  # (h, r)
        with np.errstate(divide="ignore"):
            ll_h = _logsumexp(ll_g + np.log(r_weights)[None, :], axis=1)
        # best match: the MAP hypothesis at its best radius and alignment
        post = ll + hyp.log_prior[:, None, None]
        hi, ri, gk = np.unravel_index(int(np.argmax(post)), post.shape)
        gi = int(keep[gk])
        best = np.einsum("c,cjn->jn", hyp.mix[hi].astype(np.float32), sub[:, ri, gk])
        mask = valid[gi]
        num = float((((measured - best) * mask) ** 2).sum())
        den = float(((measured * mask) ** 2).sum())
        # the misfit beyond what the station's own noise floor explains (a perfect match
        # still leaves the noise): sensor noise must not make a good match "unclassified"
        noise = float(mask.sum()) * (floor_kn / ratio) ** 2
        residual = math.sqrt(max(num - noise, 0.0) / den) if den > 0 else 1.0
        match = Match(
            kind=hyp.kind[hi],
            height_mm=float(hyp.height[hi]),
            length_mm=float(hyp.length[hi]),
            radius_m=float(model.radii[ri]),
            xi0_m=float(xi0s[gi]),
            residual=residual,
            sleepers=tuple(sig.sleepers),
            sample_rate_hz=float(sig.sample_rate_hz),
            start_s=float(sig.start_s),
            measured_kn=(measured * ratio).astype(np.float32),
            predicted_kn=(np.where(mask, best, 0.0) * ratio).astype(np.float32),
            hypothesis=int(hi),
            radius_index=int(ri),
        )
        return ll_h, match

    def _summarise(
        self,
        loglik: FloatArray,
        f_hyp: FloatArray,
        match: Match | None,
        residual: float | None,
        notes: list[str],
        speed_kmh: float,
    ) -> WheelEstimate:
        hyp, cfg = self.hyp, self.config
        lp = loglik + hyp.log_prior
        w = np.exp(lp - lp.max())
        w /= w.sum()
        kinds = np.array(hyp.kind)
        p_kind = {k: float(w[kinds == k].sum()) for k in ("healthy", "scale", "flat")}
        edges, cdf = _cdf(hyp.height, w, cfg.height_step_mm)
        return self._summarise_cdf(
            edges, cdf, p_kind, float(w @ f_hyp), match, residual, notes, speed_kmh
        )

    def _summarise_cdf(
        self,
        edges: FloatArray,
        cdf: FloatArray,
        p_kind: dict[str, float],
        force: float,
        match: Match | None,
        residual: float | None,
        notes: list[str],
        speed_kmh: float,
    ) -> WheelEstimate:
        cfg, model = self.config, self.model
        edges, cdf = with_discrepancy(edges, cdf, speed_kmh, cfg)

        def quantile(q: float) -> float:
            return float(np.interp(q, cdf, edges))

        def above(x: float) -> float:
            i = np.searchsorted(edges, x, side="right")
            if i == 0:
                return 1.0
            if i >= len(edges):
                return 0.0
            e0, e1 = edges[i - 1], edges[i]
            c = cdf[i - 1] + (cdf[i] - cdf[i - 1]) * ((x - e0) / (e1 - e0) if e1 > e0 else 1.0)
            return float(np.clip(1.0 - c, 0.0, 1.0))

        q05, q50, q95 = quantile(0.05), quantile(0.5), quantile(0.95)
        low, mid, high = min(q05, q50), q50, max(q95, q50)
        p_ex = {f"{x:.1f}": above(x) for x in (0.5, 1.0)}
        if match is None:
            defect = "healthy" if p_kind["healthy"] >= 0.5 else max(p_kind, key=lambda k: p_kind[k])
        else:
            defect = max(("scale", "flat"), key=lambda k: p_kind[k])
            if p_kind["healthy"] > 0.5:
                defect = "healthy"
            if residual is not None and residual > cfg.unclassified_residual:
                defect = "unclassified"
                notes.append(
                    f"best match leaves a residual of {residual:.2f} (threshold "
                    f"{cfg.unclassified_residual:g}): nothing in the library explains the impact"
                )
        top = float(model.scale_heights[-1])
        beyond = bool(high >= top - 1e-9 and p_kind["scale"] > 0.05)
        if beyond:
            notes.append(f"the interval reaches the library's highest scale ({top:g} mm)")
        return WheelEstimate(
            defect=defect,
            height_mm=mid,
            low_mm=low,
            high_mm=high,
            p_exceeds=p_ex,
            p_kind=p_kind,
            residual=residual,
            impact_force_kn=force,
            beyond_range=beyond,
            match=match,
            notes=tuple(notes),
            _cdf=(edges, cdf),
        )
