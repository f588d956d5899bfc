"""``scalewatch simulate``: one run of the vehicle–track model (the paper's case by default).

It writes the result file and the figures (:mod:`service.plots.simulation`) and prints a summary;
the case comes from the paper's defaults, the options and a YAML or JSON parameter file
(``--params``). A bad option or parameter file is a :class:`~service.cli.errors.UsageError`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from service.cli.errors import UsageError
from simulator.params import Case, paper_case


def _deep_merge(base: dict[str, Any], override: dict[str, Any], where: str = "") -> dict[str, Any]:
    out = dict(base)
    for key, value in override.items():
        path = f"{where}{key}"
        if key not in base:
            raise UsageError(f"--params: unknown parameter '{path}'")
        if isinstance(value, dict) and isinstance(base[key], dict):
            out[key] = _deep_merge(base[key], value, f"{path}.")
        else:
            out[key] = value
    return out


def load_params_file(path: Path) -> dict[str, Any]:
    """Read a YAML or JSON file of parameter overrides (nested like the case)."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise UsageError(f"--params: cannot read {path}: {exc.strerror}") from exc
    try:
        data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        kind = path.suffix.lstrip(".").upper() or "YAML"
        raise UsageError(f"--params: {path} is not valid {kind}: {exc}") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise UsageError(f"--params: {path} must hold a mapping of parameters")
    return data


def _validation_message(exc: ValidationError) -> str:
    err = exc.errors()[0]
    where = ".".join(str(x) for x in err["loc"]) or "case"
    return f"invalid parameter '{where}': {err['msg']}"


def build_case(args: argparse.Namespace) -> Case:
    """The case from the paper's defaults, the options and the parameter file."""
    try:
        case = paper_case(
            speed_kmh=args.speed_kmh,
            height_mm=args.height_mm,
            length_mm=args.length_mm,
            load_kn=args.load_kn,
            defect=args.defect,
            impact_bay=args.impact_bay,
            impact_fraction=args.impact_fraction,
            impact_time=args.impact_time_s,
            duration=args.duration_s,
            dt=args.dt_s,
            n_sleepers=args.sleepers,
        )
        data = case.model_dump()
        if args.output_rate_hz is not None:
            data["solver"]["output_rate"] = args.output_rate_hz
        if args.every_step:
            data["solver"]["output_rate"] = None
        if args.params is not None:
            data = _deep_merge(data, load_params_file(args.params))
        return Case.model_validate(data)
    except ValidationError as exc:
        raise UsageError(_validation_message(exc)) from exc


def describe_params(model: BaseModel, prefix: str = "") -> list[str]:
    """Every parameter with its value, unit and meaning, one per line."""
    lines: list[str] = []
    for name, info in type(model).model_fields.items():
        value = getattr(model, name)
        key = f"{prefix}{name}"
        if isinstance(value, BaseModel):
            lines.extend(describe_params(value, f"{key}."))
            continue
        if isinstance(value, tuple) and value and isinstance(value[0], BaseModel):
            for i, item in enumerate(value):
                lines.extend(describe_params(item, f"{key}[{i}]."))
            continue
        extra = info.json_schema_extra if isinstance(info.json_schema_extra, dict) else {}
        unit = extra.get("unit", "")
        lines.append(f"{key} = {value!r} [{unit}]  # {info.description or ''}".rstrip())
    return lines


def _positive(kind: type) -> Any:
    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"'{text}' is not a number") from exc
        if value <= 0:
            raise argparse.ArgumentTypeError(f"must be positive, got {text}")
        return value

    return parse


def add_simulate(sub: argparse._SubParsersAction) -> None:
    """Register ``scalewatch simulate``."""
    p = sub.add_parser(
        "simulate",
        help="run the vehicle–track model (the paper's case by default)",
        description="Run the scale paper's vehicle–track model for one wheel and write the "
        "result file, the figures and a summary.",
    )
    p.add_argument("--height-mm", type=_positive(float), default=2.0, help="scale height h_max")
    p.add_argument("--length-mm", type=_positive(float), default=100.0, help="defect length L")
    p.add_argument("--speed-kmh", type=_positive(float), default=40.0, help="vehicle speed")
    p.add_argument(
        "--load-kn", type=_positive(float), default=None, help="static wheel load (default 100)"
    )
    p.add_argument("--defect", choices=("scale", "flat", "healthy"), default="scale")
    p.add_argument("--duration-s", type=_positive(float), default=1.7, help="simulated time")
    p.add_argument("--dt-s", type=_positive(float), default=5e-6, help="integration time step")
    p.add_argument("--sleepers", type=_positive(int), default=60, help="sleepers in the model")
    p.add_argument(
        "--impact-bay", type=_positive(int), default=44, help="bay (between sleepers k and k+1)"
    )
    p.add_argument("--impact-fraction", type=float, default=0.5, help="place in the bay, 0–1")
    p.add_argument(
        "--impact-time-s", type=_positive(float), default=1.637, help="time of that impact"
    )
    p.add_argument(
        "--output-rate-hz", type=_positive(float), default=None, help="recorded rate (20000)"
    )
    p.add_argument("--every-step", action="store_true", help="record every time step")
    p.add_argument(
        "--fast",
        action="store_true",
        help="the fast path (compiled loop on the modal track, 1 mm contact elements; "
        "docs/model.md §8); refused for support gaps",
    )
    p.add_argument("--params", type=Path, default=None, help="YAML or JSON parameter overrides")
    p.add_argument("--print-params", action="store_true", help="print every parameter and stop")
    p.add_argument("--out", type=Path, default=Path("simulation.npz"), help="result file")
    p.add_argument("--plots", type=Path, default=None, help="directory for the PNG figures")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_simulate)


def _simulate(args: argparse.Namespace) -> int:
    case = build_case(args)
    if args.print_params:
        print("\n".join(describe_params(case)))
        return 0
    if not 0.0 <= args.impact_fraction <= 1.0:
        raise UsageError("--impact-fraction must lie between 0 and 1")
    from tqdm import tqdm

    from simulator import fast
    from simulator.solver import simulate

    if args.fast and (reason := fast.refusal(case)) is not None:
        raise UsageError(f"--fast: {reason}")
    bar = tqdm(total=100, unit="%", disable=args.no_progress or args.json, file=sys.stderr)

    def progress(fraction: float) -> None:
        bar.update(round(100 * fraction) - bar.n)

    result = (fast.simulate if args.fast else simulate)(case, progress=progress)
    bar.close()
    path = result.save(args.out)
    figures = []
    if args.plots is not None:
        from service.plots.simulation import plot_all

        figures = [str(p) for p in plot_all(result, args.plots, args.impact_time_s)]
    summary = result.summary()
    summary["named_impact"] = result.impact_near(args.impact_time_s)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        acc = summary["peak_acceleration_m_s2"]
        print(f"result file:          {path}")
        if figures:
            print(f"figures:              {args.plots}/ ({len(figures)} PNG)")
        print(f"peak contact force:   {summary['peak_contact_force_kn']:.1f} kN")
        print(f"peak friction force:  {summary['peak_friction_force_kn']:.1f} kN")
        print(f"peak slip speed:      {summary['peak_slip_speed_m_s']:.4f} m/s")
        print(f"peak pad force:       {summary['peak_pad_force_kn']:.1f} kN")
        print(f"loaded sleepers/side: {summary['loaded_sleepers_each_side']}")
        print(
            "peak accelerations:   " + ", ".join(f"{k} {v:.1f}" for k, v in acc.items()) + " m/s²"
        )
        print(
            f"largest impact:       t = {summary['impact_time_s']:.4f} s, "
            f"bay {summary['impact_bay']}"
        )
        named = summary["named_impact"]
        print(
            f"impact nearest {args.impact_time_s:g} s (the figures'): t = {named['time_s']:.4f} s, "
            f"bay {named['bay']}: F_N {named['contact_force_kn']:.1f} kN, "
            f"F_pad {named['pad_force_kn']:.1f} kN (sleeper {named['sleeper']})"
        )
        for hit in summary["impacts"]:
            print(
                f"  impact at t = {hit['time_s']:.4f} s, bay {hit['bay']} "
                f"(+{hit['bay_fraction']:.2f}): F_N {hit['contact_force_kn']:.1f} kN, "
                f"F_pad {hit['pad_force_kn']:.1f} kN"
            )
        print(f"steps:                {summary['steps']} in {summary['wall_time_s']:.1f} s")
    return 0
