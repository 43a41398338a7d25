"""The manned aircraft's active radar (issue 33; not in the thesis).

An active radar measures range and bearing: ``z = p + w``, ``w ~ N(0, R)`` with

    R = Rot(theta) diag(sigma_r^2, r^2 sigma_theta^2) Rot(theta)^T ,

the ES sensor's form (section 4.3) with a constant range sigma (tens of metres, from the
pulse's timing) instead of one proportional to range.  It measures a track within
``max_range`` when it looks; the aircraft chooses its revisit (adaptive revisit: it looks
again once the track's predicted 95 % semi-major axis exceeds ``revisit_threshold``, and
not sooner than ``min_revisit`` after its last look), so it radiates only when the track
needs it.

SI units: m, rad, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray
from hmpc.core.linalg import cholesky, matmul

__all__ = ["ActiveRadar"]


@dataclass(frozen=True)
class ActiveRadar:
    """Active radar parameters (SI).

    Attributes
    ----------
    range_sigma : float, m
    bearing_sigma : float, rad
    max_range : float, m
    min_revisit : float, s
        Shortest time between looks at one track.
    revisit_threshold : float, m
        Look again once the track's predicted 95 % semi-major axis exceeds this.
    """

    range_sigma: float
    bearing_sigma: float
    max_range: float
    min_revisit: float
    revisit_threshold: float

    def __post_init__(self) -> None:
        for name in ("range_sigma", "bearing_sigma", "max_range", "min_revisit",
                     "revisit_threshold"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ActiveRadar.{name} must be finite and > 0, got {v}")

    def covariance(self, delta: ArrayLike) -> FloatArray:
        """R (..., 2, 2), m^2, at ``delta`` (target minus radar, (..., 2), m)."""
        d = np.asarray(delta, dtype=float)
        r = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1.0)
        c, s = d[..., 0] / r, d[..., 1] / r
        vr, vt = self.range_sigma**2, (r * self.bearing_sigma) ** 2
        out = np.empty(d.shape[:-1] + (2, 2))
        out[..., 0, 0] = vr * c * c + vt * s * s
        out[..., 1, 1] = vr * s * s + vt * c * c
        out[..., 0, 1] = out[..., 1, 0] = (vr - vt) * c * s
        return out

    def information(self, delta: ArrayLike) -> FloatArray:
        """R^-1 (..., 2, 2), 1/m^2, zero beyond ``max_range``."""
        d = np.asarray(delta, dtype=float)
        r = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1.0)
        c, s = d[..., 0] / r, d[..., 1] / r
        live = r <= self.max_range
        ir = np.where(live, 1.0 / self.range_sigma**2, 0.0)
        it = np.where(live, 1.0 / (r * self.bearing_sigma) ** 2, 0.0)
        out = np.empty(d.shape[:-1] + (2, 2))
        out[..., 0, 0] = ir * c * c + it * s * s
        out[..., 1, 1] = ir * s * s + it * c * c
        out[..., 0, 1] = out[..., 1, 0] = (ir - it) * c * s
        return out

    def measure(self, rng: np.random.Generator, radar_pos: FloatArray,
                target: FloatArray) -> tuple[FloatArray, FloatArray]:
        """One fix of the true ``target`` (2,) from ``radar_pos`` (2,), m: ``z`` (2,), m,
        drawn from R at the true geometry, and R at the measured one (what a tracker knows).
        """
        t = np.asarray(target, dtype=float)
        p = np.asarray(radar_pos, dtype=float)
        w = matmul(cholesky(self.covariance(t - p)), rng.standard_normal(2))
        z = t + w
        return z, self.covariance(z - p)
