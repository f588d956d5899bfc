"""``scalewatch library build | info | plot``: the signature library on the command line.

* ``build --grid FILE --out PATH [--workers N] [--scheduler tcp://HOST:PORT]`` — run the grid's
  cases in parallel (all cores, or a Dask cluster) with a progress bar and an ETA; resumable
  after any stop: the same command again finishes a stopped build.
* ``info PATH`` — what a library holds: schema, versions, model hash, axes, size, figures.
* ``plot PATH --height … --speed … --out PNG`` — signatures, and peak force against speed for
  each height.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from service.cli.errors import UsageError


def add_library(sub: argparse._SubParsersAction) -> None:
    """Register ``scalewatch library`` and its subcommands."""
    p = sub.add_parser(
        "library",
        help="build, describe and plot signature libraries",
        description="The signature library: simulated pad-load signatures over a grid of "
        "defects, speeds, loads, wheel radii and impact positions (docs/library.md).",
    )
    lsub = p.add_subparsers(dest="library_command", required=True, metavar="SUBCOMMAND")

    b = lsub.add_parser(
        "build",
        help="build (or resume building) a library from a grid file",
        description="Run every case of a grid and write the library directory. A stopped "
        "build (Ctrl-C, kill -9, a crash) resumes where it stopped when run again with the "
        "same --out.",
    )
    b.add_argument(
        "--grid", required=True, help="grid file, or a shipped grid's name (default, full)"
    )
    b.add_argument("--out", type=Path, required=True, help="library directory")
    b.add_argument("--workers", type=_positive_int, default=None, help="processes (all cores)")
    b.add_argument(
        "--scheduler", default=None, help="run on the Dask cluster at tcp://HOST:PORT instead"
    )
    b.add_argument("--track-class", default=None, help="one of the grid's track_classes")
    b.add_argument(
        "--keep-parts", action="store_true", help="keep the per-entry files after finishing"
    )
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.add_argument("--json", action="store_true", help="print the build report as JSON")
    b.set_defaults(handler=_build)

    i = lsub.add_parser("info", help="describe a library", description="Describe a library.")
    i.add_argument(
        "path", type=_library_dir, help="library directory, or `default` for the shipped one"
    )
    i.add_argument("--json", action="store_true", help="print the description as JSON")
    i.set_defaults(handler=_info)

    pl = lsub.add_parser(
        "plot",
        help="plot signatures and peak forces of a library",
        description="Plot the signatures of the chosen heights and speeds, and the peak "
        "contact and pad forces against speed for each height (PNG).",
    )
    pl.add_argument(
        "path", type=_library_dir, help="library directory, or `default` for the shipped one"
    )
    pl.add_argument(
        "--height", type=float, action="append", default=None, help="scale height [mm] (repeat)"
    )
    pl.add_argument(
        "--speed", type=float, action="append", default=None, help="speed [km/h] (repeat)"
    )
    pl.add_argument("--length", type=float, default=None, help="scale length [mm]")
    pl.add_argument("--load", type=float, default=None, help="static wheel load [kN]")
    pl.add_argument("--radius", type=float, default=None, help="wheel radius [m]")
    pl.add_argument("--position", type=float, default=None, help="impact position [bay]")
    pl.add_argument("--out", type=Path, default=Path("library.png"), help="PNG file")
    pl.set_defaults(handler=_plot)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from exc
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text}")
    return value


def _build(args: argparse.Namespace) -> int:
    from simulator.library import LibraryError, build_library, load_grid, model_hash

    if args.scheduler is not None and args.workers is not None:
        raise UsageError("--workers and --scheduler exclude each other")
    try:
        grid = load_grid(args.grid, args.track_class)
        report = build_library(
            grid,
            args.out,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=not (args.no_progress or args.json),
            keep_parts=args.keep_parts,
        )
    except LibraryError as exc:
        raise UsageError(str(exc)) from exc
    summary = {
        "path": str(report.path),
        "grid": grid.name,
        "model_hash": model_hash(grid),
        "entries": report.entries,
        "computed": report.computed,
        "reused": report.reused,
        "wall_time_s": round(report.wall_time_s, 2),
        "entries_per_s": round(report.computed / report.wall_time_s, 4)
        if report.wall_time_s > 0
        else None,
        "size_bytes": report.size_bytes,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"library:   {report.path} ({grid.name}, {report.entries} entries)")
        print(f"computed:  {report.computed} (reused {report.reused} from an earlier run)")
        print(f"time:      {report.wall_time_s:.1f} s")
        print(f"size:      {report.size_bytes / 1e6:.2f} MB")
        print(f"model:     {summary['model_hash']}")
    return 0


def describe(path: Path) -> dict[str, Any]:
    """What ``library info`` prints: manifest figures, axes, counts, ranges, size, load time."""
    from simulator.library import PARAM_COLUMNS, LibraryError, load_library

    try:
        started = time.perf_counter()
        lib = load_library(path)
        load_s = time.perf_counter() - started
    except LibraryError as exc:
        raise UsageError(str(exc)) from exc
    m = lib.manifest
    a = lib.arrays
    kinds = lib.kinds()
    size = sum(f.stat().st_size for f in lib.path.iterdir() if f.is_file())
    axes = {
        name: sorted({round(float(v), 6) for v in a[name]})
        for name in PARAM_COLUMNS
        if name not in ("height_mm", "length_mm")
    }
    for kind in ("scale", "flat"):
        sel = kinds == kind
        if sel.any():
            if kind == "scale":
                axes["scale_height_mm"] = sorted({round(float(v), 6) for v in a["height_mm"][sel]})
            axes[f"{kind}_length_mm"] = sorted({round(float(v), 6) for v in a["length_mm"][sel]})
    lay = m["layout"]
    return {
        "path": str(lib.path),
        "name": lib.name,
        "description": m["description"],
        "schema": f"{m['schema']} {m['schema_version']}",
        "entries": len(lib),
        "entries_by_kind": {k: int((kinds == k).sum()) for k in m["kinds"] if (kinds == k).any()},
        "model_hash": lib.model_hash,
        "code_version": lib.code_version,
        "built": m["built"],
        "axes": axes,
        "signature": {
            "sensors": lay["sensors"],
            "sensor_offsets": [int(v) for v in a["sensor_offset"]],
            "xi_m": [float(a["xi_m"][0]), float(a["xi_m"][-1])],
            "samples": int(a["xi_m"].size),
            "dtype": str(a["signature_kn"].dtype),
        },
        "peak_contact_force_kn": [
            float(a["peak_contact_force_kn"].min()),
            float(a["peak_contact_force_kn"].max()),
        ],
        "peak_pad_force_kn": [
            float(a["peak_pad_force_kn"].min()),
            float(a["peak_pad_force_kn"].max()),
        ],
        "dynamic_ratio": [float(a["dynamic_ratio"].min()), float(a["dynamic_ratio"].max())],
        "size_bytes": size,
        "load_time_s": round(load_s, 3),
    }


def _library_dir(text: str) -> Path:
    """A library directory; ``default`` (where no such directory exists here) is the shipped
    library inside the package."""
    path = Path(text)
    if text == "default" and not path.exists():
        from simulator.library import default_library_path

        return default_library_path()
    return path


def _info(args: argparse.Namespace) -> int:
    info = describe(args.path)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    built = info["built"]
    sig = info["signature"]
    print(f"library:       {info['path']} ({info['name']}, {info['schema']})")
    if info["description"]:
        print(f"description:   {info['description']}")
    kinds = ", ".join(f"{n} {k}" for k, n in info["entries_by_kind"].items())
    print(f"entries:       {info['entries']} ({kinds})")
    print(f"model hash:    {info['model_hash']}")
    print(f"code version:  {info['code_version']}")
    print(f"built:         {built['at']} on {built['host']} ({built['with']})")
    for name, values in info["axes"].items():
        shown = ", ".join(f"{v:g}" for v in values)
        print(f"  {name + ':':16} {shown}")
    print(
        f"signature:     {sig['sensors']} sensors (sleepers {sig['sensor_offsets'][0]:+d} … "
        f"{sig['sensor_offsets'][-1]:+d} from the impact bay), {sig['samples']} samples over "
        f"xi = {sig['xi_m'][0]:g} … {sig['xi_m'][1]:g} m, {sig['dtype']}"
    )
    fn, pad, ratio = info["peak_contact_force_kn"], info["peak_pad_force_kn"], info["dynamic_ratio"]
    print(
        f"peak F_N:      {fn[0]:.1f} … {fn[1]:.1f} kN "
        f"(dynamic ratio {ratio[0]:.2f} … {ratio[1]:.2f})"
    )
    print(f"peak F_pad:    {pad[0]:.1f} … {pad[1]:.1f} kN")
    print(
        f"size:          {info['size_bytes'] / 1e6:.2f} MB (loaded in {info['load_time_s']:.2f} s)"
    )
    return 0


def _nearest(values: np.ndarray, want: float | None, name: str) -> float:
    """``want`` if the library has it, the middle value when not given; else an error."""
    uniq = np.unique(values)
    if want is None:
        return float(uniq[len(uniq) // 2])
    hit = uniq[np.isclose(uniq, want, rtol=1e-6, atol=1e-6)]
    if hit.size == 0:
        shown = ", ".join(f"{v:g}" for v in uniq)
        raise UsageError(f"--{name} {want:g} is not in the library ({shown})")
    return float(hit[0])


def _plot(args: argparse.Namespace) -> int:
    from simulator.library import LibraryError, load_library

    try:
        lib = load_library(args.path)
    except LibraryError as exc:
        raise UsageError(str(exc)) from exc
    a = lib.arrays
    scale = lib.kinds() == "scale"
    if not scale.any():
        raise UsageError(f"{args.path} holds no scale entries to plot")
    fixed = {
        "length_mm": _nearest(a["length_mm"][scale], args.length, "length"),
        "load_kn": _nearest(a["load_kn"], args.load, "load"),
        "radius_m": _nearest(a["radius_m"], args.radius, "radius"),
        "position": _nearest(a["position"], args.position, "position"),
    }
    heights_all = np.unique(a["height_mm"][scale])
    heights = (
        [_nearest(heights_all, h, "height") for h in args.height]
        if args.height
        else [float(heights_all[-1])]
    )
    speeds_all = np.unique(a["speed_kmh"])
    speeds = (
        [_nearest(speeds_all, v, "speed") for v in args.speed]
        if args.speed
        else [float(speeds_all[len(speeds_all) // 2])]
    )
    path = plot_library(lib, heights, speeds, fixed, args.out)
    print(f"figure: {path}")
    return 0


def plot_library(
    lib: Any, heights: list[float], speeds: list[float], fixed: dict[str, float], out: Path
) -> Path:
    """Signatures of the chosen heights × speeds (one panel per sensor near the impact) and
    the peak contact and pad forces against speed for each height (healthy for reference)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = lib.arrays
    xi = a["xi_m"]
    offsets = a["sensor_offset"]
    shown = [j for j, o in enumerate(offsets) if -1 <= o <= 2]  # the four sleepers nearest
    fig = plt.figure(figsize=(13, 8.5), layout="constrained")
    gs = fig.add_gridspec(2, len(shown))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    combos = [(h, v) for h in heights for v in speeds]
    for col, j in enumerate(shown):
        ax = fig.add_subplot(gs[0, col])
        for n, (h, v) in enumerate(combos):
            idx = lib.select("scale", height_mm=h, speed_kmh=v, **fixed)
            if idx.size:
                ax.plot(
                    xi,
                    a["signature_kn"][idx[0], j].astype(float),
                    color=colours[n % len(colours)],
                    label=f"{h:g} mm, {v:g} km/h",
                )
        for v in speeds:
            fixed_h = {k: val for k, val in fixed.items() if k != "length_mm"}
            idx = lib.select("healthy", speed_kmh=v, **fixed_h)
            if idx.size:
                ax.plot(xi, a["signature_kn"][idx[0], j].astype(float), "k:", lw=1)
        ax.set_title(f"sensor at sleeper k{int(offsets[j]):+d} (impact bay k)")
        ax.set_xlabel("wheel position from the impact point [m]")
        if col == 0:
            ax.set_ylabel("pad force [kN]")
            ax.legend(fontsize="small")
        ax.grid(alpha=0.3)
    half = len(shown) // 2
    for k, (name, title) in enumerate(
        (("peak_contact_force_kn", "peak contact force"), ("peak_pad_force_kn", "peak pad force"))
    ):
        ax = fig.add_subplot(gs[1, k * half : (k + 1) * half])
        all_heights = np.unique(a["height_mm"][lib.kinds() == "scale"])
        cmap = plt.get_cmap("viridis")
        for n, h in enumerate(all_heights):
            idx = lib.select("scale", height_mm=float(h), **fixed)
            idx = idx[np.argsort(a["speed_kmh"][idx])]
            emphasis = any(np.isclose(h, heights))
            ax.plot(
                a["speed_kmh"][idx],
                a[name][idx],
                "o-",
                color=cmap(n / max(1, len(all_heights) - 1)),
                lw=2 if emphasis else 0.8,
                ms=4 if emphasis else 2,
                label=f"{h:g} mm",
            )
        fixed_h = {key: val for key, val in fixed.items() if key != "length_mm"}
        idx = lib.select("healthy", **fixed_h)
        idx = idx[np.argsort(a["speed_kmh"][idx])]
        if idx.size:
            ax.plot(a["speed_kmh"][idx], a[name][idx], "k:", label="healthy")
        ax.set_xlabel("speed [km/h]")
        ax.set_ylabel(f"{title} [kN]")
        ax.set_title(f"{title} against speed, per scale height")
        ax.grid(alpha=0.3)
        if k == 1:
            ax.legend(fontsize="x-small", ncol=2)
    fig.suptitle(
        f"library {lib.name}: scale length {fixed['length_mm']:g} mm, {fixed['load_kn']:g} kN, "
        f"R_W {fixed['radius_m']:g} m, impact at {fixed['position']:g} bay"
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
