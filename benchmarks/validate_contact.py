"""The three normal-contact laws side by side: line, wheel-centre trajectory, elastic half-space.

    python benchmarks/validate_contact.py                 # every case, 2 processes
    python benchmarks/validate_contact.py --quick         # the issue's four cases and the paper's
    python benchmarks/validate_contact.py --out docs/contact-comparison.json

Every case runs on the fast path (Δt = 20 µs, the library's step) three times, once per
``contact.law`` (simulator/contact_laws.py), with the same track, vehicle and defect; the
table gives the peak contact force F_N, the peak pad force, the impact pulse's width (the time
F_N stays above half-way from the static load to its peak, around the peak) and how long the
wheel leaves the rail. The cases: the four of issue #28 (with the independent open-source
code's peak, which drives a Hertz spring along the wheel-centre trajectory of one rigid mass),
the paper's case at 40 and 100 km/h, and a grid of scales (h 0.5–3 mm × L 40–150 mm) and worn
flats (40, 80 mm) at 20, 80 and 160 km/h, 80 kN, R_W = 0.46 m.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from simulator import fast  # noqa: E402
from simulator.params import Case, paper_case  # noqa: E402
from simulator.windows import impact_window  # noqa: E402

LAWS = ("line", "trajectory", "halfspace")
DT = 2.0e-5


@dataclass(frozen=True)
class ContactCase:
    name: str
    defect: str  # scale, flat
    height_mm: float
    length_mm: float
    speed_kmh: float
    load_kn: float
    r_w: float
    reference_kn: float | None = None  # the independent code's peak (issue #28)
    paper: bool = False

    def case(self, law: str) -> Case:
        if self.paper:
            base = paper_case(speed_kmh=self.speed_kmh, impact_time=0.04, duration=0.07, dt=DT)
        else:
            base = impact_window(
                speed_kmh=self.speed_kmh,
                load_kn=self.load_kn,
                defect=self.defect,  # type: ignore[arg-type]
                height_mm=self.height_mm,
                length_mm=self.length_mm,
                r_w=self.r_w,
                fraction=0.5,
                dt=DT,
            )
        return base.model_copy(update={"contact": base.contact.model_copy(update={"law": law})})


def cases(quick: bool) -> list[ContactCase]:
    out = [
        ContactCase("issue-1.08x140", "scale", 1.08, 140, 90, 41, 0.471, 180),
        ContactCase("issue-0.84x102", "scale", 0.84, 102, 85, 80, 0.462, 218),
        ContactCase("issue-1.38x80", "scale", 1.38, 80, 89, 29, 0.462, 373),
        ContactCase("issue-2.40x57", "scale", 2.40, 57, 85, 80, 0.462, 682),
        ContactCase("paper-40", "scale", 2.0, 100, 40, 100, 0.495, 259, paper=True),
        ContactCase("paper-100", "scale", 2.0, 100, 100, 100, 0.495, 499, paper=True),
    ]
    if quick:
        return out
    for v in (20, 80, 160):
        for h in (0.5, 1.0, 2.0, 3.0):
            for length in (40, 80, 150):
                out.append(ContactCase(f"s{h}x{length}@{v}", "scale", h, length, v, 80, 0.46))
        for length in (40, 80):
            out.append(ContactCase(f"flat{length}@{v}", "flat", 0.0, length, v, 80, 0.46))
    return out


def pulse(result: Any, static: float) -> tuple[float, float]:
    """(width [ms] of the pulse above half-way from ``static`` to its peak, contact lost [ms])."""
    t = result.arrays["time"]
    f = result.arrays["normal_force"]
    k = int(np.argmax(f))
    level = static + 0.5 * (f[k] - static)
    lo = k
    while lo > 0 and f[lo - 1] >= level:
        lo -= 1
    hi = k
    while hi < len(f) - 1 and f[hi + 1] >= level:
        hi += 1
    dt = float(t[1] - t[0])
    return (hi - lo + 1) * dt * 1e3, float(np.sum(f <= 0.0)) * dt * 1e3


def run_one(item: tuple[ContactCase, str]) -> dict[str, Any]:
    cc, law = item
    case = cc.case(law)
    start = time.perf_counter()
    result = fast.simulate(case)
    wall = time.perf_counter() - start
    f_n = result.arrays["normal_force"]
    static = float(np.median(f_n[: max(1, len(f_n) // 5)]))  # before the strike
    width, lost = pulse(result, static)
    acc = np.abs(result.arrays["acceleration"]).max(axis=0)
    return {
        "case": cc.name,
        "law": law,
        "f_n_kn": float(result.peaks["normal_force"]) / 1e3,
        "pad_kn": float(result.arrays["pad_force"].max()) / 1e3,
        "pulse_ms": width,
        "lost_ms": lost,
        "wheelset_acc_m_s2": float(acc[2]),
        "wall_s": wall,
    }


def table(rows: list[dict[str, Any]], specs: list[ContactCase]) -> str:
    by = {(r["case"], r["law"]): r for r in rows}
    head = (
        "| case | F_N line | trajectory | half-space | line vs half-space | pad line / traj / "
        "half-space | pulse ms line / traj / hs | lost ms (hs) | independent code |"
    )
    lines = [head, "|" + "---|" * 9]
    for cc in specs:
        r = [by[(cc.name, law)] for law in LAWS]
        off = r[0]["f_n_kn"] / r[2]["f_n_kn"] - 1.0
        ref = f"{cc.reference_kn:.0f}" if cc.reference_kn else ""
        lines.append(
            f"| {cc.name} | {r[0]['f_n_kn']:.0f} | {r[1]['f_n_kn']:.0f} | {r[2]['f_n_kn']:.0f} | "
            f"{off:+.1%} | {r[0]['pad_kn']:.0f} / {r[1]['pad_kn']:.0f} / {r[2]['pad_kn']:.0f} | "
            f"{r[0]['pulse_ms']:.2f} / {r[1]['pulse_ms']:.2f} / {r[2]['pulse_ms']:.2f} | "
            f"{r[2]['lost_ms']:.1f} | {ref} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    specs = cases(args.quick)
    items = [(cc, law) for cc in specs for law in LAWS]
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = list(pool.map(run_one, items))
    wall = time.perf_counter() - start
    print(table(rows, specs))
    off = np.array(
        [
            by_law["line"] / by_law["halfspace"] - 1.0
            for by_law in (
                {r["law"]: r["f_n_kn"] for r in rows if r["case"] == cc.name} for cc in specs
            )
        ]
    )
    print(
        f"\nline vs half-space, peak F_N: median {np.median(off):+.1%}, "
        f"range {off.min():+.1%} … {off.max():+.1%}; |off| > 5 % in {np.mean(abs(off) > 0.05):.0%}"
        f" of {len(specs)} cases; {len(items)} runs in {wall:.0f} s on {args.workers} processes"
    )
    if args.out:
        payload = {"cases": [asdict(c) for c in specs], "rows": rows, "dt_s": DT}
        args.out.write_text(json.dumps(payload, indent=1) + "\n")


if __name__ == "__main__":
    main()
