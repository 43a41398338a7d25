"""A mixed team's mission metrics, from the run's tables alone (issue 33).

:func:`mission_summary` is ``summary.json``'s ``mixed`` block; :func:`lethal_rule_breaches`
checks the aircraft's hard rule independently of the controller that enforced it: from
``platforms.parquet`` (the aircraft and the jammers), ``tracks.parquet`` (what the team
knew) and the emitters' truth, with J/S recomputed by :func:`hmpc.world.threat.
jamming_to_signal`.

- **time to strike accuracy:** the first time the threat's track's 95 % semi-major axis is
  at most ``mixed.strike_accuracy_m`` (its true error then is reported beside it);
- **exposure:** the crew's hazard integral at the end, and ``1 - exp(-E)``, the probability
  that the threat has detected the aircraft at least once;
- **intrusions:** samples of any platform (ES UAVs and groups) inside a no-fly zone;
- **jammer effectiveness:** the mean J/S (dB) over the aircraft's ingress rows;
- **the lethal-range rule** ("never enters the threat's lethal range unless the threat is
  localized and jammed"): a breach is an aircraft row within the lethal range of the true
  threat, nearer it than the aircraft's previous row (entering, or going deeper), while the
  threat is not localized (the latest track row at or before that time: a stale track's
  rows coast) or not jammed (J/S, recomputed from the jammers' rows at the same time,
  below ``mixed.js_required_db``).  Rows inside and not cleared but moving out (a lapse
  being left) are counted apart.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from hmpc.config.platforms import KIND_CODES, Mixed
from hmpc.core.arrays import FloatArray
from hmpc.sensors.optical.model import ellipse_semi_major
from hmpc.world.threat import ThreatRadar, db, jamming_to_signal

__all__ = ["lethal_rule_breaches", "mission_summary", "semi_major_95"]

KIND_JAMMER, KIND_AIRCRAFT = KIND_CODES["jammer"], KIND_CODES["aircraft"]


def semi_major_95(pxx: FloatArray, pyy: FloatArray, pxy: FloatArray) -> FloatArray:
    """The 95 % ellipse's semi-major axis (m) of position covariances given by their
    entries (m^2): :func:`hmpc.sensors.optical.model.ellipse_semi_major`.
    """
    p = np.empty(np.shape(pxx) + (2, 2))
    p[..., 0, 0], p[..., 1, 1] = pxx, pyy
    p[..., 0, 1] = p[..., 1, 0] = pxy
    return ellipse_semi_major(p)


def _threat_rows(tracks: Mapping[str, np.ndarray], threat_id: int) -> dict[str, np.ndarray]:
    sel = np.asarray(tracks["emitter"]) == threat_id
    return {k: np.asarray(v)[sel] for k, v in tracks.items()}


def _latest_at(times: FloatArray, values: FloatArray, t: FloatArray) -> FloatArray:
    """``values`` of the latest of ``times`` at or before each ``t`` (NaN before any)."""
    order = np.argsort(times, kind="stable")
    ts, vs = times[order], values[order]
    k = np.searchsorted(ts, t, side="right") - 1
    return np.where(k >= 0, vs[np.maximum(k, 0)], np.nan)


def lethal_rule_breaches(mx: Mixed, radar: ThreatRadar, platforms: Mapping[str, np.ndarray],
                         tracks: Mapping[str, np.ndarray],
                         threat_truth: FloatArray) -> dict[str, Any]:
    """The aircraft's rows inside the true lethal range and those that break the rule.

    ``threat_truth`` (N, 2): the threat's true position at each aircraft row's time.
    Returns ``{"rows_inside": n, "rows_inside_uncleared": n, "breaches": n,
    "breach_times": [...], "closest_range_m": r}``.
    """
    kind = np.asarray(platforms["kind"])
    air = kind == KIND_AIRCRAFT
    t = np.asarray(platforms["t"])[air]
    pos = np.stack([np.asarray(platforms["x"])[air], np.asarray(platforms["y"])[air]], axis=1)
    truth = np.asarray(threat_truth, dtype=float).reshape(-1, 2)
    r = np.hypot(*(pos - truth).T)
    inside = r < mx.lethal_range_m
    trk = _threat_rows(tracks, mx.threat_emitter)
    a95 = semi_major_95(trk["pxx"], trk["pyy"], trk["pxy"]) if len(trk["t"]) else np.zeros(0)
    known = (_latest_at(trk["t"], a95, t) if len(a95) else np.full(len(t), np.nan))
    localized = known <= mx.strike_accuracy_m
    jt = np.asarray(platforms["t"])[kind == KIND_JAMMER]
    jx = np.asarray(platforms["x"])[kind == KIND_JAMMER]
    jy = np.asarray(platforms["y"])[kind == KIND_JAMMER]
    jon = np.asarray(platforms["jamming"])[kind == KIND_JAMMER]
    js = np.full(len(t), -np.inf)
    for k in np.flatnonzero(inside):
        here = (jt == t[k]) & jon
        if here.any():
            jam = np.stack([jx[here], jy[here]], axis=1)
            js[k] = float(db(jamming_to_signal(radar, truth[k], pos[k], jam)))
    jammed = js >= mx.js_required_db
    uncleared = inside & ~(localized & jammed)
    nearer = np.concatenate([[True], np.diff(r) < 0]) if len(r) else np.zeros(0, bool)
    bad = uncleared & nearer
    return {"rows_inside": int(inside.sum()), "rows_inside_uncleared": int(uncleared.sum()),
            "breaches": int(bad.sum()), "breach_times": [float(x) for x in t[bad][:20]],
            "closest_range_m": float(r.min()) if len(r) else None}


def mission_summary(mx: Mixed, radar: ThreatRadar, platforms: Mapping[str, np.ndarray],
                    tracks: Mapping[str, np.ndarray], uav_inside: np.ndarray,
                    threat_truth_at: Any, exposure: float,
                    t_release: float | None) -> dict[str, Any]:
    """``summary.json``'s ``mixed`` block (module docstring).

    ``uav_inside`` the ES UAVs' ``in_zone`` samples; ``threat_truth_at(t)`` the threat's
    true positions (N, 2), m, at times (N,), s.
    """
    trk = _threat_rows(tracks, mx.threat_emitter)
    t_loc = None
    err_at = None
    if len(trk["t"]):
        a95 = semi_major_95(trk["pxx"], trk["pyy"], trk["pxy"])
        hit = np.flatnonzero(a95 <= mx.strike_accuracy_m)
        if len(hit):
            k = int(hit[np.argmin(trk["t"][hit])])
            t_loc = float(trk["t"][k])
            truth = threat_truth_at(np.array([t_loc]))[0]
            err_at = float(np.hypot(trk["x"][k] - truth[0], trk["y"][k] - truth[1]))
    kind = np.asarray(platforms["kind"])
    air = kind == KIND_AIRCRAFT
    t_air = np.asarray(platforms["t"])[air]
    rule = lethal_rule_breaches(mx, radar, platforms, tracks, threat_truth_at(t_air))
    ingress = air & (np.asarray(platforms["phase"]) == 1)
    js = np.asarray(platforms["js_db"])[ingress]
    js = js[np.isfinite(js)]
    return {
        "team": mx.team,
        "strike_accuracy_m": mx.strike_accuracy_m,
        "time_to_strike_accuracy_s": t_loc,
        "error_at_strike_accuracy_m": err_at,
        "exposure": float(exposure),
        "p_detected": float(1.0 - math.exp(-exposure)),
        "intrusions": int(np.count_nonzero(uav_inside))
        + int(np.count_nonzero(np.asarray(platforms["in_zone"]))),
        "mean_js_ingress_db": float(np.mean(js)) if len(js) else None,
        "min_js_ingress_db": float(np.min(js)) if len(js) else None,
        "t_release_s": t_release,
        "lethal_rule": rule,
    }
