"""The second model against the project's simulator, by numbers only (docs/detector.md).

    python -m benchmarks.reference_model.compare_project

Runs the same single-wheel strikes on the project's fast path (``simulator.fast``, the
paper's case geometry: R_W = 0.495 m, the strike mid-bay, 2·10⁻⁵ s) and on this model, and
prints peak contact force, peak pad force and how alike the pad-load histories of the four most
loaded sleepers are (correlation of their changes over 60 ms around the strike, and the RMS
difference over the peak change). This module imports the simulator to *run* it for the
comparison; the second model's physics does not use it.
"""

from __future__ import annotations

import numpy as np

from .params import TrackParams, VehicleParams, single_spring_roadbed
from .profile import Defect
from .track import cached
from .wheel import simulate

CASES = ((60, 1.2, 80, 60), (40, 2.0, 100, 100), (100, 0.8, 60, 100), (30, 1.5, 100, 40))
"""(speed km/h, height mm, length mm, wheel load kN)."""


def main() -> None:
    from simulator.fast import simulate as fast_simulate
    from simulator.params import paper_case

    radius = 0.495
    for v, h, length, q in CASES:
        case = paper_case(
            speed_kmh=v,
            height_mm=h,
            length_mm=length,
            load_kn=q,
            impact_time=0.05,
            duration=0.1,
            dt=2e-5,
        )
        res = fast_simulate(case).arrays
        tp, pp = res["time"], res["pad_force"][:, 40:50]  # sleepers 41…50; bay 44 struck
        f_proj = float(res["normal_force"].max())
        speed = v / 3.6
        for label, params in (
            ("two-level roadbed", TrackParams()),
            ("one spring", single_spring_roadbed()),
        ):
            tr = cached(params)
            x_hit = tr.sleeper_x[15] + 0.5 * params.sleeper_spacing
            run = simulate(
                tr,
                list(range(12, 22)),  # sleeper 15 plays the project's 44
                VehicleParams(q * 1e3),
                radius,
                Defect("scale", length * 1e-3, h * 1e-3, angle=speed * 0.05 / radius),
                x_hit - speed * 0.05,
                speed * 0.1,
                speed,
                dt=1e-5,
                out_every=5,
            )
            tm = np.arange(len(run.force)) * run.out_dt
            pm = np.stack([np.interp(tp, tm, run.pads[:, j]) for j in range(10)], axis=1)
            sel = (tp > 0.03) & (tp < 0.09)
            a, b = pp[sel] - pp[sel][0], pm[sel] - pm[sel][0]
            top = np.argsort(pp[sel].max(axis=0))[-4:]
            corr = [float(np.corrcoef(a[:, j], b[:, j])[0, 1]) for j in top]
            rms = float(np.sqrt(np.mean((a[:, top] - b[:, top]) ** 2)) / np.abs(a[:, top]).max())
            print(
                f"{v} km/h, {h} mm × {length} mm, {q} kN, {label}: peak F {f_proj / 1e3:.1f} "
                f"(project) / {run.force.max() / 1e3:.1f} kN, peak pad {pp.max() / 1e3:.1f} / "
                f"{pm.max() / 1e3:.1f} kN, correlation {min(corr):.2f}–{max(corr):.2f}, "
                f"RMS difference {rms:.2f} of the peak change"
            )


if __name__ == "__main__":
    main()
