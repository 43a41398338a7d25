"""What one run produced, and its views: the summary, the tables, the run directory."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hmpc.core.arrays import FloatArray

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

    from hmpc.bounds.pcrlb import TrackQuality
    from hmpc.config.scenario import Scenario
    from hmpc.io.recorder import Recording
    from hmpc.metrics.ospa import ClutterView
    from hmpc.planning.planner import Plan
    from hmpc.sim.platforms import PlatformRecord
    from hmpc.world.emitters import EmitterTrajectories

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
        The scenario's warnings (narrow passages, :mod:`hmpc.control.safety`); None: not yet
        known, :meth:`summary` finds them.
    messages : list of dict or None
        With ``simulate(..., messages=True)``: the controller's inputs and outputs as
        ``hmpc serve`` JSON-lines objects.
    user_parts : dict of str to str
        The parts the run used that its scenario does not describe (``simulate(...,
        parts=...)``; :func:`hmpc.sim.assembly.user_parts`), each by its qualified class
        name.  Not empty: the run is not reproducible from ``scenario.json``, and its
        ``summary.json`` and ``scenario.json`` say so.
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
    user_parts: dict[str, str] = field(default_factory=dict)
    platforms: PlatformRecord | None = None
    _quality: dict[int, TrackQuality] | None = field(default=None, init=False, repr=False,
                                                     compare=False)
    _view: ClutterView | None = field(default=None, init=False, repr=False, compare=False)

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` contents (the README's Outputs contract)."""
        from hmpc.config.numerics import backend_label
        from hmpc.metrics.metrics import summarize
        from hmpc.version import version_info

        scn = self.scenario
        view = self.clutter_view()
        out = summarize(
            self.recording if view is None else view.recording,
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
            quality=self.track_quality(),
        )
        if view is not None:
            # Unlabelled tracks: the per-emitter metrics on the OSPA mapping, where a sample
            # no confirmed track stands for counts as not localized.
            from hmpc.metrics.metrics import time_to_localize

            for e in out["emitters"]:
                c = view.curves[e["id"]]
                e["time_to_localize_s"] = time_to_localize(c, scn.localize_threshold_m)
                fin = float(c.error[-1]) if len(c.error) else np.inf
                e["final_error_m"] = fin if np.isfinite(fin) else None
                e["covered_frac"] = float(np.mean(np.isfinite(c.error))) if len(c.error) \
                    else 0.0
            out["association"] = {
                **view.summary,
                "false_alarms": int(np.count_nonzero(self.recording.detections["emitter"] < 0)),
                "p_detection": scn.sensor.p_detection,
                "false_alarm_rate_hz": scn.sensor.false_alarm_rate_hz,
            }
        out["interrupted"] = self.interrupted
        # numerics.backend, and each part set apart from it ("compiled", "reference",
        # or e.g. "reference+kernels=numba").
        out["backend"] = backend_label(scn.numerics)
        if self.warnings is None:
            from hmpc.config.scenario import scenario_warnings

            out["warnings"] = scenario_warnings(scn)
        else:
            out["warnings"] = list(self.warnings)
        # Pairs whose path came from the exact planner (planner.fallback).
        out["planner_fallbacks"] = sum(p.n_fallbacks for p in self.plans)
        # Planner steps the wall-clock safety net (planner.time_budget_s) cut short, whose
        # plan depends on the machine, and steps the deterministic work budget stopped.
        hits = [p.budget_hits for p in self.plans if p.budget_hits is not None]
        out["planner_budget_hits"] = sum(h.clock > 0 for h in hits)
        out["planner_work_limit_hits"] = sum(h.work > 0 for h in hits)
        # The largest certified gap of a step's team assignment (0: every one optimal).
        out["assignment_gap_max"] = max((p.assignment_gap for p in self.plans), default=0.0)
        # Provenance (issue 30, item 6): the parts the scenario does not describe.
        out["reproducible"] = not self.user_parts
        out["user_parts"] = dict(self.user_parts)
        for name in ("controller", "planner"):
            if name in self.user_parts:
                out[name] = self.user_parts[name]
        if scn.mixed is not None and self.platforms is not None:
            out["mixed"] = self.mixed_summary()
        out.update(version_info())
        return out

    def mixed_summary(self) -> dict[str, Any]:
        """``summary.json``'s ``mixed`` block (:func:`hmpc.metrics.mixed.mission_summary`)."""
        from hmpc.metrics.mixed import mission_summary
        scn = self.scenario
        mx, rec = scn.mixed, self.platforms
        assert mx is not None and rec is not None
        k = [e.id for e in scn.emitters].index(mx.threat_emitter)
        traj = self.trajectories

        def truth_at(t: FloatArray) -> FloatArray:
            tt = np.broadcast_to(np.asarray(t, float), (traj.n_emitters, len(t)))
            return np.asarray(traj.state(tt)[0][k])

        return mission_summary(
            mx, mx.threat_radar(scn.emitters[k].scan_rate_deg_s), rec.table,
            self.recording.tracks, self.recording.uavs["in_zone"], truth_at,
            rec.exposure, rec.t_release)

    def scenario_record(self) -> dict[str, Any]:
        """The ``scenario.json`` contents: the resolved scenario, and, for a run with user
        parts, a ``provenance`` table (``reproducible: false`` and the parts) that
        ``hmpc run`` refuses (:func:`hmpc.config.load.refuse_unreproducible`).
        """
        data = self.scenario.model_dump(mode="json")
        if self.user_parts:
            data["provenance"] = {"reproducible": False, "user_parts": dict(self.user_parts)}
        return data

    def clutter_view(self) -> ClutterView | None:
        """With ``tracker.association = "gnn"``: the OSPA evaluation and the emitter view of
        the tracks (:func:`hmpc.metrics.ospa.clutter_summary`; computed once); else None.
        """
        scn = self.scenario
        if scn.tracker.association != "gnn":
            return None
        if self._view is None:
            from hmpc.metrics.ospa import clutter_summary

            object.__setattr__(self, "_view", clutter_summary(
                self.recording, c=scn.ospa_cutoff_m, p=scn.ospa_order,
                record_interval_s=scn.record_interval_s, end=self.sim_time_s))
        return self._view

    def track_quality(self) -> dict[int, TrackQuality]:
        """Per emitter id, the PCRLB and the NEES of each row of its track
        (:func:`hmpc.bounds.pcrlb.track_quality`; computed once).
        """
        if self._quality is None:
            from hmpc.bounds.pcrlb import track_quality
            from hmpc.sensors.registry import QualityInputs, kind
            from hmpc.sim.assembly import build_sensor

            scn = self.scenario
            sensor = build_sensor(scn)
            bound = kind(scn.sensor.model).quality
            traj = self.trajectories
            view = self.clutter_view()
            # Unlabelled tracks: the bound on each emitter's true detections (P_d-conditioned,
            # without the clutter's information loss: a lower bound), at the emitter view's
            # rows (hmpc.metrics.ospa).
            rec = self.recording if view is None else view.recording
            out = {}
            for k, e in enumerate(scn.emitters):
                def truth_at(t: FloatArray, k: int = k) -> FloatArray:
                    tt = np.broadcast_to(np.asarray(t, float), (traj.n_emitters, len(t)))
                    return traj.state(tt)[0][k]

                q = e.accel_sigma**2 * scn.truth_accel_interval_s
                if (scn.mixed is not None and self.platforms is not None
                        and e.id == scn.mixed.threat_emitter):
                    from hmpc.sim.mixed_bound import threat_quality

                    out[e.id] = threat_quality(scn, sensor, rec.tracks, rec.detections,
                                               self.platforms.looks, truth_at, q,
                                               scn.numerics.parts.kernels)
                    continue
                if bound is not None:
                    out[e.id] = bound(QualityInputs(
                        scenario=scn, sensor=sensor, tracks=rec.tracks,
                        detections=rec.detections, all_tracks=self.recording.tracks,
                        all_detections=self.recording.detections, truth_at=truth_at,
                        emitter=k, q=q))
                    continue
                cov, info = _bound_terms(sensor, scn.pcrlb)
                out[e.id] = track_quality(
                    rec.tracks, rec.detections, truth_at,
                    cov, e.id, q=q,
                    velocity_sigma=scn.tracker.init_velocity_sigma,
                    information=info, kernels=scn.numerics.parts.kernels)
            object.__setattr__(self, "_quality", out)
            return out
        return self._quality

    def track_columns(self) -> dict[str, FloatArray]:
        """The tracks table with the bound and consistency of every row: ``pcrlb_m``
        (sqrt of the trace of the position PCRLB, m) and ``nees`` (2-dof position NEES).
        """
        trk = dict(self.recording.tracks)
        n = len(trk["t"])
        pcrlb, nees = np.full(n, np.nan), np.full(n, np.nan)
        if self.scenario.tracker.association == "gnn":
            # the bound's rows are the emitter view's (clutter_view), not these
            trk["pcrlb_m"], trk["nees"] = pcrlb, nees
            return trk
        for q in self.track_quality().values():
            pcrlb[q.rows] = q.pcrlb_m
            nees[q.rows] = q.nees
        trk["pcrlb_m"], trk["nees"] = pcrlb, nees
        return trk

    def tables(self) -> dict[str, pa.Table]:
        """``{"uavs", "emitters", "tracks", "detections"}`` as pyarrow Tables (the Parquet
        files' contents; tracks with :meth:`track_columns`' bound and NEES).
        """
        from hmpc.io.outputs import table

        cols = {name: getattr(self.recording, name) for name in TABLES}
        cols["tracks"] = self.track_columns()
        return {name: table(c, name, self.scenario.origin) for name, c in cols.items()}

    def to_pandas(self) -> dict[str, pd.DataFrame]:
        """:meth:`tables` as pandas DataFrames, one per table (same columns and units).

        Needs pandas, which hmpc does not require: ``pip install 'hmpc[pandas]'``. A run
        directory's tables read the same way: ``pandas.read_parquet("DIR/uavs.parquet")``.

        Raises
        ------
        ImportError
            pandas is not installed; the message names the ``pandas`` extra.
        """
        try:
            import pandas  # noqa: F401
        except ImportError as err:
            raise ImportError(
                "RunResult.to_pandas() needs pandas, an optional extra: "
                "pip install 'hmpc[pandas]' (or pip install pandas)"
            ) from err
        return {name: tab.to_pandas() for name, tab in self.tables().items()}

    def write(self, out: str | Path, plots: bool = True, force: bool = False) -> Path:
        """Write the run directory of the README's Outputs section into ``out``; returns its path.

        ``out`` must be missing or empty unless ``force`` (then it is replaced whole); it is
        built beside and renamed into place, so it is never half-written.
        """
        from hmpc.io.outputs import staged_dir

        path = Path(out)
        with staged_dir(path, force, option="out") as tmp:
            self.write_into(tmp, plots=plots)
        return path

    def write_into(self, folder: Path, plots: bool = True) -> dict[str, Any]:
        """Write every output into an existing empty ``folder``; returns the summary."""
        from hmpc.io.outputs import table, write_json, write_tables

        (folder / "plots").mkdir(exist_ok=True)
        summary = self.summary()
        write_json(folder / "scenario.json", self.scenario_record())
        write_tables(folder, self.tables())
        write_plans(folder, self.plans, self.scenario)
        if self.recording.commands is not None:
            write_tables(folder, {"commands": table(self.recording.commands, "commands")})
        if self.platforms is not None:
            write_tables(folder, {"platforms": table(self.platforms.table, "platforms"),
                                  "looks": table(self.platforms.looks, "looks")})
        write_json(folder / "summary.json", summary)
        if plots:
            write_plots(folder / "plots", self)
        return summary


def _bound_terms(sensor: Any, which: str) -> tuple[Any, Any]:
    """The (covariance, information) of :func:`hmpc.bounds.pcrlb.track_quality` for
    ``scenario.pcrlb``: "exact" and a sensor with ``fisher_information`` (the ES fix, whose
    R depends on the range): that information, and its inverse as the first detection's
    covariance; else R alone (``information`` None).
    """
    fisher = getattr(sensor, "fisher_information", None)
    if which != "exact" or fisher is None:
        return sensor.covariance, None

    def first(delta: FloatArray) -> FloatArray:
        from hmpc.core.linalg import inv

        return inv(fisher(delta))

    return first, fisher


def write_plans(folder: Path, plans: list[Plan], scn: Scenario) -> None:
    """``plans.parquet``: every planner step (:mod:`hmpc.io.plans`)."""
    import pyarrow.parquet as pq

    from hmpc.io.plans import plans_table

    ids = np.array([u.id for u in scn.uavs], dtype=np.int64)
    pq.write_table(plans_table(list(plans), ids), folder / "plans.parquet")


def load_run(path: str | Path) -> RunResult:
    """A run directory written by ``hmpc run`` (or :meth:`RunResult.write`) read back into a
    :class:`RunResult` (issue 32): the scenario from ``scenario.json``, the four tables as
    the recording, the plans from ``plans.parquet`` (none if the directory predates it), the
    emitters' true motion rebuilt from the scenario and its seed, the run's times, warnings
    and provenance from ``summary.json``.  Its :meth:`~RunResult.summary` gives the
    directory's ``summary.json`` again.

    Raises
    ------
    hmpc.io.export.RunDirError
        Not a readable run directory.
    """
    import pyarrow.parquet as pq

    from hmpc.config.scenario import parse_scenario
    from hmpc.io.export import read_run_dir as read_dir
    from hmpc.io.plans import plans_from_table, recording_columns
    from hmpc.io.recorder import Recording
    from hmpc.sim.truth import build_truth

    data = read_dir(path)
    scenario = dict(data.scenario)
    provenance = scenario.pop("provenance", None) or {}
    scn = parse_scenario(scenario, source=str(Path(path) / "scenario.json"))
    rec = Recording(**{name: recording_columns(data.tables[name], name) for name in TABLES})
    plan_file = Path(path) / "plans.parquet"
    plans = plans_from_table(pq.read_table(plan_file)) if plan_file.is_file() else []
    command_file = Path(path) / "commands.parquet"
    if command_file.is_file():
        rec.commands = recording_columns(pq.read_table(command_file), "commands")
    s = data.summary
    platforms = None
    if "platforms" in data.tables and scn.mixed is not None:
        from hmpc.sim.platforms import PlatformRecord

        mixed = s.get("mixed") or {}
        platforms = PlatformRecord(
            table=recording_columns(data.tables["platforms"], "platforms"),
            looks=recording_columns(data.tables["looks"], "looks") if "looks" in data.tables
            else {},
            exposure=float(mixed.get("exposure", 0.0)),
            t_release=mixed.get("t_release_s"))
    return RunResult(
        scenario=scn, recording=rec, plans=plans,
        wall_time_s=float(s.get("wall_time_s") or 0.0),
        trajectories=build_truth(scn).trajectories,
        sim_time_s=float(s.get("sim_time_s") or scn.duration_s),
        interrupted=bool(s.get("interrupted", False)),
        warnings=list(s["warnings"]) if isinstance(s.get("warnings"), list) else None,
        user_parts=dict(provenance.get("user_parts") or {}),
        platforms=platforms)


def write_plots(folder: Path, res: RunResult) -> None:
    """Trajectories, errors, pair geometry and the terminal phase of emitter 1's pair."""
    from hmpc.plots.run import run_bounds, write_run_plots

    view = res.clutter_view()
    if view is not None:  # the emitter view: each emitter's estimate by the OSPA mapping
        write_run_plots(folder, res.scenario, view.recording)
        return
    write_run_plots(folder, res.scenario, res.recording,
                    bounds=run_bounds(res.track_columns()))
    if res.platforms is not None and res.scenario.mixed is not None:
        from hmpc.plots.mixed import write_mixed_plots

        write_mixed_plots(folder, res.scenario, res.recording, res.platforms.table)
