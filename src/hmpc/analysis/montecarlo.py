"""Monte Carlo campaigns on Dask: run every (scenario, variant, seed), keep every result.

Execution
---------
The driver resolves the campaign (:mod:`hmpc.analysis.campaign`), lists the runs already in
the output directory, and submits the others to a Dask cluster: an embedded
``distributed.LocalCluster`` (one single-threaded worker process per core) by default, or an
existing cluster given by its scheduler address.  Both go through the same code path.  Each
worker runs :func:`run_one` and *returns* its result; the driver writes it.  The driver
writes because then the workers need no access to the output directory (a cluster's
machines rarely share a file system with the laptop that started the campaign), there is a
single writer, and a result is a few kilobytes.

Storage (the output directory ``DIR``; :mod:`hmpc.analysis.store`)
-------------------------------------------------------------------
- ``DIR/summary/<run_id>.parquet``: one row per run: the configuration (campaign, scenario,
  variant, seed, overrides), ``status`` (``ok`` or ``error``), ``error`` and ``traceback``,
  and every ``summary.json`` figure flattened (``emitter_1.time_to_localize_s``,
  ``uav_3.path_length_m``, ...), plus run-level aggregates (:func:`flatten_summary`).
- ``DIR/curves/<run_id>.parquet``: ``run_id, emitter, t, error_m``: each emitter's true
  position error on a fixed grid (``campaign.curve_interval_s``), NaN before its track
  exists.
- ``DIR/campaign.json`` (the resolved campaign and its run ids), ``DIR/campaign.toml`` (the
  spec as given), ``DIR/scenarios/<scenario>__<variant>.json`` (resolved scenarios:
  ``hmpc run FILE --seed N`` repeats one run exactly), ``DIR/commands.log``.

Each file is written to a temporary name, flushed to disk and renamed (``os.replace``), the
curve file before the row: a run is done exactly when its summary file exists.  A killed
sweep therefore loses at most the runs in flight and never leaves a half-written file that
counts; running it again skips every run id already present.  A run that raises is recorded
with ``status = "error"`` and does not stop the campaign (``retry_failed`` runs it again).
A lock file keeps two sweeps from writing one directory at once.

Common random numbers: :func:`hmpc.sim.simulation.simulate` splits each run's seed into streams
per subsystem and per emitter or UAV-emitter pair, so variants that share a seed share the
emitters' motion, the beams' phases and the measurement-noise streams.  Each row carries
``emitter_truth_digest``, a hash of the emitters' truth trajectories, so this can be checked.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import sys
import time
import traceback
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from hashlib import sha256
from pathlib import Path
from typing import Any

import numpy as np

import hmpc
from hmpc.analysis.campaign import Campaign, RunTask
from hmpc.analysis.store import ResultStore, RunOutcome
from hmpc.core.schema import ScenarioError

#: Row columns that differ between identical runs (timings, where it ran).
NONDETERMINISTIC_COLUMNS = ("wall_time_s", "worker", "worker_pid", "finished_utc")


def _config_row(task: RunTask) -> dict[str, Any]:
    return {
        "run_id": task.run_id,
        "campaign": task.campaign,
        "scenario": task.scenario,
        "variant": task.variant,
        "seed": task.seed,
        "overrides": json.dumps(task.overrides, sort_keys=True),
        "duration_s": float(task.scenario_json["duration_s"]),
    }


def _where() -> tuple[str, int]:
    try:
        from distributed import get_worker

        return str(get_worker().address), os.getpid()
    except (ImportError, ValueError):
        return "local", os.getpid()


def _nanmean(values: list[float | None]) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def flatten_summary(summary: dict[str, Any]) -> dict[str, Any]:
    """A ``summary.json`` as one flat row, with run-level aggregates.

    Per emitter ``emitter_<id>.<field>``, per UAV ``uav_<id>.<field>``, per safety status
    ``status_samples.<status>``; ``trapped_uavs`` (and ``warnings``, ``user_parts``) as
    JSON.  Aggregates: ``localized_all`` (every emitter localized),
    ``time_to_localize_all_s`` (the last emitter's time to localize; None unless every
    emitter is localized), ``final_error_mean_m`` and ``rms_error_last_300s_mean_m`` (means
    over emitters), ``path_length_total_m`` (sum over UAVs), ``n_trapped_uavs``.
    """
    row: dict[str, Any] = {}
    for key, value in summary.items():
        if key in ("emitters", "uavs", "trapped_uavs", "scenario", "seed", "warnings",
                   "user_parts"):
            continue
        if key == "status_samples":
            row.update({f"status_samples.{k}": v for k, v in value.items()})
            continue
        row[key] = value
    for e in summary["emitters"]:
        for k, v in e.items():
            if k != "id":
                row[f"emitter_{e['id']}.{k}"] = v
    for u in summary["uavs"]:
        for k, v in u.items():
            if k != "id":
                row[f"uav_{u['id']}.{k}"] = v
    ttl = [e["time_to_localize_s"] for e in summary["emitters"]]
    row["trapped_uavs"] = json.dumps(summary["trapped_uavs"])
    if "warnings" in summary:
        row["warnings"] = json.dumps(summary["warnings"])
    if "user_parts" in summary:
        row["user_parts"] = json.dumps(summary["user_parts"], sort_keys=True)
    row["n_trapped_uavs"] = len(summary["trapped_uavs"])
    row["localized_all"] = all(t is not None for t in ttl)
    done = [t for t in ttl if t is not None]
    row["time_to_localize_all_s"] = max(done) if row["localized_all"] and done else None
    row["final_error_mean_m"] = _nanmean([e["final_error_m"] for e in summary["emitters"]])
    row["rms_error_last_300s_mean_m"] = _nanmean(
        [e["rms_error_last_300s_m"] for e in summary["emitters"]]
    )
    row["path_length_total_m"] = float(sum(u["path_length_m"] for u in summary["uavs"]))
    return row


def resample_curve(t: np.ndarray, error: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The error at each grid time: the latest sample at or before it; NaN before the first.

    Parameters
    ----------
    t : (N,) float array, s
        Sample times, increasing.
    error : (N,) float array, m
        The error at ``t``.
    grid : (K,) float array, s
        The times to resample at.

    Returns
    -------
    (K,) float array, m
    """
    idx = np.searchsorted(t, grid + 1e-9, side="right") - 1
    out = np.full(len(grid), np.nan)
    ok = idx >= 0
    out[ok] = error[idx[ok]]
    return out


def run_one(task: RunTask) -> RunOutcome:
    """Simulate one run of a campaign and summarize it (executed on a Dask worker).

    Never raises for a failing run: the exception is returned as ``status = "error"``.
    """
    from hmpc.config.scenario import parse_scenario
    from hmpc.metrics.metrics import error_curves
    from hmpc.sim.simulation import simulate

    row = _config_row(task)
    row["worker"], row["worker_pid"] = _where()
    row["hmpc_version"] = hmpc.__version__
    try:
        scn = parse_scenario(task.scenario_json, source=f"{task.scenario}/{task.variant}")
        result = simulate(scn)
        rec = result.recording
        summary = result.summary()
        if result.interrupted:
            # A worker interrupted by Ctrl-C: a truncated run must never count as done.
            return RunOutcome(task.run_id, "interrupted", row)
        grid = np.arange(0.0, scn.duration_s + 1e-9, task.curve_interval_s)
        ids, ts, errs = [], [], []
        for eid, c in error_curves(rec).items():
            ids.append(np.full(len(grid), eid, dtype=np.int64))
            ts.append(grid)
            errs.append(resample_curve(c.t, c.error, grid))
        curves = {"emitter": np.concatenate(ids), "t": np.concatenate(ts),
                  "error_m": np.concatenate(errs)}
        digest = sha256(np.ascontiguousarray(result.trajectories.positions).tobytes())
        row.update(status="ok", error=None, traceback=None)
        row.update(flatten_summary(summary))
        if task.extra is not None:
            row.update(task.extra(scn, result))
        row["emitter_truth_digest"] = digest.hexdigest()[:16]
        return RunOutcome(task.run_id, "ok", row, curves)
    except Exception as err:  # noqa: BLE001 - every failure is recorded, none stops a campaign
        row.update(status="error", error=f"{type(err).__name__}: {err}",
                   traceback=traceback.format_exc())
        return RunOutcome(task.run_id, "error", row)


def failed_outcome(task: RunTask, err: BaseException) -> RunOutcome:
    """The outcome of a run whose worker could not return one (e.g. it died)."""
    row = _config_row(task)
    row.update(worker="?", worker_pid=-1, hmpc_version=hmpc.__version__, status="error",
               error=f"{type(err).__name__}: {err}", traceback="".join(
                   traceback.format_exception(err)))
    return RunOutcome(task.run_id, "error", row)


# -- execution ----------------------------------------------------------------------------

@dataclass(frozen=True)
class SweepResult:
    """What a sweep did: runs in the campaign, already done, run now, failed (in total)."""

    total: int
    skipped: int
    ran: int
    failed: int
    wall_s: float
    workers: int


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A ``distributed.Client`` on an embedded or an existing cluster.

    An embedded ``LocalCluster`` of ``workers`` single-threaded processes (default: one per
    core), or, given ``scheduler``, a connection to that scheduler.
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as err:
            raise ScenarioError(f"--scheduler: cannot connect to {scheduler} ({err})") from None
        with client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    # Worker processes start with SIGINT ignored (inherited), so Ctrl-C reaches only the
    # driver, which then shuts the cluster down in order.
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
    finally:
        signal.signal(signal.SIGINT, old)
    with cluster, Client(cluster) as client:
        yield client


#: The file in a campaign directory that receives Dask's own log records during a sweep.
DASK_LOG = "dask.log"


@contextlib.contextmanager
def dask_logs(path: Path) -> Iterator[None]:
    """Dask's log records (the ``distributed`` logger: reconnection attempts, their
    tracebacks) go to ``path`` while the block runs, not to stderr.

    A lost scheduler made Dask print 36 lines of tracebacks above hmpc's one-line message;
    they are kept in the file for whoever needs them.
    """
    handler, old = send_dask_logs(path)
    try:
        yield
    finally:
        for lg, (handlers, propagate) in old.items():
            lg.handlers, lg.propagate = handlers, propagate
        handler.close()


def send_dask_logs(path: Path) -> tuple[logging.Handler, dict[logging.Logger, Any]]:
    """Send Dask's log records to ``path`` from now on (``hmpc sweep`` until it exits: the
    client's event loop logs its last reconnection failure while it shuts down, after any
    block); returns the file handler and each logger's previous (handlers, propagate).
    """
    import distributed  # noqa: F401 - its import configures the loggers swapped here

    handler = logging.FileHandler(path, encoding="utf-8", delay=True)
    handler.setFormatter(logging.Formatter("%(asctime)s - %(name)s - %(levelname)s - "
                                           "%(message)s"))
    # Dask's logging config gives "distributed", "distributed.client", ... and tornado's
    # loggers each a stderr handler of their own (propagate off): swap every one of them.
    names = [n for n, lg in logging.root.manager.loggerDict.items()
             if n.split(".")[0] in _DASK_LOGGERS and isinstance(lg, logging.Logger)
             and lg.handlers]
    loggers = [logging.getLogger(n) for n in dict.fromkeys(["distributed", *names])]
    old = {lg: (lg.handlers[:], lg.propagate) for lg in loggers}
    for lg in loggers:
        lg.handlers, lg.propagate = [handler], False
    return handler, old


#: The top-level loggers whose records :func:`dask_logs` sends to the file.
_DASK_LOGGERS = ("distributed", "tornado")


def run_sweep(
    campaign: Campaign,
    out: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    retry_failed: bool = False,
    progress: bool = True,
    command: str | None = None,
) -> SweepResult:
    """Run every run of ``campaign`` not yet in ``out``.

    Parameters
    ----------
    campaign : Campaign
        From :func:`hmpc.analysis.campaign.load_campaign`.
    out : Path
        The campaign directory (created if needed).
    workers : int, optional
        Worker processes of the embedded LocalCluster (default: one per core).
    scheduler : str, optional
        Address of an existing Dask scheduler (its workers must have hmpc installed).
    client : distributed.Client, optional
        Use this client instead (it is not closed).
    retry_failed : bool
        Run again the runs recorded with ``status = "error"``.
    progress : bool
        Show a progress bar (runs done, failures, time left) on stderr.
    command : str, optional
        Appended to ``commands.log``.

    Notes
    -----
    KeyboardInterrupt propagates once the cluster is shut down; what was written stays.
    """
    t0 = time.perf_counter()
    store = ResultStore(out)
    store.prepare()
    with store.lock():
        store.write_campaign(campaign, command)
        done = store.completed()
        todo = [t for t in campaign.tasks
                if t.run_id not in done or (retry_failed and done[t.run_id] == "error")]
        skipped = len(campaign.tasks) - len(todo)
        n_workers = 0
        if todo:
            ctx = contextlib.nullcontext(client) if client is not None else dask_client(
                workers, scheduler)
            with dask_logs(store.root / DASK_LOG), ctx as c:
                n_workers = len(c.nthreads())
                _execute(c, todo, store, campaign.name, skipped, progress)
        status = store.completed()
        failed = sum(1 for t in campaign.tasks if status.get(t.run_id) == "error")
    return SweepResult(total=len(campaign.tasks), skipped=skipped, ran=len(todo), failed=failed,
                       wall_s=time.perf_counter() - t0, workers=n_workers)


#: Runs in flight per worker thread: enough to keep every worker busy while the driver
#: writes, few enough that the scheduler never holds a whole campaign's task payloads.
IN_FLIGHT_PER_WORKER = 4


class SchedulerLost(RuntimeError):
    """The Dask scheduler went away mid-sweep (not a failure of any run)."""


def outcome_of(fut: Any, task: RunTask, root: Path) -> RunOutcome:
    """The outcome of a finished future: :func:`run_one`'s, or, when the future failed
    without one (its worker died, which the run may have caused), an error row.

    Raises :class:`SchedulerLost` for a *cancelled* future: the scheduler connection was
    lost or the cluster is shutting down, which says nothing about the run, so nothing may
    be recorded for it (an error row would make a resumed sweep skip it).
    """
    from concurrent.futures import CancelledError

    try:
        return fut.result()
    except CancelledError as err:
        raise SchedulerLost(
            f"the Dask scheduler was lost ({type(err).__name__}); the runs done are kept "
            f"in {root}: the same command resumes (Dask's log: {root / DASK_LOG})") from None
    except Exception as err:  # noqa: BLE001 - a dead worker: record, keep going
        return failed_outcome(task, err)


def _execute(client: Any, todo: list[RunTask], store: ResultStore, name: str, skipped: int,
             progress: bool) -> None:
    """Run ``todo`` on ``client``, at most :data:`IN_FLIGHT_PER_WORKER` per worker thread
    at a time, writing each outcome as it arrives.

    A run that raises on its worker comes back as ``status = "error"`` from
    :func:`run_one`; a future that fails without an outcome (its worker died) is recorded as
    an error too, since the run may have killed it.  A *cancelled* future is not a run's
    failure (:func:`outcome_of`): nothing is written for it, and :class:`SchedulerLost`
    stops the sweep; rerunning resumes.
    """
    from distributed import as_completed
    from tqdm import tqdm

    nonce = uuid.uuid4().hex[:8]
    window = max(1, IN_FLIGHT_PER_WORKER * max(1, sum(client.nthreads().values())))
    queue = iter(todo)
    pending: dict[str, tuple[Any, RunTask]] = {}

    def submit(n: int) -> list[Any]:
        futs = []
        for t in (next(queue, None) for _ in range(n)):
            if t is None:
                break
            fut = client.submit(run_one, t, key=f"hmpc-run-{t.run_id}-{nonce}", pure=False)
            pending[fut.key] = (fut, t)
            futs.append(fut)
        return futs

    n_failed = 0
    bar = tqdm(total=len(todo), unit="run", desc=f"{name} ({skipped} done before)",
               file=sys.stderr, disable=not progress, dynamic_ncols=True)
    try:
        bar.set_postfix_str("failed 0")
        stream = as_completed(submit(window))
        for fut in stream:
            _, task = pending.pop(fut.key)
            outcome = outcome_of(fut, task, store.root)
            if outcome.status == "interrupted":
                continue  # shutting down: submit no more
            for more in submit(1):
                stream.add(more)
            store.write(outcome)
            n_failed += outcome.status == "error"
            bar.set_postfix_str(f"failed {n_failed}", refresh=False)
            bar.update(1)
    finally:
        bar.close()
        if pending:
            with contextlib.suppress(Exception):
                client.cancel([f for f, _ in pending.values()])
