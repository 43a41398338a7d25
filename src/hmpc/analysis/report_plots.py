"""Campaign reports' figures: the time-to-localize CDF and the error bands per scenario."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hmpc.analysis.report_stats import TTL, CampaignData, _column, _emitter_ids, quantile_bands

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


def plot_all(out: Path, data: CampaignData, curves: Any) -> list[tuple[str, str]]:
    """The report's figures in ``out``; (file name, caption) of each."""
    from hmpc.plots.common import save_figure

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

    from hmpc.plots.common import figure_of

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
