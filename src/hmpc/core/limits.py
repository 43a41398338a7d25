"""Physical limits of scenario values: the one table that scenario validation bounds them by.

A value beyond its limit is refused when the scenario is validated (exit code 2, naming the
field and saying why), instead of overflowing deep in a run (``1e300``) or being silently
accepted.  Each limit is far beyond anything physical, so that no meaningful scenario meets
it, and well inside what float64 arithmetic handles (squares of distances, products of
speeds and times stay finite and precise).  The fields use them through the bounded types
of :mod:`hmpc.core.schema`; the resource limits of a run (its memory estimate) are in
:mod:`hmpc.config.limits`.  Importable without numpy or pydantic.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Limit:
    """The accepted range of one kind of value.

    Attributes
    ----------
    lo, hi : float
        Smallest and largest value accepted (inclusive), in ``unit``.
    unit : str
        The unit, for messages.
    why : str
        Why these bounds, for messages and the docs.
    """

    lo: float
    hi: float
    unit: str
    why: str

    def problem(self, v: float) -> str | None:
        """Why ``v`` is outside the limit, or None."""
        if v > self.hi:
            return f"must be at most {self._fmt(self.hi)} ({self.why})"
        if v < self.lo:
            return f"must be at least {self._fmt(self.lo)} ({self.why})"
        return None

    def _fmt(self, v: float) -> str:
        text = f"{v:,}" if isinstance(v, int) else f"{v:g}"
        return f"{text} {self.unit}" if self.unit else text


#: Positions (x, y, circle centres, polygon vertices, +-) and lengths (radii, ranges,
#: margins, path steps), m.
DISTANCE = Limit(-2.0e7, 2.0e7, "m", "20,000 km, half of Earth's circumference: no two "
                 "points on Earth are farther apart")
#: Speeds and velocity components of UAVs and emitters, and velocity sigmas, m/s.
SPEED = Limit(-8.0e3, 8.0e3, "m/s", "about the orbital speed, 7.9 km/s: nothing faster stays "
              "in the atmosphere")
#: Accelerations (turn controls, +-) and acceleration noise sigmas, m/s^2.
ACCELERATION = Limit(-1.0e3, 1.0e3, "m/s^2", "about 100 g, beyond any airframe")
#: Turn rates of manoeuvres and IMM turn modes, deg/s.
TURN_RATE = Limit(-360.0, 360.0, "deg/s", "a full turn every second, beyond any vehicle "
                  "carrying an emitter")
#: Headings, deg (an angle means the same modulo 360).
ANGLE = Limit(-3.6e5, 3.6e5, "deg", "1,000 turns, as hmpc serve accepts: every angle that "
              "means something, still resolved to 1e-10 deg")
#: Mechanical scan rates of radars (and the scan-ekf's prior), deg/s.
SCAN_RATE = Limit(1.0e-3, 3.6e4, "deg/s", "from one turn in 100 hours, longer than any "
                  "run, to 100 turns a second, 100 times the fastest scanning radar antennas")
#: Times: durations, intervals, windows, time constants, s.
TIME = Limit(0.0, 1.0e7, "s", "116 days, longer than any UAV has flown (64 days); float64 "
             "still resolves such times to 2 ns")
#: The 1-sigma bearing error of the ES sensor, deg.
BEARING_SIGMA = Limit(1.0e-2, 180.0, "deg", "from 0.01 deg, ten times finer than the best "
                      "direction finders (at 1e-4 deg the tracker's estimates diverge), to a "
                      "half turn: a wider error carries no direction")
#: The 1-sigma range error as a fraction of the range (sensor.range_sigma_frac).
RANGE_SIGMA_FRAC = Limit(1.0e-2, 1.0, "of the range", "from 1 %, about 0.1 dB of received "
                         "power, far finer than any power-based ranging (at 1e-4 the "
                         "tracker's estimates diverge), to the range itself: a wider error "
                         "carries no range")
#: The 1-sigma error of a measured time (TDOA, beam-crossing time), s.
TIMING_SIGMA = Limit(1.0e-12, 1.0, "s", "from 1 ps, 0.3 mm of light travel, finer than any "
                     "clock synchronisation (tens of ps)")
#: Powers (emitters' P_t and the power-ekf's prior), dBm.
POWER = Limit(-300.0, 300.0, "dBm", "1e27 W, more than the Sun radiates (3.8e26 W, 296 dBm)")
#: The height of a geodetic scenario's tangent point above the ellipsoid, m.
ALTITUDE = Limit(-1.0e5, 1.0e5, "m", "100 km, the edge of space (the deepest ocean is "
                 "11 km deep)")
#: UAV and emitter ids.
ID = Limit(0, 2**53 - 1, "", "ids pass through float64 columns while recorded, which hold "
           "every integer only up to 2^53")
#: The master random seed.
SEED = Limit(0, 2**63 - 1, "", "a 64-bit signed integer, what the campaign tables' seed "
             "column holds")
#: Work budgets of one planner call: base-policy evaluations, walk work units.
WORK = Limit(1, 10**15, "", "at the fastest measured rate, 0.07 us a walk work unit, 1e15 "
             "units take 2 years: beyond any planner step")
