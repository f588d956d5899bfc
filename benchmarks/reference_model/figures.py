"""The figures of issue 20 over scored wheels (detector.scoring.Wheel), for any test set.

Beside :func:`detector.scoring.score`'s figures: the mean *signed* height error and the MAE by
speed band and by static wheel load, flats by shape, verdict accuracy at each limit (0.5 and
1.0 mm applied to every wheel), false alarms at each limit, ``unknown`` rates, and the **missed
exceedances**: wheels above their vehicle type's limit reported ``ok`` although the station saw
a strike (an impact of the truth ``in_zone``), and beside them every wheel above its limit
reported ``ok`` whether or not a strike was seen (:func:`silent_exceedances`: one with no strike
in the zone would be a coverage failure, ``ok`` for a revolution the zone did not see). The
score's tables "levels at the 0.5 / 1 mm limit" judge *every* wheel at that limit
(:func:`detector.scoring.level_at`: the level a row would have under it), so a passenger wheel
of 1.07 mm reported ``exceeds`` at its own 0.5 mm limit is counted ``ok`` in the 1 mm table
when its interval stays below 1 mm; it is no wheel reported ``ok`` above its limit.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from detector.scoring import LIMITS_MM, SPEED_BANDS_KMH, Wheel, level_at

LOAD_BANDS_KN = ((0.0, 50.0), (50.0, 90.0), (90.0, 1e9))
DEFAULT_LIMITS = {"passenger": 0.5, "freight": 1.0, "locomotive": 0.5, "unknown": 0.5}


def pair_known(
    rows: Sequence[Mapping[str, Any]], truth: Mapping[str, Any]
) -> tuple[list[Wheel], list[Mapping[str, Any]], int]:
    """:func:`detector.scoring.pair` that keeps going: the rows the truth has, the rows it does
    not have (axles the detector found that the train does not have), and the truth's wheels
    no row reports."""
    tw = {(w["vehicle"], w["axle"], w["side"]): w for w in truth["wheels"]}
    known, extra = [], []
    for r in rows:
        key = (r["vehicle"], r["axle"], r["side"])
        if key in tw:
            known.append(Wheel(dict(r), tw[key]))
        else:
            extra.append(r)
    return known, extra, len(tw) - len(known)


def _speed(w: Wheel) -> float:
    v = w.truth.get("zone_speed_kmh") or w.row.get("speed_kmh") or 0.0
    return float(v)


def _load(w: Wheel) -> float:
    return float(w.truth.get("wheel_load_kn") or w.row.get("static_load_kn") or 0.0)


def _assessed(w: Wheel) -> bool:
    return w.row["height_mm"] is not None and w.row["level"] != "unknown"


def _err(ws: Sequence[Wheel]) -> tuple[int, float | None, float | None]:
    e = [float(w.row["height_mm"]) - w.true_height for w in ws if _assessed(w)]
    if not e:
        return 0, None, None
    return len(e), float(np.mean(np.abs(e))), float(np.mean(e))


def _fmt(x: float | None, spec: str = ".3f") -> str:
    return "n/a" if x is None else format(x, spec)


def defect_class(w: Wheel) -> str:
    """healthy, scale, fresh flat or worn flat."""
    if w.kind == "flat":
        return f"{w.truth.get('flat_shape', 'worn')} flat"
    return w.kind


def struck(w: Wheel) -> bool:
    """The station saw one of the wheel's strikes (an impact in the zone)."""
    return any(i.get("in_zone") for i in w.truth.get("impacts", []))


def missed_exceedances(
    wheels: Sequence[Wheel], limits: Mapping[str, float] | None = None
) -> list[Wheel]:
    """Wheels above their limit reported ``ok`` although a strike was seen."""
    return [w for w in silent_exceedances(wheels, limits) if struck(w)]


def silent_exceedances(
    wheels: Sequence[Wheel], limits: Mapping[str, float] | None = None
) -> list[Wheel]:
    """Wheels above their own limit whose *reported* level is ``ok``, a strike seen or not."""
    lim = dict(limits or DEFAULT_LIMITS)
    return [
        w
        for w in wheels
        if w.true_height > lim.get(str(w.truth.get("vehicle_type") or "freight"), 0.5)
        and w.row["level"] == "ok"
    ]


def figure_lines(wheels: Sequence[Wheel], limits: Mapping[str, float] | None = None) -> list[str]:
    """The figures as text lines."""
    lim = dict(limits or DEFAULT_LIMITS)
    scaled = [w for w in wheels if w.kind == "scale"]
    out = []
    n, mae, signed = _err(scaled)
    out.append(
        f"scaled wheels assessed {n}: height MAE {_fmt(mae)} mm, mean signed {_fmt(signed)} mm"
    )
    for lo, hi in SPEED_BANDS_KMH:
        n, mae, signed = _err([w for w in scaled if lo <= _speed(w) < hi])
        out.append(
            f"  speed {lo:g}-{hi:g} km/h: n {n}, MAE {_fmt(mae)} mm, signed {_fmt(signed)} mm"
        )
    for lo, hi in LOAD_BANDS_KN:
        n, mae, signed = _err([w for w in scaled if lo <= _load(w) < hi])
        band = f"≥ {lo:g}" if hi > 1e8 else f"{lo:g}-{hi:g}"
        out.append(f"  load {band} kN: n {n}, MAE {_fmt(mae)} mm, signed {_fmt(signed)} mm")
    for shape in ("fresh", "worn"):
        flats = [w for w in wheels if defect_class(w) == f"{shape} flat"]
        if flats:
            n, mae, signed = _err(flats)
            out.append(
                f"{shape} flats {len(flats)} (assessed {n}): depth MAE {_fmt(mae)} mm, "
                f"signed {_fmt(signed)} mm"
            )
    cover = [
        float(w.row["height_interval_mm"][0] <= w.true_height <= w.row["height_interval_mm"][1])
        for w in scaled
        if _assessed(w)
    ]
    out.append(f"90 % interval coverage (scaled, assessed): {_fmt(_mean(cover), '.1%')}")
    for limit in LIMITS_MM:
        right = [
            float((level_at(w.row, limit) == "exceeds") == (w.true_height > limit)) for w in wheels
        ]
        false = [level_at(w.row, limit) == "exceeds" for w in wheels if w.true_height <= limit]
        out.append(
            f"verdict accuracy at {limit:g} mm (every wheel): {_fmt(_mean(right), '.1%')}; "
            f"false alarms (≤ {limit:g} mm at exceeds) "
            f"{_fmt(_mean([float(f) for f in false]), '.2%')}"
        )
    healthy = [w for w in wheels if w.kind == "healthy"]
    fa = [float(w.row["level"] == "exceeds") for w in healthy]
    out.append(f"false alarms (healthy at exceeds, own limit): {_fmt(_mean(fa), '.2%')}")
    for name, sel in (
        ("all", wheels),
        ("healthy", healthy),
        ("defective", [w for w in wheels if w.kind != "healthy"]),
    ):
        u = [float(w.row["level"] == "unknown") for w in sel]
        out.append(f"unknown rate, {name} wheels: {_fmt(_mean(u), '.1%')} of {len(sel)}")
    classes: dict[str, list[Wheel]] = {}
    for w in wheels:
        classes.setdefault(defect_class(w), []).append(w)
    for name, sel in sorted(classes.items()):
        hits: list[float] = []
        for w in sel:
            limit = lim.get(str(w.truth.get("vehicle_type") or "freight"), 0.5)
            hits.append(float((w.row["level"] == "exceeds") == (w.true_height > limit)))
        unknown = _mean([float(w.row["level"] == "unknown") for w in sel])
        out.append(
            f"  {name}: {len(sel)} wheels, verdict accuracy (own limit) "
            f"{_fmt(_mean(hits), '.1%')}, unknown {_fmt(unknown, '.1%')}"
        )
    missed = missed_exceedances(wheels, lim)
    out.append(f"MISSED EXCEEDANCES (above the limit, a strike seen, reported ok): {len(missed)}")
    out.extend("  missed: " + describe(w) for w in missed)
    silent = silent_exceedances(wheels, lim)
    unseen = [w for w in silent if not struck(w)]
    out.append(
        f"above the limit reported ok, a strike seen or not: {len(silent)} "
        f"(no strike in the zone: {len(unseen)})"
    )
    out.extend("  unseen: " + describe(w) for w in unseen)
    return out


def describe(w: Wheel) -> str:
    t, r = w.truth, w.row
    return (
        f"vehicle {r['vehicle']} axle {r['axle']} {r['side']} ({t.get('vehicle_type')}): truth "
        f"{defect_class(w)} {w.true_height:.2f} mm, {t.get('wheel_load_kn', 0):.0f} kN, "
        f"{_speed(w):.0f} km/h; reported {r['defect']} {r['height_mm']} {r['level']}"
    )


def _mean(xs: Sequence[float]) -> float | None:
    return float(np.mean(xs)) if xs else None


__all__: list[str] = ["figure_lines", "missed_exceedances", "silent_exceedances", "struck"]
