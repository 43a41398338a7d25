"""Campaign reports: per-variant means with bootstrap intervals, paired differences, plots.

Statistics (all intervals are 95% percentile-bootstrap intervals, resampling runs with a
seeded ``numpy.random.Generator``; the seed and the number of resamples are printed in the
report):

- Per variant, over its finished runs: the mean of each run-level figure (final error and
  RMS error over the last 300 s, both averaged over emitters; path length summed over UAVs;
  no-fly-zone intrusions; trapped UAVs) and the fraction of runs with a trapped UAV.
- Time to localize (the time at which the *last* emitter becomes localized) is censored: a
  run may never localize every emitter.  Reported: the fraction of runs localized; the mean
  over localized runs only (conditional, so it flatters a variant that localizes fewer);
  the restricted mean, with "never" counted as the run's duration (a lower bound of the true
  mean, and the figure the paired differences use); and the median with "never" = +inf
  (infinite when fewer than half the runs localize).
- Paired differences, variant minus baseline, over the seeds both finished: the same seed
  gives both the same emitter motion, beam phases and noise streams (common random
  numbers), so the per-seed difference removes most of the scenario-to-scenario spread.
  Every figure is "lower is better"; the report counts the seeds where the variant is
  lower, higher and tied.
"""

from __future__ import annotations

import html
import json
import re
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hmpc.analysis.montecarlo import load_curves, load_summary
from hmpc.config.base import ScenarioError
from hmpc.core.arrays import FloatArray

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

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


# -- formatting ----------------------------------------------------------------------------

def _num(x: float, decimals: int) -> str:
    if np.isnan(x):
        return "-"
    if np.isinf(x):
        return "never" if x > 0 else "-inf"
    s = f"{x:,.{decimals}f}"
    return s[1:] if s.startswith("-") and not s.strip("-0.,") else s  # no "-0"


def fmt(e: Estimate, decimals: int = 0) -> str:
    """``value [lo, hi]``."""
    if np.isnan(e.lo):
        return _num(e.value, decimals)
    return f"{_num(e.value, decimals)} [{_num(e.lo, decimals)}, {_num(e.hi, decimals)}]"


Block = tuple[str, Any]


def _tables(data: CampaignData, st: Stats, baseline: str) -> list[Block]:
    blocks: list[Block] = []
    for s in data.scenarios:
        vs = data.variants
        blocks.append(("h2", f"{s}: per variant"))
        head = ["figure"] + [f"{v} (n={len(data.ok[(s, v)])})" for v in vs]
        pv = [st.per_variant[(s, v)] for v in vs]
        rows = [
            ["all emitters localized (fraction)"] + [fmt(p["localized"], 2) for p in pv],
            ["time to localize, localized runs only (s)"] + [fmt(p["ttl_localized"]) for p in pv],
            ["time to localize, restricted mean: never = duration (s)"]
            + [fmt(p["ttl_restricted"]) for p in pv],
            ["time to localize, median: never = inf (s)"] + [fmt(p["ttl_median"]) for p in pv],
        ]
        for col, label, unit, dec in METRICS:
            rows.append([f"{label}{f' ({unit})' if unit else ''}"] + [fmt(p[col], dec) for p in pv])
        rows.append(["runs with a trapped UAV (fraction)"] + [fmt(p["trapped_any"], 2) for p in pv])
        rows.append(["runs with an intrusion (fraction)"]
                    + [fmt(p["intrusion_any"], 2) for p in pv])
        rows.append(["wall time per run (s)"] + [fmt(p["wall_time_s"], 2) for p in pv])
        blocks.append(("table", (head, rows)))
        others = [v for v in vs if v != baseline]
        if others:
            blocks.append(("h2", f"{s}: paired differences, variant - {baseline}"))
            head = ["figure"] + [f"{v} - {baseline}" for v in others] + [
                f"{v}: lower / higher / tied" for v in others]
            labels = [("localized", "all emitters localized (fraction)", 2),
                      ("ttl_restricted", "time to localize, restricted (s)", 0)] + [
                (c, f"{lab}{f' ({u})' if u else ''}", d) for c, lab, u, d in METRICS]
            rows = []
            for key, lab, dec in labels:
                cells = [st.paired[(s, v)][key] for v in others]
                rows.append([lab] + [fmt(c[0], dec) for c in cells]
                            + [f"{c[1]} / {c[2]} / {c[3]}" for c in cells])
            n_pairs = [st.paired[(s, v)]["ttl_restricted"][0].n for v in others]
            blocks.append(("table", (head, rows)))
            blocks.append(("p", f"Pairs (seeds finished by both): {', '.join(map(str, n_pairs))}. "
                                "For every figure lower is better, except the localized fraction."))
        if st.emitters[s]:
            blocks.append(("h2", f"{s}: per emitter"))
            head = ["emitter", "variant", "localized (fraction)",
                    "time to localize, restricted (s)", "final error (m)"]
            rows = []
            for e in st.emitters[s]:
                for v in vs:
                    pe = st.per_emitter[(s, v, e)]
                    rows.append([str(e), v, fmt(pe["localized"], 2), fmt(pe["ttl_restricted"]),
                                 fmt(pe["final_error"])])
            blocks.append(("table", (head, rows)))
    return blocks


def build_report(
    root: Path, out: Path, *, baseline: str | None = None, n_resamples: int | None = None,
    seed: int | None = None, command: str | None = None,
) -> Path:
    """Write ``report.md``, ``report.html`` and the PNG figures of a campaign into ``out``.

    ``out`` is written in place (other files in it are kept), except that an
    ``errors-*.png`` this report does not draw (an older report's) is removed.

    Returns the path of ``report.md``.
    """
    data = load_campaign_data(root)
    spec_report = data.meta["spec"]["report"]
    baseline = baseline or data.meta["baseline"]
    if baseline not in data.variants:
        raise ScenarioError(f"--baseline: {baseline!r} is not a variant "
                            f"({', '.join(data.variants)})")
    n_resamples = n_resamples or int(spec_report["bootstrap_resamples"])
    seed = int(spec_report["bootstrap_seed"]) if seed is None else seed
    if not any(data.ok.values()):
        raise ScenarioError(f"{root}: no finished runs yet")
    st = compute_stats(data, baseline, n_resamples, seed)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ScenarioError(f"--out: cannot create {out} ({err})") from None
    ok_ids = [r["run_id"] for runs in data.ok.values() for r in runs.values()]
    figs = plot_all(out, data, load_curves(root, ok_ids))
    written = {name for name, _ in figs}
    for stale in out.glob("errors-*.png"):  # an older report's scenario figure, not this one's
        if stale.name not in written:
            stale.unlink()
    blocks = _header(data, st, baseline, n_resamples, seed)
    blocks += _tables(data, st, baseline)
    blocks.append(("h2", "Figures"))
    for name, alt in figs:
        blocks.append(("img", (name, alt)))
    blocks += _footer(root, data, command)
    (out / "report.md").write_text(render_markdown(blocks), encoding="utf-8")
    (out / "report.html").write_text(render_html(blocks, data.meta["name"]), encoding="utf-8")
    return out / "report.md"


def _header(data: CampaignData, st: Stats, baseline: str, n_resamples: int,
            seed: int) -> list[Block]:
    m = data.meta
    n_ok = sum(len(r) for r in data.ok.values())
    seeds = m["seeds"]
    wall = sum(float(r.get("wall_time_s") or 0) for runs in data.ok.values()
               for r in runs.values())
    blocks: list[Block] = [("h1", f"Campaign {m['name']}")]
    if m.get("description"):
        blocks.append(("p", m["description"]))
    seed_txt = (f"{seeds[0]}..{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1))
                else ", ".join(map(str, seeds)))
    blocks.append(("p", (
        f"Scenarios: {', '.join(m['scenarios'])}. Variants: {', '.join(m['variants'])} "
        f"(baseline {baseline}). Seeds: {len(seeds)} ({seed_txt}). Runs: {len(m['runs'])} "
        f"in the spec, {n_ok} finished, {len(data.failed)} failed, {data.missing} not run. "
        f"Simulation time: {wall / 3600:.2f} CPU-hours. hmpc "
        f"{', '.join(sorted({str(r.get('hmpc_version')) for r in data.rows}))}.")))
    if data.missing or data.failed:
        blocks.append(("p", "**Incomplete campaign**: the statistics cover finished runs only."))
    crn = "; ".join(f"{s}: {a} of {b} seeds" for s, (a, b) in st.crn.items())
    blocks.append(("p", (
        f"Intervals: 95% percentile bootstrap, {n_resamples} resamples, numpy Generator seed "
        f"{seed}. Common random numbers: the variants of a seed share the emitters' truth "
        f"trajectories in {crn} (checked by hash). Time to localize is the time at which the "
        "last emitter becomes localized (error below the threshold to the end); runs that "
        "never localize every emitter are counted as the run's duration in the restricted "
        "mean and as +inf in the median; the mean over localized runs is conditional on "
        "success.")))
    return blocks


def _footer(root: Path, data: CampaignData, command: str | None) -> list[Block]:
    blocks: list[Block] = []
    if data.failed:
        blocks.append(("h2", "Failed runs"))
        rows = [[r["scenario"], r["variant"], str(r["seed"]), str(r.get("error"))]
                for r in data.failed[:20]]
        blocks.append(("table", (["scenario", "variant", "seed", "error"], rows)))
    blocks.append(("h2", "How this report was made"))
    cmds: list[str] = []
    log = Path(root) / "commands.log"
    if log.exists():
        for line in log.read_text(encoding="utf-8").splitlines():
            c = line.split("\t", 1)[-1]
            if c not in cmds:
                cmds.append(c)
    if command:
        cmds.append(command)
    blocks.append(("code", "\n".join(cmds)))
    blocks.append(("p", "A single run again: `hmpc run DIR/scenarios/<scenario>__<variant>.json "
                        "--seed N`. The campaign spec:"))
    spec = Path(root) / "campaign.toml"
    if spec.exists():
        blocks.append(("code", spec.read_text(encoding="utf-8").rstrip()))
    return blocks


# -- rendering -----------------------------------------------------------------------------

def render_markdown(blocks: list[Block]) -> str:
    """Blocks as Markdown."""
    out: list[str] = []
    for kind, body in blocks:
        if kind == "h1":
            out.append(f"# {body}")
        elif kind == "h2":
            out.append(f"## {body}")
        elif kind == "p":
            out.append(str(body))
        elif kind == "code":
            out.append(f"```\n{body}\n```")
        elif kind == "img":
            out.append(f"![{body[1]}]({body[0]})")
        elif kind == "table":
            head, rows = body
            out.append("\n".join(
                ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                + ["| " + " | ".join(r) + " |" for r in rows]))
    return "\n\n".join(out) + "\n"


def _inline(text: str) -> str:
    t = html.escape(text)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", t)


_CSS = ("body{font-family:sans-serif;max-width:70em;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:.25em .6em;text-align:right}td:first-child,th:first-child{text-align:left}"
        "pre{background:#f6f6f6;padding:.6em;overflow-x:auto}img{max-width:100%}")


def render_html(blocks: list[Block], title: str) -> str:
    """Blocks as a self-contained HTML page (figures referenced by relative path)."""
    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
           f"</title><style>{_CSS}</style></head><body>"]
    for kind, body in blocks:
        if kind in ("h1", "h2"):
            out.append(f"<{kind}>{_inline(str(body))}</{kind}>")
        elif kind == "p":
            out.append(f"<p>{_inline(str(body))}</p>")
        elif kind == "code":
            out.append(f"<pre>{html.escape(str(body))}</pre>")
        elif kind == "img":
            out.append(f"<p><img src='{html.escape(body[0])}' alt='{html.escape(body[1])}'></p>")
        elif kind == "table":
            head, rows = body
            out.append("<table><tr>" + "".join(f"<th>{_inline(h)}</th>" for h in head) + "</tr>"
                       + "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>"
                                 for r in rows) + "</table>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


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


# -- figures -------------------------------------------------------------------------------

def plot_all(out: Path, data: CampaignData, curves: Any) -> list[tuple[str, str]]:
    """The report's figures in ``out``; (file name, caption) of each."""
    from hmpc.plots.run import save_figure

    figs = [("time_to_localize.png", "Fraction of runs with every emitter localized by time t "
             "(empirical CDF of the time to localize; the plateau is the fraction localized)")]
    save_figure(time_to_localize_figure(data), out / figs[0][0])
    for s in data.scenarios:
        fig = errors_figure(data, curves, s)
        if fig is None:
            continue
        name = f"errors-{s}.png"
        figs.append((name, f"{s}: true position error against time, median (line), 25-75% "
                           "(dark band) and 5-95% (light band) over runs"))
        save_figure(fig, out / name)
    return figs


def _colors() -> list[str]:
    import matplotlib

    colors: list[str] = matplotlib.rcParams["axes.prop_cycle"].by_key()["color"]
    return colors


def _panels(ax: Sequence[Axes] | None, n: int) -> tuple[Figure, list[Axes], bool]:
    """``n`` side-by-side 6 x 4 in panels of a new figure, or the given ``ax``."""
    from matplotlib.figure import Figure

    from hmpc.plots.run import figure_of

    if ax is not None:
        axes = list(ax)
        if len(axes) != n:
            raise ValueError(f"ax: expected {n} Axes, got {len(axes)}")
        return figure_of(axes[0]), axes, False
    fig = Figure(figsize=(6 * n, 4))
    return fig, list(fig.subplots(1, n, squeeze=False)[0]), True


def time_to_localize_figure(data: CampaignData, *, ax: Sequence[Axes] | None = None
                            ) -> Figure:
    """Empirical CDF of the time to localize every emitter, one panel per scenario, one
    line per variant; ``ax``: one Axes per scenario to draw into instead of a new figure.
    """
    colors = _colors()
    fig, axes, new = _panels(ax, len(data.scenarios))
    for ax_s, s in zip(axes, data.scenarios, strict=True):
        for k, v in enumerate(data.variants):
            runs = data.ok[(s, v)]
            if not runs:
                continue
            seeds = sorted(runs)
            t = np.sort(_column(runs, TTL, seeds))
            dur = float(np.nanmax(_column(runs, "duration_s", seeds)))
            tt = t[~np.isnan(t)]
            x = np.concatenate([[0.0], tt, [dur]])
            y = np.concatenate([[0.0], np.arange(1, len(tt) + 1) / len(t), [len(tt) / len(t)]])
            ax_s.step(x, y, where="post", color=colors[k % len(colors)],
                      label=f"{v} ({len(tt)}/{len(t)} localized)")
        ax_s.set(xlabel="time (s)", ylabel="fraction of runs localized", title=s,
                 ylim=(0, 1.02))
        ax_s.grid(alpha=0.3)
        ax_s.legend(loc="upper left", fontsize=8)
    if new:
        fig.tight_layout()
    return fig


def errors_figure(data: CampaignData, curves: Any, scenario: str, *,
                  ax: Sequence[Axes] | None = None) -> Figure | None:
    """True position error against time of one scenario's runs, one panel per emitter:
    median and 5/25/75/95% bands over runs per variant.  None when no run has an emitter.

    ``curves`` is the campaign's error-curve table (``run_id, emitter, t, error_m``); ``ax``:
    one Axes per emitter to draw into instead of a new figure.
    """
    colors = _colors()
    rid = np.asarray(curves.column("run_id").to_pylist(), dtype=object)
    emi = curves.column("emitter").to_numpy()
    tcol = curves.column("t").to_numpy()
    err = curves.column("error_m").to_numpy()
    s = scenario
    ids = sorted({int(e) for v in data.variants for e in _emitter_ids(data.ok[(s, v)])})
    if not ids:
        return None
    fig, axes, new = _panels(ax, len(ids))
    for ax_e, e in zip(axes, ids, strict=True):
        for k, v in enumerate(data.variants):
            runs = data.ok[(s, v)]
            sel_runs = {r["run_id"] for r in runs.values()}
            mask = (emi == e) & np.isin(rid, list(sel_runs))
            if not np.any(mask):
                continue
            grid = np.unique(tcol[mask])
            mat = np.full((len(sel_runs), len(grid)), np.nan)
            row_of = {r: i for i, r in enumerate(sorted(sel_runs))}
            rows = np.array([row_of[r] for r in rid[mask]])
            mat[rows, np.searchsorted(grid, tcol[mask])] = err[mask]
            q = quantile_bands(mat, [0.05, 0.25, 0.5, 0.75, 0.95])
            c = colors[k % len(colors)]
            ax_e.fill_between(grid, q[0], q[4], color=c, alpha=0.12, lw=0)
            ax_e.fill_between(grid, q[1], q[3], color=c, alpha=0.3, lw=0)
            ax_e.plot(grid, q[2], color=c, label=f"{v} (n={len(sel_runs)})")
        thr = [r.get("localize_threshold_m") for v in data.variants
               for r in data.ok[(s, v)].values()]
        if thr and thr[0] is not None:
            ax_e.axhline(float(thr[0]), color="k", ls=":", lw=1, label="localized threshold")
        ax_e.set(yscale="log", xlabel="time (s)", ylabel="position error (m)",
                 title=f"{s}: emitter {e}")
        ax_e.grid(alpha=0.3, which="both")
        ax_e.legend(fontsize=8)
    if new:
        fig.tight_layout()
    return fig
