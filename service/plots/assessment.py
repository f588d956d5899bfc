"""Figures of ``scalewatch assess --plot DIR``: each flagged wheel's measured signature against
its best-matching library curve, one panel per sensor."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def plot_wheels(rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """One PNG per wheel that has a signature; returns the files written."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for r in rows:
        sig, match = r.get("signature"), r.get("best_match")
        if not sig or not match:
            continue
        measured = np.asarray(sig["dynamic_kn"], dtype=float)
        predicted = np.asarray(match["dynamic_kn"], dtype=float)
        t_ms = 1e3 * (sig["start_s"] + np.arange(measured.shape[1]) / sig["sample_rate_hz"])
        fig, axes = plt.subplots(
            len(measured), 1, figsize=(7, 1.8 * len(measured)), sharex=True, squeeze=False
        )
        for ax, m, p, sleeper in zip(axes[:, 0], measured, predicted, sig["sleepers"], strict=True):
            ax.plot(t_ms, m, "k-", lw=1, label="measured")
            ax.plot(t_ms, p, "r--", lw=1, label="best match")
            ax.set_ylabel(f"sleeper {sleeper}\nkN")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(loc="upper right", fontsize=8)
        axes[-1, 0].set_xlabel("time from the strike's peak [ms]")
        interval = r["height_interval_mm"] or [float("nan")] * 2
        fig.suptitle(
            f"vehicle {r['vehicle']} axle {r['axle']} {r['side']}: {r['defect']} "
            f"{r['height_mm']:.2f} mm ({interval[0]:.2f}–{interval[1]:.2f}), {r['level']}; "
            f"match {match['kind']} {match['height_mm']:.2f} mm × {match['length_mm']:.0f} mm",
            fontsize=9,
        )
        fig.tight_layout()
        path = out / f"wheel-v{r['vehicle']}-a{r['axle']}-{r['side']}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
