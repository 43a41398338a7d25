"""Multi-target error without labels: OSPA, and the track-to-emitter mapping it defines.

OSPA (optimal sub-pattern assignment, Schuhmacher, Vo & Vo 2008) between the true emitter
positions X (m points) and the estimated ones Y (n points), m <= n (else swap), with cutoff
c (m) and order p:

    d(X, Y) = ( (1/n) ( min_pi sum_i min(c, |x_i - y_pi(i)|)^p + c^p (n - m) ) )^(1/p),

0 for two empty sets, c for one empty and one not.  The minimum over the one-to-one maps pi
is solved by :func:`scipy.optimize.linear_sum_assignment`.  It is a metric on finite sets.

:func:`clutter_summary` evaluates it at every recorder sample of a ``tracker.association =
"gnn"`` run, X the emitters' truth and Y the confirmed tracks, and uses the same optimal
assignment (pairs closer than c) to say which track stands for which emitter at that sample:
the per-emitter metrics (``time_to_localize_s`` etc.) are computed on that mapping.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from hmpc.core.arrays import FloatArray, IntArray
from hmpc.io.recorder import Columns, Recording
from hmpc.metrics.metrics import ErrorCurve


def ospa_assignment(x: FloatArray, y: FloatArray, c: float,
                    p: float = 2.0) -> tuple[float, IntArray]:
    """OSPA distance of point sets ``x`` (m, 2) and ``y`` (n, 2), m, and its assignment.

    Returns
    -------
    d : float, m
        The OSPA distance with cutoff ``c`` (m) and order ``p`` (>= 1).
    assigned : (m,) int array
        Row of ``y`` the optimal assignment gives each ``x``, -1 if none or if the pair is at
        least ``c`` apart (a cut-off pair counts as unassigned).
    """
    xa = np.asarray(x, float).reshape(-1, 2)
    ya = np.asarray(y, float).reshape(-1, 2)
    if not (c > 0 and p >= 1):
        raise ValueError(f"need c > 0 and p >= 1, got c = {c}, p = {p}")
    m, n = len(xa), len(ya)
    assigned = np.full(m, -1, dtype=np.int64)
    if m == 0 and n == 0:
        return 0.0, assigned
    if m == 0 or n == 0:
        return float(c), assigned
    d = np.hypot(xa[:, None, 0] - ya[None, :, 0], xa[:, None, 1] - ya[None, :, 1])
    cost = np.minimum(d, c) ** p
    rows, cols = linear_sum_assignment(cost)
    total = float(cost[rows, cols].sum()) + c**p * abs(n - m)
    for r, col in zip(rows, cols, strict=True):
        if d[r, col] < c:
            assigned[r] = col
    return float((total / max(m, n)) ** (1.0 / p)), assigned


def ospa(x: FloatArray, y: FloatArray, c: float, p: float = 2.0) -> float:
    """OSPA distance (m) of point sets ``x`` (m, 2) and ``y`` (n, 2), m
    (:func:`ospa_assignment`).
    """
    return ospa_assignment(x, y, c, p)[0]


@dataclass(frozen=True)
class ClutterView:
    """The OSPA evaluation of a run with unlabelled tracks.

    Attributes
    ----------
    recording : Recording
        The run's recording with its tracks table replaced by the *emitter view*: at every
        sample, one row per emitter that a confirmed track stands for (OSPA assignment), the
        track's estimate labelled with the emitter id, plus a ``track`` column (track id);
        the uavs table's ``assigned_emitter`` is the assigned track's majority emitter under
        that mapping (-1: none).  What the per-emitter metrics, the PCRLB and the plots
        read.
    t : (S,) float array, s
        Sample times.
    ospa_m : (S,) float array, m
        OSPA at each sample.
    curves : dict of int to ErrorCurve
        Per emitter id, its error at every sample (inf where no track stands for it).
    summary : dict
        The association keys of ``summary.json`` (:func:`clutter_summary`).
    """

    recording: Recording
    t: FloatArray
    ospa_m: FloatArray
    curves: dict[int, ErrorCurve]
    summary: dict[str, Any]


def sample_times(emitters: Columns, record_interval_s: float, end: float) -> FloatArray:
    """The recorder's sample times (s): multiples of ``record_interval_s`` and ``end``
    (the emitters table also has rows at controller ticks, which are left out).
    """
    t = np.unique(emitters["t"])
    k = np.round(t / record_interval_s)
    on_grid = np.isclose(t, k * record_interval_s, rtol=0, atol=1e-9) | (t == end)
    return np.asarray(t[on_grid])


def clutter_summary(rec: Recording, *, c: float, p: float, record_interval_s: float,
                    end: float, window: float = 300.0) -> ClutterView:
    """OSPA per sample, the track-to-emitter mapping, false tracks and missed emitters.

    At each sample time, X = every emitter's true position, Y = the confirmed tracks'
    predicted positions (tracks table rows with ``update`` False and ``confirmed`` True).

    Summary keys (``summary.json``):

    * ``ospa_mean_m``, ``ospa_mean_last_300s_m``: the mean OSPA over all samples and over
      those with ``t >= end - window``; ``ospa_cutoff_m``, ``ospa_order``: c and p.
    * ``confirmed_tracks``: tracks confirmed at one sample at least.
    * ``false_tracks``: those of them that the OSPA assignment maps to no emitter at more
      than half of their confirmed samples.
    * ``missed_emitters_end``: emitters that no confirmed track stands for at the last
      sample; ``missed_emitters_ever``: emitters that none stands for at any sample.
    * ``false_alarms``, ``missed_detections`` are added by the caller (detection counts).
    """
    trk, emi = rec.tracks, rec.emitters
    times = sample_times(emi, record_interval_s, end)
    conf = trk["confirmed"] if "confirmed" in trk else np.ones(len(trk["t"]), bool)
    srows = np.nonzero(~trk["update"] & conf)[0]
    by_t: dict[float, list[int]] = {}
    for r in srows:
        by_t.setdefault(float(trk["t"][r]), []).append(int(r))
    eids = np.unique(emi["emitter"])
    err = {int(e): np.full(len(times), np.inf) for e in eids}
    ospa_m = np.empty(len(times))
    view_rows: list[int] = []
    view_emitter: list[int] = []
    tracks_seen: dict[int, list[bool]] = {}
    for s, t in enumerate(times):
        sel = emi["t"] == t
        ids_t = emi["emitter"][sel]
        x = np.stack([emi["x"][sel], emi["y"][sel]], axis=-1)
        rows = by_t.get(float(t), [])
        y = np.stack([trk["x"][rows], trk["y"][rows]], axis=-1) if rows else np.zeros((0, 2))
        ospa_m[s], assigned = ospa_assignment(x, y, c, p)
        used: set[int] = set()
        for i, a in enumerate(assigned.tolist()):
            if a >= 0:
                used.add(a)
                view_rows.append(rows[a])
                view_emitter.append(int(ids_t[i]))
                err[int(ids_t[i])][s] = float(np.hypot(*(y[a] - x[i])))
        for a_row, row in enumerate(rows):
            tracks_seen.setdefault(int(trk["emitter"][row]), []).append(a_row in used)
    order = np.argsort(np.array(view_rows, dtype=np.int64), kind="stable")
    vr = np.array(view_rows, dtype=np.int64)[order]
    ve = np.array(view_emitter, dtype=np.int64)[order]
    view = {k: np.asarray(v)[vr] for k, v in trk.items() if k != "confirmed"}
    view["track"] = view.pop("emitter")
    view["emitter"] = ve
    # Each track's majority emitter (the one the mapping gives it most often): the UAVs'
    # assigned track ids become emitter ids (-1: a track that stands for none).
    label: dict[int, int] = {}
    for k in np.unique(view["track"]):
        e, n = np.unique(view["emitter"][view["track"] == k], return_counts=True)
        label[int(k)] = int(e[np.argmax(n)])
    uavs = dict(rec.uavs)
    uavs["assigned_emitter"] = np.array(
        [label.get(int(a), -1) for a in rec.uavs["assigned_emitter"]], dtype=np.int64)
    curves = {e: ErrorCurve(t=times, error=v) for e, v in err.items()}
    last = times >= end - window
    summary: dict[str, Any] = {
        "ospa_cutoff_m": float(c),
        "ospa_order": float(p),
        "ospa_mean_m": float(np.mean(ospa_m)) if len(times) else None,
        "ospa_mean_last_300s_m": float(np.mean(ospa_m[last])) if np.any(last) else None,
        "confirmed_tracks": len(tracks_seen),
        "false_tracks": sum(1 for v in tracks_seen.values() if np.mean(v) < 0.5),
        "missed_emitters_end": sum(1 for v in err.values() if not np.isfinite(v[-1]))
        if len(times) else len(err),
        "missed_emitters_ever": sum(1 for v in err.values() if not np.isfinite(v).any()),
    }
    return ClutterView(
        recording=Recording(uavs=uavs, emitters=rec.emitters, tracks=view,
                            detections=rec.detections),
        t=times, ospa_m=ospa_m, curves=curves, summary=summary)

