"""Campaign reports: the bootstrap against known answers, and a report of a synthetic
campaign whose statistics are known exactly."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hmpc.analysis.campaign import load_campaign
from hmpc.analysis.montecarlo import flatten_summary
from hmpc.analysis.report_stats import (
    bootstrap,
    compute_stats,
    load_campaign_data,
    quantile_bands,
)
from hmpc.analysis.store import ResultStore, RunOutcome
from hmpc.app.cli import main


def test_bootstrap_mean_matches_the_normal_interval() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(5.0, 2.0, size=400)
    e = bootstrap(x, "mean", np.random.default_rng(1), 4000)
    half = 1.96 * x.std(ddof=1) / np.sqrt(len(x))
    assert e.value == pytest.approx(x.mean())
    assert e.lo == pytest.approx(x.mean() - half, abs=0.1 * half)
    assert e.hi == pytest.approx(x.mean() + half, abs=0.1 * half)
    again = bootstrap(x, "mean", np.random.default_rng(1), 4000)
    assert (again.lo, again.hi) == (e.lo, e.hi)


def test_bootstrap_coverage() -> None:
    """The 95% interval covers the true mean in 95% of samples (n = 40, exponential data);
    over 300 samples the count lies within +-3.5 binomial sigma of 95%, allowing the
    percentile bootstrap's known small undercoverage at this n."""
    rng = np.random.default_rng(2)
    hits = 0
    for _ in range(300):
        x = rng.exponential(1.0, size=40)
        e = bootstrap(x, "mean", rng, 1000)
        hits += e.lo <= 1.0 <= e.hi
    sigma = np.sqrt(300 * 0.95 * 0.05)
    assert 300 * 0.95 - 3.5 * sigma - 6 <= hits <= 300 * 0.95 + 3.5 * sigma


def test_bootstrap_median_with_never_and_small_samples() -> None:
    rng = np.random.default_rng(3)
    x = np.array([1.0, 2.0, 3.0, np.inf, np.inf])
    e = bootstrap(x, "median", rng, 1000)
    assert e.value == 3.0 and e.hi == np.inf and e.lo <= 2.0
    assert np.isinf(bootstrap(np.full(4, np.inf), "median", rng, 200).value)
    assert np.isnan(bootstrap(np.array([]), "mean", rng, 200).value)
    one = bootstrap(np.array([7.0]), "mean", rng, 200)
    assert one.value == 7.0 and np.isnan(one.lo)


def test_quantile_bands() -> None:
    v = np.array([[1.0, np.nan, np.nan], [3.0, 4.0, np.nan], [5.0, 6.0, np.nan]])
    q = quantile_bands(v, [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(q[:, 0], [1.0, 3.0, 5.0])
    np.testing.assert_array_equal(q[:, 1], [4.0, 5.0, 6.0])
    assert np.all(np.isnan(q[:, 2]))


SPEC = """
[campaign]
name = "synthetic"
scenarios = ["thesis-4.6.1"]
seeds = { start = 0, count = 40 }
tuning_seeds = []
overrides = { duration_s = 1000.0 }

[[variants]]
name = "a"

[[variants]]
name = "b"
overrides = { "controller.name" = "myopic" }
"""


@pytest.fixture
def campaign_dir(tmp_path: Path) -> Path:
    """A campaign directory with made-up results: b's final error is a's + 100 m on every
    seed; b never localizes on seeds divisible by 4; b's seed 39 failed."""
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    c = load_campaign(spec)
    root = tmp_path / "camp"
    store = ResultStore(root)
    store.prepare()
    store.write_campaign(c, "hmpc sweep s.toml --out camp")
    rng = np.random.default_rng(0)
    base = {s: rng.lognormal(6, 1.0) for s in range(40)}
    for t in c.tasks:
        row = {"run_id": t.run_id, "campaign": t.campaign, "scenario": t.scenario,
               "variant": t.variant, "seed": t.seed, "overrides": "{}", "duration_s": 1000.0,
               "worker": "w", "worker_pid": 1, "hmpc_version": "0"}
        if t.variant == "b" and t.seed == 39:
            store.write(RunOutcome(t.run_id, "error", {**row, "status": "error",
                                                       "error": "RuntimeError: boom"}))
            continue
        b = t.variant == "b"
        ttl = None if b and t.seed % 4 == 0 else 500.0 + 10 * t.seed + 50 * b
        summary = {
            "planner": "heuristic", "controller": "x", "dynamics": "idealized",
            "sim_time_s": 1000.0, "wall_time_s": 1.0, "nfz_intrusions": 0,
            "trapped_uavs": [3] if b and t.seed < 10 else [], "localize_threshold_m": 500.0,
            "emitters": [{"id": 1, "first_detection_s": 1.0, "time_to_localize_s": ttl,
                          "final_error_m": base[t.seed] + 100 * b,
                          "rms_error_last_300s_m": base[t.seed]}],
            "uavs": [{"id": 1, "path_length_m": 40000.0 + 1000 * b}],
        }
        row.update(status="ok", error=None, **flatten_summary(summary),
                   emitter_truth_digest=f"d{t.seed}")
        grid = np.arange(0.0, 1001.0, 100.0)
        curves = {"emitter": np.ones(len(grid), dtype=np.int64), "t": grid,
                  "error_m": 5000.0 * np.exp(-grid / 300) + 100 * b}
        store.write(RunOutcome(t.run_id, "ok", row, curves))
    return root


def test_statistics_of_a_synthetic_campaign(campaign_dir: Path) -> None:
    data = load_campaign_data(campaign_dir)
    assert len(data.failed) == 1 and data.missing == 0
    st = compute_stats(data, "a", 2000, 0)
    a, b = st.per_variant[("thesis-4.6.1", "a")], st.per_variant[("thesis-4.6.1", "b")]
    assert a["localized"].value == 1.0 and b["localized"].value == 29 / 39
    seeds_b = [s for s in range(39)]
    ttl_b = [1000.0 if s % 4 == 0 else 550.0 + 10 * s for s in seeds_b]
    assert b["ttl_restricted"].value == pytest.approx(np.mean(ttl_b))
    assert b["ttl_localized"].value == pytest.approx(
        np.mean([550.0 + 10 * s for s in seeds_b if s % 4]))
    assert b["trapped_any"].value == pytest.approx(10 / 39)
    d_err, lower, higher, tied = st.paired[("thesis-4.6.1", "b")]["final_error_mean_m"]
    assert d_err.value == pytest.approx(100.0) and d_err.lo == pytest.approx(100.0)
    assert d_err.hi == pytest.approx(100.0) and (lower, higher, tied) == (0, 39, 0)
    # The unpaired intervals are wide: the seed-to-seed spread dominates the 100 m.
    assert b["final_error_mean_m"].lo < a["final_error_mean_m"].value
    d_ttl = st.paired[("thesis-4.6.1", "b")]["ttl_restricted"][0]
    expected = np.mean([t - (500.0 + 10 * s) for s, t in zip(seeds_b, ttl_b, strict=True)])
    assert d_ttl.value == pytest.approx(expected) and d_ttl.n == 39
    assert st.crn["thesis-4.6.1"] == (39, 39)


@pytest.mark.slow
def test_report_command(campaign_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "rep"
    assert main(["report", str(campaign_dir), "--out", str(out), "--resamples", "500"]) == 0
    md = (out / "report.md").read_text()
    assert "Evaluation seeds: 40 (0..39). Tuning seeds: none." in md
    assert "| all emitters localized (fraction) | 1.00 [1.00, 1.00] | 0.74 [" in md
    assert "| final error (mean over emitters) (m) | 100 [100, 100] | 0 / 39 / 0 |" in md
    assert "1 failed" in md and "RuntimeError: boom" in md
    assert "500 resamples, numpy Generator seed 0" in md
    assert "hmpc sweep s.toml --out camp" in md and f"--out {out}" in md
    html = (out / "report.html").read_text()
    assert html.count("<table>") == md.count("\n|---") and "<img src='errors-" in html
    for png in ("time_to_localize.png", "errors-thesis-4.6.1.png"):
        assert (out / png).stat().st_size > 10_000
    # Same inputs, same report (the bootstrap is seeded); an older report's scenario figure
    # in the reused --out goes, a file of the user's stays.
    (out / "errors-an-older-scenario.png").write_bytes(b"old")
    (out / "notes.txt").write_text("mine")
    assert main(["report", str(campaign_dir), "--out", str(out), "--resamples", "500"]) == 0
    assert (out / "report.md").read_text() == md
    assert sorted(p.name for p in out.iterdir()) == [
        "errors-thesis-4.6.1.png", "notes.txt", "report.html", "report.md",
        "time_to_localize.png"]


def test_report_bad_input(campaign_dir: Path, tmp_path: Path,
                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "not a campaign directory" in capsys.readouterr().err
    assert main(["report", str(campaign_dir), "--baseline", "zzz"]) == 2
    assert "--baseline: 'zzz' is not a variant" in capsys.readouterr().err
    meta = json.loads((campaign_dir / "campaign.json").read_text())
    assert meta["baseline"] == "a" and len(meta["runs"]) == 80


def test_seed_text_compresses_runs_of_seeds() -> None:
    from hmpc.analysis.report import seed_text

    assert seed_text([1, 2, 301, 302, 303, 304]) == "1, 2, 301..304"
    assert seed_text(list(range(1001, 1101))) == "1001..1100"
    assert seed_text([5, 7, 8, 9, 11]) == "5, 7..9, 11"
    assert seed_text([]) == "none"
