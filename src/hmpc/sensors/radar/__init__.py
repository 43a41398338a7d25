"""The manned aircraft's active radar (issue 33): range and bearing of a track, at a
revisit the aircraft chooses (:mod:`hmpc.sensors.radar.model`).

A platform's sensor (``mixed.platforms``, kind ``aircraft``), not a scenario-wide
``sensor.model``.
"""
