"""Campaign reports' statistics: per-variant means with bootstrap intervals, paired differences.

The statistics that :mod:`hmpc.analysis.report` prints (its docstring says what each
figure is): the campaign's run tables (:func:`load_campaign_data`), percentile-bootstrap
intervals (:func:`bootstrap`), every table's figures (:func:`compute_stats`), and the
quantile bands of the report's figures (:func:`quantile_bands`).
"""

from __future__ import annotations

import json
import re
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hmpc.analysis.store import load_summary
from hmpc.core.arrays import FloatArray
from hmpc.core.schema import ScenarioError

if TYPE_CHECKING:
    pass

LEVEL = 0.95

#: Run-level figures: (column, label, unit, decimals).
METRICS: list[tuple[str, str, str, int]] = [
    ("final_error_mean_m", "final error (mean over emitters)", "m", 0),
    ("rms_error_last_300s_mean_m", "RMS error, last 300 s (mean over emitters)", "m", 0),
    ("path_length_total_m", "path length (sum over UAVs)", "m", 0),
    ("nfz_intrusions", "no-fly-zone intrusions (samples)", "", 2),
    ("n_trapped_uavs", "trapped UAVs", "", 2),
]
TTL = "time_to_localize_all_s"


@dataclass(frozen=True)
class Estimate:
    """A statistic with its bootstrap interval over ``n`` values (NaN when undefined)."""

    value: float
    lo: float
    hi: float
    n: int


def bootstrap(
    x: FloatArray, stat: str, rng: np.random.Generator, n_resamples: int, level: float = LEVEL
) -> Estimate:
    """Percentile-bootstrap interval of ``stat`` (``"mean"`` or ``"median"``) of ``x``.

    Parameters
    ----------
    x : (n,) float array
        The values (``+inf`` allowed for the median).
    stat : {"mean", "median"}
        The statistic.
    rng : numpy.random.Generator
        The resampling stream.
    n_resamples : int
        Number of bootstrap resamples B.
    level : float
        Coverage of the interval (0.95).

    Returns
    -------
    Estimate
        The statistic of ``x`` and the (1 - level)/2 and (1 + level)/2 quantiles of the
        statistic over B resamples of size n drawn with replacement.
    """
    x = np.asarray(x, dtype=float)
    n = len(x)
    fns: dict[str, Callable[..., Any]] = {"mean": np.mean, "median": np.median}
    fn = fns[stat]
    if n == 0:
        return Estimate(np.nan, np.nan, np.nan, 0)
    value = float(fn(x))
    if n == 1:
        return Estimate(value, np.nan, np.nan, 1)
    stats = np.empty(n_resamples)
    chunk = max(1, 2_000_000 // n)  # resample in blocks to bound memory
    for s in range(0, n_resamples, chunk):
        m = min(chunk, n_resamples - s)
        stats[s:s + m] = fn(x[rng.integers(0, n, size=(m, n))], axis=1)
    a = (1 - level) / 2
    lo, hi = np.quantile(stats, [a, 1 - a], method="inverted_cdf")
    return Estimate(value, float(lo), float(hi), n)


# -- data ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class CampaignData:
    """A campaign directory's finished runs, indexed for the statistics."""

    meta: dict[str, Any]
    rows: list[dict[str, Any]]
    #: (scenario, variant) -> seed -> row, finished (status ok) runs only.
    ok: dict[tuple[str, str], dict[int, dict[str, Any]]]
    failed: list[dict[str, Any]]
    missing: int

    @property
    def scenarios(self) -> list[str]:
        """Scenario names in spec order."""
        return list(self.meta["scenarios"])

    @property
    def variants(self) -> list[str]:
        """Variant names in spec order."""
        return list(self.meta["variants"])


def load_campaign_data(root: Path) -> CampaignData:
    """Read ``campaign.json`` and the rows of the runs of the current spec."""
    try:
        meta = json.loads((Path(root) / "campaign.json").read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        raise ScenarioError(f"{root}: not a campaign directory ({err})") from None
    ids = [r["run_id"] for r in meta["runs"]]
    rows = load_summary(root, ids).to_pylist()
    ok: dict[tuple[str, str], dict[int, dict[str, Any]]] = {
        (s, v): {} for s in meta["scenarios"] for v in meta["variants"]
    }
    for r in rows:
        if r["status"] == "ok":
            ok[(r["scenario"], r["variant"])][int(r["seed"])] = r
    failed = [r for r in rows if r["status"] != "ok"]
    return CampaignData(meta, rows, ok, failed, missing=len(ids) - len(rows))


def _column(runs: dict[int, dict[str, Any]], col: str, seeds: Sequence[int]) -> FloatArray:
    return np.array([np.nan if runs[s].get(col) is None else float(runs[s][col])
                     for s in seeds], dtype=float)


def _ttl(runs: dict[int, dict[str, Any]], seeds: Sequence[int], col: str = TTL) -> FloatArray:
    """Restricted time to localize: never -> the run's duration."""
    t = _column(runs, col, seeds)
    dur = _column(runs, "duration_s", seeds)
    return np.where(np.isnan(t), dur, t)


# -- statistics ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Stats:
    """Everything the report prints, computed once."""

    per_variant: dict[tuple[str, str], dict[str, Estimate]]
    paired: dict[tuple[str, str], dict[str, tuple[Estimate, int, int, int]]]
    per_emitter: dict[tuple[str, str, int], dict[str, Estimate]]
    crn: dict[str, tuple[int, int]]
    emitters: dict[str, list[int]]


def _emitter_ids(runs: dict[int, dict[str, Any]]) -> list[int]:
    ids = set()
    for r in runs.values():
        ids |= {int(m.group(1)) for k in r if (m := re.match(r"emitter_(\d+)\.time_to", k))}
    return sorted(ids)


def compute_stats(data: CampaignData, baseline: str, n_resamples: int, seed: int) -> Stats:
    """Per-variant, paired and per-emitter statistics (see the module docstring)."""
    rng = np.random.default_rng(seed)

    def bs(x: FloatArray, stat: str = "mean") -> Estimate:
        return bootstrap(x, stat, rng, n_resamples)

    per_variant: dict[tuple[str, str], dict[str, Estimate]] = {}
    per_emitter: dict[tuple[str, str, int], dict[str, Estimate]] = {}
    emitters: dict[str, list[int]] = {}
    for s in data.scenarios:
        emitters[s] = sorted({e for v in data.variants for e in _emitter_ids(data.ok[(s, v)])})
        for v in data.variants:
            runs = data.ok[(s, v)]
            seeds = sorted(runs)
            t = _column(runs, TTL, seeds)
            loc = ~np.isnan(t)
            trapped = _column(runs, "n_trapped_uavs", seeds)
            out = {
                "localized": bs(loc.astype(float)),
                "ttl_localized": bs(t[loc]),
                "ttl_restricted": bs(_ttl(runs, seeds)),
                "ttl_median": bs(np.where(loc, t, np.inf), "median"),
                "trapped_any": bs((trapped > 0).astype(float)),
                "intrusion_any": bs((_column(runs, "nfz_intrusions", seeds) > 0).astype(float)),
                "wall_time_s": bs(_column(runs, "wall_time_s", seeds)),
            }
            for col, *_ in METRICS:
                x = _column(runs, col, seeds)
                out[col] = bs(x[~np.isnan(x)])
            per_variant[(s, v)] = out
            for e in emitters[s]:
                col = f"emitter_{e}.time_to_localize_s"
                te = _column(runs, col, seeds)
                fe = _column(runs, f"emitter_{e}.final_error_m", seeds)
                per_emitter[(s, v, e)] = {
                    "localized": bs((~np.isnan(te)).astype(float)),
                    "ttl_restricted": bs(_ttl(runs, seeds, col)),
                    "final_error": bs(fe[~np.isnan(fe)]),
                }
    paired: dict[tuple[str, str], dict[str, tuple[Estimate, int, int, int]]] = {}
    crn: dict[str, tuple[int, int]] = {}
    for s in data.scenarios:
        base = data.ok[(s, baseline)]
        for v in data.variants:
            if v == baseline:
                continue
            runs = data.ok[(s, v)]
            seeds = sorted(set(base) & set(runs))
            res = {}
            pairs: list[tuple[str, FloatArray, FloatArray]] = [
                ("localized", (~np.isnan(_column(runs, TTL, seeds))).astype(float),
                 (~np.isnan(_column(base, TTL, seeds))).astype(float)),
                ("ttl_restricted", _ttl(runs, seeds), _ttl(base, seeds)),
            ] + [(c, _column(runs, c, seeds), _column(base, c, seeds)) for c, *_ in METRICS]
            for key, xv, xb in pairs:
                d = xv - xb
                d = d[~np.isnan(d)]
                res[key] = (bs(d), int(np.sum(d < 0)), int(np.sum(d > 0)), int(np.sum(d == 0)))
            paired[(s, v)] = res
        by_seed: dict[int, set[str]] = {}
        for v in data.variants:
            for sd, r in data.ok[(s, v)].items():
                by_seed.setdefault(sd, set()).add(str(r.get("emitter_truth_digest")))
        multi = [d for sd, d in by_seed.items()
                 if sum(sd in data.ok[(s, v)] for v in data.variants) > 1]
        crn[s] = (sum(len(d) == 1 for d in multi), len(multi))
    return Stats(per_variant, paired, per_emitter, crn, emitters)


def quantile_bands(values: FloatArray, qs: Sequence[float]) -> FloatArray:
    """Quantiles over runs (axis 0) ignoring NaN; NaN where no run has a value.

    Parameters
    ----------
    values : (R, K) float array
        R runs' values at K times (NaN: none).
    qs : sequence of Q floats in [0, 1]
        The quantiles.

    Returns
    -------
    (Q, K) float array
    """
    out = np.full((len(qs), values.shape[1]), np.nan)
    has = np.any(~np.isnan(values), axis=0)
    if np.any(has):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            out[:, has] = np.nanquantile(values[:, has], qs, axis=0)
    return out
