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

The statistics are computed in :mod:`hmpc.analysis.report_stats`, the figures drawn in
:mod:`hmpc.analysis.report_plots`; this module writes the tables, Markdown and HTML.
"""

from __future__ import annotations

import html
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hmpc.analysis.report_plots import plot_all
from hmpc.analysis.report_stats import (
    METRICS,
    CampaignData,
    Estimate,
    Stats,
    compute_stats,
    load_campaign_data,
)
from hmpc.analysis.store import load_curves
from hmpc.core.schema import ScenarioError

if TYPE_CHECKING:
    pass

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
    blocks.append(("p", (
        f"Scenarios: {', '.join(m['scenarios'])}. Variants: {', '.join(m['variants'])} "
        f"(baseline {baseline}). Evaluation seeds: {len(seeds)} ({seed_text(seeds)}). "
        f"{_tuning(m)} Runs: {len(m['runs'])} "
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


def seed_text(seeds: list[int]) -> str:
    """The seeds in order, each run of three or more consecutive ones as ``a..b``."""
    parts: list[str] = []
    i = 0
    while i < len(seeds):
        j = i
        while j + 1 < len(seeds) and seeds[j + 1] == seeds[j] + 1:
            j += 1
        parts += ([f"{seeds[i]}..{seeds[j]}"] if j - i >= 2
                  else [str(x) for x in seeds[i : j + 1]])
        i = j + 1
    return ", ".join(parts) if parts else "none"


def _tuning(m: dict[str, Any]) -> str:
    """The report's sentence on the tuning seeds (issue 31, item 5)."""
    if "tuning_seeds" not in m:
        return ("Tuning seeds: **not declared** (a campaign stored before they were "
                "required): its figures may be on seeds that tuning used.")
    tuning = m["tuning_seeds"]
    note = f" ({m['tuning_note']})" if m.get("tuning_note") else ""
    if not tuning:
        return f"Tuning seeds: none{note}."
    return (f"Tuning seeds: {len(tuning)} ({seed_text(tuning)}){note}, disjoint from the "
            "evaluation seeds and not run here.")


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
