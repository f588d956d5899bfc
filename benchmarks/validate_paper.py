"""Validation runs against the scale paper: the figures of docs/validation.md.

Runs the paper's case (h_max = 2 mm, L = 100 mm, 100 kN, R_W = 0.495 m) over its full 1.7 s at
40 km/h with the impact mid-bay between sleepers 44 and 45 and over sleeper 44, short windows
around one impact at 40, 60, 80 and 100 km/h, and the sensitivity of max F_N and max pad force
to each open modelling choice. Prints the tables and writes them as JSON.

    python benchmarks/validate_paper.py [--quick] [--out docs/validation-results.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from simulator.params import Case, paper_case
from simulator.solver import simulate


def _with(case: Case, **sections: dict[str, Any]) -> Case:
    data = case.model_dump()
    for section, values in sections.items():
        data[section].update(values)
    return Case.model_validate(data)


def _row(case: Case, impact: float | None = None) -> dict[str, Any]:
    """Figures of a run; with ``impact`` [s], of the impact within half a revolution of it."""
    result = simulate(case)
    if impact is None:
        s = result.summary()
        inside = np.ones(len(result.arrays["time"]), dtype=bool)
    else:
        half = np.pi * case.wheel.r_w / case.speed
        s = result.window_summary(impact - half, impact + half)
        inside = np.abs(result.arrays["time"] - impact) <= half
    top, before, after = result.loaded_sleepers(inside)
    acc = result.arrays["acceleration"][inside]
    return {
        **s,
        "loaded_sleepers_before_after": [before, after],
        "most_loaded_sleeper": top,
        "pad_to_contact_ratio": s["peak_pad_force_kn"] / s["peak_contact_force_kn"],
        "min_acceleration_m_s2": {
            name: float(acc[:, i].min())
            for i, name in enumerate(("car_body", "bogie", "wheelset", "contact_mass"))
        },
    }


def short_window(speed_kmh: float, fraction: float = 0.5, dt: float = 5e-6) -> Case:
    """One impact at t = 0.04 s, between sleepers 44 and 45 (or over 44 for fraction 0)."""
    return paper_case(
        speed_kmh=speed_kmh, impact_time=0.04, duration=0.07, impact_fraction=fraction, dt=dt
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="skip the two 1.7 s runs")
    parser.add_argument("--only-paper", action="store_true", help="only the two 1.7 s runs")
    parser.add_argument("--out", type=Path, default=Path("docs/validation-results.json"))
    args = parser.parse_args()
    started = time.perf_counter()
    results: dict[str, Any] = {}
    if not args.quick:
        results["paper_mid_bay"] = _row(paper_case(), impact=1.637)
        results["paper_over_sleeper"] = _row(paper_case(impact_fraction=0.0), impact=1.637)
    if args.only_paper:
        args.out.write_text(json.dumps(results, indent=2) + "\n")
        for key, r in results.items():
            print(key, json.dumps(r))
        return
    results["speeds"] = {str(v): _row(short_window(v)) for v in (40, 60, 80, 100)}
    results["speeds_over_sleeper"] = {str(v): _row(short_window(v, 0.0)) for v in (40, 100)}
    base = short_window(40)
    scale = base.wheel.defects[0]
    boxy = scale.model_copy(
        update={
            "layers": (
                scale.layers[0],
                *(layer.model_copy(update={"n_z": 4.0}) for layer in scale.layers[1:]),
            )
        }
    )
    reversed_scale = scale.model_copy(
        update={
            "layers": (
                scale.layers[0],
                *(layer.model_copy(update={"centre": -layer.centre}) for layer in scale.layers[1:]),
            )
        }
    )
    symmetric_scale = scale.model_copy(
        update={
            "layers": (
                scale.layers[0],
                *(layer.model_copy(update={"centre": 0.0}) for layer in scale.layers[1:]),
            )
        }
    )

    def with_scale(defect: Any) -> Case:
        return base.model_copy(
            update={"wheel": base.wheel.model_copy(update={"defects": (defect,)})}
        )

    variants: dict[str, Case] = {
        "default": base,
        "damping: Lankarani–Nikravesh": _with(base, contact={"damping_law": "lankarani_nikravesh"}),
        "damping: none": _with(base, contact={"damping_law": "none"}),
        "dampers: named layout": _with(base, vehicle={"damper_layout": "named"}),
        "friction: tanh": _with(base, contact={"friction_regularisation": "tanh"}),
        "Hertz: rail crown 0.5 m": _with(base, track={"rail_crown_radius": 0.5}),
        "Hertz: rail crown 0.2 m": _with(base, track={"rail_crown_radius": 0.2}),
        "scale: Fourier NH = 401": _with(base, wheel={"representation": "fourier"}),
        "scale: boxy upper layers (n_Z = 4)": with_scale(boxy),
        "scale: reversed (highest part trailing)": with_scale(reversed_scale),
        "scale: symmetric layers (Z_k0 = 0)": with_scale(symmetric_scale),
        "contact: 2000 elements": _with(base, contact={"n_elements_min": 2000}),
        "dt = 1e-5 s": short_window(40, dt=1e-5),
    }
    results["sensitivity"] = {name: _row(case) for name, case in variants.items()}
    results["wall_time_s"] = time.perf_counter() - started
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=2) + "\n")

    def line(name: str, r: dict[str, Any]) -> str:
        a = r["peak_acceleration_m_s2"]
        return (
            f"| {name} | {r['peak_contact_force_kn']:.1f} | {r['peak_friction_force_kn']:.1f} | "
            f"{r['peak_slip_speed_m_s']:.4f} | {r['peak_pad_force_kn']:.1f} | "
            f"{r['loaded_sleepers_each_side']} | {a['wheelset']:.0f} | {a['bogie']:.1f} | "
            f"{a['car_body']:.2f} |"
        )

    print("| run | F_N kN | F_T kN | slip m/s | F_pad kN | loaded/side | a_bg2 | a_bg3 | a_bg4 |")
    print("|---|---|---|---|---|---|---|---|---|")
    for key in ("paper_mid_bay", "paper_over_sleeper"):
        if key in results:
            print(line(key, results[key]))
    for v, r in results["speeds"].items():
        print(line(f"{v} km/h mid-bay (window)", r))
    for v, r in results["speeds_over_sleeper"].items():
        print(line(f"{v} km/h over sleeper (window)", r))
    for name, r in results["sensitivity"].items():
        print(line(name, r))
    print(f"wall time {results['wall_time_s']:.0f} s")


if __name__ == "__main__":
    main()
