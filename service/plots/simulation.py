"""PNG figures of a simulation like the scale paper's Figures 6, 7, 8, 10 and 11."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from simulator.model import MASS_NAMES
from simulator.results import Result

MASS_LABELS = {
    "car_body": "car body $m_{bg4}$",
    "bogie": "bogie $m_{bg3}$",
    "wheelset": "wheelset $m_{bg2}$",
    "contact_mass": "mass in contact $m_{bg1}$",
}


def _window(result: Result, centre: float, half_width: float) -> np.ndarray:
    return np.abs(result.arrays["time"] - centre) <= half_width


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_all(result: Result, directory: str | Path, near_time_s: float | None = None) -> list[Path]:
    """Write the figures into ``directory`` and return their paths. The zoomed panels show the
    impact :meth:`Result.impact_near` picks (nearest ``near_time_s``, else the largest), Fig. 11
    the sleepers that carry it (four each side of the most loaded one); the times on the axes
    are the run's. ``figures.json`` beside them says which impact, windows and sleepers."""
    impact = result.impact_near(near_time_s)
    centre = impact["time_s"]
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    a = result.arrays
    t = a["time"]
    paths = []

    near = _window(result, centre, 0.012)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t[near], a["radius"][near] * 1e3)
    ax.set(
        xlabel="time [s]", ylabel="wheel radius at the contact [mm]", title="Fig. 6: wheel radius"
    )
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "fig06_wheel_radius.png"))

    wide = _window(result, centre, 0.05)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6))
    ax1.plot(t[wide], a["normal_force"][wide] / 1e3)
    ax1.set(xlabel="time [s]", ylabel="$F_N$ [kN]", title="Fig. 7a: normal contact force")
    ax2.plot(t[near], a["friction_force"][near] / 1e3, color="C1")
    ax2.set(xlabel="time [s]", ylabel="$F_T$ [kN]", title="Fig. 7b: friction force")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "fig07_contact_forces.png"))

    zoom = _window(result, centre, 0.03)
    fig, axes = plt.subplots(4, 2, figsize=(10, 10))
    for i, name in enumerate(reversed(MASS_NAMES)):
        col = MASS_NAMES.index(name)
        axes[i, 0].plot(t, a["acceleration"][:, col], lw=0.6)
        axes[i, 1].plot(t[zoom], a["acceleration"][zoom, col], lw=0.8)
        for ax in axes[i]:
            ax.set(ylabel="[m/s²]", title=f"acceleration, {MASS_LABELS[name]}")
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    paths.append(_save(fig, out / "fig08_accelerations.png"))

    fig, axes = plt.subplots(2, 2, figsize=(10, 6))
    axes[0, 0].plot(t, a["omega"], lw=0.6)
    axes[0, 1].plot(t[near], a["omega"][near])
    axes[1, 0].plot(t, a["omega_dot"], lw=0.6, color="C1")
    axes[1, 1].plot(t[near], a["omega_dot"][near], color="C1")
    for ax in axes[0]:
        ax.set(ylabel="Ω [rad/s]", title="Fig. 10: angular velocity")
    for ax in axes[1]:
        ax.set(ylabel="dΩ/dt [rad/s²]", xlabel="time [s]", title="angular acceleration")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "fig10_wheel_rotation.png"))

    top = impact["sleeper"] - 1
    pads = a["pad_force"]
    window = _window(result, centre, 0.03)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    shown = list(range(max(0, top - 4), min(pads.shape[1], top + 5)))
    for k in shown:
        ax.plot(t[window], pads[window, k] / 1e3, label=f"sleeper {k + 1}")
    ax.set(
        xlabel="time [s]",
        ylabel="$F_{pad}$ [kN]",
        title=f"Fig. 11: loads on the sleepers, impact at t = {centre:.3f} s",
    )
    ax.legend(ncol=3, fontsize=8)
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "fig11_sleeper_loads.png"))
    index = {
        "impact": impact,
        "zoom_windows_s": {
            "fig06": [centre - 0.012, centre + 0.012],
            "fig07a": [centre - 0.05, centre + 0.05],
            "fig08": [centre - 0.03, centre + 0.03],
            "fig11": [centre - 0.03, centre + 0.03],
        },
        "fig11_sleepers": [k + 1 for k in shown],
        "figures": [p.name for p in paths],
    }
    (out / "figures.json").write_text(json.dumps(index, indent=2) + "\n")
    return paths
