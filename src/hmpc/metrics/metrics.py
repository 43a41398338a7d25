"""Run metrics: position errors, time to localize, path lengths, ranges, intrusions, trapping.

All functions take the column arrays of a :class:`hmpc.io.recorder.Recording`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from hmpc.control.status import STATUSES
from hmpc.core.arrays import FloatArray
from hmpc.core.geometry import Zones, distance_to_zones, segments_intersect
from hmpc.io.recorder import Columns, Recording

if TYPE_CHECKING:
    from hmpc.bounds.pcrlb import TrackQuality
    from hmpc.planning.exact import ExactField



@dataclass(frozen=True)
class ErrorCurve:
    """True position error of one emitter's track at the recorder's sample times.

    Attributes
    ----------
    t : (N,) float array, s
    error : (N,) float array, m
    """

    t: FloatArray
    error: FloatArray


def error_curves(rec: Recording) -> dict[int, ErrorCurve]:
    """Position error |estimate - truth| (m) per emitter id, at sample times (not updates)."""
    trk = rec.tracks
    emi = rec.emitters
    out: dict[int, ErrorCurve] = {}
    sample = ~trk["update"]
    for eid in np.unique(emi["emitter"]):
        sel = sample & (trk["emitter"] == eid)
        tt = trk["t"][sel]
        truth, ok = _truth_at(emi, int(eid), tt)
        ex = trk["x"][sel][ok] - truth[ok, 0]
        ey = trk["y"][sel][ok] - truth[ok, 1]
        out[int(eid)] = ErrorCurve(t=tt[ok], error=np.hypot(ex, ey))
    return out


def _truth_at(emitters: Columns, eid: int, t: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Recorded truth (N, 2) of emitter ``eid`` at times ``t``, and where a row matches exactly.

    Truth rows exist at every sample time, so a sample time finds its own row.
    """
    sel = emitters["emitter"] == eid
    te = emitters["t"][sel]
    idx = np.clip(np.searchsorted(te, t), 0, len(te) - 1)
    pos = np.stack([emitters["x"][sel][idx], emitters["y"][sel][idx]], axis=-1)
    return pos, np.asarray(np.isclose(te[idx], t, rtol=0, atol=1e-9))


def time_to_localize(curve: ErrorCurve, threshold: float) -> float | None:
    """First time (s) after which the error stays below ``threshold`` (m) to the end.

    None if the error is at or above the threshold at the last sample (or there is none).
    """
    if len(curve.t) == 0 or curve.error[-1] >= threshold:
        return None
    above = np.nonzero(curve.error >= threshold)[0]
    if len(above) == 0:
        return float(curve.t[0])
    return float(curve.t[above[-1] + 1])


def rms_last(curve: ErrorCurve, end: float, window: float = 300.0) -> float | None:
    """RMS error (m) over samples with ``t >= end - window``; None without samples."""
    sel = curve.t >= end - window
    if not np.any(sel):
        return None
    return float(np.sqrt(np.mean(curve.error[sel] ** 2)))


def _per_uav(uavs: Columns, uid: int) -> tuple[FloatArray, FloatArray]:
    sel = uavs["uav"] == uid
    return uavs["t"][sel], np.stack([uavs["x"][sel], uavs["y"][sel]], axis=-1)


def path_length(uavs: Columns, uid: int) -> float:
    """Length (m) of a UAV's recorded path (exact: samples include every course change)."""
    _, p = _per_uav(uavs, uid)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=-1)))


def emitter_positions_at(emitters: Columns, t: FloatArray) -> FloatArray:
    """Truth (E, N, 2) of every emitter at sample times ``t`` (which are recorded times)."""
    ids = np.unique(emitters["emitter"])
    return np.stack([_truth_at(emitters, int(eid), t)[0] for eid in ids]).reshape(-1, len(t), 2)


def min_emitter_range(rec: Recording, uid: int) -> float:
    """Smallest distance (m) between the UAV and any emitter over the recorded samples."""
    t, p = _per_uav(rec.uavs, uid)
    e = emitter_positions_at(rec.emitters, t)
    return float(np.min(np.linalg.norm(e - p[None], axis=-1)))


def trapped_uavs(
    rec: Recording,
    zones: Zones,
    end: float,
    window: float = 300.0,
    near: float = 2000.0,
    min_progress: float = 1000.0,
    useful_range: float = 5000.0,
) -> list[int]:
    """UAV ids trapped behind a no-fly zone: held by it, short of a goal it could reach.

    Definition.  Over the final ``window`` seconds (the run must cover it), a UAV is
    trapped when all of these hold:

    1. *Held by a zone*: at every sample it is within ``near`` metres of a zone boundary.
    2. *No progress*: toward each of its goals, its shortest path around the zones (exact,
       :class:`hmpc.planning.exact.ExactField`, to the goal emitter's truth at the last
       sample) is less than ``min_progress`` metres shorter at the last sample than at the
       first sample of the window.  Both ends are measured to the same, final, emitter
       position, so the emitter's own motion neither hides nor fakes progress.
    3. *It could get closer*: toward each goal a path exists, its range to the emitter
       exceeds by more than ``useful_range`` the least range any admissible point has (0
       for an emitter in the open; for an emitter inside a zone, the distance from it to
       the nearest point outside every zone), and the straight line to the emitter crosses
       a zone.

    Its goals are the emitters assigned to it at any sample of the window (hierarchical
    controller).  A UAV left unassigned while the planner assigned others in the window is
    idle: it seeks nothing and is never trapped.  With no assignment in the run's window at
    all (myopic controller) every emitter is a goal, so a UAV that progresses toward any
    of them is not trapped.

    What this excludes, and why.  A pair holding at the edge of a zone that contains its
    emitter is not trapped (3: it is as close as an admissible point can be).  A UAV still
    skirting a large zone when a short run ends is not trapped (2: its path distance falls
    at nearly its speed).  A UAV near its emitter is not trapped (3), nor is an idle one
    sliding along a zone.  What remains is the
    local minimum of thesis section 4.6.1: a UAV pressed into a zone's notch, not moving
    along the path around it, with its emitter far behind the zone.

    Parameters
    ----------
    rec : Recording
        The run's recording (UAV samples, emitter truth).
    zones : Zones
        The no-fly zones.
    end : float, s
        End of the run (the window is ``[end - window, end]``).
    window : float, s
        Length of the final window judged.
    near : float, m
        Largest distance from a zone boundary that counts as held by the zone.
    min_progress : float, m
        Path-distance decrease over the window that counts as progress (a UAV at 30 m/s
        flies 9 km in 300 s; 1 km is an average closing speed of 3.3 m/s).
    useful_range : float, m
        Range beyond the least reachable one within which a UAV is where it should be
        (5 km: 5 deg bearings give ~440 m cross-range; the thesis's pairs settle at 2 km).

    Returns
    -------
    list of int
        Trapped UAV ids, ascending.
    """
    if zones.empty or len(rec.uavs["t"]) == 0:
        return []
    emitter_ids = [int(e) for e in np.unique(rec.emitters["emitter"])]
    in_window = rec.uavs["t"] >= end - window - 1e-9
    planned = bool(np.any(rec.uavs["assigned_emitter"][in_window] >= 0))
    goal_field = _goal_fields(rec, zones)
    trapped = []
    for uid in np.unique(rec.uavs["uav"]):
        if _is_trapped(rec, zones, int(uid), end, window, near, planned, emitter_ids,
                       goal_field, min_progress, useful_range):
            trapped.append(int(uid))
    return trapped


def _goal_fields(rec: Recording, zones: Zones
                 ) -> Callable[[int, float], tuple[ExactField, FloatArray, float]]:
    """:func:`trapped_uavs`' goal fields, each built once: ``(eid, t)`` -> the exact
    distance field to emitter ``eid``'s truth at ``t``, that truth, the least range.
    """
    from hmpc.planning.exact import ExactField, zone_graph

    fields: dict[tuple[int, float], tuple[ExactField, FloatArray, float]] = {}

    def goal_field(eid: int, t: float) -> tuple[ExactField, FloatArray, float]:
        """Exact distance field to emitter ``eid``'s truth at ``t``, that truth, least range."""
        if (eid, t) not in fields:
            target = _truth_at(rec.emitters, eid, np.array([t]))[0][0]
            f = ExactField(zone_graph(zones, 0.0), target)
            least = float(np.hypot(*(f.goal - target))) if f.goal is not None else np.inf
            fields[(eid, t)] = (f, target, least)
        return fields[(eid, t)]

    return goal_field


def _is_trapped(rec: Recording, zones: Zones, uid: int, end: float, window: float,
                near: float, planned: bool, emitter_ids: list[int],
                goal_field: Callable[[int, float], tuple[ExactField, FloatArray, float]],
                min_progress: float, useful_range: float) -> bool:
    """:func:`trapped_uavs`' verdict on UAV ``uid`` (``goal_field(eid, t)``: the exact
    distance field to emitter ``eid``'s truth at ``t``, that truth, the least range).
    """
    t, p = _per_uav(rec.uavs, uid)
    if len(t) < 2 or t[0] > end - window + 1e-9:
        return False  # the run does not cover the window: no verdict
    sel = t >= end - window - 1e-9
    t, p = t[sel], p[sel]
    if not np.all(distance_to_zones(zones, p) <= near):
        return False
    assigned = rec.uavs["assigned_emitter"][rec.uavs["uav"] == uid][sel]
    goals = sorted({int(a) for a in assigned if a >= 0})
    if not goals and planned:
        return False  # idle: the planner assigned others, not this one; it seeks nothing
    goals = goals or emitter_ids
    for eid in goals:
        # errstate: the planner's polygon test divides 0/0 for a zero-length segment
        # (harmlessly: the comparisons with NaN come out False).
        with np.errstate(invalid="ignore", divide="ignore"):
            f, target, least = goal_field(eid, float(t[-1]))
            d_first, d_last = f.path(p[0])[1], f.path(p[-1])[1]
        progress = d_first - d_last
        far = float(np.hypot(*(p[-1] - target))) > least + useful_range
        behind = bool(segments_intersect(zones, p[-1], target))
        if not (np.isfinite(d_last) and progress < min_progress and far and behind):
            return False
    return True


def summarize(
    rec: Recording,
    *,
    scenario: str,
    seed: int,
    planner: str,
    controller: str,
    dynamics: str,
    sim_time_s: float,
    wall_time_s: float,
    localize_threshold_m: float,
    zones: Zones,
    p_e: float = 0.95,
    quality: dict[int, TrackQuality] | None = None,
) -> dict[str, Any]:
    """The ``summary.json`` contents (the README's Outputs contract).

    ``p_e``: probability P_e of the error ellipse whose major axis (section 4.5) is reported
    per emitter as ``final_ellipse_major_axis_m`` (the last recorded estimate's).
    ``quality``: per emitter id, the PCRLB and NEES of its track rows
    (:func:`hmpc.bounds.pcrlb.track_quality`), summarized by :func:`bound_summary`.
    """
    curves = error_curves(rec)
    first_det: dict[int, float] = {}
    for eid in np.unique(rec.detections["emitter"]):
        first_det[int(eid)] = float(rec.detections["t"][rec.detections["emitter"] == eid].min())
    emitters = []
    for eid, c in curves.items():
        emitters.append(
            {
                "id": eid,
                "first_detection_s": first_det.get(eid),
                "time_to_localize_s": time_to_localize(c, localize_threshold_m),
                "final_error_m": float(c.error[-1]) if len(c.error) else None,
                "rms_error_last_300s_m": rms_last(c, sim_time_s),
                "final_ellipse_major_axis_m": final_ellipse_major_axis(rec, eid, p_e),
                **(bound_summary(rec, quality[eid], sim_time_s)
                   if quality is not None and eid in quality else {}),
            }
        )
    uavs = []
    for uid in np.unique(rec.uavs["uav"]):
        sel = rec.uavs["uav"] == uid
        last = int(rec.uavs["assigned_emitter"][sel][-1])
        uavs.append(
            {
                "id": int(uid),
                "path_length_m": path_length(rec.uavs, int(uid)),
                "min_emitter_range_m": min_emitter_range(rec, int(uid)),
                "final_assignment": None if last < 0 else last,
            }
        )
    return {
        "scenario": scenario,
        "seed": seed,
        "planner": planner,
        "controller": controller,
        "dynamics": dynamics,
        "sim_time_s": sim_time_s,
        "wall_time_s": wall_time_s,
        "nfz_intrusions": int(np.count_nonzero(rec.uavs["in_zone"])),
        "status_samples": status_counts(rec.uavs),
        "trapped_uavs": trapped_uavs(rec, zones, sim_time_s),
        "localize_threshold_m": localize_threshold_m,
        "emitters": emitters,
        "uavs": uavs,
    }


def status_counts(uavs: Mapping[str, np.ndarray]) -> dict[str, int]:
    """The recorded UAV samples per safety status (:mod:`hmpc.control.status`), every
    status listed (0 where none).
    """
    codes = uavs.get("status")
    counts = (np.zeros(len(STATUSES), dtype=np.int64) if codes is None
              else np.bincount(np.asarray(codes, dtype=np.int64), minlength=len(STATUSES)))
    return {name: int(n) for name, n in zip(STATUSES, counts, strict=True)}


def bound_summary(rec: Recording, q: TrackQuality, end: float,
                  window: float = 300.0) -> dict[str, float | None]:
    """An emitter's bound and consistency for ``summary.json`` (issue 12).

    ``pcrlb_rms_last_300s_m``: RMS of ``sqrt(trace)`` of the position PCRLB over the samples
    that ``rms_error_last_300s_m`` averages (samples, not updates, with ``t >= end - window``);
    ``nees_mean`` and ``nees_in_band_frac`` (inside :data:`hmpc.bounds.pcrlb.NEES_BAND_95`): the
    2-dof position NEES over the samples after the track's first update;
    ``nees_above_band_max_s`` (issue 31): the longest stretch of those samples above the
    band, s, from the first sample above it to the last of the run (0: never above).  None
    without such samples.
    """
    from hmpc.bounds.pcrlb import NEES_BAND_95

    trk = rec.tracks
    t = trk["t"][q.rows]
    sample = ~trk["update"][q.rows]
    ok = sample & np.isfinite(q.pcrlb_m)
    last = ok & (t >= end - window)
    after = sample & np.isfinite(q.nees) & (t > t.min()) if len(t) else sample
    nees = q.nees[after]
    lo, hi = NEES_BAND_95
    return {
        "pcrlb_rms_last_300s_m": float(np.sqrt(np.mean(q.pcrlb_m[last] ** 2)))
        if np.any(last) else None,
        "nees_mean": float(np.mean(nees)) if len(nees) else None,
        "nees_in_band_frac": float(np.mean((nees >= lo) & (nees <= hi))) if len(nees) else None,
        "nees_above_band_max_s": longest_run(t[after], nees > hi) if len(nees) else None,
    }


def longest_run(t: FloatArray, flag: NDArray[np.bool_]) -> float:
    """The longest time (s) from the first to the last sample of a run of consecutive
    ``flag`` samples, over samples at times ``t`` (non-decreasing); 0 without any.
    """
    f = np.asarray(flag, dtype=bool)
    if not f.any():
        return 0.0
    edges = np.diff(np.concatenate([[0], f.astype(np.int8), [0]]))
    start, stop = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return float(np.max(np.asarray(t)[stop] - np.asarray(t)[start]))


def final_ellipse_major_axis(rec: Recording, emitter_id: int, p_e: float) -> float | None:
    """Major axis l_max (m) of the P_e error ellipse of an emitter's last recorded estimate
    (section 4.5: l_max = 2 sqrt(-2 ln(1 - P_e) lambda_max)); None if it was never tracked.
    """
    from hmpc.control.costs import ellipse_major_axis

    trk = rec.tracks
    rows = np.flatnonzero(trk["emitter"] == emitter_id)
    if len(rows) == 0:
        return None
    k = rows[-1]
    a, b, c = trk["pxx"][k], trk["pxy"][k], trk["pyy"][k]
    lam = 0.5 * (a + c) + math.sqrt(0.25 * (a - c) ** 2 + b * b)
    return float(ellipse_major_axis(np.array(lam), p_e))


@dataclass(frozen=True)
class PairGeometry:
    """Geometry of the UAVs assigned to one emitter over time (thesis figure 5.5).

    Attributes
    ----------
    t : (N,) float array, s
        Sample times at which exactly two UAVs were assigned to the emitter.
    uavs : (N, 2) int array
        Their ids.
    ranges : (N, 2) float array, m
        True UAV-emitter distances.
    angle : (N,) float array, rad
        Angle subtended at the (true) emitter by the two UAVs, in [0, pi].
    """

    t: FloatArray
    uavs: NDArray[np.int64]
    ranges: FloatArray
    angle: FloatArray


def pair_geometry(rec: Recording, emitter_id: int) -> PairGeometry:
    """Ranges and subtended angle of the pair assigned to ``emitter_id`` at each sample."""
    u = rec.uavs
    sel = u["assigned_emitter"] == emitter_id
    t, uid, x, y = u["t"][sel], u["uav"][sel], u["x"][sel], u["y"][sel]
    times, counts = np.unique(t, return_counts=True)
    keep = times[counts == 2]
    rows = np.isin(t, keep)
    t, uid, x, y = t[rows], uid[rows], x[rows], y[rows]
    order = np.lexsort((uid, t))
    t, uid, x, y = t[order], uid[order], x[order], y[order]
    ep, _ = _truth_at(rec.emitters, emitter_id, keep)  # (N, 2)
    d = np.stack([x, y], axis=-1).reshape(-1, 2, 2) - ep[:, None, :]
    r = np.linalg.norm(d, axis=-1)
    cosang = np.sum(d[:, 0] * d[:, 1], axis=-1) / np.maximum(r[:, 0] * r[:, 1], 1e-9)
    return PairGeometry(
        t=keep, uavs=uid.reshape(-1, 2), ranges=r, angle=np.arccos(np.clip(cosang, -1, 1))
    )
