"""Building libraries: local, killed and resumed, on Dask; what a built library holds.

All on the tests-sized grid (tests/data/library-tiny.yaml: ten runs at Δt = 2·10⁻⁵ s).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from simulator.library import (
    ARRAYS,
    MANIFEST,
    PARTS,
    Library,
    LibraryFormatError,
    LibraryMismatchError,
    build_case,
    build_library,
    compute_entry,
    entry_key,
    extract_entry,
    find_library,
    load_grid,
    load_library,
    model_hash,
    sensor_sleepers,
    simulate_case,
)

ROOT = Path(__file__).resolve().parents[1]
TINY = Path(__file__).parent / "data" / "library-tiny.yaml"


@pytest.fixture(scope="module")
def tiny_library(tmp_path_factory: pytest.TempPathFactory) -> Library:
    """The tiny grid built once, uninterrupted, on two local processes."""
    out = tmp_path_factory.mktemp("lib") / "tiny"
    report = build_library(load_grid(TINY), out, workers=2, progress=False)
    assert report.computed == 10 and report.reused == 0
    return load_library(out)


def _assert_same_arrays(a: Library, b: Library) -> None:
    assert sorted(a.arrays) == sorted(b.arrays)
    for name, value in a.arrays.items():
        other = b.arrays[name]
        assert value.dtype == other.dtype, name
        assert np.array_equal(value, other), f"array {name} differs"
    assert a.model_hash == b.model_hash
    assert a.manifest["grid"] == b.manifest["grid"]


def test_built_library_is_self_describing(tiny_library: Library) -> None:
    lib = tiny_library
    m = lib.manifest
    assert m["schema"] == "scalewatch-library" and m["schema_version"] == 1
    assert m["model_hash"] == model_hash(load_grid(TINY))
    assert m["code_version"] and m["built"]["at"] and m["built"]["host"]
    assert m["grid"]["name"] == "tiny" and m["entries"] == 10 == len(lib) and m["complete"]
    assert set(m["arrays"]) == set(lib.arrays)
    for name, desc in m["arrays"].items():
        assert desc["unit"] and desc["description"], name
        assert list(lib.arrays[name].shape) == desc["shape"]
    assert lib.signatures.shape == (10, 10, 161) and lib.signatures.dtype == np.float16
    assert np.all(np.isfinite(lib.signatures))
    assert list(lib.arrays["sensor_offset"]) == list(range(-4, 6))
    assert lib.xi[0] == pytest.approx(-0.2) and lib.xi[-1] == pytest.approx(0.6)
    assert not (lib.path / PARTS).exists()  # parts are gone once the library is written
    # the entries are the grid's cases
    grid = load_grid(TINY)
    for i, point in enumerate(grid.points()):
        assert lib.point(i) == point
        key = entry_key(build_case(grid, point), grid)
        assert str(lib.arrays["entry_key"][i]) == key


def test_entries_of_shared_prefixes_equal_entries_computed_alone(tiny_library: Library) -> None:
    """The build runs a cell's points as one unit sharing their common prefix; each stored
    entry is what an unforked run of its point stores."""
    grid = load_grid(TINY)
    grid_json = grid.model_dump_json()
    lay = grid.signature
    for i, point in enumerate(grid.points()):
        alone = compute_entry(grid_json, point)
        stored = tiny_library.signatures[i]
        assert np.array_equal(stored, alone.signature_kn.astype(lay.dtype)), point.label()
        for name, value in alone.results.items():
            assert tiny_library.arrays[name][i] == np.float32(value), (point.label(), name)
        assert str(tiny_library.arrays["case_hash"][i]) == alone.case_hash


def test_peak_forces_rise_with_scale_height(tiny_library: Library) -> None:
    lib = tiny_library
    a = lib.arrays
    fn, pad = a["peak_contact_force_kn"], a["peak_pad_force_kn"]
    for speed in (80.0, 100.0):
        (healthy,) = lib.select("healthy", speed_kmh=speed)
        scales = lib.select("scale", speed_kmh=speed)
        order = scales[np.argsort(a["height_mm"][scales])]
        assert len(order) == 3
        assert np.all(np.diff(fn[order]) > 0), fn[order]
        assert np.all(np.diff(pad[order]) > 0), pad[order]
        assert fn[order[0]] > 1.5 * fn[healthy]
        # a healthy wheel rolls at its static load: dynamic ratio ≈ 1 …
        assert a["dynamic_ratio"][healthy] == pytest.approx(1.0, abs=0.03)
        # … and before the impact the sensors carry the whole wheel load between them
        static = lib.signatures[healthy, :, 0].astype(float).sum()
        assert static == pytest.approx(70.0, rel=0.08)
    assert np.allclose(a["dynamic_ratio"], fn / a["load_kn"], rtol=1e-5)


def test_model_hash_mismatch_is_refused(tiny_library: Library) -> None:
    path = tiny_library.path
    assert load_library(path, expected_model_hash=tiny_library.model_hash).model_hash
    station = model_hash(load_grid("default"))
    with pytest.raises(LibraryMismatchError) as err:
        load_library(path, expected_model_hash=station)
    message = str(err.value)
    assert tiny_library.model_hash[:16] in message and station[:16] in message
    assert "is not mixed in" in message
    # several libraries side by side: the right one is found by its model hash
    assert find_library(tiny_library.model_hash, [path.parent]) == path
    with pytest.raises(LibraryMismatchError, match="no library for model"):
        find_library(station, [path.parent])


def test_a_damaged_library_is_refused(tiny_library: Library, tmp_path: Path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(tiny_library.path, copy)
    blob = bytearray((copy / ARRAYS).read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    (copy / ARRAYS).write_bytes(bytes(blob))
    with pytest.raises(LibraryFormatError, match="does not match its manifest"):
        load_library(copy)
    (copy / MANIFEST).unlink()
    with pytest.raises(LibraryFormatError, match="not a finished library"):
        load_library(copy)


def test_rebuilding_a_finished_library_computes_nothing(
    tiny_library: Library, tmp_path: Path
) -> None:
    copy = tmp_path / "again"
    shutil.copytree(tiny_library.path, copy)
    report = build_library(load_grid(TINY), copy, workers=1, progress=False)
    assert report.computed == 0 and report.reused == 10
    _assert_same_arrays(load_library(copy), tiny_library)


def _cli(*args: str, **kwargs: object) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "service.cli", "library", *args],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,  # type: ignore[call-overload]
    )


def test_sigkill_mid_build_then_restart_equals_an_uninterrupted_build(
    tiny_library: Library, tmp_path: Path
) -> None:
    out = tmp_path / "killed"
    args = ("build", "--grid", str(TINY), "--out", str(out), "--workers", "2", "--no-progress")
    proc = _cli(*args)
    parts = out / PARTS
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if parts.exists() and len(list(parts.glob("*.npz"))) >= 2:
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the build ended before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert not (out / MANIFEST).exists()
    finished = len(list(parts.glob("*.npz")))
    assert 2 <= finished < 10
    # a damaged part file and a half-written temporary one: neither may be used
    grid = load_grid(TINY)
    keys = [entry_key(build_case(grid, p), grid) for p in grid.points()]
    missing = [k for k in keys if not (parts / f"{k}.npz").exists()]
    (parts / f"{missing[0]}.npz").write_bytes(b"PK\x03\x04 not a finished entry")
    (parts / f".tmp-{missing[-1]}.npz-123-456").write_bytes(b"half")
    restarted = _cli(*args, "--json")
    stdout, stderr = restarted.communicate(timeout=600)
    assert restarted.returncode == 0, stderr
    report = json.loads(stdout)
    assert report["reused"] == finished and report["computed"] == 10 - finished
    _assert_same_arrays(load_library(out), tiny_library)


def test_dask_build_equals_local_build(tiny_library: Library, tmp_path: Path) -> None:
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        report = build_library(
            load_grid(TINY),
            tmp_path / "dask",
            scheduler=cluster.scheduler_address,
            progress=False,
        )
    assert report.computed == 10
    lib = load_library(tmp_path / "dask")
    assert lib.manifest["built"]["with"].startswith("tcp://")
    _assert_same_arrays(lib, tiny_library)


def test_cli_info_and_plot(tiny_library: Library, tmp_path: Path) -> None:
    from service.cli import main

    path = str(tiny_library.path)
    info = _cli("info", path, "--json")
    stdout, stderr = info.communicate(timeout=120)
    assert info.returncode == 0, stderr
    described = json.loads(stdout)
    assert described["entries"] == 10
    assert described["entries_by_kind"] == {"healthy": 2, "scale": 6, "flat": 2}
    assert described["model_hash"] == tiny_library.model_hash
    assert described["axes"]["scale_height_mm"] == [1.0, 2.0, 3.0]
    png = tmp_path / "plot.png"
    assert main(["library", "plot", path, "--height", "1", "--height", "3", "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["library", "plot", path, "--speed", "55", "--out", str(png)]) == 2
    assert main(["library", "info", str(tmp_path / "none")]) == 2


def test_an_entry_computes_only_its_sensors_pads_and_loses_nothing() -> None:
    """The fast path computes only the signature's pads (the others are recorded as 0): the
    entry — signature, peak pad force and the rest — is the one of a run of every pad."""
    grid = load_grid(TINY)
    point = next(p for p in grid.points() if p.kind == "scale")
    case = build_case(grid, point)
    sensors = sensor_sleepers(grid, point)
    assert len(sensors) == grid.signature.sensors
    every_pad = simulate_case(case, grid.simulator)
    only_sensors = simulate_case(case, grid.simulator, sensors)
    pads = only_sensors.arrays["pad_force"]
    others = np.setdiff1d(np.arange(pads.shape[1]), np.asarray(sensors) - 1)
    # (the first sample is the static state's, every pad)
    assert not pads[1:, others].any() and every_pad.arrays["pad_force"][1:, others].any()
    a = extract_entry(every_pad, grid, point, "k")
    b = extract_entry(only_sensors, grid, point, "k")
    np.testing.assert_array_equal(b.signature_kn, a.signature_kn)
    assert b.results == a.results


def test_cli_info_names_the_shipped_library_default(capsys: pytest.CaptureFixture[str]) -> None:
    """``scalewatch library info default`` describes the library inside the package."""
    from service.cli import main
    from simulator.library import default_library_path, load_default_library

    assert main(["library", "info", "default", "--json"]) == 0
    described = json.loads(capsys.readouterr().out)
    assert Path(described["path"]) == default_library_path()
    assert described["model_hash"] == load_default_library().model_hash
