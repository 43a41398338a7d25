"""Chapter 6 stability analysis: the facts the thesis states, checked numerically.

Grids here are coarser than those of ``hmpc stability``; the functions are the same.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from hmpc.analysis import stability as st
from hmpc.analysis import stability_idealized as sti
from hmpc.analysis import stability_report as cmd
from hmpc.app.cli import main
from hmpc.core.angles import wrap_angle
from hmpc.world.dynamics import (
    FIXED_WING_ACCELERATIONS,
    IdealizedDynamics,
    UavState,
    coordinated_turn,
)

P = st.StabilityParams()
KD, KV, VM = P.k_d, P.k_v, P.v_m


@pytest.fixture(scope="module")
def brute() -> st.OneStepController:
    return st.OneStepController(st.turn_table(st.brute_force_accelerations(), P), P)


@pytest.fixture(scope="module")
def eleven() -> st.OneStepController:
    return st.OneStepController(st.turn_table(FIXED_WING_ACCELERATIONS, P), P)


# ------------------------------------------------------------------ C_P (equation 6.7)


def test_cost_p_is_equation_6_7_and_positive_definite() -> None:
    th, yy = np.meshgrid(np.linspace(-np.pi, np.pi, 181), np.linspace(-3600, 3600, 181))
    cost = st.cost_p(th, yy, P)
    np.testing.assert_allclose(cost, KD * yy**2 + KV * VM**2 * (1 - np.cos(th)) ** 2,
                               rtol=1e-12, atol=1e-12)
    off = (th != 0) | (yy != 0)
    assert np.all(cost[off] > 0) and np.all(cost[~off] == 0)
    # Tiny offsets are still positive (no cancellation inside path_cost).
    assert st.cost_p(1e-6, 0.0, P) > 0 and st.cost_p(0.0, 1e-6, P) > 0
    # Stationary (equation 6.15): k_d y^2 + k_v v_M^2.
    np.testing.assert_allclose(st.cost_p(0.3, 100.0, P, speed=0.0), KD * 1e4 + KV * VM**2)


def test_params_are_validated() -> None:
    with pytest.raises(ValueError, match="k_d must be positive"):
        st.StabilityParams(k_d=0.0)


# ------------------------------------------------------------ section 6.3 (idealized)


def test_equation_6_8_is_the_idealized_dynamics_model() -> None:
    rng = np.random.default_rng(0)
    heading, y = rng.uniform(-np.pi, np.pi, 50), rng.uniform(-3600, 3600, 50)
    model = IdealizedDynamics(cruise_speed=np.full(50, VM), heading_increment=np.deg2rad(5))
    state = UavState(pos=np.stack([np.zeros(50), y], -1), heading=heading,
                     speed=np.full(50, VM))
    y1, vel = sti.idealized_transition(y, heading, VM, P.dt_idealized)
    after = model.advance(state, P.dt_idealized)
    np.testing.assert_allclose(y1, after.pos[:, 1], atol=1e-9)
    np.testing.assert_allclose(vel, state.vel, atol=1e-12)


def test_idealized_choice_decreases_cp_everywhere_off_equilibrium() -> None:
    """Section 6.3's proof on a grid: Delta V < 0 off (0, 0), = 0 at it (odd grid sizes put
    the equilibrium and both axes on it; the extra values probe tiny offsets)."""
    tiny = [1e-3, 1e-2, 0.1]
    theta = np.unique(np.r_[np.linspace(-np.pi, np.pi, 181), tiny, np.negative(tiny)])
    y = np.unique(np.r_[np.linspace(-3600, 3600, 181), tiny, np.negative(tiny)])
    dv, dv_stop = sti.idealized_delta_v(theta, y, P)
    th, yy = np.meshgrid(theta, y)
    eq = (th == 0) & (yy == 0)
    assert dv[eq].item() == 0.0
    assert np.all(dv[~eq] < 0)
    # theta_{k+1} = 0 alone gives -k_v v_M^2 (1 - cos theta_k)^2 (section 6.3); the choice
    # can only do better.
    assert np.all(dv <= -KV * VM**2 * (1 - np.cos(th)) ** 2 + 1e-9)
    # From a stopped UAV (equation 6.16), theta_{k+1} = 0 gives -k_v v_M^2.
    assert np.all(dv_stop <= -KV * VM**2 + 1e-9)


def test_idealized_delta_v_is_equations_6_13_and_6_16() -> None:
    y = np.linspace(-3600, 3600, 97)
    choice = sti.idealized_best_control(y, P)
    assert not choice.stop.any()
    theta_k = np.linspace(-3, 3, 97)
    dv = choice.cost_next - st.cost_p(theta_k, y, P)
    np.testing.assert_allclose(dv, sti.equation_6_13(theta_k, choice.heading, y, P),
                               rtol=1e-9, atol=1e-9)
    dv_stop = choice.cost_next - st.cost_p(0.0, y, P, speed=0.0)
    np.testing.assert_allclose(dv_stop, sti.equation_6_16(choice.heading, y, P), rtol=1e-9)


def test_idealized_refinement_finds_the_minimum() -> None:
    """The chosen heading is a stationary point of equation 6.13 (equation 6.14 = 0)."""
    y = np.array([-3000.0, -50.0, -0.5, 0.5, 50.0, 3000.0])
    h = sti.idealized_best_control(y, P).heading
    for step in (-1e-4, 1e-4):
        assert np.all(sti.equation_6_13(0.0, h + step, y, P)
                      > sti.equation_6_13(0.0, h, y, P))


def test_five_degree_options_stall_near_the_path() -> None:
    """With hmpc's real option set (5 deg increments + stop), flying parallel to the leg
    (theta = 0) at |y| < y* is a fixed point: keeping the heading gives Delta V = 0 and every
    other option increases C_P, y* = (k_d (vT s)^2 + k_v v^2 (1 - c)^2) / (2 k_d v T s)."""
    model = IdealizedDynamics(cruise_speed=np.array([VM]), heading_increment=np.deg2rad(5))
    s, c, vt = np.sin(np.deg2rad(5)), np.cos(np.deg2rad(5)), VM * P.dt_idealized
    y_star = (KD * (vt * s) ** 2 + KV * VM**2 * (1 - c) ** 2) / (2 * KD * vt * s)
    assert sti.idealized_stall_band(np.deg2rad(5), P) == pytest.approx(y_star, rel=1e-12)
    assert 6.8 < y_star < 6.9
    y = np.array([0.99 * y_star, 1.01 * y_star])
    dv = sti.idealized_option_delta_v(np.array([0.0]), y, model.heading_changes, True, P)
    assert dv[0, 0] == 0.0 and dv[1, 0] < 0
    far = sti.idealized_option_delta_v(np.linspace(-np.pi, np.pi, 73),
                                      np.linspace(-3600, 3600, 73), model.heading_changes,
                                      True, P)
    assert np.mean(far < 0) > 0.999


# -------------------------------------------------------- section 6.4 (fixed-wing)


def test_turn_table_step_is_equation_5_1(brute: st.OneStepController) -> None:
    rng = np.random.default_rng(1)
    th, y = rng.uniform(-np.pi, np.pi, 200), rng.uniform(-3600, 3600, 200)
    a = rng.choice(brute.table.accel, 200)
    t1, y1, c1 = st.fixed_wing_step(th, y, a, P)
    pos = np.stack([np.zeros(200), y], -1)
    vel = VM * np.stack([np.cos(th), np.sin(th)], -1)
    p1, v1 = coordinated_turn(pos, vel, a, 3.0)
    np.testing.assert_allclose(y1, p1[:, 1], atol=1e-9)
    np.testing.assert_allclose(np.cos(t1), v1[:, 0] / VM, atol=1e-12)
    np.testing.assert_allclose(c1, st.cost_p(t1, y1, P), rtol=1e-12)
    # Heading change a T / v (equation 5.2), speed unchanged.
    np.testing.assert_allclose(wrap_angle(t1 - th - a * 3.0 / VM), 0, atol=1e-12)


def _states(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    th = np.r_[rng.uniform(-np.pi, np.pi, 1500), rng.normal(0, 1e-3, 500), 0.0, -np.pi, 0.0]
    y = np.r_[rng.uniform(-3600, 3600, 1500), rng.normal(0, 0.5, 500), 0.0, 0.0, 2.0]
    return th, y


@pytest.mark.slow
def test_separable_scores_are_path_cost(brute: st.OneStepController) -> None:
    """The scores' rounding error stays far below the 1e-9 tie tolerance."""
    th, y = _states(np.random.default_rng(2))
    scores = st._separable_scores(th, y, st._score_matrix(brute.table, P))
    exact = st.option_costs(th, y, brute.table.accel, P)
    const = (KD * y**2 + KV * VM**2)[:, None]
    assert np.max(np.abs(scores + const - exact)) < 1e-10


@pytest.mark.parametrize("which", [pytest.param("brute", marks=pytest.mark.slow), "eleven"])
def test_controller_choice_is_argmin_of_path_cost(which: str, request: pytest.FixtureRequest
                                                  ) -> None:
    ctl: st.OneStepController = request.getfixturevalue(which)
    th, y = _states(np.random.default_rng(3))
    j = ctl.choose(th, y)
    exact = st.option_costs(th, y, ctl.table.accel, P)
    np.testing.assert_array_equal(exact[np.arange(len(j)), j], exact.min(axis=1))


def test_brute_force_has_1001_options() -> None:
    a = st.brute_force_accelerations()
    assert len(a) == 1001 and a[0] == -5.0 and a[-1] == 5.0 and a[500] == 0.0
    np.testing.assert_allclose(np.diff(a), 0.01)


def _local(brute: st.OneStepController, shrink: float, n: int = 41
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    th, yy = np.meshgrid(np.linspace(-np.pi / 1800 / shrink, np.pi / 1800 / shrink, n),
                         np.linspace(-2 / shrink, 2 / shrink, n))
    return th, yy, st.delta_v(th, yy, brute), st.equation_6_35(th, yy, P)


def test_equation_6_35_agrees_with_brute_force_near_equilibrium(
    brute: st.OneStepController,
) -> None:
    """Measured on 201 x 201 grids by ``hmpc stability``: 37.4 % of max |Delta V| over the
    thesis's box (|theta| <= pi/1800, |y| <= 2 m) and 2.1 % over a box 10 times smaller; the
    tolerances below allow for the coarser grid here."""
    th, yy, bf, e635 = _local(brute, 1.0)
    rel = st.relative_disagreement(e635, bf)
    assert 0.30 < rel < 0.40
    assert st.relative_disagreement(st.equation_6_34(th, yy, P), e635) < 1e-3
    _, _, bf_s, e635_s = _local(brute, 10.0)
    assert st.relative_disagreement(e635_s, bf_s) < 0.03
    # 6.35 is a decrease wherever y != 0, like the brute force (up to the 0.01 m/s^2
    # quantization, whose ΔV increases stay below 1e-6).
    assert np.all(e635[yy != 0] < 0)
    assert bf.max() < 1e-6 and np.all(bf[np.abs(yy) >= 0.5] < 0)


def test_why_6_35_overstates_the_decrease(brute: st.OneStepController) -> None:
    """The linearized turn (6.27) keeps xdot at v_M, so it drops the heading cost the turn
    itself costs, k_v v_M^2 (omega T)^4 / 4.  At theta = 0 equation 6.35 is -k_d y^2; with
    that quartic restored the minimum over phi = omega T matches the brute force."""
    y = np.array([0.5, 1.0, 2.0])
    bf = st.delta_v(np.zeros(3), y, brute)
    np.testing.assert_allclose(st.equation_6_35(np.zeros(3), y, P), -KD * y**2)
    phi = np.linspace(-0.1, 0.1, 200_001)[:, None]
    t = P.dt_fixed_wing
    quartic = (KD * (y + VM * t * phi / 2) ** 2 + KV * VM**2 * phi**4 / 4).min(axis=0)
    np.testing.assert_allclose(bf, quartic - KD * y**2, rtol=0.02)
    # The brute force achieves 96 %, 88 % and 74 % of 6.35's decrease at y = 0.5, 1, 2 m.
    ratio = bf / (-KD * y**2)
    assert np.all(np.diff(ratio) < 0) and ratio[0] > 0.9 and ratio[-1] < 0.8


def test_36_trajectories_of_figure_6_7_converge(brute: st.OneStepController) -> None:
    th0, y0 = (a.ravel() for a in np.meshgrid(np.deg2rad(cmd.FIG67_THETA_DEG), cmd.FIG67_Y_M))
    tr = st.follow(th0, y0, brute.table, P, 300)
    steps = st.convergence_steps(tr.cost, 0.01, 50)
    assert len(steps) == 36 and np.all(steps >= 0) and steps.max() <= 200
    assert not st.left_after_converging(tr.cost, steps, 0.01).any()
    # The thesis: some steps increase C_P, yet every trajectory ends at the equilibrium.
    assert np.any(np.diff(tr.cost, axis=0) > 0)
    assert np.all(tr.cost[-1] < 1e-5) and np.all(np.abs(tr.y[-1]) < 0.05)


def test_dense_convergence_both_option_sets(brute: st.OneStepController,
                                            eleven: st.OneStepController) -> None:
    th0, y0 = (a.ravel() for a in np.meshgrid(np.linspace(-np.pi, np.pi, 12, endpoint=False),
                                              np.linspace(-3600, 3600, 13)))
    full = st.follow(th0, y0, eleven.table, P, 300)
    s11 = st.convergence_steps(full.cost, 0.01, 50)
    assert np.all(s11 >= 0) and not st.left_after_converging(full.cost, s11, 0.01).any()
    # The 11 options cannot settle exactly (the smallest turn is 1.8 deg a step): the
    # ultimate bound measured on the 100 x 101 grid is C_P <= 1.8e-3, |y| <= 1.4 m.
    assert full.cost[-50:].max() < 2.5e-3
    stopped = st.follow(th0, y0, brute.table, P, 300, stop=(0.01, 50))
    sbf = st.convergence_steps(stopped.cost, 0.01, 50)
    assert np.all(sbf >= 0) and sbf.max() <= 200


def test_tolerance_set_invariance(brute: st.OneStepController,
                                  eleven: st.OneStepController) -> None:
    frac_bf, worst_bf = st.sublevel_invariance(brute.table, P, 0.01, 61)
    frac_11, worst_11 = st.sublevel_invariance(eleven.table, P, 0.01, 61)
    assert frac_bf == 1.0 and worst_bf <= 0.01
    assert frac_11 < 1.0 and worst_11 > 0.01


# -------------------------------------------------------------- trajectory helpers


def test_convergence_steps_semantics() -> None:
    c = np.array([[5, 5, 0, 5], [5, 0, 0, 0], [0, 0, 5, 0], [0, 0, 0, 0], [np.nan, 0, 0, 0]],
                 dtype=float)
    # Windows of 2 steps inside (<= 1): column 0 from step 2; column 1 from 1; column 2 from
    # 0; column 3 from 1.
    np.testing.assert_array_equal(st.convergence_steps(c, 1.0, 2), [2, 1, 0, 1])
    np.testing.assert_array_equal(st.convergence_steps(c, 1.0, 5), [-1, -1, -1, -1])
    np.testing.assert_array_equal(st.convergence_steps(c, 1.0, 4), [-1, 1, -1, 1])
    left = st.left_after_converging(c, st.convergence_steps(c, 1.0, 2), 1.0)
    np.testing.assert_array_equal(left, [False, False, True, False])


def test_follow_with_stop_matches_full_run(brute: st.OneStepController) -> None:
    th0, y0 = np.array([0.5, -2.0, 3.0]), np.array([300.0, -1000.0, 50.0])
    full = st.follow(th0, y0, brute.table, P, 200)
    part = st.follow(th0, y0, brute.table, P, 200, stop=(0.01, 20))
    ran = ~np.isnan(part.cost)
    np.testing.assert_array_equal(part.cost[ran], full.cost[ran])
    steps = st.convergence_steps(part.cost, 0.01, 20)
    np.testing.assert_array_equal(steps, st.convergence_steps(full.cost, 0.01, 20))
    np.testing.assert_array_equal(ran.sum(axis=0), steps + 20)


# -------------------------------------------------------------------- command


SMALL = dataclasses.replace(
    cmd.StabilityConfig(), fig61=(31, 31), idealized=(61, 61), options_full=(31, 31),
    options_local=(41, 41), local=(31, 31), fig66=(9, 9), dense=(10, 11), invariance=41,
)


@pytest.mark.slow
def test_command_writes_json_and_figures(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(cmd, "StabilityConfig", lambda: SMALL)
    out = tmp_path / "st"
    assert main(["stability", "--out", str(out)]) == 0
    s = json.loads((out / "stability.json").read_text())
    assert s["parameters"]["k_d"] == 0.001 and s["parameters"]["dt_fixed_wing"] == 3.0
    assert s["figure_6_1"]["positive_definite"]
    assert s["idealized"]["decreases_everywhere_off_equilibrium"]
    assert s["idealized"]["delta_v_at_equilibrium"] == 0.0
    assert s["figure_6_7"]["converged"] == 36
    conv = s["convergence"]
    assert conv["grid"] == [10, 11]
    for key in ("brute_force", "eleven_options"):
        assert conv[key]["fraction_converged"] == 1.0 and conv[key]["failures_theta_y"] == []
    for name in ("figure_6_1", "figure_6_3", "figure_6_4", "figure_6_5", "figure_6_6",
                 "figure_6_7", "idealized_check", "convergence_map"):
        assert (out / f"{name}.png").stat().st_size > 10_000, name
    table = capsys.readouterr().out
    assert "fig 6.7 trajectories" in table and "36/36 converge" in table
