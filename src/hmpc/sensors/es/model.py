"""ES (electronic support) measurement model of thesis section 4.3.

An ES sensor measures the bearing of an emitter accurately and its range coarsely (from
received power).  Converted to Cartesian coordinates the measurement is
``z = p_emitter + w`` with ``w ~ N(0, R)`` and

    R = Rot(theta) diag(sigma_r^2, r^2 sigma_theta^2) Rot(theta)^T ,

the covariance of section 4.3.  (The thesis prints the off-diagonal as
``0.5 (sigma_r^2 - sigma_theta^2) sin 2 theta``; dimensional consistency and the diagonal
terms require ``r^2 sigma_theta^2`` there, which is what is implemented.)

As in the thesis, the simulated "actual" measurements follow this linear-Gaussian model
(section 4.3: "the 'actual' measurements that are simulated also follow this model"); the
reported bearing and range are those of ``z`` seen from the UAV.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hmpc.core.angles import wrap_angle
from hmpc.core.arrays import FloatArray
from hmpc.core.linalg import cholesky, matmul
from hmpc.core.measurement import Measurement

if TYPE_CHECKING:
    from hmpc.core.components import MeasurementModel



@dataclass(frozen=True)
class SensorModel:
    """ES sensor parameters in SI units.

    Attributes
    ----------
    detection_range : float, m
    bearing_sigma : float, rad
        1-sigma bearing error (thesis: 5 deg).
    range_sigma_frac : float
        1-sigma range error as a fraction of range.
    """

    detection_range: float
    bearing_sigma: float
    range_sigma_frac: float

    def covariance(self, delta: FloatArray) -> FloatArray:
        """R (..., 2, 2), m^2, at the geometry ``delta`` = emitter - sensor (..., 2), m."""
        return measurement_covariance(delta, self.bearing_sigma, self.range_sigma_frac)

    def information(self, delta: FloatArray) -> FloatArray:
        """Fisher information R^-1 (..., 2, 2), 1/m^2, at the geometry ``delta`` (..., 2), m.

        The controller's C_E adds it to the prior information of each target.
        """
        return information_matrix(delta, self.bearing_sigma, self.range_sigma_frac)

    def expected_covariance(self, delta: FloatArray, p_pos: FloatArray) -> FloatArray:
        """R's expectation (2, 2), m^2, over a position ``delta`` + e, e ~ N(0, p_pos)
        (m, m^2): R = r^2 M(theta), and E[r^2] = |delta|^2 + tr p_pos, so R(delta) times
        (1 + tr p_pos / |delta|^2) (the bearing's spread neglected).  The fix covariance of
        ``tracker.fix_covariance = "expected"`` (issue 31).
        """
        d = np.asarray(delta, dtype=float)
        r2 = max(float(d[0] * d[0] + d[1] * d[1]), 1.0)
        return self.covariance(d) * (1.0 + float(p_pos[0, 0] + p_pos[1, 1]) / r2)

    def fisher_information(self, delta: FloatArray) -> FloatArray:
        """The exact Gaussian Fisher information (..., 2, 2), 1/m^2, of one fix about the
        emitter's position, at the geometry ``delta`` (..., 2), m
        (:func:`fisher_information`): :meth:`information` plus the Slepian-Bangs term of
        R's dependence on the position.  The PCRLB's (issue 31); the controller's C_E keeps
        :meth:`information`, the thesis's R^-1.
        """
        return fisher_information(delta, self.bearing_sigma, self.range_sigma_frac)

    @property
    def closed_form(self) -> bool:
        """Whether :meth:`information` is this class's closed form (not a subclass's own):
        :class:`hmpc.core.components.ClosedFormInformation`.
        """
        return type(self).information is SensorModel.information

    def information_entries(self, dx: FloatArray, dy: FloatArray,
                            out: tuple[FloatArray, FloatArray, FloatArray] | None = None
                            ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:meth:`information`'s entries ``(xx, yy, xy)``, 1/m^2, at offsets ``(dx, dy)``, m
        (:func:`information_components`, the same arithmetic).
        """
        return information_components(dx, dy, self.bearing_sigma, self.range_sigma_frac,
                                      out=out)

    def measure(self, t: float, uav: int, emitter: int, uav_pos: FloatArray,
                emitter_pos: FloatArray, rng: np.random.Generator) -> Measurement:
        """One simulated detection (:func:`measure`); ``uav`` and ``emitter`` are ids."""
        return measure(t, uav, emitter, uav_pos, emitter_pos, self, rng)


def require_positive(params: object, *names: str) -> None:
    """Raise ValueError unless every attribute ``names`` of ``params`` is finite and > 0
    (the parameter checks of the sensor models and their trackers).
    """
    for name in names:
        v = getattr(params, name)
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be > 0, got {v}")


def fisher_information(delta: FloatArray, bearing_sigma: float, range_sigma_frac: float,
                       min_range: float = 1.0) -> FloatArray:
    """Fisher information (..., 2, 2), 1/m^2, of a fix z ~ N(x, R(x)) about the emitter
    position x, at the geometry ``delta`` = x - sensor (..., 2), m (not in the thesis;
    issue 31).

    The Gaussian (Slepian-Bangs) information is ``J = H^T R^-1 H + 1/2 tr(R^-1 dR/dx_i
    R^-1 dR/dx_j)``, H = I.  With ``R = r^2 Rot(theta) diag(a, b) Rot(theta)^T``, a =
    range_sigma_frac^2 and b = bearing_sigma^2 (:func:`measurement_covariance`), moving x
    along the line of sight scales R (R^-1 dR/dr = 2/r I) and moving it across turns R
    (R^-1 dR/ds = (1/r) Rot [[0, (a-b)/a], [(a-b)/b, 0]] Rot^T), so the second term is
    ``4/r^2`` along the line of sight, ``(a - b)^2 / (a b r^2)`` across it, and 0 between.
    The mean term alone (:func:`information_matrix`) is what the thesis's filter uses; it
    overstates the bound by 2-3 % on the built-ins (issue 31).  ``min_range`` as
    :func:`measurement_covariance`.
    """
    d = np.asarray(delta, dtype=float)
    r = np.maximum(np.hypot(d[..., 0], d[..., 1]), min_range)
    c = np.where((d[..., 0] == 0) & (d[..., 1] == 0), 1.0, d[..., 0] / r)
    s = d[..., 1] / r
    a, b = range_sigma_frac**2, bearing_sigma**2
    along = 1.0 / (a * r * r) + 4.0 / (r * r)  # R^-1's 1/(a r^2), plus 4/r^2
    across = 1.0 / (b * r * r) + (a - b) ** 2 / (a * b * r * r)
    out = np.empty(d.shape[:-1] + (2, 2))
    out[..., 0, 0] = along * c * c + across * s * s
    out[..., 1, 1] = along * s * s + across * c * c
    out[..., 0, 1] = out[..., 1, 0] = (along - across) * c * s
    return out


def measurement_covariance(
    delta: FloatArray, bearing_sigma: float, range_sigma_frac: float, min_range: float = 1.0
) -> FloatArray:
    """Cartesian covariance R (m^2) of an ES measurement, thesis section 4.3.

    Parameters
    ----------
    delta : (..., 2) float array, m
        Emitter position minus sensor position (gives range r and bearing theta).
    bearing_sigma : float
        1-sigma bearing error, rad.
    range_sigma_frac : float
        sigma_r = range_sigma_frac * r.
    min_range : float, m
        Range floor, keeps R positive definite when the two points coincide (then the
        bearing is taken as 0, atan2's convention, so R = diag(var_r, var_t) at the floor).

    Returns
    -------
    (..., 2, 2) float array, m^2
    """
    d = np.asarray(delta, dtype=float)
    if d.shape == (2,):
        # one geometry (every detection, up to three times): the operations numpy performs
        # on its 0-d scalars here (``** 2`` is C pow, as numpy's scalar power), on Python
        # floats: the same bits without the array overhead
        dx, dy = float(d[0]), float(d[1])
        r1 = max(float(np.hypot(dx, dy)), min_range)
        c1, s1 = (dx / r1, dy / r1) if dx or dy else (1.0, 0.0)
        vr, vt = (range_sigma_frac * r1) ** 2, (r1 * bearing_sigma) ** 2
        xy = (vr - vt) * c1 * s1
        return np.array([[vr * c1 * c1 + vt * s1 * s1, xy], [xy, vr * s1 * s1 + vt * c1 * c1]])
    r = np.maximum(np.hypot(d[..., 0], d[..., 1]), min_range)
    c = d[..., 0] / r
    s = d[..., 1] / r
    zero = (d[..., 0] == 0) & (d[..., 1] == 0)
    if zero.any():  # coincident points: bearing 0
        c = np.where(zero, 1.0, c)
    var_r = (range_sigma_frac * r) ** 2
    var_t = (r * bearing_sigma) ** 2
    out = np.empty(d.shape[:-1] + (2, 2))
    out[..., 0, 0] = var_r * c * c + var_t * s * s
    out[..., 1, 1] = var_r * s * s + var_t * c * c
    out[..., 0, 1] = out[..., 1, 0] = (var_r - var_t) * c * s
    return out


def information_matrix(
    delta: FloatArray, bearing_sigma: float, range_sigma_frac: float, min_range: float = 1.0
) -> FloatArray:
    """R^-1 (1/m^2) of :func:`measurement_covariance`, computed in closed form."""
    d = np.asarray(delta, dtype=float)
    out = np.empty(d.shape[:-1] + (2, 2))
    information_components(d[..., 0], d[..., 1], bearing_sigma, range_sigma_frac, min_range,
                           out=(out[..., 0, 0], out[..., 1, 1], out[..., 0, 1]))
    out[..., 1, 0] = out[..., 0, 1]
    return out


def information_components(
    dx: FloatArray, dy: FloatArray, bearing_sigma: float, range_sigma_frac: float,
    min_range: float = 1.0, out: tuple[FloatArray, FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The entries ``(xx, yy, xy)`` of :func:`information_matrix` (1/m^2), same arithmetic.

    Parameters
    ----------
    dx, dy : (...) float arrays, m
        Components of emitter minus sensor position.
    bearing_sigma, range_sigma_frac, min_range
        As in :func:`measurement_covariance`.
    out : three (...) float arrays, optional
        Where to write ``xx``, ``yy`` and ``xy`` (e.g. strided views of a larger array).
    """
    r = np.maximum(np.hypot(dx, dy), min_range)
    c = dx / r
    s = dy / r
    zero = (dx == 0) & (dy == 0)
    if np.any(zero):  # coincident points: bearing 0, as measurement_covariance
        c = np.where(zero, 1.0, c)
    inv_r = 1.0 / (range_sigma_frac * r) ** 2
    inv_t = 1.0 / (r * bearing_sigma) ** 2
    if out is None:
        out = (np.empty(r.shape), np.empty(r.shape), np.empty(r.shape))
    xx, yy, xy = out
    np.add(inv_r * c * c, inv_t * s * s, out=xx)
    np.add(inv_r * s * s, inv_t * c * c, out=yy)
    np.multiply((inv_r - inv_t) * c, s, out=xy)
    return xx, yy, xy


def measure(
    t: float,
    uav: int,
    emitter: int,
    uav_pos: FloatArray,
    emitter_pos: FloatArray,
    model: SensorModel,
    rng: np.random.Generator,
) -> Measurement:
    """Simulate one ES detection of the emitter at ``emitter_pos`` from ``uav_pos`` (m).

    The noise is drawn from ``N(0, R(true geometry))``; the tracker receives R evaluated at
    the *measured* geometry, since it does not know the truth.
    """
    delta = np.asarray(emitter_pos, float) - np.asarray(uav_pos, float)
    r_true = measurement_covariance(delta, model.bearing_sigma, model.range_sigma_frac)
    w = matmul(cholesky(r_true), rng.standard_normal(2))
    dz = (np.asarray(emitter_pos, float) + w) - np.asarray(uav_pos, float)
    bearing = float(np.arctan2(dz[1], dz[0]))
    rng_m = float(np.hypot(dz[0], dz[1]))
    # What the tracker receives is the report (bearing, range) made Cartesian, exactly as
    # an online system receiving the same report does (hmpc.sim.online).
    z, r_meas = fix(uav_pos, bearing, rng_m, model)
    return Measurement(t=t, uav=uav, emitter=emitter, z=z, R=r_meas, bearing=bearing,
                       range=rng_m)


def fix(uav_pos: FloatArray, bearing: float, range_m: float,
        model: MeasurementModel) -> tuple[FloatArray, FloatArray]:
    """The Cartesian fix of a reported bearing and range: z (2,), m, and R (2, 2), m^2.

    ``z = uav_pos + range (cos bearing, sin bearing)``, R at that geometry (section 4.3).
    """
    dz = range_m * np.array([np.cos(bearing), np.sin(bearing)])
    return np.asarray(uav_pos, float) + dz, model.covariance(dz)


@dataclass(frozen=True)
class BearingOnlySensor:
    """A passive sensor that measures bearing only: no range (``sensor.model =
    "bearing-only"``; not in the thesis, whose ES sensor also gives a coarse range).

    A detection reports the bearing ``theta = atan2(dy, dx) + w``, ``w ~ N(0,
    bearing_sigma^2)``, and no range (``Measurement.range`` is NaN).  Its Fisher information
    about the emitter's position is rank one, across the line of sight,

        J = u u^T / (r^2 sigma_theta^2),   u = (-sin theta, cos theta),

    which is what C_E adds (:meth:`information`); along the line of sight a single bearing
    says nothing.  A track therefore starts from the bearing with a range *prior*: the
    emitter is somewhere within the detection range ``R_d``, uniformly over the disc's
    area (range density ``2 r / R_d^2``), matched in mean and variance
    (``r0 = 2 R_d / 3``, ``sigma_r0 = R_d / sqrt(18)``).  :meth:`covariance` is that starting
    covariance, and ``Measurement.z`` the point ``r0`` along the bearing; a filter updates
    with the bearing itself (:class:`hmpc.sensors.bearing.filter.BearingEkfTracker`).

    Attributes
    ----------
    detection_range : float, m
    bearing_sigma : float, rad
    """

    detection_range: float
    bearing_sigma: float

    @property
    def prior_range(self) -> tuple[float, float]:
        """Mean and 1-sigma of the range prior of a new track, m."""
        return 2.0 * self.detection_range / 3.0, self.detection_range / math.sqrt(18.0)

    def covariance(self, delta: FloatArray) -> FloatArray:
        """(..., 2, 2) m^2: one bearing at the geometry ``delta`` (..., 2), m, combined with
        the range prior: ``Rot diag(sigma_r0^2, r^2 sigma_theta^2) Rot^T``.
        """
        d = np.asarray(delta, dtype=float)
        r = np.maximum(np.hypot(d[..., 0], d[..., 1]), 1.0)
        c, s = d[..., 0] / r, d[..., 1] / r
        var_r = self.prior_range[1] ** 2
        var_t = (r * self.bearing_sigma) ** 2
        out = np.empty(d.shape[:-1] + (2, 2))
        out[..., 0, 0] = var_r * c * c + var_t * s * s
        out[..., 1, 1] = var_r * s * s + var_t * c * c
        out[..., 0, 1] = out[..., 1, 0] = (var_r - var_t) * c * s
        return out

    def information(self, delta: FloatArray) -> FloatArray:
        """Rank-one Fisher information (..., 2, 2), 1/m^2, of one bearing at ``delta``."""
        d = np.asarray(delta, dtype=float)
        r2 = np.maximum(d[..., 0] ** 2 + d[..., 1] ** 2, 1.0)
        w = 1.0 / (r2 * r2 * self.bearing_sigma**2)  # u = (-dy, dx) / r
        out = np.empty(d.shape[:-1] + (2, 2))
        out[..., 0, 0] = w * d[..., 1] ** 2
        out[..., 1, 1] = w * d[..., 0] ** 2
        out[..., 0, 1] = out[..., 1, 0] = -w * d[..., 0] * d[..., 1]
        return out

    def measure(self, t: float, uav: int, emitter: int, uav_pos: FloatArray,
                emitter_pos: FloatArray, rng: np.random.Generator) -> Measurement:
        """One simulated bearing; ``z`` and ``R`` are the range-prior fix (:meth:`fix`)."""
        d = np.asarray(emitter_pos, float) - np.asarray(uav_pos, float)
        bearing = float(wrap_angle(float(np.arctan2(d[1], d[0]))
                                   + self.bearing_sigma * rng.standard_normal()))
        z, r_fix = self.fix(uav_pos, bearing)
        return Measurement(t=t, uav=uav, emitter=emitter, z=z, R=r_fix, bearing=bearing,
                           range=math.nan)

    def fix(self, uav_pos: FloatArray, bearing: float) -> tuple[FloatArray, FloatArray]:
        """The starting fix of a bearing: z (2,) at the prior range ``r0``, m, and
        :meth:`covariance` there, m^2.
        """
        return fix(uav_pos, bearing, self.prior_range[0], self)
