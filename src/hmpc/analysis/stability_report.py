"""The chapter 6 stability analysis as ``hmpc stability`` runs it, reproducibly.

:func:`analyse` computes the grid sizes, convergence fractions, step counts and
disagreement figures (``stability.json``), :func:`write_figures` draws figures 6.1 and
6.3-6.7 (plus the idealized-dynamics check and the dense convergence map), and
:func:`format_table` is the summary the command prints.  The numerics are in
:mod:`hmpc.analysis.stability`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hmpc.analysis import stability as st
from hmpc.analysis import stability_idealized as sti

Progress = Callable[[str], None]


@dataclass(frozen=True)
class StabilityConfig:
    """Grids and tolerances of the analysis (shapes are (n_theta, n_y)).

    Attributes
    ----------
    params : StabilityParams
    fig61 : grid of figure 6.1 over [-pi, pi] x [-3600, 3600] m.
    idealized : grid of the section 6.3 check (odd sizes put the equilibrium on it).
    idealized_resolution_deg : heading search step of the section 6.3 controller.
    idealized_increment_deg : heading increment of hmpc's real option set (5 deg, plus stop).
    options_full, options_local : grids for that option set, full range and near the
        equilibrium (``options_box``: |theta| <= deg, |y| <= m).
    local : grid of figures 6.3-6.5 over |theta| <= pi/1800, |y| <= 2 m; ``small_box``
        repeats the comparison on a box ``small_box`` times smaller.
    fig66 : starting points of figure 6.6.
    dense : starting points of the convergence test, over [-pi, pi) x [-3600, 3600] m.
    n_steps, hold, tolerance : a trajectory converges if, within ``n_steps`` controller
        steps, it has C_P <= tolerance for ``hold`` consecutive steps (0.01: |y| <= 3.2 m
        on the leg's heading, |theta| <= 3.4 deg on the leg; 50 steps: 150 s).
    invariance : grid of the sublevel-set check {C_P <= tolerance}.
    a_max, accel_step : the brute force's accelerations, -a_max to a_max in accel_step.
    """

    params: st.StabilityParams = field(default_factory=st.StabilityParams)
    fig61: tuple[int, int] = (181, 181)
    idealized: tuple[int, int] = (1441, 1441)
    idealized_resolution_deg: float = 0.1
    idealized_increment_deg: float = 5.0
    options_full: tuple[int, int] = (181, 181)
    options_local: tuple[int, int] = (201, 201)
    options_box: tuple[float, float] = (10.0, 20.0)
    local: tuple[int, int] = (201, 201)
    small_box: float = 10.0
    fig66: tuple[int, int] = (25, 25)
    dense: tuple[int, int] = (100, 101)
    n_steps: int = 300
    hold: int = 50
    tolerance: float = 0.01
    invariance: int = 301
    a_max: float = 5.0
    accel_step: float = 0.01


#: The 36 starting points of figure 6.7 (the thesis does not list them): a 6 x 6 grid.
FIG67_THETA_DEG = (-150.0, -90.0, -30.0, 30.0, 90.0, 150.0)
FIG67_Y_M = (-3000.0, -1800.0, -600.0, 600.0, 1800.0, 3000.0)

Y_RANGE = 3600.0


def _grid(n_theta: int, n_y: int, theta_max: float, y_max: float,
          endpoint: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Grid axes: theta over [-theta_max, theta_max] (or [.., theta_max)), y likewise."""
    if endpoint:
        theta = np.linspace(-theta_max, theta_max, n_theta)
    else:
        theta = np.linspace(-theta_max, theta_max, n_theta, endpoint=False)
    return theta, np.linspace(-y_max, y_max, n_y)


def _figure_6_1(cfg: StabilityConfig) -> tuple[dict[str, Any], dict[str, Any]]:
    theta, y = _grid(*cfg.fig61, np.pi, Y_RANGE)
    th, yy = np.meshgrid(theta, y)
    cost = st.cost_p(th, yy, cfg.params)
    off = (th != 0) | (yy != 0)
    summary = {
        "grid": list(cfg.fig61),
        "cost_at_equilibrium": float(cost[~off].max()),
        "min_cost_off_equilibrium": float(cost[off].min()),
        "max_cost": float(cost.max()),
        "positive_definite": bool(np.all(cost[off] > 0) and np.all(cost[~off] == 0)),
    }
    return summary, {"theta": theta, "y": y, "cost": cost}


def _idealized(cfg: StabilityConfig) -> tuple[dict[str, Any], dict[str, Any]]:
    from hmpc.world.dynamics import IdealizedDynamics

    p = cfg.params
    theta, y = _grid(*cfg.idealized, np.pi, Y_RANGE)
    dv, dv_stat = sti.idealized_delta_v(theta, y, p,
                                       resolution=np.deg2rad(cfg.idealized_resolution_deg))
    th, yy = np.meshgrid(theta, y)
    eq = (th == 0) & (yy == 0)
    model = IdealizedDynamics(cruise_speed=np.array([p.v_m]),
                              heading_increment=np.deg2rad(cfg.idealized_increment_deg))
    changes = model.heading_changes
    ft, fy = _grid(*cfg.options_full, np.pi, Y_RANGE)
    full = sti.idealized_option_delta_v(ft, fy, changes, model.allow_stop, p)
    lt, ly = _grid(*cfg.options_local, np.deg2rad(cfg.options_box[0]), cfg.options_box[1])
    local = sti.idealized_option_delta_v(lt, ly, changes, model.allow_stop, p)
    ltt, lyy = np.meshgrid(lt, ly)
    lfail = (local >= 0) & ((ltt != 0) | (lyy != 0))
    summary = {
        "grid": list(cfg.idealized),
        "dt_s": p.dt_idealized,
        "heading_resolution_deg": cfg.idealized_resolution_deg,
        "delta_v_at_equilibrium": float(dv[eq].max()),
        "max_delta_v_off_equilibrium": float(dv[~eq].max()),
        "decreases_everywhere_off_equilibrium": bool(np.all(dv[~eq] < 0)),
        "stationary_grid": len(y),
        "stationary_max_delta_v": float(dv_stat.max()),
        "option_set": {
            "heading_increment_deg": cfg.idealized_increment_deg,
            "n_options": int(len(changes) + model.allow_stop),
            "grid_full": list(cfg.options_full),
            "fraction_decreasing_full": float(np.mean(full < 0)),
            "grid_local": list(cfg.options_local),
            "box_local": {"theta_deg": cfg.options_box[0], "y_m": cfg.options_box[1]},
            "fraction_decreasing_local": float(np.mean(local < 0)),
            "no_decrease_max_abs_theta_deg":
                float(np.rad2deg(np.abs(ltt[lfail]).max())) if lfail.any() else 0.0,
            "no_decrease_max_abs_y_m": float(np.abs(lyy[lfail]).max()) if lfail.any() else 0.0,
            "stall_band_y_m": sti.idealized_stall_band(np.deg2rad(cfg.idealized_increment_deg), p),
        },
    }
    data = {"theta": theta, "y": y, "dv": dv, "dv_stationary": dv_stat,
            "opt_theta": lt, "opt_y": ly, "opt_dv": local}
    return summary, data


def _local_box(cfg: StabilityConfig, bf: st.OneStepController, shrink: float
               ) -> tuple[dict[str, Any], dict[str, Any]]:
    p = cfg.params
    theta, y = _grid(*cfg.local, np.pi / 1800 / shrink, 2.0 / shrink)
    th, yy = np.meshgrid(theta, y)
    brute = st.delta_v(th, yy, bf)
    e635 = st.equation_6_35(th, yy, p)
    e634 = st.equation_6_34(th, yy, p)
    summary = {
        "grid": list(cfg.local),
        "shrink": shrink,
        "theta_max_rad": float(theta[-1]),
        "y_max_m": float(y[-1]),
        "max_abs_delta_v_brute_force": float(np.abs(brute).max()),
        "rel_disagreement_6_35": st.relative_disagreement(e635, brute),
        "rel_disagreement_6_34": st.relative_disagreement(e634, brute),
        "rel_disagreement_6_34_vs_6_35": st.relative_disagreement(e634, e635),
        "brute_force_fraction_positive": float(np.mean(brute > 0)),
        "brute_force_max_delta_v": float(brute.max()),
    }
    return summary, {"theta": theta, "y": y, "brute": brute, "e635": e635, "e634": e634}


def _trajectory_summary(tr: st.Trajectories, cfg: StabilityConfig) -> dict[str, Any]:
    """Convergence figures of a set of trajectories (see :func:`st.convergence_steps`)."""
    steps = st.convergence_steps(tr.cost, cfg.tolerance, cfg.hold)
    ok = steps >= 0
    # The last step computed: the horizon, or the end of the hold window if stopped early.
    last = np.sum(~np.isnan(tr.cost), axis=0) - 1
    cols = np.arange(len(last))
    end_cost, end_y, end_th = (a[last, cols][ok] for a in (tr.cost, tr.y, tr.theta))
    out: dict[str, Any] = {
        "starts": int(len(steps)),
        "converged": int(ok.sum()),
        "fraction_converged": float(ok.mean()),
        "max_steps": int(steps[ok].max()) if ok.any() else None,
        "median_steps": float(np.median(steps[ok])) if ok.any() else None,
        "max_time_s": float(steps[ok].max() * cfg.params.dt_fixed_wing) if ok.any() else None,
        "single_step_fraction_decreasing": float(np.mean(tr.cost[1] < tr.cost[0])),
        "end_max_cost": float(end_cost.max()) if ok.any() else None,
        "end_max_abs_y_m": float(np.abs(end_y).max()) if ok.any() else None,
        "end_max_abs_theta_deg": float(np.rad2deg(np.abs(end_th).max())) if ok.any() else None,
    }
    if np.all(last == len(tr.cost) - 1):  # run to the horizon: did any leave again?
        out["left_after_converging"] = int(st.left_after_converging(tr.cost, steps,
                                                                    cfg.tolerance).sum())
    return out


def analyse(cfg: StabilityConfig, progress: Progress | None = None,
            step_progress: Callable[[str, int], Callable[[int], None]] | None = None
            ) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run every part of the analysis; returns (summary for stability.json, plot data).

    ``progress`` is told the name of each stage; ``step_progress(name, total)`` may
    return a per-step callback for the two long convergence runs.
    """
    from hmpc.world.dynamics import FIXED_WING_ACCELERATIONS

    say = progress or (lambda _msg: None)
    p = cfg.params
    summary: dict[str, Any] = {"parameters": {**asdict(p), "a_max": cfg.a_max,
                                              "accel_step": cfg.accel_step}}
    data: dict[str, Any] = {}
    say("figure 6.1: C_P(theta, y), equation 6.7")
    summary["figure_6_1"], data["fig61"] = _figure_6_1(cfg)
    say("section 6.3: idealized dynamics, Delta V of the chosen heading")
    summary["idealized"], data["idealized"] = _idealized(cfg)
    accel = st.brute_force_accelerations(cfg.a_max, cfg.accel_step)
    bf = st.OneStepController(st.turn_table(accel, p), p)
    eleven = st.OneStepController(st.turn_table(FIXED_WING_ACCELERATIONS, p), p)
    say("section 6.4: figures 6.3-6.5, equations 6.34/6.35 against the brute force")
    summary["local"], data["local"] = _local_box(cfg, bf, 1.0)
    summary["local_small"], _ = _local_box(cfg, bf, cfg.small_box)
    say("figure 6.6: single-step transitions")
    t6, y6 = _grid(*cfg.fig66, np.pi, Y_RANGE)
    tt, yy = (a.ravel() for a in np.meshgrid(t6, y6))
    t1, y1, c1 = bf.step(tt, yy)
    dec = c1 < st.cost_p(tt, yy, p)
    summary["figure_6_6"] = {"grid": list(cfg.fig66), "fraction_decreasing": float(dec.mean())}
    data["fig66"] = {"theta0": tt, "y0": yy, "theta1": t1, "y1": y1, "decreasing": dec}
    say("figure 6.7: 36 trajectories")
    th0, y0 = (a.ravel() for a in np.meshgrid(np.deg2rad(FIG67_THETA_DEG), FIG67_Y_M))
    tr = st.follow(th0, y0, bf.table, p, cfg.n_steps)
    summary["figure_6_7"] = {"theta0_deg": list(FIG67_THETA_DEG), "y0_m": list(FIG67_Y_M),
                             **_trajectory_summary(tr, cfg)}
    data["fig67"] = tr
    dt_, dy_ = _grid(*cfg.dense, np.pi, Y_RANGE, endpoint=False)
    dth, dyy = (a.ravel() for a in np.meshgrid(dt_, dy_))
    conv: dict[str, Any] = {"grid": list(cfg.dense), "n_steps": cfg.n_steps,
                            "hold_steps": cfg.hold, "tolerance_cost": cfg.tolerance}
    steps: dict[str, np.ndarray] = {}
    for key, label, ctl in (("brute_force", "brute force (0.01 m/s^2)", bf),
                            ("eleven_options", "11 options (section 5.1)", eleven)):
        say(f"dense convergence: {label}, {len(dth):,} starts x {cfg.n_steps} steps")
        cb = step_progress(label, cfg.n_steps) if step_progress else None
        # The brute force stops each trajectory once converged (the 11 options are cheap
        # enough to run to the horizon, which also shows whether any leaves the set again).
        stop = (cfg.tolerance, cfg.hold) if key == "brute_force" else None
        tr = st.follow(dth, dyy, ctl.table, p, cfg.n_steps, stop, cb)
        conv[key] = {"n_options": len(ctl.table.accel), **_trajectory_summary(tr, cfg)}
        frac, worst = st.sublevel_invariance(ctl.table, p, cfg.tolerance, cfg.invariance)
        conv[key]["tolerance_set_invariant_fraction"] = frac
        conv[key]["tolerance_set_max_next_cost"] = worst
        s = st.convergence_steps(tr.cost, cfg.tolerance, cfg.hold)
        steps[label] = s.reshape(len(dy_), len(dt_))
        bad = s < 0
        conv[key]["failures_theta_y"] = [[float(a), float(b)]
                                         for a, b in zip(dth[bad], dyy[bad], strict=True)]
    summary["convergence"] = conv
    data["dense"] = {"theta": dt_, "y": dy_, "steps": steps}
    return summary, data


def write_figures(out: Path, data: dict[str, Any], dt_fixed_wing: float,
                  increment_deg: float) -> list[Path]:
    """All figures of the analysis into ``out``; returns their paths."""
    from hmpc.plots import stability as sp
    from hmpc.plots.common import save_figure

    paths: list[Path] = []

    def put(key: str, fig: Any) -> None:  # saved at once: one figure in memory at a time
        paths.append(save_figure(fig, out / f"{key}.png"))

    f = data["fig61"]
    put("figure_6_1", sp.surface(f["theta"], f["y"], f["cost"],
                                 r"Figure 6.1: $C_P(\theta, y)$ (equation 6.7)", r"$C_P$"))
    i = data["idealized"]
    put("idealized_check", sp.idealized_check(
        i["theta"], i["y"], i["dv"], i["dv_stationary"], i["opt_theta"], i["opt_y"],
        i["opt_dv"], f"{increment_deg:g} deg heading options + stop"))
    loc = data["local"]
    for key, z, title in (("figure_6_3", loc["e635"], "Figure 6.3: equation 6.35"),
                          ("figure_6_4", loc["e634"], "Figure 6.4: equation 6.34"),
                          ("figure_6_5", loc["brute"],
                           "Figure 6.5: brute-force cost difference (0.01 m/s$^2$)")):
        put(key, sp.surface(loc["theta"], loc["y"], z, title, r"$\Delta V_k$",
                            theta_scale=1e3, theta_label=r"heading $\theta_k$ (mrad)"))
    s6 = data["fig66"]
    put("figure_6_6", sp.transitions(s6["theta0"], s6["y0"], s6["theta1"], s6["y1"],
                                     s6["decreasing"]))
    tr = data["fig67"]
    put("figure_6_7", sp.trajectories(tr.theta, tr.y, tr.cost))
    d = data["dense"]
    put("convergence_map", sp.convergence_map(d["theta"], d["y"], d["steps"], dt_fixed_wing))
    return paths


def format_table(s: dict[str, Any]) -> str:
    """A short human-readable summary of ``stability.json``."""
    p, i, o = s["parameters"], s["idealized"], s["idealized"]["option_set"]
    loc, small, c = s["local"], s["local_small"], s["convergence"]

    def g(v: list[int]) -> str:
        return " x ".join(str(n) for n in v)

    def conv(r: dict[str, Any]) -> str:
        return (f"{r['fraction_converged']:.2%} converge, max {r['max_steps']} steps; "
                f"then |y| <= {r['end_max_abs_y_m']:.3g} m, "
                f"|theta| <= {r['end_max_abs_theta_deg']:.2g} deg")

    rows = [
        ("C_P positive definite (fig 6.1)", g(s["figure_6_1"]["grid"]),
         f"{s['figure_6_1']['positive_definite']}, min off-eq "
         f"{s['figure_6_1']['min_cost_off_equilibrium']:.2g}"),
        ("idealized dV < 0 off eq (6.13)", g(i["grid"]),
         f"{i['decreases_everywhere_off_equilibrium']}, max {i['max_delta_v_off_equilibrium']:.2g},"
         f" {i['delta_v_at_equilibrium']:g} at eq"),
        ("idealized from stop (6.16)", str(i["stationary_grid"]),
         f"max dV {i['stationary_max_delta_v']:.4g}"),
        (f"idealized, {o['n_options']} options", g(o["grid_full"]),
         f"{o['fraction_decreasing_full']:.2%} decrease (not within "
         f"|theta| <= {o['no_decrease_max_abs_theta_deg']:.2g} deg, "
         f"|y| <= {o['no_decrease_max_abs_y_m']:.3g} m); stalls at theta = 0, "
         f"|y| < {o['stall_band_y_m']:.3g} m"),
        ("6.35 vs brute force (fig 6.3/6.5)", g(loc["grid"]),
         f"{loc['rel_disagreement_6_35']:.1%} of max|dV| (6.34: "
         f"{loc['rel_disagreement_6_34']:.1%}); box / {small['shrink']:g}: "
         f"{small['rel_disagreement_6_35']:.1%}"),
        ("fig 6.6 single steps decreasing", g(s["figure_6_6"]["grid"]),
         f"{s['figure_6_6']['fraction_decreasing']:.1%}"),
        ("fig 6.7 trajectories", "36",
         f"{s['figure_6_7']['converged']}/36 converge, max {s['figure_6_7']['max_steps']} steps"),
        (f"dense, brute force ({c['brute_force']['n_options']})", g(c["grid"]),
         conv(c["brute_force"])),
        (f"dense, {c['eleven_options']['n_options']} options", g(c["grid"]),
         conv(c["eleven_options"])),
    ]
    head = (f"k_d={p['k_d']:g} k_v={p['k_v']:g} v_M={p['v_m']:g} m/s, T={p['dt_idealized']:g} s"
            f" (idealized), {p['dt_fixed_wing']:g} s (fixed-wing); converged: C_P <= "
            f"{c['tolerance_cost']:g} for {c['hold_steps']} steps within {c['n_steps']}")
    w = max(len(r[0]) for r in rows)
    lines = [head, "", f"{'check':<{w}}  {'grid':>11}  result"]
    lines += [f"{a:<{w}}  {b:>11}  {r}" for a, b, r in rows]
    return "\n".join(lines)
