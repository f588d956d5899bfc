"""What a run records, its summary, and the self-describing result file (.npz).

The file is a NumPy ``.npz`` archive: one array per channel and a ``metadata`` entry, a JSON
document with the case, the code version, the case hash, the contact discretisation and, for
every array, its unit and meaning (docs/results.md).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from simulator.model import MASS_NAMES, ROTATION, wheel_dofs
from simulator.params import Case, VehicleParams

if TYPE_CHECKING:
    from simulator.contact import ContactState, LineContact
    from simulator.model import SystemModel
    from simulator.params import WheelSpec

FloatArray = NDArray[np.float64]
FORMAT = "scalewatch-simulation"
FORMAT_VERSION = 1
LOADED_FRACTION = 0.10
IMPACT_WINDOW_S = 2e-3

CHANNELS: dict[str, tuple[str, str]] = {
    "time": ("s", "time of each recorded sample"),
    "wheel_x": ("m", "track position of the wheel centre (sleeper 1 at x = 0)"),
    "normal_force": ("N", "contact normal force F_N (sum over the contact line)"),
    "friction_force": ("N", "contact friction force F_T (sum over the contact line)"),
    "slip_speed": ("m/s", "slip speed V − Ω·ρ, averaged over the contact weighted by force"),
    "omega": ("rad/s", "angular velocity Ω of the wheel (rolling sense)"),
    "omega_dot": ("rad/s²", "angular acceleration Ω̇ of the wheel"),
    "radius": ("m", "wheel radius at the contact (force-weighted; bottom point without contact)"),
    "displacement": ("m", "displacement of car body, bogie, wheelset, contact mass (down +)"),
    "velocity": ("m/s", "velocity of car body, bogie, wheelset, contact mass (down +)"),
    "acceleration": ("m/s²", "acceleration of car body, bogie, wheelset, contact mass (down +)"),
    "pad_force": ("N", "force in every rail pad (columns: sleepers 1…n), compression +"),
    "sleeper_x": ("m", "track position of each sleeper"),
    "pressure_time": ("s", "times of the contact-pressure snapshots"),
    "pressure_xi": ("m", "offset of each contact element ahead of the wheel centre"),
    "pressure": ("N/m", "contact pressure per unit length of every element at pressure_time"),
    "pressure_at_peak": ("N/m", "contact pressure distribution at the peak normal force"),
    "wheel_offset": ("m", "distance of every wheel behind the leading one (0 for the leading)"),
    "normal_force_wheels": ("N", "contact normal force of every wheel (columns: wheels)"),
    "friction_force_wheels": ("N", "contact friction force of every wheel (columns: wheels)"),
    "slip_speed_wheels": ("m/s", "force-weighted slip speed of every wheel (columns: wheels)"),
    "omega_wheels": ("rad/s", "angular velocity Ω of every wheel (columns: wheels)"),
    "omega_dot_wheels": ("rad/s²", "angular acceleration Ω̇ of every wheel (columns: wheels)"),
    "radius_wheels": ("m", "radius at the contact of every wheel (columns: wheels)"),
    "displacement_wheels": (
        "m",
        "displacement of car body, bogie, wheelset, contact mass of every wheel (n, wheels, 4)",
    ),
    "velocity_wheels": (
        "m/s",
        "velocity of car body, bogie, wheelset, contact mass of every wheel (n, wheels, 4)",
    ),
    "acceleration_wheels": (
        "m/s²",
        "acceleration of car body, bogie, wheelset, contact mass of every wheel (n, wheels, 4)",
    ),
    "gap_sleeper": ("-", "sleeper number of every gapped support link (track.gaps order)"),
    "gap_force": (
        "N",
        "force in every gapped support link, compression + (never negative; columns: track.gaps)",
    ),
    "gap_opening": (
        "m",
        "how far every gapped support link is open, max(0, gap − compression) (columns: "
        "track.gaps)",
    ),
}
WHEEL_SCALARS = ("normal_force", "friction_force", "slip_speed", "omega", "omega_dot", "radius")
WHEEL_VECTORS = ("displacement", "velocity", "acceleration")


def case_hash(case_json: str) -> str:
    """SHA-256 of the canonical JSON of a case: the identity of a run."""
    return hashlib.sha256(case_json.encode()).hexdigest()


def canonical_case_json(case: Case) -> str:
    """The case's JSON; without ``axles`` when there are none, without ``track.gaps`` and
    ``track.rail_bending`` when they are off, and without ``contact.law`` when it is the line
    contact, so that such a case keeps the identity (and hash) it had before those options
    existed."""
    exclude: dict[str, Any] = {}
    if not case.axles:
        exclude["axles"] = True
    track_new = {
        name
        for name, off in (
            ("gaps", not case.track.gaps),
            ("rail_bending", not case.track.rail_bending),
        )
        if off
    }
    if track_new:
        exclude["track"] = track_new
    if case.contact.law == "line":
        exclude["contact"] = {"law"}
    return case.model_dump_json(exclude=exclude or None)


def code_version() -> str:
    """Version of the installed scalewatch package."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("scalewatch")
    except PackageNotFoundError:  # pragma: no cover - running from a bare checkout
        return "unknown"


@dataclass
class Result:
    """Recorded time series, exact per-step peaks and the run's metadata."""

    arrays: dict[str, np.ndarray]
    peaks: dict[str, Any]
    metadata: dict[str, Any] = field(default_factory=dict)

    def impacts(self, threshold: float = 1.1) -> list[dict[str, Any]]:
        """Every impact of the run: where the contact force exceeds ``threshold`` × static load.

        Samples above the threshold less than a quarter revolution apart form one impact; each
        is reported at its largest recorded contact force, with the largest pad force around it
        (within a quarter revolution).
        """
        case = self.metadata["case"]
        static = VehicleParams.model_validate(case["vehicle"]).wheel_load
        a = self.arrays
        t, fn = a["time"], a["normal_force"]
        above = np.flatnonzero(fn > threshold * static)
        if len(above) == 0:
            return []
        quarter = 0.5 * np.pi * case["wheel"]["r_w"] / case["speed"]
        breaks = np.flatnonzero(np.diff(t[above]) > quarter) + 1
        l_sl = case["track"]["l_sl"]
        out = []
        for group in np.split(above, breaks):
            k = int(group[np.argmax(fn[group])])
            near = np.abs(t - t[k]) <= quarter
            x = float(a["wheel_x"][k])
            out.append(
                {
                    "time_s": float(t[k]),
                    "wheel_x_m": x,
                    "bay": int(np.floor(x / l_sl)) + 1,
                    "bay_fraction": float(x / l_sl - np.floor(x / l_sl)),
                    "contact_force_kn": float(fn[k]) / 1e3,
                    "pad_force_kn": float(a["pad_force"][near].max()) / 1e3,
                }
            )
        return out

    def impact_near(self, time_s: float | None = None) -> dict[str, Any]:
        """The impact of :meth:`impacts` nearest ``time_s`` (None: the largest), with the
        ``sleeper`` (1-based) whose pad carries the most of it within a quarter revolution.
        A run without an impact gives its largest contact force as one."""
        a = self.arrays
        t = a["time"]
        case = self.metadata["case"]
        hits = self.impacts()
        if not hits:
            k = int(np.argmax(a["normal_force"]))
            x = float(a["wheel_x"][k])
            l_sl = case["track"]["l_sl"]
            hits = [
                {
                    "time_s": float(t[k]),
                    "wheel_x_m": x,
                    "bay": int(np.floor(x / l_sl)) + 1,
                    "bay_fraction": float(x / l_sl - np.floor(x / l_sl)),
                    "contact_force_kn": float(a["normal_force"][k]) / 1e3,
                    "pad_force_kn": float(a["pad_force"].max()) / 1e3,
                }
            ]
        if time_s is None:
            hit = max(hits, key=lambda h: h["contact_force_kn"])
        else:
            hit = min(hits, key=lambda h: abs(h["time_s"] - time_s))
        quarter = 0.5 * np.pi * case["wheel"]["r_w"] / case["speed"]
        near = np.abs(t - hit["time_s"]) <= quarter
        sleeper = int(np.argmax(a["pad_force"][near].max(axis=0))) + 1
        return {**hit, "sleeper": sleeper}

    def window_summary(self, start: float, end: float) -> dict[str, Any]:
        """Peaks of the recorded samples between ``start`` and ``end`` [s] (one impact of a run).

        Same keys as :meth:`summary`; from the recorded series, so at the output rate.
        """
        a = self.arrays
        inside = (a["time"] >= start) & (a["time"] <= end)
        if not np.any(inside):
            raise ValueError(f"no recorded sample between {start} s and {end} s")
        fn = a["normal_force"][inside]
        k = int(np.argmax(fn))
        x = float(a["wheel_x"][inside][k])
        l_sl = self.metadata["case"]["track"]["l_sl"]
        _, before, after = self.loaded_sleepers(inside)
        acc = np.abs(a["acceleration"][inside]).max(axis=0)
        return {
            "peak_contact_force_kn": float(fn[k]) / 1e3,
            "peak_friction_force_kn": float(np.abs(a["friction_force"][inside]).max()) / 1e3,
            "peak_slip_speed_m_s": float(np.abs(a["slip_speed"][inside]).max()),
            "peak_pad_force_kn": float(a["pad_force"][inside].max()) / 1e3,
            "loaded_sleepers_each_side": max(before, after),
            "peak_acceleration_m_s2": {name: float(acc[i]) for i, name in enumerate(MASS_NAMES)},
            "impact_time_s": float(a["time"][inside][k]),
            "impact_bay": int(np.floor(x / l_sl)) + 1,
            "steps": self.metadata["steps"],
            "wall_time_s": self.metadata["wall_time_s"],
        }

    def loaded_sleepers(self, within: NDArray[np.bool_] | None = None) -> tuple[int, int, int]:
        """(most loaded sleeper number, loaded sleepers before it, after it) at the impact.

        Within ±2 ms of the largest recorded pad force (among the samples ``within``, default
        all), the sleepers on each side of the most loaded one, contiguous, whose peak pad force
        exceeds 10 % of the largest.
        """
        pads = self.arrays["pad_force"]
        t = self.arrays["time"]
        if within is not None:
            pads, t = pads[within], t[within]
        k = int(np.unravel_index(np.argmax(pads), pads.shape)[0])
        window = np.abs(t - t[k]) <= IMPACT_WINDOW_S
        peak = pads[window].max(axis=0)
        top = int(np.argmax(peak))
        loaded = peak > LOADED_FRACTION * peak[top]
        before = 0
        while top - before - 1 >= 0 and loaded[top - before - 1]:
            before += 1
        after = 0
        while top + after + 1 < len(peak) and loaded[top + after + 1]:
            after += 1
        return top + 1, before, after

    def summary(self) -> dict[str, Any]:
        """The figures ``scalewatch simulate --json`` prints (kN, m/s, m/s², s)."""
        p = self.peaks
        _, before, after = self.loaded_sleepers()
        return {
            "peak_contact_force_kn": p["normal_force"] / 1e3,
            "peak_friction_force_kn": p["friction_force"] / 1e3,
            "peak_slip_speed_m_s": p["slip_speed"],
            "peak_pad_force_kn": p["pad_force"] / 1e3,
            "loaded_sleepers_each_side": max(before, after),
            "peak_acceleration_m_s2": {
                name: p["acceleration"][i] for i, name in enumerate(MASS_NAMES)
            },
            "impact_time_s": p["normal_force_time"],
            "impact_bay": p["impact_bay"],
            "steps": self.metadata["steps"],
            "wall_time_s": self.metadata["wall_time_s"],
            "impacts": self.impacts(),
        }

    def save(self, path: str | Path) -> Path:
        """Write the result file (.npz) with its metadata and channel descriptions."""
        path = Path(path)
        meta = dict(self.metadata)
        meta["peaks"] = self.peaks
        meta["channels"] = {
            name: {"unit": CHANNELS[name][0], "description": CHANNELS[name][1]}
            for name in self.arrays
        }
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as fh:
            payload = {"metadata": np.array(json.dumps(meta)), **self.arrays}
            np.savez_compressed(fh, allow_pickle=False, **payload)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Read a result file written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["metadata"]))
            if meta.get("format") != FORMAT:
                raise ValueError(f"{path} is not a {FORMAT} file")
            arrays = {k: data[k] for k in data.files if k != "metadata"}
        peaks = meta.pop("peaks")
        meta.pop("channels", None)
        return cls(arrays=arrays, peaks=peaks, metadata=meta)


class _RecordedWheel(Protocol):
    @property
    def spec(self) -> WheelSpec: ...


class Recordable(Protocol):
    """What :class:`ResultRecorder` reads of the run it records: a
    :class:`simulator.solver.Simulation` (or the fast path's), named by its shape so that this
    module, which the solver imports, does not import the solver."""

    @property
    def case(self) -> Case: ...

    @property
    def model(self) -> SystemModel: ...

    @property
    def wheels(self) -> Sequence[_RecordedWheel]: ...

    @property
    def contact(self) -> LineContact: ...

    def wheel_x(self, t: float, wheel: int = 0) -> float: ...


class ResultRecorder:
    """Decimated time series plus exact running peaks, filled during the time loop."""

    def __init__(self, sim: Recordable, n_steps: int) -> None:
        sol = sim.case.solver
        self.sim = sim
        self.every = 1 if sol.output_rate is None else max(1, round(1 / (sol.output_rate * sol.dt)))
        self.pressure_every = max(1, round(1 / (sol.pressure_rate * sol.dt)))
        n_rec = n_steps // self.every + 1
        n_pr = n_steps // self.pressure_every + 1
        n_sl = sim.case.track.n_sleepers
        n_el = sim.contact.n_elements
        n_w = len(sim.wheels)
        dofs = np.array([wheel_dofs(i) for i in range(n_w)])
        self.mass_dofs = dofs[:, :4]
        self.rotation_dofs = dofs[:, ROTATION]
        self.scalars: dict[str, np.ndarray] = {
            name: np.zeros(n_rec)
            for name in (
                "time",
                "wheel_x",
                "normal_force",
                "friction_force",
                "slip_speed",
                "omega",
                "omega_dot",
                "radius",
            )
        }
        self.vectors = {
            "displacement": np.zeros((n_rec, 4)),
            "velocity": np.zeros((n_rec, 4)),
            "acceleration": np.zeros((n_rec, 4)),
            "pad_force": np.zeros((n_rec, n_sl)),
        }
        self.wheel_arrays: dict[str, np.ndarray] = {
            f"{name}_wheels": np.zeros((n_rec, n_w)) for name in WHEEL_SCALARS
        }
        self.wheel_arrays.update(
            {f"{name}_wheels": np.zeros((n_rec, n_w, 4)) for name in WHEEL_VECTORS}
        )
        gaps = sim.model.gaps
        n_g = 0 if gaps is None else len(gaps)
        self.gap_arrays = (
            {}
            if gaps is None
            else {"gap_force": np.zeros((n_rec, n_g)), "gap_opening": np.zeros((n_rec, n_g))}
        )
        self.pressure_time: np.ndarray = np.zeros(n_pr)
        self.pressure = np.zeros((n_pr, n_el), dtype=np.float32)
        self.pressure_at_peak = np.zeros(n_el)
        self.n_rec = 0
        self.n_pr = 0
        self.peaks: dict[str, Any] = {
            "normal_force": 0.0,
            "normal_force_time": 0.0,
            "normal_force_x": 0.0,
            "friction_force": 0.0,
            "slip_speed": 0.0,
            "acceleration": [0.0, 0.0, 0.0, 0.0],
            "pad_force": 0.0,
            "pad_force_time": 0.0,
            "pad_force_sleeper": 0,
            "normal_force_wheels": [0.0] * n_w,
            "normal_force_time_wheels": [0.0] * n_w,
        }
        self._acc_peak = np.zeros(4)

    def record(
        self,
        step: int,
        t: float,
        q: FloatArray,
        v: FloatArray,
        a: FloatArray,
        states: Sequence[ContactState],
        force: bool = False,
    ) -> None:
        """One step: running peaks, and the sample when it falls on the output rate.

        ``states``: every wheel's contact, the leading wheel's first (the channels without
        ``_wheels`` are the leading wheel's).
        """
        sim = self.sim
        state = states[0]
        pads = sim.model.pad_forces(q, v)
        pk = self.peaks
        for i, st in enumerate(states):
            if st.normal_force > pk["normal_force_wheels"][i]:
                pk["normal_force_wheels"][i] = st.normal_force
                pk["normal_force_time_wheels"][i] = t
        if state.normal_force > pk["normal_force"]:
            pk["normal_force"] = state.normal_force
            pk["normal_force_time"] = t
            pk["normal_force_x"] = sim.wheel_x(t)
            self.pressure_at_peak = state.element_force / sim.contact.element_length
        pk["friction_force"] = max(pk["friction_force"], abs(state.friction_force))
        pk["slip_speed"] = max(pk["slip_speed"], abs(state.slip_speed))
        np.maximum(self._acc_peak, np.abs(a[:4]), out=self._acc_peak)
        top = int(np.argmax(pads))
        if pads[top] > pk["pad_force"]:
            pk["pad_force"] = float(pads[top])
            pk["pad_force_time"] = t
            pk["pad_force_sleeper"] = top + 1
        if force or step % self.every == 0:
            i = self.n_rec
            sc = self.scalars
            sc["time"][i] = t
            sc["wheel_x"][i] = sim.wheel_x(t)
            sc["normal_force"][i] = state.normal_force
            sc["friction_force"][i] = state.friction_force
            sc["slip_speed"][i] = state.slip_speed
            sc["omega"][i] = v[ROTATION]
            sc["omega_dot"][i] = a[ROTATION]
            sc["radius"][i] = state.radius
            self.vectors["displacement"][i] = q[:4]
            self.vectors["velocity"][i] = v[:4]
            self.vectors["acceleration"][i] = a[:4]
            self.vectors["pad_force"][i] = pads
            self._record_wheels(i, q, v, a, states)
            gaps = sim.model.gaps
            if gaps is not None:
                self.gap_arrays["gap_force"][i] = gaps.link_forces(q, v)
                self.gap_arrays["gap_opening"][i] = gaps.openings(q)
            self.n_rec += 1
        if force or step % self.pressure_every == 0:
            self.pressure_time[self.n_pr] = t
            self.pressure[self.n_pr] = state.element_force / sim.contact.element_length
            self.n_pr += 1

    def _record_wheels(
        self,
        i: int,
        q: FloatArray,
        v: FloatArray,
        a: FloatArray,
        states: Sequence[ContactState],
    ) -> None:
        """Sample ``i`` of the per-wheel channels."""
        wa = self.wheel_arrays
        for j, st in enumerate(states):
            wa["normal_force_wheels"][i, j] = st.normal_force
            wa["friction_force_wheels"][i, j] = st.friction_force
            wa["slip_speed_wheels"][i, j] = st.slip_speed
            wa["radius_wheels"][i, j] = st.radius
        wa["omega_wheels"][i] = v[self.rotation_dofs]
        wa["omega_dot_wheels"][i] = a[self.rotation_dofs]
        wa["displacement_wheels"][i] = q[self.mass_dofs]
        wa["velocity_wheels"][i] = v[self.mass_dofs]
        wa["acceleration_wheels"][i] = a[self.mass_dofs]

    def finish(self, *, wall_time: float, steps: int) -> Result:
        sim = self.sim
        n, m = self.n_rec, self.n_pr
        arrays: dict[str, np.ndarray] = {k: v[:n] for k, v in self.scalars.items()}
        arrays.update({k: v[:n] for k, v in self.vectors.items()})
        arrays["sleeper_x"] = sim.model.layout.sleeper_x
        arrays["pressure_time"] = self.pressure_time[:m]
        arrays["pressure_xi"] = sim.contact.xi_elements
        arrays["pressure"] = self.pressure[:m]
        arrays["pressure_at_peak"] = self.pressure_at_peak
        arrays["wheel_offset"] = np.array([w.spec.offset for w in sim.wheels])
        arrays.update({k: v[:n] for k, v in self.wheel_arrays.items()})
        if sim.model.gaps is not None:
            arrays["gap_sleeper"] = sim.model.gaps.sleepers.copy()
            arrays.update({k: v[:n] for k, v in self.gap_arrays.items()})
        peaks = dict(self.peaks)
        peaks["acceleration"] = [float(x) for x in self._acc_peak]
        peaks["normal_force_wheels"] = list(self.peaks["normal_force_wheels"])
        peaks["normal_force_time_wheels"] = list(self.peaks["normal_force_time_wheels"])
        l_sl = sim.case.track.l_sl
        x_peak = peaks["normal_force_x"]
        peaks["impact_bay"] = int(np.floor(x_peak / l_sl)) + 1
        peaks["impact_bay_fraction"] = float(x_peak / l_sl - np.floor(x_peak / l_sl))
        case_json = canonical_case_json(sim.case)
        metadata = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "code_version": code_version(),
            "case": json.loads(case_json),
            "case_hash": case_hash(case_json),
            "hertz_constant_n_m1_5": sim.model.c_h,
            "hertz_constant_wheels_n_m1_5": list(sim.model.c_h_wheels),
            "wheels": len(sim.wheels),
            "line_stiffness_n_m2": sim.contact.k_l,
            "contact_elements": sim.contact.n_elements,
            "contact_element_length_m": sim.contact.element_length,
            "dofs": sim.model.n_dofs,
            "steps": steps,
            "record_every_steps": self.every,
            "wall_time_s": wall_time,
        }
        return Result(arrays=arrays, peaks=peaks, metadata=metadata)
