"""Command-line interface: ``hmpc run``, ``hmpc scenarios``, ``hmpc schema``.

Exit codes: 0 done; 1 an unexpected error (one line; ``--debug`` shows the traceback);
2 bad input (scenario, arguments, an output directory that cannot be used), with a message
naming the field and what is wrong; 130 stopped by SIGINT (Ctrl-C), 143 by SIGTERM; 141
the reader of stdout went away (``hmpc plan --json | head``: as a shell's SIGPIPE, without
a message).  An interrupted ``hmpc run`` still writes its outputs, with ``"interrupted":
true``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import signal
import sys
import threading
import traceback
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, suppress
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Any

from hmpc.app.overrides import key_value, resolve_scenario
from hmpc.config.builtins import DEFAULT_SCENARIO, builtin_names
from hmpc.core.errors import ScenarioError

if TYPE_CHECKING:
    from hmpc.config.scenario import Scenario

EXIT_ERROR = 1
EXIT_USAGE = 2
#: The reader of stdout closed the pipe (128 + SIGPIPE, as a shell reports it).
EXIT_PIPE = 141


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised the way Ctrl-C raises KeyboardInterrupt.

    A simulation therefore stops (and writes what it has) the same way on either.
    """


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        print(f"hmpc: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``hmpc``."""
    from hmpc import __version__

    p = _Parser(prog="hmpc", description=__doc__.splitlines()[0] if __doc__ else None)
    p.add_argument("--version", action="version", version=f"hmpc {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    r = sub.add_parser(
        "run", help="run one scenario and write its outputs",
        epilog=("exit codes: 0 done; 1 unexpected error; 2 bad scenario, argument or --out; "
                "130 stopped by SIGINT (Ctrl-C), 143 by SIGTERM: the outputs so far are "
                "written, with \"interrupted\": true in summary.json"),
    )
    r.add_argument("scenario", nargs="?", default=None,
                   help=f"a scenario file or built-in name (default: {DEFAULT_SCENARIO})")
    r.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output directory (default: runs/<scenario>-<timestamp>); written "
                        "in a temporary folder beside it and renamed at the end, so it is "
                        "never half-written; an existing non-empty DIR is refused (exit 2) "
                        "unless --force")
    r.add_argument("--force", action="store_true",
                   help="replace an existing --out directory whole (no older file survives)")
    r.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    r.add_argument("--planner", default=None,
                   help="override planner.name (heuristic, rollout, exact)")
    r.add_argument("--controller", default=None,
                   help="override controller.name (hierarchical, myopic)")
    r.add_argument("--duration", type=float, default=None, help="override duration_s, s")
    r.add_argument("--set", action="append", default=[], type=key_value, metavar="KEY=VALUE",
                   help="set a scenario field, a dotted path as in a sweep's overrides "
                        "(--set controller.k_d=0.002 --set dynamics.allow_stop=false); VALUE "
                        "is a TOML value (600, 1e-3, true, \"text\", [...], {k = v}: a table "
                        "sets those fields of the section), else taken as a string; lists "
                        "are replaced whole.  Repeatable, later wins; --seed, --planner, "
                        "--controller and --duration are applied after, so they win")
    r.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    r.add_argument("--quiet", action="store_true",
                   help="no progress bar or table: only the line saying where the outputs are")
    sub.add_parser("scenarios", help="list the built-in scenarios")
    sub.add_parser("schema", help="print the scenario JSON schema")
    for module in _command_modules():
        module.register(sub)
    return p


def _command_modules() -> list[Any]:
    """Modules of ``hmpc.app.commands``; each has ``register(subparsers)``, which adds its
    subcommand with ``set_defaults(func=...)``, ``func(args) -> exit code``.
    """
    import importlib
    import pkgutil

    import hmpc.app.commands as pkg

    names = sorted(m.name for m in pkgutil.iter_modules(pkg.__path__))
    return [importlib.import_module(f"hmpc.app.commands.{n}") for n in names]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args = build_parser().parse_args(argv)
    from hmpc.io.outputs import OutputDirError  # numpy, after --help and bad arguments

    with _stop_signals() as received:
        try:
            if args.command == "scenarios":
                return _cmd_scenarios()
            if args.command == "schema":
                from hmpc.config.load import schema

                print(json.dumps(schema(), indent=2))
                return 0
            if args.command == "run":
                return _cmd_run(args, received)
            return int(args.func(args))
        except (ScenarioError, OutputDirError) as err:
            if args.debug:
                traceback.print_exc()
            print(f"hmpc: error: {err}", file=sys.stderr)
            return EXIT_USAGE
        except KeyboardInterrupt:
            print("hmpc: interrupted", file=sys.stderr)
            return _signal_exit(received)
        except BrokenPipeError:  # the pipe's reader closed it: not an error of hmpc's
            with suppress(OSError):  # no flush of the dead pipe at exit either
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return EXIT_PIPE
        except Exception as err:  # the promise: one line, no traceback without --debug
            if args.debug:
                traceback.print_exc()
            first = str(err).strip().splitlines()
            detail = f": {first[0]}" if first else ""
            print(f"hmpc: error: unexpected {type(err).__name__}{detail} (--debug shows the "
                  "traceback)", file=sys.stderr)
            return EXIT_ERROR


@contextmanager
def _stop_signals() -> Iterator[list[int]]:
    """While the block runs, SIGINT raises KeyboardInterrupt and SIGTERM :class:`Terminated`.

    Installed explicitly, so that a run started in the background by a shell (which starts
    it with SIGINT ignored) still stops on SIGINT.  Yields the signals received, in order;
    the previous handlers are restored afterwards.  Outside the main thread (where Python
    cannot set handlers) nothing is installed.

    A signal that arrives while numba compiles or loads a kernel (a frame of numba or
    llvmlite on the stack) is held: raised there, it would leave numba half-done (an
    exception lost in an LLVM callback, and the run going on; or a broken cache entry).
    The handler sends the same signal again every :data:`HOLD_S` until the main thread is
    back in hmpc's code, then raises it.  Once raised, later stop signals are ignored: the
    run is stopping and writing its outputs, which a second signal would cut short (a
    second SIGTERM still ends with 143, the outputs written).
    """
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    raised: list[bool] = []

    def handler(signum: int, frame: FrameType | None) -> None:
        if raised:  # already stopping: the outputs are being written, let them be
            return
        if not received or received[-1] != signum:
            received.append(signum)
        if _in_compiler(frame):
            timer = threading.Timer(HOLD_S, os.kill, (os.getpid(), signum))
            timer.daemon = True
            timer.start()
            return
        raised.append(True)
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield received
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


#: How often a held stop signal is sent again (s): see :func:`_stop_signals`.
HOLD_S = 0.05


def _in_compiler(frame: FrameType | None) -> bool:
    """Whether ``frame`` or a caller of it runs numba's or llvmlite's code."""
    while frame is not None:
        name = frame.f_globals.get("__name__", "")
        if name.startswith(("numba.", "llvmlite.")) or name in ("numba", "llvmlite"):
            return True
        frame = frame.f_back
    return False


def _signal_exit(received: list[int]) -> int:
    """128 + the first stopping signal: 130 for SIGINT, 143 for SIGTERM.

    A KeyboardInterrupt raised without a signal counts as SIGINT.
    """
    return 128 + (received[0] if received else int(signal.SIGINT))


def _cmd_scenarios() -> int:
    from hmpc.config.load import load_scenario

    for name in builtin_names():
        scn = load_scenario(name)
        mark = " (default)" if name == DEFAULT_SCENARIO else ""
        print(f"{name:16s} {scn.description}{mark}")
    return 0


def _resolve(args: argparse.Namespace) -> Scenario:
    """The scenario with the ``--set`` overrides, then the explicit flags, applied."""
    return resolve_scenario(args.scenario, args.set, {
        "seed": args.seed,
        "planner.name": args.planner,
        "controller.name": args.controller,
        "duration_s": args.duration,
    })


def _out_dir(args: argparse.Namespace, scn: Scenario) -> Path:
    if args.out is not None:
        out: Path = args.out
        return out
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    label = run_label(scn.name)
    out = Path("runs") / f"{label}-{stamp}"
    k = 1
    while out.exists():
        out = Path("runs") / f"{label}-{stamp}-{k}"
        k += 1
    return out


def run_label(name: str) -> str:
    """A scenario name as one folder name: a label, never a path.  Every character but
    letters, digits, ``.``, ``_`` and ``-`` becomes ``_``, leading dots and dashes go, and
    it is cut to 100 characters (``"../../x"`` -> ``"x"``, ``"/abs/x"`` -> ``"abs_x"``;
    empty: ``"scenario"``).  A scenario file handed on cannot so write outside ``runs/``.
    """
    label = "".join(c if c.isascii() and (c.isalnum() or c in "._-") else "_" for c in name)
    label = label.lstrip(".-_") if label.lstrip("._-") else ""
    return label[:100] or "scenario"


def _cmd_run(args: argparse.Namespace, received: list[int]) -> int:
    scn = _resolve(args)
    from hmpc.io.outputs import check_out_dir, staged_dir

    out = _out_dir(args, scn)
    source = Path(args.scenario) if args.scenario is not None else None
    check_out_dir(out, args.force,
                  inputs=(source,) if source is not None and source.exists() else ())
    # Heavy imports only once the input is known good, so errors answer at once.
    from hmpc.config.scenario import scenario_warnings
    from hmpc.sim.simulation import simulate

    warnings = scenario_warnings(scn)
    for warning in warnings:
        print(f"hmpc: warning: {warning}", file=sys.stderr)
    with staged_dir(out, args.force) as tmp:
        summary = _run_into(tmp, scn, simulate, args, warnings)
    if not args.quiet:
        print(format_summary(summary))
    print(f"outputs in {out}")  # even with --quiet: where the outputs went
    if summary["interrupted"]:
        print(f"hmpc: interrupted at {summary['sim_time_s']:.0f} s simulated; the outputs so "
              f"far are in {out}", file=sys.stderr)
        return _signal_exit(received)
    return 0


def _run_into(folder: Path, scn: Scenario, simulate: Any, args: argparse.Namespace,
              warnings: list[str]) -> dict[str, Any]:
    """Simulate and write every output into ``folder``; returns the summary."""
    result = _simulate_with_progress(simulate, scn, quiet=args.quiet, warnings=warnings)
    summary: dict[str, Any] = result.write_into(folder, plots=not args.no_plots)
    return summary


def _simulate_with_progress(simulate: Any, scn: Scenario, quiet: bool,
                            warnings: list[str]) -> Any:
    if quiet:
        return simulate(scn, warnings=warnings)
    from tqdm import tqdm

    with tqdm(total=scn.duration_s, unit="sim s", desc=scn.name, file=sys.stderr,
              bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} sim s [{elapsed}<{remaining}]") as bar:
        def progress(t: float) -> None:
            bar.update(t - bar.n)

        return simulate(scn, progress, warnings=warnings)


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
        f"seed={s['seed']}  backend={s.get('backend', '?')}  sim {s['sim_time_s']:.0f} s in "
        f"{s['wall_time_s']:.2f} s wall",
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
    m = s.get("mixed")
    if m is not None:  # a mixed team (issue 33)
        rule = m["lethal_rule"]
        lines += [
            "",
            f"mixed team ({m['team']}): strike accuracy {m['strike_accuracy_m']:.0f} m at "
            f"{_fmt(m['time_to_strike_accuracy_s'], ' s')} (true error "
            f"{_fmt(m['error_at_strike_accuracy_m'], ' m')}), release at "
            f"{_fmt(m['t_release_s'], ' s')}",
            f"crew exposure {m['exposure']:.3g} (P detected {m['p_detected']:.3f}), J/S over "
            f"the ingress {_fmt(m['mean_js_ingress_db'], ' dB')}, intrusions "
            f"{m['intrusions']}, lethal-range rule: {rule['breaches']} breaches in "
            f"{rule['rows_inside']} rows inside",
        ]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
