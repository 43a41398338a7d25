"""What one run produced, and its views: the summary, the tables, the run directory."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pyarrow as pa

    from hmpc.emitters import EmitterTrajectories
    from hmpc.planning.planner import Plan
    from hmpc.recorder import Recording
    from hmpc.scenario import Scenario

TABLES = ("uavs", "emitters", "tracks", "detections")


@dataclass(frozen=True)
class RunResult:
    """One run: its scenario, its recording, its plans, and how long it took.

    Attributes
    ----------
    scenario : Scenario
        The resolved scenario it ran.
    recording : Recording
        Column arrays of the four tables.
    plans : list of Plan
        Every plan the planner made, in time order.
    wall_time_s : float, s
    trajectories : EmitterTrajectories
        The emitters' true motion.
    sim_time_s : float, s
        Simulated time reached (the duration, unless interrupted).
    interrupted : bool
        Stopped early by SIGINT or SIGTERM.
    warnings : list of str or None
        The scenario's warnings (narrow passages, :mod:`hmpc.safety`); None: not yet
        known, :meth:`summary` finds them.
    messages : list of dict or None
        With ``simulate(..., messages=True)``: the controller's inputs and outputs as
        ``hmpc serve`` JSON-lines objects.
    """

    scenario: Scenario
    recording: Recording
    plans: list[Plan]
    wall_time_s: float
    trajectories: EmitterTrajectories
    sim_time_s: float
    interrupted: bool = False
    warnings: list[str] | None = None
    messages: list[dict[str, Any]] | None = None

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` contents (design.md contract)."""
        from hmpc.metrics import summarize
        from hmpc.version import version_info

        scn = self.scenario
        out = summarize(
            self.recording,
            scenario=scn.name,
            seed=scn.seed,
            planner=scn.planner.name if scn.controller.name == "hierarchical" else "none",
            controller=scn.controller.name,
            dynamics=scn.dynamics.model,
            sim_time_s=self.sim_time_s,
            wall_time_s=self.wall_time_s,
            localize_threshold_m=scn.localize_threshold_m,
            zones=scn.zones(),
            p_e=scn.controller.p_e,
        )
        out["interrupted"] = self.interrupted
        if self.warnings is None:
            from hmpc.safety import narrow_passages

            out["warnings"] = narrow_passages(scn)
        else:
            out["warnings"] = list(self.warnings)
        # Pairs whose path came from the exact planner (planner.fallback).
        out["planner_fallbacks"] = sum(p.n_fallbacks for p in self.plans)
        out.update(version_info())
        return out

    def tables(self) -> dict[str, pa.Table]:
        """``{"uavs", "emitters", "tracks", "detections"}`` as pyarrow Tables (the Parquet
        files' contents).
        """
        from hmpc.outputs import table

        return {name: table(getattr(self.recording, name)) for name in TABLES}

    def write(self, out: str | Path, plots: bool = True, force: bool = False) -> Path:
        """Write the run directory of design.md into ``out``; returns its path.

        ``out`` must be missing or empty unless ``force`` (then it is replaced whole); it is
        built beside and renamed into place, so it is never half-written.
        """
        from hmpc.outputs import staged_dir

        path = Path(out)
        with staged_dir(path, force, option="out") as tmp:
            self.write_into(tmp, plots=plots)
        return path

    def write_into(self, folder: Path, plots: bool = True) -> dict[str, Any]:
        """Write every output into an existing empty ``folder``; returns the summary."""
        from hmpc.outputs import write_json, write_tables

        (folder / "plots").mkdir(exist_ok=True)
        summary = self.summary()
        write_json(folder / "scenario.json", self.scenario.model_dump(mode="json"))
        write_tables(folder, self.recording)
        write_json(folder / "summary.json", summary)
        if plots:
            write_plots(folder / "plots", self)
        return summary


def write_plots(folder: Path, res: RunResult) -> None:
    """Trajectories, errors, pair geometry and the terminal phase of emitter 1's pair."""
    from hmpc.plots import write_run_plots

    write_run_plots(folder, res.scenario, res.recording)
