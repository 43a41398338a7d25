"""Tangent segments among circles and polygon vertices: the edges of the visibility graph.

A shortest path around circles and polygons leaves a point along a tangent to a circle or
through a convex vertex, and goes from obstacle to obstacle along bitangents (the outer and
inner common tangents of two circles), circle-to-vertex tangents and vertex-to-vertex
segments tangent at both ends.  This module computes these candidate segments in closed
form; :mod:`hmpc.planning.visibility` keeps the ones that enter no zone.
"""

from __future__ import annotations

import math

import numpy as np

from hmpc.core.arrays import BoolArray, FloatArray, IntArray
from hmpc.planning.obstacles import TOL, Obstacles


def tangent_angles(p: FloatArray, c: FloatArray) -> tuple[FloatArray, BoolArray]:
    """Angles (P, C, 2), seen from each circle's centre, of the tangent points from points
    ``p`` (P, 2) to circles ``c`` (C, 3); valid (P, C) where the point is not inside.
    """
    dx = p[:, None, 0] - c[:, 0]
    dy = p[:, None, 1] - c[:, 1]
    dist = np.hypot(dx, dy)
    ok = dist >= c[:, 2] - TOL
    w = np.arccos(np.clip(c[:, 2] / np.maximum(dist, 1e-300), -1.0, 1.0))
    base = np.arctan2(dy, dx)
    return np.stack([base + w, base - w], axis=-1), ok


def on_circle(c: FloatArray, ang: FloatArray) -> FloatArray:
    """Points (..., 2), m, at angles ``ang`` (rad) on circles ``c`` (..., 3)."""
    return np.stack([c[..., 0] + c[..., 2] * np.cos(ang), c[..., 1] + c[..., 2] * np.sin(ang)], -1)


def bitangents(c: FloatArray) -> tuple[IntArray, IntArray, FloatArray, FloatArray]:
    """Every bitangent of every pair of circles (C, 3): circle indices and tangent-point
    angles (rad) on each.  Outer tangents share the normal n at both ends (d.n = r_i - r_j);
    inner ones have opposite normals (d.n = r_i + r_j), d the centre offset.
    """
    ci, cj = np.triu_indices(len(c), 1)
    d = c[cj, :2] - c[ci, :2]
    dist = np.hypot(d[:, 0], d[:, 1])
    base = np.arctan2(d[:, 1], d[:, 0])
    out_i, out_j, ang_i, ang_j = [], [], [], []
    for flip, cos_w in ((0.0, c[ci, 2] - c[cj, 2]), (math.pi, c[ci, 2] + c[cj, 2])):
        with np.errstate(divide="ignore", invalid="ignore"):
            cw = cos_w / dist
        ok = (dist > 0) & (abs(cw) < 1)
        w = np.arccos(np.clip(cw[ok], -1, 1))
        for sign in (1.0, -1.0):
            ai = base[ok] + sign * w
            out_i.append(ci[ok])
            out_j.append(cj[ok])
            ang_i.append(ai)
            ang_j.append(ai + flip)
    return (
        np.concatenate(out_i),
        np.concatenate(out_j),
        np.concatenate(ang_i),
        np.concatenate(ang_j),
    )


def candidate_segments(
    obs: Obstacles,
) -> tuple[FloatArray, FloatArray, IntArray, IntArray, FloatArray, FloatArray]:
    """Bitangents, circle-vertex tangents and vertex-vertex segments tangent at both ends.

    Returns ends ``a``, ``b`` (S, 2), their kinds (circle index, or -1 - vertex index) and
    their angles on their circles (0 for vertices).
    """
    c, v = obs.circles, obs.vertices
    parts: list[tuple[FloatArray, FloatArray, IntArray, IntArray, FloatArray, FloatArray]] = []
    bi, bj, ai, aj = bitangents(c)
    parts.append((on_circle(c[bi], ai), on_circle(c[bj], aj), bi, bj, ai, aj))
    if len(v) and len(c):
        ta, ok = tangent_angles(v, c)
        vi, ck, side = np.nonzero(np.repeat(ok[..., None], 2, axis=2))
        ang = ta[vi, ck, side]
        q = on_circle(c[ck], ang)
        keep = obs.tangent_at_vertex(vi, q)
        vi, ck, ang, q = vi[keep], ck[keep], ang[keep], q[keep]
        parts.append((v[vi], q, -1 - vi, ck, np.zeros(len(vi)), ang))
    if len(v) > 1:
        vi, vj = np.triu_indices(len(v), 1)
        keep = obs.tangent_at_vertex(vi, v[vj]) & obs.tangent_at_vertex(vj, v[vi])
        vi, vj = vi[keep], vj[keep]
        zero = np.zeros(len(vi))
        parts.append((v[vi], v[vj], -1 - vi, -1 - vj, zero, zero))
    a, b, aa, ab = (np.asarray(np.concatenate([p[k] for p in parts]), dtype=np.float64)
                    for k in (0, 1, 4, 5))
    ka, kb = (np.asarray(np.concatenate([p[k] for p in parts]), dtype=np.int64) for k in (2, 3))
    return a.reshape(-1, 2), b.reshape(-1, 2), ka, kb, aa, ab

