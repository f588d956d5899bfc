"""Validation figures of the second model (docs/detector.md, "The second model").

    python -m benchmarks.reference_model.validate [--json OUT]

1. Hertz: C_H and the static approach under 100 kN (R_W = 0.495 m, R65 crown 0.3 m).
2. Track statics against Hetényi's Winkler beam (the supports smeared), load over a sleeper
   and mid-bay: rail deflection and the most loaded pad's share; the sum of pad loads.
3. The paper's case (h = 2 mm, L = 100 mm, 100 kN, R_W = 0.495 m) at 40, 60, 80, 100 km/h,
   struck mid-bay and over a sleeper: peak contact and pad force (the paper: 300 kN and 130 kN
   at 40 km/h; the project's simulator: docs/validation.md).
4. Flats of 50 and 80 mm, fresh and worn, 100 kN, R = 0.46 m, at 40, 70, 100, 130 km/h.
5. Numerics: Δt 2·10⁻⁵ against 5·10⁻⁶ s, cut-off 6 against 10 kHz, on a 3 mm scale and a fresh
   90 mm flat at 160 km/h.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

from .hertz import hertz_constant, static_approach
from .params import TrackParams, VehicleParams
from .profile import Defect
from .track import cached, winkler_deflection
from .wheel import simulate

SLEEPERS = list(range(8, 24))


def strike(
    defect_kind: str,
    length: float,
    height: float,
    shape: str,
    speed_kmh: float,
    *,
    radius: float = 0.495,
    load: float = 100e3,
    fraction: float = 0.5,
    track: TrackParams | None = None,
    dt: float = 2e-5,
) -> dict[str, float]:
    """One strike at bay 15 (fraction of the bay past sleeper 15; 0: over it): peak contact
    force, peak pad force, and the defect's depth [kN, kN, mm]."""
    p = track or TrackParams()
    tr = cached(p)
    x_hit = tr.sleeper_x[15] + fraction * p.sleeper_spacing
    x0 = x_hit - 1.2
    angle = 1.2 / radius  # the defect's centre comes down 1.2 m after the start
    d = Defect(defect_kind, length, height, shape=shape, angle=angle)
    run = simulate(
        tr,
        SLEEPERS,
        VehicleParams(static_load=load),
        radius,
        d,
        x0,
        1.6,
        speed_kmh / 3.6,
        dt=dt,
        out_every=1,
    )
    return {
        "peak_contact_kn": float(run.force.max() / 1e3),
        "peak_pad_kn": float(run.pads.max() / 1e3),
        "depth_mm": 1e3 * d.depth(radius),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    out: dict[str, Any] = {}
    c_h = hertz_constant(0.495)
    out["hertz"] = {"c_h": c_h, "approach_100kn_mm": 1e3 * static_approach(100e3, c_h)}
    approach = 1e3 * static_approach(1e5, c_h)
    print(f"Hertz: C_H = {c_h:.4g} N/m^1.5, approach under 100 kN {approach:.4f} mm")
    p = TrackParams()
    tr = cached(p)
    w_h, share_h = winkler_deflection(p, 100e3)
    rows = {}
    for name, frac in (("over sleeper", 0.0), ("mid-bay", 0.5)):
        x = tr.sleeper_x[15] + frac * p.sleeper_spacing
        i = int(round(x / tr.dx))
        w = 100e3 * tr.static_w[i]
        pads = tr.static_pad[i]
        rows[name] = {
            "deflection_mm": 1e3 * w,
            "vs_hetenyi": w / w_h - 1,
            "max_pad_share": float(pads.max()),
            "pad_sum": float(pads.sum()),
        }
        print(
            f"static, load {name}: w = {1e3 * w:.4f} mm (Hetényi {1e3 * w_h:.4f} mm, "
            f"{100 * (w / w_h - 1):+.2f} %), most loaded pad {pads.max():.4f} of the load "
            f"(Hetényi {share_h:.4f}), Σ pads {pads.sum():.5f}"
        )
    out["static"] = rows | {"hetenyi_mm": 1e3 * w_h, "hetenyi_share": share_h}
    out["modes_kept"] = len(tr.lam)
    paper = {}
    for v in (40, 60, 80, 100):
        for name, frac in (("mid-bay", 0.5), ("over sleeper", 0.0)):
            r = strike("scale", 0.1, 2e-3, "worn", v, fraction=frac)
            paper[f"{v} {name}"] = r
            print(
                f"paper case {v} km/h {name}: peak F {r['peak_contact_kn']:.1f} kN, "
                f"peak pad {r['peak_pad_kn']:.1f} kN"
            )
    out["paper_case"] = paper
    flats = {}
    for shape in ("fresh", "worn"):
        for length in (0.05, 0.08):
            for v in (40, 70, 100, 130):
                r = strike("flat", length, 0.0, shape, v, radius=0.46)
                flats[f"{shape} {1e3 * length:.0f} mm {v} km/h"] = r
                print(
                    f"{shape} flat {1e3 * length:.0f} mm (depth {r['depth_mm']:.2f} mm) {v} km/h: "
                    f"peak F {r['peak_contact_kn']:.1f} kN, peak pad {r['peak_pad_kn']:.1f} kN"
                )
    out["flats"] = flats
    numerics = {}
    for label, kind, length, h, shape in (
        ("scale 3 mm 150 mm", "scale", 0.15, 3e-3, "worn"),
        ("fresh flat 90 mm", "flat", 0.09, 0.0, "fresh"),
    ):
        base = strike(kind, length, h, shape, 160, radius=0.46)
        fine = strike(kind, length, h, shape, 160, radius=0.46, dt=5e-6)
        wide = strike(kind, length, h, shape, 160, radius=0.46, track=replace(p, cutoff_hz=10000.0))
        numerics[label] = {"base": base, "dt_5us": fine, "cutoff_10khz": wide}
        for name, r in (("Δt 5 µs", fine), ("cut-off 10 kHz", wide)):
            print(
                f"numerics, {label} at 160 km/h, {name}: peak F "
                f"{100 * (r['peak_contact_kn'] / base['peak_contact_kn'] - 1):+.2f} %, peak pad "
                f"{100 * (r['peak_pad_kn'] / base['peak_pad_kn'] - 1):+.2f} %"
            )
    out["numerics"] = numerics
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
