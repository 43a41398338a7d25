"""Command-line interface: ``hmpc run``, ``hmpc scenarios``, ``hmpc schema``.

Bad input (scenario or arguments) ends with exit code 2 and a message naming the field and
what is wrong; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hmpc.scenario import (
    DEFAULT_SCENARIO,
    Scenario,
    ScenarioError,
    builtin_names,
    load_scenario,
    schema,
)

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"hmpc: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hmpc``."""
    p = _Parser(prog="hmpc", description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser("run", help="run one scenario and write its outputs")
    r.add_argument("scenario", nargs="?", default=None,
                   help=f"a scenario file or built-in name (default: {DEFAULT_SCENARIO})")
    r.add_argument("--out", type=Path, default=None,
                   help="output directory (default: runs/<scenario>-<timestamp>)")
    r.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    r.add_argument("--planner", default=None,
                   help="override planner.name (heuristic, rollout, exact)")
    r.add_argument("--controller", default=None,
                   help="override controller.name (hierarchical, myopic)")
    r.add_argument("--duration", type=float, default=None, help="override duration_s, s")
    r.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    r.add_argument("--quiet", action="store_true", help="no progress bar or table")
    sub.add_parser("scenarios", help="list the built-in scenarios")
    sub.add_parser("schema", help="print the scenario JSON schema")
    for module in _command_modules():
        module.register(sub)
    return p


def _command_modules() -> list[Any]:
    """Modules of ``hmpc.commands``; each has ``register(subparsers)``, which adds its
    subcommand with ``set_defaults(func=...)``, ``func(args) -> exit code``.
    """
    import importlib
    import pkgutil

    import hmpc.commands as pkg

    names = sorted(m.name for m in pkgutil.iter_modules(pkg.__path__))
    return [importlib.import_module(f"hmpc.commands.{n}") for n in names]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args = build_parser().parse_args(argv)
    try:
        if args.command == "scenarios":
            return _cmd_scenarios()
        if args.command == "schema":
            print(json.dumps(schema(), indent=2))
            return 0
        if args.command == "run":
            return _cmd_run(args)
        return int(args.func(args))
    except ScenarioError as err:
        if args.debug:
            traceback.print_exc()
        print(f"hmpc: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("hmpc: interrupted", file=sys.stderr)
        return 130


def _cmd_scenarios() -> int:
    for name in builtin_names():
        scn = load_scenario(name)
        mark = " (default)" if name == DEFAULT_SCENARIO else ""
        print(f"{name:16s} {scn.description}{mark}")
    return 0


def _resolve(args: argparse.Namespace) -> Scenario:
    scn = load_scenario(args.scenario)
    return scn.with_overrides(
        **{
            "seed": args.seed,
            "planner.name": args.planner,
            "controller.name": args.controller,
            "duration_s": args.duration,
        }
    )


def _out_dir(args: argparse.Namespace, scn: Scenario) -> Path:
    if args.out is not None:
        out: Path = args.out
    else:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path("runs") / f"{scn.name}-{stamp}"
        k = 1
        while out.exists():
            out = Path("runs") / f"{scn.name}-{stamp}-{k}"
            k += 1
    try:
        (out / "plots").mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ScenarioError(f"--out: cannot create {out} ({err})") from None
    return out


def _cmd_run(args: argparse.Namespace) -> int:
    scn = _resolve(args)
    # Heavy imports only once the input is known good, so errors answer at once.
    from hmpc.metrics import error_curves, summarize
    from hmpc.outputs import write_json, write_tables
    from hmpc.simulation import simulate

    out = _out_dir(args, scn)
    write_json(out / "scenario.json", scn.model_dump(mode="json"))
    result = _simulate_with_progress(simulate, scn, quiet=args.quiet)
    rec = result.recording
    zones = scn.zones()
    summary = summarize(
        rec,
        scenario=scn.name,
        seed=scn.seed,
        planner=scn.planner.name if scn.controller.name == "hierarchical" else "none",
        controller=scn.controller.name,
        dynamics=scn.dynamics.model,
        sim_time_s=result.sim_time_s,
        wall_time_s=result.wall_time_s,
        localize_threshold_m=scn.localize_threshold_m,
        zones=zones,
    )
    summary["interrupted"] = result.interrupted
    write_tables(out, rec)
    write_json(out / "summary.json", summary)
    if not args.no_plots:
        _plots(out / "plots", scn, rec, error_curves(rec))
    if not args.quiet:
        print(format_summary(summary))
        print(f"outputs in {out}")
    return 130 if result.interrupted else 0


def _plots(folder: Path, scn: Scenario, rec: Any, curves: Any) -> None:
    """Trajectories, errors, pair geometry and the terminal phase of emitter 1's pair."""
    import numpy as np

    from hmpc.metrics import pair_geometry
    from hmpc.plots import plot_errors, plot_pair_geometry, plot_terminal, plot_trajectories

    zones = scn.zones()
    title = f"{scn.name}: {scn.controller.name} controller, {scn.dynamics.model} UAVs"
    plot_trajectories(folder / "trajectories.png", rec, zones, title)
    plot_errors(folder / "errors.png", curves, scn.localize_threshold_m, title)
    geometry = {e.id: pair_geometry(rec, e.id) for e in scn.emitters}
    if any(len(g.t) for g in geometry.values()):
        plot_pair_geometry(folder / "pair_geometry.png", geometry, scn.controller.min_range_m,
                           title)
    first = scn.emitters[0].id
    if np.any(rec.uavs["assigned_emitter"] == first):
        start = max(0.0, float(rec.uavs["t"].max()) - 600.0)
        plot_terminal(folder / "terminal.png", rec, zones, first, start,
                      f"{scn.name}: last 10 minutes around emitter {first}")


def _simulate_with_progress(simulate: Any, scn: Scenario, quiet: bool) -> Any:
    if quiet:
        return simulate(scn)
    from tqdm import tqdm

    with tqdm(total=scn.duration_s, unit="sim s", desc=scn.name, file=sys.stderr,
              bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]") as bar:
        def progress(t: float) -> None:
            bar.update(t - bar.n)

        return simulate(scn, progress)


def _fmt(v: Any, unit: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:,.0f}{unit}" if abs(v) >= 10 else f"{v:.2f}{unit}"
    return f"{v}{unit}"


def format_summary(s: dict[str, Any]) -> str:
    """A short human-readable table of a run's summary."""
    lines = [
        f"{s['scenario']}  controller={s['controller']}  planner={s['planner']}  "
        f"seed={s['seed']}  sim {s['sim_time_s']:.0f} s in {s['wall_time_s']:.2f} s wall",
        f"no-fly-zone intrusions: {s['nfz_intrusions']}   trapped UAVs: "
        f"{s['trapped_uavs'] or 'none'}",
        "",
        f"{'emitter':>8} {'first det (s)':>14} {'localized (s)':>14} {'final err (m)':>14} "
        f"{'rms 300s (m)':>13}",
    ]
    for e in s["emitters"]:
        lines.append(
            f"{e['id']:>8} {_fmt(e['first_detection_s']):>14} {_fmt(e['time_to_localize_s']):>14} "
            f"{_fmt(e['final_error_m']):>14} {_fmt(e['rms_error_last_300s_m']):>13}"
        )
    lines += ["", f"{'uav':>8} {'path (m)':>14} {'min range (m)':>14} {'assigned':>14}"]
    for u in s["uavs"]:
        lines.append(
            f"{u['id']:>8} {_fmt(u['path_length_m']):>14} {_fmt(u['min_emitter_range_m']):>14} "
            f"{_fmt(u['final_assignment']):>14}"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
