"""Estimate: a wheel's defect and scale height from its impact signatures and the library.

For every wheel of a :class:`~detector.analysis.PassAnalysis`, the measured signature of each of
its impacts (the dynamic pad force at the nearest sensors, :class:`~detector.impacts.
ImpactSignature`) is compared with the library's prediction for every hypothesis — healthy, a
scale of height h and length L, a flat of length L — at the wheel's speed and static load
(interpolated between the library's grid points), at every place of the defect relative to the
sensors (interpolated between the library's impact positions), for every wheel radius of the
library (marginalised: the station does not know it). The likelihood of a hypothesis is a
Gaussian one whose variance is the station's noise floor plus a model error, tempered for the
correlation of neighbouring samples; with a prior, it gives a posterior over the height. A
model-discrepancy term in height (Kennedy & O'Hagan 2001), calibrated on a calibration set
(detector.calibration), adds what the library cannot know (the station's track, off-grid radii
and lengths, interpolation); from the result come the point estimate (median), the 90 %
interval, P(h > 0.5 mm) and P(h > 1.0 mm).
docs/detector.md ("Estimate") gives the method, every setting, and how it was calibrated.

A wheel without an impact is judged by what the station would have seen: the likelihood of a
hypothesis is the probability that its strike stays below the detection threshold of the
analysis, so a wheel with no impact is healthy unless a scale too small to be seen is possible
(at low speed and load the interval then says so).

Pure numerics; SI units inside but for the library's kN, km/h and mm (named so).

The estimate's parts: its settings and results (detector.estimate_types), the library
arranged for matching and the hypotheses (detector.estimate_model), the likelihood kernels
(detector.estimate_kernels), the height posterior and the model discrepancy
(detector.estimate_posterior), one wheel on its own signatures (detector.estimate_wheel); this
module holds the :class:`Estimator` with the joint match of overlapping strikes, and re-exports
the public names of them all (and, for the tests that import them from here, the private
kernels and hypotheses).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from detector.analysis import Impact, PassAnalysis, WheelAnalysis
from detector.estimate_kernels import _bilinear_curves as _bilinear_curves
from detector.estimate_kernels import _bilinear_loglik as _bilinear_loglik
from detector.estimate_kernels import _logsumexp as _logsumexp
from detector.estimate_kernels import _mixed_loglik as _mixed_loglik
from detector.estimate_kernels import _tempered_loglik as _tempered_loglik
from detector.estimate_model import LibraryModel, _alignment, _NodeCurves, load_weights
from detector.estimate_model import _Hypotheses as _Hypotheses
from detector.estimate_model import _hypotheses as _hypotheses
from detector.estimate_posterior import cdf_at, with_discrepancy
from detector.estimate_types import EstimateConfig, Match, WheelEstimate
from detector.estimate_wheel import WheelEstimator
from simulator.library import LibraryError

__all__ = [
    "EstimateConfig",
    "Estimator",
    "LibraryModel",
    "Match",
    "WheelEstimate",
    "WheelEstimator",
    "cdf_at",
    "estimate_pass",
    "load_weights",
    "select_library",
    "with_discrepancy",
]

FloatArray = NDArray[np.float64]


class Estimator(WheelEstimator):
    """Matches wheels against one library (build once, use for many passes)."""

    # -- one wheel

    def estimate(
        self,
        wheel: WheelAnalysis,
        analysis: PassAnalysis,
        *,
        radius_m: float | None = None,
    ) -> WheelEstimate:
        """The estimate of one wheel of ``analysis`` (``radius_m``: the wheel's radius when
        known, else every radius of the library is taken as equally likely). A wheel whose
        strike overlaps another wheel's is matched jointly with it (:meth:`joint_estimates`;
        each wheel at its own recorded radius there)."""
        key = _wheel_key(wheel)
        pairs = self._overlaps(analysis)
        if any(key in (_wheel_key(analysis.wheels[a]), _wheel_key(analysis.wheels[b]))
               for (a, _), (b, _) in pairs):  # fmt: skip
            joint = self.joint_estimates(analysis, pairs)
            for w, e in joint.items():
                if _wheel_key(analysis.wheels[w]) == key:
                    return e
        return self._estimate_one(wheel, analysis, radius_m=radius_m)

    # -- strikes that overlap: matched jointly

    def _overlaps(self, analysis: PassAnalysis) -> list[tuple[tuple[int, int], tuple[int, int]]]:
        """Pairs of strikes ((wheel, impact), (wheel, impact)), indices into ``analysis.wheels``
        and each wheel's ``impacts``, of two wheels of one rail close enough in time and along
        the rail that each may ring in the other's signature."""
        cfg = self.config
        sign = 1.0 if analysis.direction == "increasing" else -1.0
        strikes = []
        for w, wheel in enumerate(analysis.wheels):
            if wheel.covered_m < wheel.circumference_m:
                continue  # not estimated
            judged = set(map(id, self.judged(wheel)))
            for i, imp in enumerate(wheel.impacts):
                if id(imp) in judged:
                    strikes.append((w, i, imp))
        pairs = []
        for n, (wa, ia, a) in enumerate(strikes):
            for wb, ib, b in strikes[n + 1 :]:
                if wb == wa or a.rail != b.rail:
                    continue
                if abs(a.time_s - b.time_s) > cfg.overlap_s:
                    continue
                if abs(sign * (a.position_m - b.position_m)) > cfg.overlap_reach_m + 1e-9:
                    continue
                pairs.append(((wa, ia), (wb, ib)))
        return pairs

    def joint_estimates(
        self,
        analysis: PassAnalysis,
        pairs: list[tuple[tuple[int, int], tuple[int, int]]] | None = None,
    ) -> dict[int, WheelEstimate]:
        """Estimates of the wheels whose strikes overlap another wheel's on the same sensors,
        by index into ``analysis.wheels`` (the others are not in it).

        The measured signature of a strike is the sum of the strikes that ring in it. Each
        wheel keeps its own hypotheses; the sum is matched by subtract-and-refit (backfitting,
        Hastie & Tibshirani 1990, *Generalized Additive Models*, ch. 4; a Gauss–Seidel sweep
        over the wheels): every wheel's strikes are matched with the other wheels' predicted
        strikes (their best match, at their own speed, load and alignment) taken out of its
        signatures, in pass order, each wheel's best match updated before the next is fitted,
        until no wheel's best match (hypothesis, radius, alignment: a discrete point) moves —
        a fixed point, where each wheel's estimate is the one given the others' — or
        ``overlap_rounds`` rounds (the note says so). The first wheel of the first round is
        matched alone (no prediction of the others yet)."""
        pairs = self._overlaps(analysis) if pairs is None else pairs
        if not pairs:
            return {}
        sources: dict[tuple[int, int], list[tuple[int, int]]] = {}
        for a, b in pairs:
            sources.setdefault(a, []).append(b)
            sources.setdefault(b, []).append(a)
        group = sorted({w for a, b in pairs for w in (a[0], b[0])})
        predictions: dict[tuple[int, int], tuple[Any, ...]] = {}
        node_cache: dict[tuple[int, Any, float], np.ndarray] = {}
        out: dict[int, WheelEstimate] = {}
        ratio = self.track_scale(analysis)[0]
        settled = False
        rounds = 0
        for rounds in range(1, max(1, self.config.overlap_rounds) + 1):
            moved = False
            for w in group:
                wheel = analysis.wheels[w]
                impacts = list(wheel.impacts)
                for i, imp in enumerate(impacts):
                    srcs = [s for s in sources.get((w, i), []) if s in predictions]
                    if srcs:
                        impacts[i] = self._less(imp, [predictions[s] for s in srcs], analysis)
                alone = dataclasses.replace(wheel, impacts=tuple(impacts))
                est = self._estimate_one(alone, analysis, radius_m=_radius_of(wheel))
                for i, imp in enumerate(impacts):
                    if (w, i) not in sources:
                        continue
                    pred = self._prediction(alone, imp, analysis, ratio, node_cache)
                    old = predictions.get((w, i))
                    if old is None or old[:4] != pred[:4]:
                        moved = True
                    predictions[(w, i)] = pred
                out[w] = est
            if not moved and rounds > 1:
                settled = True
                break
        for w, est in out.items():
            others = sorted({s[0] for (ww, _), ss in sources.items() if ww == w for s in ss})
            with_ = ", ".join(
                f"vehicle {analysis.wheels[o].vehicle} axle {analysis.wheels[o].axle} "
                f"{analysis.wheels[o].side}"
                for o in others
            )
            note = f"its strike overlaps that of {with_} on the same sensors: matched jointly " + (
                f"(settled after {rounds} rounds)"
                if settled
                else f"(still moving after {rounds} rounds: less certain)"
            )
            out[w] = dataclasses.replace(est, notes=(*est.notes, note), joint_rounds=rounds,
                                         joint_settled=settled)  # fmt: skip
        return out

    def _prediction(
        self,
        wheel: WheelAnalysis,
        imp: Impact,
        analysis: PassAnalysis,
        ratio: float,
        node_cache: dict[tuple[int, Any, float], np.ndarray],
    ) -> tuple[Any, ...]:
        """The best match of one strike (the other wheels' strikes taken out of it), at the
        wheel's heaviest grid node: (hypothesis, radius index, alignment, node, its curves,
        the strike, speed [m/s]) — what :meth:`_less` predicts it from."""
        cfg = self.config
        speed = wheel.speed_m_s * 3.6
        nodes = self.node_weights(speed, wheel.static_load_n / 1e3)
        (iv, il), _ = max(nodes.items(), key=lambda kv: kv[1])
        key = (iv, il, round(speed, 6))
        if key not in node_cache:
            node_cache[key] = self.model.at_node(iv, il, speed)[0]
        dyn_c = node_cache[key]
        _, track_note = self.track_scale(analysis)
        mismatch = max(0.0, abs(ratio - 1) - cfg.track_tolerance) if track_note else 0.0
        floor_kn = max(analysis.health.noise_floor_n.get(wheel.rail, 200.0), 1.0) / 1e3
        r_weights = self._radius_weights(_radius_of(wheel))
        _, m = self._impact(imp, _NodeCurves.of(dyn_c), r_weights, floor_kn, speed, ratio, mismatch)
        return (m.hypothesis, m.radius_index, round(m.xi0_m, 6), (iv, il), dyn_c, imp, speed / 3.6)

    def _less(
        self, target: Impact, sources: list[tuple[Any, ...]], analysis: PassAnalysis
    ) -> Impact:
        """``target`` with the predicted strikes of ``sources`` (other wheels') taken out of its
        signature."""
        sign = 1.0 if analysis.direction == "increasing" else -1.0
        ratio = self.track_scale(analysis)[0]
        sig = target.signature
        measured = np.asarray(sig.dynamic_n, dtype=float)
        present = np.any(measured != 0.0, axis=0)
        total = np.zeros_like(measured)
        t_rel = sig.start_s + np.arange(measured.shape[1]) / sig.sample_rate_hz
        for hyp_i, r_i, xi0, _node, dyn_c, src, v in sources:
            # target's sensors seen from the source wheel at its strike's peak, and the
            # target's samples in the source's time
            dq = sign * (target.position_m - src.position_m)
            d = np.asarray(sig.distance_m, dtype=float) + dq
            t = t_rel + (target.time_s - src.time_s)
            total += 1e3 * ratio * self.predict(dyn_c, hyp_i, r_i, xi0, d, t, v)
        corrected = np.where(present[None, :], measured - total, 0.0).astype(np.float32)
        return dataclasses.replace(target, signature=dataclasses.replace(sig, dynamic_n=corrected))

    def predict(
        self,
        dyn_c: np.ndarray,
        hypothesis: int,
        radius_index: int,
        xi0_m: float,
        distance_m: FloatArray,
        time_s: FloatArray,
        speed_m_s: float,
    ) -> FloatArray:
        """The library's dynamic pad force [kN] of one hypothesis at one radius and alignment,
        at sensors ``distance_m`` ahead of the wheel at the strike's peak and at times
        ``time_s`` from it; 0 outside the library's sensors and window. ``dyn_c``: a grid
        node's curves (c, r, p, K, S) (:meth:`LibraryModel.at_node`)."""
        model = self.model
        row = self.hyp.mix[hypothesis]
        cols = np.flatnonzero(row)
        if not len(cols):
            return np.zeros((len(distance_m), len(time_s)))
        curve = np.tensordot(row[cols], dyn_c[cols, radius_index], axes=(0, 0))  # (p, K, S)
        pa, ka, pb, kb, ok, wp, ia, wx, inside = _alignment(
            model, np.asarray(distance_m, dtype=float), np.asarray(time_s, dtype=float),
            np.array([xi0_m]), speed_m_s,
        )  # fmt: skip
        i0, x1 = ia[0], wx[0].astype(float)
        a = curve[pa[0], ka[0]]  # (J, S)
        b = curve[pb[0], kb[0]]
        va = a[:, i0] * (1 - x1) + a[:, i0 + 1] * x1
        vb = b[:, i0] * (1 - x1) + b[:, i0 + 1] * x1
        w1 = wp[0][:, None]
        out = (1 - w1) * va + w1 * vb
        return np.asarray(np.where(ok[0][:, None] & inside[0][None, :], out, 0.0))


def estimate_pass(
    analysis: PassAnalysis, estimator: Estimator, wheels: Sequence[WheelAnalysis] | None = None
) -> list[WheelEstimate]:
    """Estimates of ``wheels`` (default: every wheel of the analysis); wheels whose strikes
    overlap are matched jointly, once."""
    joint = estimator.joint_estimates(analysis)
    by_key = {_wheel_key(analysis.wheels[w]): e for w, e in joint.items()}
    return [
        by_key.get(_wheel_key(w)) or estimator.estimate_alone(w, analysis)
        for w in (wheels or analysis.wheels)
    ]


def _radius_of(wheel: WheelAnalysis) -> float | None:
    """The wheel's radius from the vehicle register, where the pass records it."""
    r = getattr(wheel, "wheel_radius_m", None)
    return None if r is None else float(r)


def _wheel_key(wheel: WheelAnalysis) -> tuple[int, int, str]:
    return (wheel.axle_index, wheel.vehicle, wheel.rail)


def select_library(analysis: PassAnalysis, estimators: Sequence[Estimator]) -> Estimator:
    """Of several libraries (one per track class), the one whose track's influence line is
    nearest the pass's: the pass's quasi-static response picks its track class."""
    if not estimators:
        raise LibraryError("no library to select from")
    peak = float(analysis.influence_line.peak)
    return min(estimators, key=lambda e: abs(math.log(peak / e.model.influence_peak)))
