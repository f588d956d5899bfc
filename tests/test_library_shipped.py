"""The shipped default library (simulator/data/library-default): present, current, physical.

It is built once with ``scalewatch library build --grid default --out
simulator/data/library-default`` (docs/library.md). Without it these tests skip (and fail in CI,
``SCALEWATCH_REQUIRE_ALL=1``): ``serve`` and ``assess`` need it on a fresh machine.
"""

from __future__ import annotations

import numpy as np
import pytest

from simulator.library import (
    DEFAULT_LIBRARY,
    MANIFEST,
    Library,
    compute_entry,
    load_default_library,
    load_grid,
    model_hash,
)

MAX_BYTES = 40_000_000  # issue #20: the shipped library stays within 40 MB
FLOAT16_REL = 2.0**-10  # two roundings' worth: a recomputed value may round the other way


@pytest.fixture(scope="module")
def shipped() -> Library:
    if not (DEFAULT_LIBRARY / MANIFEST).exists():
        pytest.skip(
            f"the default library is not built: scalewatch library build --grid default "
            f"--out {DEFAULT_LIBRARY}"
        )
    return load_default_library()


def test_shipped_library_is_the_default_grid(shipped: Library) -> None:
    grid = load_grid("default")
    assert shipped.manifest["grid"] == grid.model_dump(mode="json")
    assert shipped.model_hash == model_hash(grid)
    assert len(shipped) == len(grid.points())
    size = sum(f.stat().st_size for f in DEFAULT_LIBRARY.iterdir() if f.is_file())
    assert size <= MAX_BYTES
    assert not (DEFAULT_LIBRARY / "parts").exists()


def test_a_random_sample_rebuilds_to_the_stored_precision(shipped: Library) -> None:
    """A model or code change that makes the shipped library stale fails here."""
    grid = load_grid("default")
    grid_json = grid.model_dump_json()
    # seeded by the library's model hash: the same sample for one library, a new one per rebuild
    rng = np.random.default_rng(int(shipped.model_hash[:12], 16))
    sample = rng.choice(len(shipped), size=3, replace=False)
    for i in sample:
        point = shipped.point(int(i))
        entry = compute_entry(grid_json, point)
        stored = shipped.signatures[i].astype(np.float64)
        new = entry.signature_kn.astype(np.float64)
        tolerance = FLOAT16_REL * np.abs(new) + 1e-3  # kN
        worst = float(np.max(np.abs(stored - new) - tolerance))
        assert worst <= 0, f"entry {i} ({point.label()}) differs from a rebuild by {worst} kN"
        assert str(shipped.arrays["entry_key"][i]) == entry.key
        for name, value in entry.results.items():
            assert float(shipped.arrays[name][i]) == pytest.approx(value, rel=1e-5, abs=1e-6)


def test_peak_contact_force_rises_with_height_and_with_speed(shipped: Library) -> None:
    a = shipped.arrays
    scale = shipped.kinds() == "scale"
    fn = a["peak_contact_force_kn"]
    groups: dict[tuple[float, ...], list[int]] = {}
    for i in np.flatnonzero(scale):
        key = tuple(float(a[n][i]) for n in ("length_mm", "speed_kmh", "load_kn", "radius_m"))
        groups.setdefault((*key, float(a["position"][i])), []).append(int(i))
    for key, idx in groups.items():
        order = np.array(idx)[np.argsort(a["height_mm"][idx])]
        assert np.all(np.diff(fn[order]) > 0), f"not rising with height at {key}: {fn[order]}"
    by_speed: dict[tuple[float, ...], list[int]] = {}
    for i in np.flatnonzero(scale & (a["speed_kmh"] >= 40)):
        key = tuple(
            float(a[n][i]) for n in ("height_mm", "length_mm", "load_kn", "radius_m", "position")
        )
        by_speed.setdefault(key, []).append(int(i))
    for key, idx in by_speed.items():
        order = np.array(idx)[np.argsort(a["speed_kmh"][idx])]
        assert np.all(np.diff(fn[order]) > 0), f"not rising with speed at {key}: {fn[order]}"
