"""Small dense linear algebra whose results do not depend on the BLAS or LAPACK kernel.

numpy's ``@``, ``dot`` and ``linalg`` hand even a 2 x 2 product to OpenBLAS (or whatever
BLAS numpy was built with).  OpenBLAS picks its kernels for the CPU at start-up (or as
``OPENBLAS_CORETYPE`` says): Haswell's kernels fuse multiply and add and sum in another
order than Sandybridge's or Nehalem's, so the same product differs in its last bits from one
machine to the next, and a simulation that feeds such products back into decisions differs
from then on (issue 27: 3 of 30 regression digests matched under another kernel).

Every function here but :func:`eigh2` uses only numpy's element-wise multiply, add,
subtract, divide and square root, which IEEE 754 rounds exactly on any CPU, in a fixed order
(:func:`eigh2`'s eigenvectors need ``arctan2``, ``cos`` and ``sin``, which come from the C
library; only the exported error ellipses use them):

- a product sums its terms in increasing order of the shared index,
  ``c_ij = ((a_i0 b_0j + a_i1 b_1j) + a_i2 b_2j) + ...``, with no fused multiply-add;
- systems of two equations are solved in closed form (Cramer's rule), larger ones by
  Gaussian elimination with partial pivoting (the first largest pivot in magnitude);
- Cholesky factors and the 2 x 2 symmetric eigen-decomposition are the textbook closed forms.

Cramer's rule needs the 2 x 2 determinant inside the floating-point range (|det| between
about 1e-308 and 1e308, so entries between about 1e-154 and 1e154): every covariance in m^2,
(m/s)^2 or rad^2 that hmpc meets is.

All functions broadcast over leading (batch) axes like their numpy namesakes, and take and
return float64.  They are meant for the tiny matrices of filters, bounds and controllers
(n <= ~8); they cost a few numpy calls per row of the shared index.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray

__all__ = ["cholesky", "dot", "eigh2", "eigvalsh2", "inv", "matmul", "sandwich", "solve",
           "solve_spd", "transpose"]


def transpose(a: FloatArray) -> FloatArray:
    """Swap the last two axes (``a.T`` of a stack of matrices)."""
    return np.swapaxes(a, -1, -2)


def matmul(a: ArrayLike, b: ArrayLike, out: FloatArray | None = None) -> FloatArray:
    """``a @ b`` with numpy's shape rules (1-D operands as row or column vectors, leading
    axes broadcast), the sum over the shared index taken in increasing order; ``out``
    (2-D operands only): the array to write the product into (no temporary of its size
    but one).
    """
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    if x.ndim == 0 or y.ndim == 0:
        raise ValueError("matmul: scalar operands are not allowed, use *")
    k = x.shape[-1]
    if y.shape[-2 if y.ndim > 1 else 0] != k:
        raise ValueError(f"matmul: shapes {x.shape} and {y.shape} do not align")
    if out is not None:
        if x.ndim != 2 or y.ndim != 2 or k == 0 or out.shape != (x.shape[0], y.shape[1]):
            raise ValueError("matmul: out= needs two 2-D operands and out of their product's "
                             "shape")
        np.multiply(x[:, 0, None], y[None, 0, :], out=out)
        term = np.empty_like(out)
        for i in range(1, k):
            np.multiply(x[:, i, None], y[None, i, :], out=term)
            np.add(out, term, out=out)
        return out
    if k == 0:
        if x.ndim > 1 and y.ndim > 1:
            return np.zeros(np.broadcast_shapes(x.shape[:-2], y.shape[:-2])
                            + (x.shape[-2], y.shape[-1]))
        return np.zeros(x.shape[:-1] if y.ndim == 1 else y.shape[:-2] + y.shape[-1:])
    # every product at once, then the sum over k term by term, in increasing k
    if y.ndim == 1:  # (..., n, k) @ (k,)
        terms = x * y
        res = terms[..., 0]
        for i in range(1, k):
            res = res + terms[..., i]
    elif x.ndim == 1:  # (k,) @ (..., k, m)
        terms = x[:, None] * y
        res = terms[..., 0, :]
        for i in range(1, k):
            res = res + terms[..., i, :]
    else:  # (..., n, k) @ (..., k, m)
        terms = x[..., :, :, None] * y[..., None, :, :]
        res = terms[..., 0, :]
        for i in range(1, k):
            res = res + terms[..., i, :]
    return np.asarray(res)


def dot(a: ArrayLike, b: ArrayLike) -> float:
    """Inner product of two vectors (n,), summed in increasing index order."""
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    if x.ndim != 1 or x.shape != y.shape:
        raise ValueError(f"dot: needs two vectors of one length, got {x.shape} and {y.shape}")
    return float(matmul(x, y))


def sandwich(a: ArrayLike, p: ArrayLike) -> FloatArray:
    """``a @ p @ a^T`` (``F P F^T``, ``W R W^T``): :func:`matmul` twice, left to right."""
    x = np.asarray(a, dtype=np.float64)
    return matmul(matmul(x, p), transpose(x))


def _solve2(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cramer's rule for (..., 2, 2) ``a`` and (..., 2, m) ``b``."""
    a00, a01 = a[..., 0, 0, None], a[..., 0, 1, None]
    a10, a11 = a[..., 1, 0, None], a[..., 1, 1, None]
    det = a00 * a11 - a01 * a10
    if np.any(det == 0.0):
        raise np.linalg.LinAlgError("Singular matrix")
    b0, b1 = b[..., 0, :], b[..., 1, :]
    return np.stack([(a11 * b0 - a01 * b1) / det, (a00 * b1 - a10 * b0) / det], axis=-2)


def _solve_gauss(a: FloatArray, b: FloatArray) -> FloatArray:
    """Gaussian elimination with partial pivoting for (..., n, n) ``a``, (..., n, m) ``b``.

    Step ``k`` swaps the first largest pivot of column ``k`` into row ``k`` and updates the
    rows below, ``m_ij <- m_ij - (m_ik / m_kk) m_kj``; back substitution takes
    ``x_i = (((b_i - m_i,i+1 x_i+1) - m_i,i+2 x_i+2) - ...) / m_ii``, vectorized over the
    batch and the rows.  :func:`_gauss_rows` does the same operations in the same order for
    one system in Python floats (the same bits, cheaper for one small system).
    """
    n = a.shape[-1]
    shape = np.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    m = np.concatenate([np.broadcast_to(a, shape + a.shape[-2:]),
                        np.broadcast_to(b, shape + b.shape[-2:])], axis=-1)
    m = m.reshape((-1,) + m.shape[-2:]).copy()
    rows = np.arange(len(m))
    for k in range(n):
        piv = k + np.argmax(np.abs(m[:, k:, k]), axis=1)
        if np.any(m[rows, piv, k] == 0.0):
            raise np.linalg.LinAlgError("Singular matrix")
        top = m[rows, piv].copy()
        m[rows, piv] = m[:, k]
        m[:, k] = top
        if k + 1 < n:
            f = m[:, k + 1:, k, None] / m[:, k, None, k, None]
            m[:, k + 1:, k:] = m[:, k + 1:, k:] - f * m[:, k, None, k:]
    x = np.empty((len(m), n, m.shape[-1] - n))
    for i in range(n - 1, -1, -1):
        r = m[:, i, n:]
        for j in range(i + 1, n):
            r = r - m[:, i, j, None] * x[:, j]
        x[:, i] = r / m[:, i, i, None]
    return x.reshape(shape + x.shape[-2:])


def _gauss_rows(m: list[list[float]], n: int) -> list[list[float]]:
    """:func:`_solve_gauss` of one augmented system ``[a | b]`` (n rows) in Python floats."""
    for k in range(n):
        col = [abs(m[i][k]) for i in range(k, n)]
        piv = k + col.index(max(col))  # the first largest, as argmax
        if m[piv][k] == 0.0:
            raise np.linalg.LinAlgError("Singular matrix")
        m[k], m[piv] = m[piv], m[k]
        pk = m[k]
        tail = pk[k:]
        for i in range(k + 1, n):
            row = m[i]
            f = row[k] / pk[k]
            row[k:] = [rj - f * pj for rj, pj in zip(row[k:], tail, strict=True)]
    return _back_substitute(m, [row[n:] for row in m])


def _back_substitute(upper: list[list[float]], rhs: list[list[float]]) -> list[list[float]]:
    """``x`` of ``U x = rhs`` for upper triangular ``U`` (entries below the diagonal and
    beyond column n ignored), rows of Python floats, from the last row up:
    ``x_i = (((rhs_i - u_i,i+1 x_i+1) - u_i,i+2 x_i+2) - ...) / u_ii``.
    """
    n = len(rhs)
    x: list[list[float]] = [[] for _ in range(n)]
    for i in range(n - 1, -1, -1):
        r = rhs[i]
        ui = upper[i]
        for j in range(i + 1, n):
            uij = ui[j]
            r = [rc - uij * xc for rc, xc in zip(r, x[j], strict=True)]
        d = ui[i]
        x[i] = [rc / d for rc in r]
    return x


def solve(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """``a^-1 b`` for (..., n, n) ``a``; ``b`` (..., n, m), or (n,) as a vector (numpy 2's
    rule).  n = 1, 2 in closed form, larger n by Gaussian elimination with partial pivoting.
    Raises :class:`numpy.linalg.LinAlgError` on an exactly singular pivot.
    """
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    n = x.shape[-1]
    if x.ndim < 2 or x.shape[-2] != n:
        raise ValueError(f"solve: a must be (..., n, n), got {x.shape}")
    vec = y.ndim == 1
    if vec:
        y = y[:, None]
    if y.shape[-2] != n:
        raise ValueError(f"solve: shapes {x.shape} and {np.shape(b)} do not align")
    if n == 0:
        out = np.zeros(np.broadcast_shapes(x.shape[:-2], y.shape[:-2]) + y.shape[-2:])
    elif n == 1:
        if np.any(x == 0.0):
            raise np.linalg.LinAlgError("Singular matrix")
        out = y / x
    elif n == 2:
        out = _solve2(x, y)
    elif x.ndim == 2 and y.ndim == 2:  # one system: no stacking, straight to Python floats
        out = np.array(_gauss_rows([ra + rb for ra, rb in zip(x.tolist(), y.tolist(),
                                                               strict=True)], n))
    else:
        out = _solve_gauss(x, y)
    return np.asarray(out[..., 0] if vec else out, dtype=np.float64)


def solve_spd(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """``a^-1 b`` for one symmetric positive definite (n, n) ``a`` (an innovation
    covariance) and (n, m) or (n,) ``b``: the Cholesky factor ``L`` (Cholesky-Banachiewicz,
    lower triangle of ``a`` read), then ``L y = b`` and ``L^T x = y``, in Python floats
    (about 1.7 times cheaper than :func:`solve` at n = 7).  Where ``a`` is not positive
    definite in floating point, :func:`solve` (Gaussian elimination) answers instead.
    """
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    n = x.shape[-1]
    if x.ndim != 2 or x.shape[0] != n or y.ndim not in (1, 2) or y.shape[0] != n:
        raise ValueError(f"solve_spd: needs a (n, n) and b (n,) or (n, m), got {x.shape} "
                         f"and {y.shape}")
    vec = y.ndim == 1
    rows = _cholesky_solve_rows(x.tolist(), (y[:, None] if vec else y).tolist())
    if rows is None:
        return solve(x, y)
    out = np.array(rows)
    return out[:, 0] if vec else out


def _cholesky_solve_rows(a: list[list[float]],
                         b: list[list[float]]) -> list[list[float]] | None:
    """:func:`solve_spd` in Python floats; None where a pivot is not positive."""
    n = len(a)
    low = [[0.0] * n for _ in range(n)]
    for j in range(n):
        lj = low[j]
        d = a[j][j]
        for k in range(j):
            d = d - lj[k] * lj[k]
        if not d > 0.0:
            return None
        ljj = math.sqrt(d)
        lj[j] = ljj
        for i in range(j + 1, n):
            li = low[i]
            s = a[i][j]
            for k in range(j):
                s = s - li[k] * lj[k]
            li[j] = s / ljj
    fwd: list[list[float]] = []
    for i in range(n):
        li = low[i]
        r = b[i]
        for k in range(i):
            lk = li[k]
            r = [rc - lk * yc for rc, yc in zip(r, fwd[k], strict=True)]
        d = li[i]
        fwd.append([rc / d for rc in r])
    return _back_substitute([list(col) for col in zip(*low, strict=True)], fwd)  # L^T x = y


def inv(a: ArrayLike) -> FloatArray:
    """Inverse of (..., n, n) ``a``: :func:`solve` with the identity (n = 2: the adjugate
    over the determinant).
    """
    x = np.asarray(a, dtype=np.float64)
    n = x.shape[-1]
    if x.ndim < 2 or x.shape[-2] != n:
        raise ValueError(f"inv: a must be (..., n, n), got {x.shape}")
    if n == 0:
        return np.zeros(x.shape)
    if n == 2:
        det = x[..., 0, 0] * x[..., 1, 1] - x[..., 0, 1] * x[..., 1, 0]
        if np.any(det == 0.0):
            raise np.linalg.LinAlgError("Singular matrix")
        adj = np.stack([np.stack([x[..., 1, 1], -x[..., 0, 1]], -1),
                        np.stack([-x[..., 1, 0], x[..., 0, 0]], -1)], -2)
        return np.asarray(adj / det[..., None, None], dtype=np.float64)
    return solve(x, np.broadcast_to(np.eye(n), x.shape))


def cholesky(a: ArrayLike) -> FloatArray:
    """Lower Cholesky factor ``L`` (``L L^T = a``) of symmetric positive definite
    (..., n, n) ``a``, column by column (the Cholesky-Banachiewicz order); raises
    :class:`numpy.linalg.LinAlgError` where ``a`` is not positive definite.
    """
    x = np.asarray(a, dtype=np.float64)
    n = x.shape[-1]
    low = np.zeros(x.shape)
    for j in range(n):
        d = x[..., j, j]
        for k in range(j):
            d = d - low[..., j, k] * low[..., j, k]
        if np.any(d <= 0.0):  # NaN passes on, as numpy's does
            raise np.linalg.LinAlgError("Matrix is not positive definite")
        low[..., j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            s = x[..., i, j]
            for k in range(j):
                s = s - low[..., i, k] * low[..., j, k]
            low[..., i, j] = s / low[..., j, j]
    return low


def eigvalsh2(a: ArrayLike) -> FloatArray:
    """Eigenvalues (..., 2), ascending, of symmetric (..., 2, 2) ``a`` (lower triangle
    used).  The one of larger magnitude is ``m + sign(m) sqrt(h^2 + b^2)`` (``m`` the mean
    and ``h`` the half difference of the diagonal, ``b`` the off-diagonal entry), the other
    ``det / that`` (no cancellation: ``diag(1e8, 1e-8)`` gives ``1e-8``, not rounding noise).
    """
    x = np.asarray(a, dtype=np.float64)
    p, b, q = x[..., 0, 0], x[..., 1, 0], x[..., 1, 1]
    m, h = 0.5 * (p + q), 0.5 * (p - q)
    r = np.sqrt(h * h + b * b)
    big = np.where(m >= 0.0, m + r, m - r)
    with np.errstate(invalid="ignore", divide="ignore"):
        small = np.where(big != 0.0, (p * q - b * b) / big, 0.0)
    return np.stack([np.minimum(big, small), np.maximum(big, small)], axis=-1)


def eigh2(a: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Eigenvalues (..., 2), ascending, and unit eigenvectors (..., 2, 2) as columns, of
    symmetric (..., 2, 2) ``a``: the larger eigenvalue's direction at angle
    ``phi = atan2(2 b, p - q) / 2`` from +x, the smaller's at ``phi + pi/2``.
    """
    x = np.asarray(a, dtype=np.float64)
    lam = eigvalsh2(x)
    phi = 0.5 * np.arctan2(2.0 * x[..., 1, 0], x[..., 0, 0] - x[..., 1, 1])
    c, s = np.cos(phi), np.sin(phi)
    vec = np.stack([np.stack([-s, c], -1), np.stack([c, s], -1)], -1)
    return lam, vec
