"""The optical sensor of a mixed team (issue 33): a milliradian bearing within a field of
view and a line-of-sight range, pointed at a track (:mod:`hmpc.sensors.optical.model`).

It is a platform's sensor (``mixed.platforms``, kind ``optical``), not a scenario-wide
``sensor.model``: it can only look where a track already is.
"""
