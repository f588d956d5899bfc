"""Build time, entries per second and size of a signature library; load time.

    python benchmarks/bench_library.py [--grid default] [--sample 48] [--workers N]
    python benchmarks/bench_library.py --grid default --sample 0      # the whole grid
    python benchmarks/bench_library.py --grid full --cells 12         # 12 whole cells

The build runs the points of a grid cell (speed, load, radius, position) that share a contact
line as one unit, simulating the common prefix of their runs once (``--no-share``: every point
alone, the same entries). With ``--sample N`` it builds N points of the grid drawn at random
(seeded, every speed equally represented) — points of many cells, so little is shared — and
*extrapolates* to the whole grid by time steps (a run's cost is proportional to its steps;
low speeds cost most). With ``--cells N`` it builds N whole cells drawn at random (seeded, the
speeds covered in turn) and extrapolates by cells: each cell of the grid costs what the built
cells of its speed cost (the shared prefix is a larger part of a run at high speed), scaled to
the build's wall time. With ``--sample 0`` it builds the whole grid and reports measured
figures. It prints the wall time and the CPU seconds of the build (all processes), and the
load time (``load_library``) of the library it built and, when present, of the shipped one.
"""

from __future__ import annotations

import argparse
import random
import resource
import shutil
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from simulator.library import (
    DEFAULT_LIBRARY,
    MANIFEST,
    PARTS,
    GridPoint,
    build_case,
    build_library,
    default_workers,
    entry_key,
    load_grid,
    load_library,
    read_part,
    window,
)


def grid_steps(name: str) -> tuple[int, int]:
    """(points, time steps) of a grid."""
    grid = load_grid(name)
    points = grid.points()
    return len(points), sum(window(grid, p).steps for p in points)


def cell(p: GridPoint) -> tuple[float, float, float, float]:
    return (p.speed_kmh, p.load_kn, p.radius_m, p.position)


def cpu_seconds() -> float:
    """CPU time of this process and its finished children (the build's worker processes)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", default="default", help="grid file or shipped grid name")
    parser.add_argument("--sample", type=int, default=48, help="points to build (0: all)")
    parser.add_argument("--cells", type=int, default=0, help="whole cells to build instead")
    parser.add_argument("--workers", type=int, default=None, help="processes (all cores)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--no-share", action="store_true", help="run every point alone")
    parser.add_argument("--out", type=Path, default=None, help="keep the library here")
    args = parser.parse_args()

    grid = load_grid(args.grid)
    points = grid.points()
    workers = args.workers or default_workers()
    rng = random.Random(args.seed)
    by_cell: dict[tuple[float, float, float, float], list[GridPoint]] = defaultdict(list)
    for p in points:
        by_cell[cell(p)].append(p)
    speeds = sorted({p.speed_kmh for p in points})
    if args.cells:
        chosen_cells: list[tuple[float, float, float, float]] = []
        pools = {v: [c for c in by_cell if c[0] == v] for v in speeds}
        for v in pools:
            rng.shuffle(pools[v])
        while len(chosen_cells) < min(args.cells, len(by_cell)):
            for v in speeds:
                if pools[v] and len(chosen_cells) < args.cells:
                    chosen_cells.append(pools[v].pop())
        sample = [p for c in chosen_cells for p in by_cell[c]]
    elif args.sample and args.sample < len(points):
        per_speed = max(1, args.sample // len(speeds))
        sample = []
        for v in speeds:
            at_v = [p for p in points if p.speed_kmh == v]
            sample += rng.sample(at_v, min(per_speed, len(at_v)))
    else:
        sample = points
    sampled = len(sample) < len(points)
    steps = sum(window(grid, p).steps for p in sample)
    share = not args.no_share

    out = args.out or Path(tempfile.mkdtemp(prefix="bench-library-")) / grid.name
    # one entry first, so that compiling and the track's modes (cached on disk) are not timed
    warm = Path(tempfile.mkdtemp(prefix="bench-library-warm-"))
    build_library(grid, warm / "w", workers=1, points=[sample[-1]], progress=False)
    shutil.rmtree(warm)
    if out.exists():
        shutil.rmtree(out)
    cpu0 = cpu_seconds()
    report = build_library(
        grid,
        out,
        workers=workers,
        points=sample,
        progress=True,
        keep_parts=True,
        share_prefix=share,
    )
    cpu = cpu_seconds() - cpu0
    rate = len(sample) / report.wall_time_s
    step_rate = steps / report.wall_time_s
    manifest_bytes = (out / MANIFEST).stat().st_size
    size_per_entry = (report.size_bytes - manifest_bytes) / len(sample)
    # each entry's compute time (its own march, its share of its unit's prefix and set-up)
    compute = {}
    for p in sample:
        entry = read_part(out / PARTS, entry_key(build_case(grid, p), grid), grid.signature)
        assert entry is not None
        compute[p] = entry.compute_s
    shutil.rmtree(out / PARTS, ignore_errors=True)

    started = time.perf_counter()
    lib = load_library(out)
    load_s = time.perf_counter() - started

    how = "each point alone" if args.no_share else "cells sharing their prefix"
    print(
        f"grid {grid.name}: {len(points)} points; built {len(sample)} on {workers} processes "
        f"({how})"
    )
    print(
        f"  build time      {report.wall_time_s:.1f} s wall, {cpu:.1f} CPU s   "
        f"({rate:.2f} entries/s, {step_rate:,.0f} equivalent time steps/s in all, "
        f"{step_rate / workers:,.0f} per process)"
    )
    print(f"  entry compute   {sum(compute.values()):.1f} s in all (the entries' own times)")
    print(
        f"  size on disk    {report.size_bytes / 1e6:.2f} MB ({size_per_entry / 1e3:.2f} kB/entry)"
    )
    print(f"  load time       {load_s:.3f} s for {len(lib)} entries")
    # wall time per second of entry compute time: the pool's efficiency on this machine
    wall_per_compute = report.wall_time_s / max(sum(compute.values()), 1e-9)
    cell_cost: dict[float, list[float]] = defaultdict(list)
    if args.cells:
        for c in {cell(p) for p in sample}:
            cell_cost[c[0]].append(sum(compute[p] for p in sample if cell(p) == c))
    for name in ("default", "full"):
        if name == grid.name:
            n, total = len(points), sum(window(grid, p).steps for p in points)
        else:
            n, total = grid_steps(name)
        if name == grid.name and not sampled:
            minutes, marker = report.wall_time_s / 60, "measured"
        elif name == grid.name and args.cells:
            cells_at: dict[float, int] = defaultdict(int)
            for c in by_cell:
                cells_at[c[0]] += 1
            missing = [v for v in cells_at if v not in cell_cost]
            if missing:
                minutes, marker = float("nan"), f"no cell built at {missing} km/h: more --cells"
            else:
                est = sum(k * sum(cell_cost[v]) / len(cell_cost[v]) for v, k in cells_at.items())
                minutes = est * wall_per_compute / 60
                marker = (
                    f"EXTRAPOLATED by whole cells ({len(cell_cost)} speeds) from the built ones"
                )
        else:
            minutes = total / step_rate / 60
            marker = "EXTRAPOLATED by time steps from the built entries"
            if share and not args.cells:
                marker += " (points of many cells: little shared; --cells N is honest)"
        print(
            f"  {name:8} grid: {n:7d} entries, {total / 1e6:8.1f} M steps → "
            f"{minutes:7.1f} min on {workers} processes here, "
            f"~{(n * size_per_entry + manifest_bytes) / 1e6:7.1f} MB ({marker})"
        )
    if (DEFAULT_LIBRARY / MANIFEST).exists():
        started = time.perf_counter()
        shipped = load_library(DEFAULT_LIBRARY)
        print(
            f"  shipped default library: {len(shipped)} entries loaded in "
            f"{time.perf_counter() - started:.3f} s"
        )
    else:
        print(f"  shipped default library: not built ({DEFAULT_LIBRARY})")
    if args.out is None:
        shutil.rmtree(out.parent)


if __name__ == "__main__":
    main()
