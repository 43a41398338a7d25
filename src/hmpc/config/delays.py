"""Measurement and command latencies of a scenario (``[delays]``, hmpc.world.delays)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hmpc.core.schema import _Model

#: Largest measurement or command delay a scenario accepts, s (10 minutes: longer is no
#: longer a delay but a lost message; the re-filter keeps that much history).
MAX_DELAY_S = 600.0


class Delays(_Model):
    """Measurement and command latencies (hmpc.world.delays; thesis section 7.2, not in the thesis).

    A detection made at t reaches the fusion centre at t + measurement_s + J, J >= 0 drawn
    per detection from its own random stream (exponential with mean measurement_jitter_s, or
    uniform on [0, measurement_jitter_s]); a command computed at a tick takes effect
    command_s later.  Every field 0 (the default): today's instantaneous loop.
    """

    measurement_s: float = Field(
        0.0, ge=0.0, le=MAX_DELAY_S,
        description="fixed part of every detection's latency to the fusion centre, s")
    measurement_jitter_s: float = Field(
        0.0, ge=0.0, le=MAX_DELAY_S,
        description=(
            "random part of the latency, s: the mean of an exponential or the width of a "
            "uniform jitter (measurement_jitter), independent per detection; > 0 lets "
            "detections arrive out of sequence"))
    measurement_jitter: Literal["exponential", "uniform"] = Field(
        "exponential", description="distribution of the random part of the latency")
    command_s: float = Field(
        0.0, ge=0.0, le=MAX_DELAY_S,
        description=(
            "a command computed at a tick takes effect this much later, s; the controller "
            "decides from the UAVs' state predicted to that time (the commands still pending "
            "applied), which keeps the no-fly-zone guarantee (docs/delays.md)"))
    @property
    def measurement_delayed(self) -> bool:
        """Whether detections reach the fusion centre late."""
        return self.measurement_s > 0 or self.measurement_jitter_s > 0
