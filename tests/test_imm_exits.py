"""Where an IMM mode goes when it leaves (hmpc.tracking.imm.ImmMode.exits,
tracker.imm_models[].exit_to)."""

from __future__ import annotations

import numpy as np
import pytest

import hmpc
from hmpc.core.schema import ScenarioError
from hmpc.sim.assembly import build_tracker
from hmpc.tracking.imm import ImmMode, ImmTracker, exit_shares, mode_transition_matrix
from test_imm_modes import _fixes, drive_checking_mixing

SOJ = (3000.0, 100.0, 30.0, 3000.0)
# Quiet cv, drifting cv, manoeuvring cv, stop; the two noisy modes return to cv 0.01 or stop.
EXITS = (None, (0, 3), (0, 3), None)


def _modes(exits: tuple[tuple[int, ...] | None, ...] = EXITS) -> tuple[ImmMode, ...]:
    kinds = (("cv", 0.01), ("cv", 0.1), ("cv", 1.0), ("stop", 0.03))
    return tuple(ImmMode(k, s, sojourn_s=so, exits=ex)
                 for (k, s), so, ex in zip(kinds, SOJ, exits, strict=True))


def test_exit_matrix_entries() -> None:
    dt = 1.25
    pij = mode_transition_matrix(dt, SOJ, exit_shares(_modes()))
    leave = 1.0 - np.exp(-dt / np.array(SOJ))
    np.testing.assert_allclose(np.diag(pij), 1.0 - leave, rtol=1e-15)
    np.testing.assert_allclose(pij.sum(axis=1), 1.0, rtol=1e-15)
    # Mode 0 and 3 leave to the three others equally; modes 1 and 2 only to 0 and 3.
    np.testing.assert_allclose(pij[0, 1:], leave[0] / 3, rtol=1e-15)
    np.testing.assert_allclose(pij[3, :3], leave[3] / 3, rtol=1e-15)
    for i in (1, 2):
        assert pij[i, 0] == pij[i, 3] == pytest.approx(leave[i] / 2, rel=1e-15)
        assert pij[i, 3 - i] == 0.0


def test_stationary_distribution_closed_form() -> None:
    """Quiet mode 0 leaves equally to 1 and 2, which return to 0 only: balance of the flows
    gives pi_i = pi_0 l_0 / (2 l_i) (l_i = 1 - exp(-T / tau_i)); the chain's left
    eigenvector of eigenvalue 1 must equal it."""
    dt, soj = 2.0, (2000.0, 60.0, 25.0)
    modes = (ImmMode("cv", 0.01, sojourn_s=soj[0]), ImmMode("cv", 0.3, sojourn_s=soj[1],
                                                              exits=(0,)),
             ImmMode("cv", 1.0, sojourn_s=soj[2], exits=(0,)))
    pij = mode_transition_matrix(dt, soj, exit_shares(modes))
    w, v = np.linalg.eig(pij.T)
    pi = np.real(v[:, np.argmin(abs(w - 1))])
    pi /= pi.sum()
    leave = 1.0 - np.exp(-dt / np.array(soj))
    expect = np.array([1.0, leave[0] / (2 * leave[1]), leave[0] / (2 * leave[2])])
    np.testing.assert_allclose(pi, expect / expect.sum(), rtol=1e-12)


def test_all_other_modes_is_the_default_bit_for_bit() -> None:
    np.testing.assert_array_equal(
        mode_transition_matrix(1.7, SOJ, exit_shares(_modes((None,) * 4))),
        mode_transition_matrix(1.7, SOJ))
    every = tuple(tuple(j for j in range(4) if j != i) for i in range(4))
    default = ImmTracker((), 300.0, 10.0, 60.0, modes=_modes((None,) * 4))
    spelt = ImmTracker((), 300.0, 10.0, 60.0, modes=_modes(every))
    assert default._exits is None
    assert spelt._exits is not None
    for imm in (default, spelt):
        for j, (t, z, r) in enumerate(_fixes(5)):
            (imm.initiate if j == 0 else imm.update)(1, t, z, r)
    np.testing.assert_array_equal(default.tracks[1].x, spelt.tracks[1].x)
    np.testing.assert_array_equal(default.tracks[1].P, spelt.tracks[1].P)
    np.testing.assert_array_equal(default.tracks[1].mu, spelt.tracks[1].mu)


def test_exit_modes_keep_covariances_positive_definite() -> None:
    imm = ImmTracker((), 300.0, 10.0, 60.0, modes=_modes())
    assert imm._exits is not None
    drive_checking_mixing(imm)


def test_exits_name_other_modes() -> None:
    with pytest.raises(ValueError, match="exits"):
        ImmMode("cv", 0.1, exits=())
    with pytest.raises(ValueError, match="exits"):
        ImmMode("cv", 0.1, exits=(1, 1))
    with pytest.raises(ValueError, match="mode 1: exits"):
        exit_shares((ImmMode("cv", 0.01), ImmMode("cv", 1.0, exits=(1,))))
    with pytest.raises(ValueError, match="mode 1: exits"):
        exit_shares((ImmMode("cv", 0.01), ImmMode("cv", 1.0, exits=(2,))))


def test_scenario_exit_to() -> None:
    scn = hmpc.load_scenario("thesis-4.6.1")
    models = [{"kind": "cv", "accel_sigma": 0.01},
              {"kind": "cv", "accel_sigma": 1.0, "sojourn_s": 30.0, "exit_to": [0]}]
    s2 = scn.with_overrides(**{"tracker.model": "imm", "tracker.imm_models": models})
    dumped = s2.model_dump(mode="json")["tracker"]["imm_models"]
    assert "exit_to" not in dumped[0] and dumped[1]["exit_to"] == [0]
    trk = build_tracker(s2)
    assert isinstance(trk, ImmTracker)
    np.testing.assert_array_equal(trk._exits, [[0.0, 1.0], [1.0, 0.0]])  # 0/1: may move to
    assert trk._sojourns == (20000.0, 30.0)
    for bad in ([1], [2], [0, 0]):
        models[1]["exit_to"] = bad
        with pytest.raises(ScenarioError, match=r"imm_models\[1\]\.exit_to"):
            scn.with_overrides(**{"tracker.model": "imm", "tracker.imm_models": models})
    models[1]["exit_to"] = []
    with pytest.raises(ScenarioError, match=r"exit_to"):
        scn.with_overrides(**{"tracker.model": "imm", "tracker.imm_models": models})
