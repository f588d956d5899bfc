"""The signature library's store: the entries' files, the library's files, and loading them.

A library is one directory (docs/library.md): while it builds, one small file per finished
entry in ``parts/`` (:func:`write_part`, :func:`read_part`, each keyed by :func:`entry_key`),
then ``library.npz`` and ``manifest.json`` (:func:`finalise`); :func:`load_library` reads it
back, checks its schema, checksum and model hash (:class:`Library`), and :func:`find_library`
picks one by model hash. Part of :mod:`simulator.library`, which re-exports these names.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import platform
import socket
import threading
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from simulator.library_grid import (
    KINDS,
    Grid,
    GridPoint,
    LibraryBuildError,
    LibraryFormatError,
    LibraryMismatchError,
    SignatureLayout,
    _track,
    model_dict,
    model_hash,
)
from simulator.params import Case
from simulator.results import canonical_case_json, case_hash, code_version

SCHEMA = "scalewatch-library"
SCHEMA_VERSION = 1
MANIFEST = "manifest.json"
ARRAYS = "library.npz"
PARTS = "parts"
LOCK = ".build.lock"
DEFAULT_LIBRARY = Path(__file__).resolve().parent / "data" / "library-default"
"""Where the shipped default library lives (package data)."""

PARAM_COLUMNS: dict[str, tuple[str, str]] = {
    "height_mm": ("mm", "scale height h_max (0 for healthy wheels and flats)"),
    "length_mm": ("mm", "defect length L (0 for healthy wheels)"),
    "speed_kmh": ("km/h", "vehicle speed"),
    "load_kn": ("kN", "static wheel load"),
    "radius_m": ("m", "nominal wheel radius R_W"),
    "position": ("bay", "impact point in the impact bay: 0 over its first sleeper, 0.5 mid-bay"),
}
RESULT_COLUMNS: dict[str, tuple[str, str]] = {
    "peak_contact_force_kn": ("kN", "largest contact force F_N of the run (exact, every step)"),
    "peak_pad_force_kn": ("kN", "largest force in any rail pad of the run (exact, every step)"),
    "dynamic_ratio": ("-", "peak contact force / static wheel load"),
    "peak_contact_xi_m": ("m", "wheel position at the peak contact force, from the impact point"),
    "min_contact_force_kn": (
        "kN",
        "smallest recorded contact force inside the signature window (0: the wheel lost contact)",
    ),
}


def entry_key(case: Case, grid: Grid) -> str:
    """Identity of a library entry: its case, the simulator that runs it, the signature layout
    and the library schema."""
    text = json.dumps(
        {
            "schema": SCHEMA_VERSION,
            "case_hash": case_hash(canonical_case_json(case)),
            "simulator": grid.simulator.model_dump(mode="json"),
            "layout": grid.signature.model_dump(mode="json"),
        },
        sort_keys=True,
    )
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class Entry:
    """One computed library entry (full precision; the library stores it reduced)."""

    key: str
    case_hash: str
    signature_kn: NDArray[np.float32]  # (K, samples)
    results: dict[str, float]  # RESULT_COLUMNS
    compute_s: float
    code_version: str


# --------------------------------------------------------------------------------------------
# Parts: one file per finished entry


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    """Write ``path`` through a temporary file in the same directory, fsync, os.replace."""
    tmp = path.with_name(f".tmp-{path.name}-{os.getpid()}-{threading.get_ident()}")
    try:
        with tmp.open("wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    _fsync_dir(path.parent)


def write_part(parts: Path, entry: Entry) -> Path:
    """Store one finished entry atomically as ``parts/<key>.npz``."""
    meta = {
        "key": entry.key,
        "case_hash": entry.case_hash,
        "code_version": entry.code_version,
        "compute_s": entry.compute_s,
        "results": entry.results,
    }
    path = parts / f"{entry.key}.npz"

    def write(fh: IO[bytes]) -> None:
        np.savez(
            fh, allow_pickle=False, meta=np.array(json.dumps(meta)), signature_kn=entry.signature_kn
        )

    _atomic_write(path, write)
    return path


def read_part(parts: Path, key: str, layout: SignatureLayout) -> Entry | None:
    """The entry stored for ``key``, or None if there is none or it is not a complete, valid
    entry of this code version and layout (such a file is removed)."""
    path = parts / f"{key}.npz"
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            signature = np.asarray(data["signature_kn"], dtype=np.float32)
        ok = (
            meta["key"] == key
            and meta["code_version"] == code_version()
            and signature.shape == (layout.sensors, layout.samples)
            and bool(np.all(np.isfinite(signature)))
            and set(meta["results"]) == set(RESULT_COLUMNS)
        )
        if ok:
            return Entry(
                key=key,
                case_hash=meta["case_hash"],
                signature_kn=signature,
                results={k: float(v) for k, v in meta["results"].items()},
                compute_s=float(meta["compute_s"]),
                code_version=meta["code_version"],
            )
    except Exception:  # a damaged file of any kind: recompute it
        pass
    with contextlib.suppress(FileNotFoundError):
        path.unlink()
    return None


def _file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def finalise(
    grid: Grid,
    out: Path,
    points: Sequence[GridPoint],
    keys: Sequence[str],
    built_with: str = "",
) -> int:
    """Gather the parts of ``points`` into the library files; returns their size [bytes]."""
    lay = grid.signature
    n = len(points)
    dtype = np.dtype(lay.dtype)
    signatures = np.empty((n, lay.sensors, lay.samples), dtype=dtype)
    results = {name: np.empty(n, dtype=np.float32) for name in RESULT_COLUMNS}
    hashes = np.empty(n, dtype="<U64")
    compute_s = 0.0
    for i, key in enumerate(keys):
        entry = read_part(out / PARTS, key, lay)
        if entry is None:
            raise LibraryBuildError(f"entry {points[i].label()} is missing from {out / PARTS}")
        signatures[i] = entry.signature_kn.astype(dtype)
        for name in RESULT_COLUMNS:
            results[name][i] = entry.results[name]
        hashes[i] = entry.case_hash
        compute_s += entry.compute_s
    arrays: dict[str, np.ndarray] = {
        "signature_kn": signatures,
        "xi_m": lay.xi(),
        "sensor_offset": lay.sensor_offsets.astype(np.int16),
        "kind": np.array([KINDS.index(p.kind) for p in points], dtype=np.uint8),
    }
    for name in PARAM_COLUMNS:
        arrays[name] = np.array([getattr(p, name) for p in points], dtype=np.float64)
    arrays.update(results)
    arrays["case_hash"] = hashes
    arrays["entry_key"] = np.array(keys, dtype="<U64")

    def write_arrays(fh: IO[bytes]) -> None:
        np.savez_compressed(fh, allow_pickle=False, **arrays)

    _atomic_write(out / ARRAYS, write_arrays)
    track = _track(grid)
    manifest = {
        "schema": SCHEMA,
        "schema_version": SCHEMA_VERSION,
        "name": grid.name,
        "description": grid.description,
        "entries": n,
        "complete": n == len(grid.points()),
        "model_hash": model_hash(grid),
        "code_version": code_version(),
        "built": {
            "at": datetime.now(UTC).isoformat(timespec="seconds"),
            "with": built_with,
            "host": socket.gethostname(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "cpus": os.cpu_count(),
            "entry_compute_s": round(compute_s, 3),
        },
        "grid": grid.model_dump(mode="json"),
        "model": model_dict(grid),
        "layout": {
            **lay.model_dump(mode="json"),
            "sensors": lay.sensors,
            "sleeper_spacing_m": track.l_sl,
            "normalisation": "position: samples at fixed wheel positions xi_m from the impact "
            "point (the defect's centre at the bottom of the wheel)",
            "sensor_x_m": "(sensor_offset - position) * sleeper_spacing_m, from the impact point",
        },
        "kinds": list(KINDS),
        "arrays": _array_descriptions(arrays),
        "precision": {
            "signature_kn": (
                "float16: relative rounding error at most 2^-11 (0.049 %) of each value"
                if lay.dtype == "float16"
                else "float32"
            ),
            "resampling": "none: each sample is the pad force at the time step the wheel is at "
            "xi_m (the step is chosen per speed so that one falls there)",
        },
        "arrays_file": ARRAYS,
        "arrays_sha256": _file_sha256(out / ARRAYS),
    }
    text = json.dumps(manifest, indent=2) + "\n"

    def write_manifest(fh: IO[bytes]) -> None:
        fh.write(text.encode())

    _atomic_write(out / MANIFEST, write_manifest)
    return (out / ARRAYS).stat().st_size + (out / MANIFEST).stat().st_size


def _array_descriptions(arrays: dict[str, np.ndarray]) -> dict[str, dict[str, Any]]:
    described: dict[str, tuple[str, str]] = {
        "signature_kn": (
            "kN",
            "pad force at each sensor (entries × sensors × samples), compression +",
        ),
        "xi_m": ("m", "wheel position of each sample from the impact point"),
        "sensor_offset": (
            "sleepers",
            "sensor sleeper relative to the impact bay's first sleeper (0) — bay k lies between "
            "sleepers k and k + 1",
        ),
        "kind": ("-", "defect kind: index into the manifest's kinds"),
        **PARAM_COLUMNS,
        **RESULT_COLUMNS,
        "case_hash": ("-", "SHA-256 of the entry's case (simulator.results.case_hash)"),
        "entry_key": ("-", "identity of the entry: case hash, layout, schema version"),
    }
    return {
        name: {
            "unit": described[name][0],
            "description": described[name][1],
            "dtype": str(a.dtype),
            "shape": list(a.shape),
        }
        for name, a in arrays.items()
    }


# --------------------------------------------------------------------------------------------
# Loading


@dataclass
class Library:
    """A loaded signature library: its manifest and arrays (``arrays[name]``)."""

    path: Path
    manifest: dict[str, Any]
    arrays: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.manifest["entries"])

    @property
    def model_hash(self) -> str:
        return str(self.manifest["model_hash"])

    @property
    def code_version(self) -> str:
        return str(self.manifest["code_version"])

    @property
    def name(self) -> str:
        return str(self.manifest["name"])

    @property
    def signatures(self) -> np.ndarray:
        """(entries, sensors, samples) pad forces [kN], stored precision."""
        return self.arrays["signature_kn"]

    @property
    def xi(self) -> np.ndarray:
        return self.arrays["xi_m"]

    def kinds(self) -> np.ndarray:
        """The kind of every entry as a string."""
        return np.array(self.manifest["kinds"])[self.arrays["kind"]]

    def grid(self) -> Grid:
        return Grid.model_validate(self.manifest["grid"])

    def select(self, kind: str | None = None, **values: float) -> NDArray[np.int64]:
        """Indices of the entries of ``kind`` whose parameter columns equal ``values``
        (``height_mm=1.0, speed_kmh=60``, …)."""
        mask = np.ones(len(self), dtype=bool)
        if kind is not None:
            if kind not in self.manifest["kinds"]:
                raise KeyError(f"unknown kind '{kind}' (kinds: {self.manifest['kinds']})")
            mask &= self.arrays["kind"] == self.manifest["kinds"].index(kind)
        for name, value in values.items():
            if name not in PARAM_COLUMNS:
                raise KeyError(f"unknown parameter '{name}' (parameters: {list(PARAM_COLUMNS)})")
            mask &= np.isclose(self.arrays[name], value, rtol=1e-9, atol=1e-9)
        return np.flatnonzero(mask)

    def entry(self, i: int) -> dict[str, Any]:
        """Entry ``i``: its kind, parameters and peaks (edge units) and its signature [kN]."""
        a = self.arrays
        out: dict[str, Any] = {"kind": self.manifest["kinds"][int(a["kind"][i])]}
        for name in (*PARAM_COLUMNS, *RESULT_COLUMNS):
            out[name] = float(a[name][i])
        out["case_hash"] = str(a["case_hash"][i])
        out["signature_kn"] = a["signature_kn"][i].astype(np.float32)
        return out

    def point(self, i: int) -> GridPoint:
        e = self.entry(i)
        return GridPoint(**{k: e[k] for k in ("kind", *PARAM_COLUMNS)})


def _manifest_path(path: Path) -> Path:
    return path if path.name == MANIFEST else path / MANIFEST


def read_manifest(path: str | Path) -> dict[str, Any]:
    """The manifest of the library at ``path`` (its directory or its manifest.json)."""
    mpath = _manifest_path(Path(path))
    try:
        manifest = json.loads(mpath.read_text())
    except FileNotFoundError as exc:
        raise LibraryFormatError(
            f"{mpath.parent} is not a finished library (no {MANIFEST}; an interrupted build "
            "resumes with the same `scalewatch library build` command)"
        ) from exc
    except (OSError, json.JSONDecodeError) as exc:
        raise LibraryFormatError(f"cannot read {mpath}: {exc}") from exc
    if not isinstance(manifest, dict) or manifest.get("schema") != SCHEMA:
        raise LibraryFormatError(f"{mpath} is not a {SCHEMA} manifest")
    version = manifest.get("schema_version")
    if version != SCHEMA_VERSION:
        raise LibraryFormatError(
            f"{mpath}: schema version {version}, this code reads version {SCHEMA_VERSION}"
        )
    return manifest


def check_model_hash(manifest: dict[str, Any], expected: str | None, where: str | Path) -> None:
    """Raise :class:`LibraryMismatchError` when the library's model hash is not ``expected``."""
    if expected is None or manifest["model_hash"] == expected:
        return
    raise LibraryMismatchError(
        f"library {where} ({manifest['name']}) was built for model {manifest['model_hash'][:16]}…, "
        f"but model {expected[:16]}… is expected: a library from another track or vehicle model "
        "is not mixed in; build one for this model (scalewatch library build --grid …) or "
        "configure the station with the library of its model"
    )


def load_library(path: str | Path, expected_model_hash: str | None = None) -> Library:
    """Read the library at ``path`` (directory or manifest.json) for matching.

    ``expected_model_hash``: the model hash the caller is configured for (a station's); a
    library of another model raises :class:`LibraryMismatchError`. The arrays file must match
    the manifest's checksum (a half-replaced library is refused).
    """
    mpath = _manifest_path(Path(path))
    manifest = read_manifest(mpath)
    check_model_hash(manifest, expected_model_hash, mpath.parent)
    apath = mpath.parent / manifest["arrays_file"]
    try:
        blob = apath.read_bytes()
    except OSError as exc:
        raise LibraryFormatError(f"cannot read {apath}: {exc}") from exc
    if hashlib.sha256(blob).hexdigest() != manifest["arrays_sha256"]:
        raise LibraryFormatError(f"{apath} does not match its manifest (checksum differs)")
    import io

    with np.load(io.BytesIO(blob), allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    missing = set(manifest["arrays"]) - set(arrays)
    if missing:
        raise LibraryFormatError(f"{apath} lacks arrays {sorted(missing)}")
    return Library(path=mpath.parent, manifest=manifest, arrays=arrays)


def default_library_path() -> Path:
    """The shipped default library (package data)."""
    return DEFAULT_LIBRARY


def load_default_library(expected_model_hash: str | None = None) -> Library:
    """The shipped default library, refused if its model hash is not the expected one."""
    if not (DEFAULT_LIBRARY / MANIFEST).exists():
        raise LibraryFormatError(
            f"the default library is not installed at {DEFAULT_LIBRARY}; build it with "
            f"`scalewatch library build --grid default --out {DEFAULT_LIBRARY}`"
        )
    return load_library(DEFAULT_LIBRARY, expected_model_hash)


def find_library(model_hash_: str, directories: Iterable[str | Path]) -> Path:
    """The first library among ``directories`` (each a library, or a folder of libraries)
    whose model hash is ``model_hash_``; several libraries, one per station or track class,
    can coexist side by side."""
    seen: list[str] = []
    for d in directories:
        d = Path(d)
        candidates = (
            [d] if (d / MANIFEST).exists() else sorted(p.parent for p in d.glob(f"*/{MANIFEST}"))
        )
        for cand in candidates:
            try:
                manifest = read_manifest(cand)
            except LibraryFormatError:
                continue
            if manifest["model_hash"] == model_hash_:
                return cand
            seen.append(f"{cand} ({manifest['model_hash'][:12]}…)")
    raise LibraryMismatchError(
        f"no library for model {model_hash_[:16]}…; found: {', '.join(seen) or 'none'}"
    )
