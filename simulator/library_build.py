"""The signature library's build: every missing entry run, in parallel, and the library gathered.

:func:`build_library` runs the grid points whose entries are not yet stored, on local processes
or on a Dask cluster (the runners), writes each finished entry atomically, gathers them into the
library (:func:`simulator.library_store.finalise`), and resumes a stopped build where it
stopped. Part of :mod:`simulator.library`, which re-exports these names.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from simulator.library_entry import compute_unit, fit_contacts, fit_identity, unit_key
from simulator.library_grid import (
    Grid,
    GridError,
    GridPoint,
    LibraryBuildError,
    LibraryError,
    build_case,
    window,
)
from simulator.library_store import (
    LOCK,
    MANIFEST,
    PARTS,
    RESULT_COLUMNS,
    Entry,
    entry_key,
    finalise,
    load_library,
    read_part,
    write_part,
)
from simulator.results import code_version

# --------------------------------------------------------------------------------------------
# Runners


def _watch_parent(parent: int) -> None:
    """In a worker process: exit when the build that started it is gone (even by SIGKILL)."""

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True).start()


Unit = Sequence[GridPoint]


def _local_pool(workers: int) -> ProcessPoolExecutor:
    """``workers`` spawned processes that end with this one (:func:`_watch_parent`)."""
    import multiprocessing

    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_watch_parent,
        initargs=(os.getpid(),),
    )


def _run_local(grid_json: str, units: Sequence[Unit], workers: int) -> Iterator[list[Entry]]:
    if workers == 1:
        for unit in units:
            yield compute_unit(grid_json, unit)
        return
    from concurrent.futures import FIRST_COMPLETED, Future, wait

    with _local_pool(workers) as pool:
        todo = iter(units)
        running: set[Future[list[Entry]]] = set()
        try:
            while True:
                while len(running) < 2 * workers:
                    nxt = next(todo, None)
                    if nxt is None:
                        break
                    running.add(pool.submit(compute_unit, grid_json, list(nxt)))
                if not running:
                    return
                done, running = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield fut.result()
        finally:
            for fut in running:
                fut.cancel()


def _fit_local(grid_json: str, points: Sequence[GridPoint], workers: int) -> Iterator[float]:
    """The half-space fits of ``points`` (one per wheel geometry), on local processes."""
    if workers == 1:
        for point in points:
            yield fit_contacts(grid_json, point)
        return
    with _local_pool(workers) as pool:
        yield from pool.map(fit_contacts, [grid_json] * len(points), points)


def _run_dask(grid_json: str, units: Sequence[Unit], address: str) -> Iterator[list[Entry]]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise LibraryBuildError(
            "--scheduler needs dask.distributed: pip install -e '.[cluster]'"
        ) from exc
    try:
        client = Client(address, timeout=30)
    except (OSError, TimeoutError) as exc:
        raise LibraryBuildError(f"cannot reach the Dask scheduler at {address}: {exc}") from exc
    with client:
        futures = client.map(
            compute_unit,
            [grid_json] * len(units),
            [list(u) for u in units],
            pure=False,
            key=[f"library-unit-{i}-{os.getpid()}-{time.time_ns()}" for i in range(len(units))],
        )
        try:
            for fut in as_completed(futures):
                entries = fut.result()
                fut.release()
                yield entries
        finally:
            client.cancel(futures)


# --------------------------------------------------------------------------------------------
# Build


@dataclass
class BuildReport:
    """What a build did."""

    path: Path
    entries: int
    computed: int
    reused: int
    wall_time_s: float
    steps: int  # time steps of the computed entries
    size_bytes: int = 0
    extra: dict[str, Any] = field(default_factory=dict)


@contextlib.contextmanager
def _build_lock(out: Path) -> Iterator[None]:
    with (out / LOCK).open("w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            raise LibraryBuildError(f"another build is writing {out}") from exc
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def default_workers() -> int:
    """All cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def build_library(
    grid: Grid,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    points: Sequence[GridPoint] | None = None,
    progress: bool = True,
    keep_parts: bool = False,
    share_prefix: bool = True,
) -> BuildReport:
    """Build the library of ``grid`` in directory ``out``, resuming a stopped build.

    Every grid point (or ``points``, a subset) whose entry is not yet in ``out/parts`` is run,
    on ``workers`` local processes (default: all cores) or on the Dask cluster at ``scheduler``
    (``tcp://host:port``); each finished entry is written atomically to ``out/parts`` by this
    process. Then the parts are gathered into ``out/library.npz`` and ``out/manifest.json``
    (written last), and ``out/parts`` is removed unless ``keep_parts``. The points of one
    cell that share a contact line run as one unit, sharing the prefix of their runs
    (:func:`unit_key`); ``share_prefix=False`` runs every point alone (the same entries; for
    benchmarks).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    parts = out / PARTS
    parts.mkdir(exist_ok=True)
    started = time.perf_counter()
    pts = list(grid.points() if points is None else points)
    if not pts:
        raise LibraryBuildError("no grid points to build")
    grid_json = grid.model_dump_json()
    with _build_lock(out):
        for tmp in parts.glob(".tmp-*"):
            tmp.unlink(missing_ok=True)
        keys, unit_of, fit_of = [], {}, {}
        for p in pts:
            case = build_case(grid, p)
            keys.append(entry_key(case, grid))
            unit_of[p] = unit_key(grid, p, case) if share_prefix else (p,)
            fit_of[p] = fit_identity(case)
        if len(set(keys)) != len(keys):
            raise GridError(f"grid {grid.name}: two points give the same case")
        _parts_from_finished_library(out, grid, set(keys))
        todo = [
            (p, k)
            for p, k in zip(pts, keys, strict=True)
            if read_part(parts, k, grid.signature) is None
        ]
        # the units of work (the missing points of a cell that share a prefix), the longest
        # first: the pool's tail is short and the ETA honest sooner
        grouped: dict[tuple[Any, ...], list[GridPoint]] = {}
        for p, _ in todo:
            grouped.setdefault(unit_of[p], []).append(p)
        units = sorted(grouped.values(), key=lambda u: -sum(window(grid, p).steps for p in u))
        workers = workers or default_workers()
        from tqdm import tqdm

        bar = tqdm(
            total=len(pts),
            initial=len(pts) - len(todo),
            unit="entry",
            desc=f"library {grid.name}",
            disable=not progress,
            file=sys.stderr,
            smoothing=0.05,
            dynamic_ncols=True,
        )
        todo_points = [p for p, _ in todo]
        fit_workers = 1 if scheduler else workers
        fit_s = _fit_first(grid_json, todo_points, fit_of, fit_workers, progress)
        runner = (
            _run_dask(grid_json, units, scheduler)
            if scheduler
            else _run_local(grid_json, units, workers)
        )
        with bar:
            for entries in runner:
                for entry in entries:
                    write_part(parts, entry)
                    bar.update(1)
        computed = len(todo)
        steps = sum(window(grid, p).steps for p in todo_points)
        where = scheduler or f"local, {workers} process{'es' if workers > 1 else ''}"
        size = finalise(grid, out, pts, keys, built_with=where)
        if not keep_parts:
            shutil.rmtree(parts, ignore_errors=True)
    return BuildReport(
        path=out,
        entries=len(pts),
        computed=computed,
        reused=len(pts) - computed,
        wall_time_s=time.perf_counter() - started,
        steps=steps,
        size_bytes=size,
        extra={"fit_s": fit_s} if fit_s else {},
    )


def _fit_first(
    grid_json: str,
    points: Sequence[GridPoint],
    fit_of: dict[GridPoint, str | None],
    workers: int,
    progress: bool,
) -> float:
    """Before the runs: the half-space fit of every wheel geometry the missing points need,
    once each and in parallel (they are kept on disk, where every run of that geometry reads
    them), instead of each process fitting every geometry it meets. Returns the fits' CPU
    seconds (0 where the grid's contact law needs none)."""
    first: dict[str, GridPoint] = {}
    for p in points:
        ident = fit_of[p]
        if ident is not None:
            first.setdefault(ident, p)
    if not first:
        return 0.0
    from tqdm import tqdm

    total = 0.0
    with tqdm(
        total=len(first),
        unit="fit",
        desc="half-space fits",
        disable=not progress,
        file=sys.stderr,
        dynamic_ncols=True,
    ) as bar:
        for seconds in _fit_local(grid_json, list(first.values()), workers):
            total += seconds
            bar.update(1)
    return total


def _parts_from_finished_library(out: Path, grid: Grid, wanted: set[str]) -> int:
    """Turn the entries of a finished library already in ``out`` (same code version and
    layout) that the build wants back into parts, so that re-running a build, or one of a
    grown grid, computes only what is new. Returns how many."""
    if not (out / MANIFEST).exists():
        return 0
    try:
        old = load_library(out)
    except LibraryError:
        return 0
    lay = grid.signature
    if old.code_version != code_version() or old.signatures.shape[1:] != (
        lay.sensors,
        lay.samples,
    ):
        return 0
    parts = out / PARTS
    count = 0
    for i, key in enumerate(old.arrays["entry_key"]):
        key = str(key)
        if key not in wanted or (parts / f"{key}.npz").exists():
            continue
        entry = Entry(
            key=key,
            case_hash=str(old.arrays["case_hash"][i]),
            signature_kn=old.signatures[i].astype(np.float32),
            results={name: float(old.arrays[name][i]) for name in RESULT_COLUMNS},
            compute_s=0.0,
            code_version=old.code_version,
        )
        write_part(parts, entry)
        count += 1
    return count
