"""hmpc.core.linalg: kernel-independent small linear algebra, and no BLAS call outside it.

The functions must give (a) the fixed-order element-wise result bit for bit, whatever BLAS
numpy has, and (b) numpy's result to the rounding that the algorithm's error bound allows.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from hmpc.core.linalg import cholesky, dot, eigh2, eigvalsh2, inv, matmul, sandwich, solve

EPS = np.finfo(float).eps
SRC = Path(__file__).resolve().parents[1] / "src" / "hmpc"


def _reference_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Python floats, summed over k = 0, 1, ... left to right: the order matmul promises."""
    n, k = a.shape
    m = b.shape[1]
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            s = float(a[i, 0]) * float(b[0, j])
            for t in range(1, k):
                s = s + float(a[i, t]) * float(b[t, j])
            out[i, j] = s
    return out


@pytest.mark.parametrize("shape", [(1, 1, 1), (2, 2, 2), (4, 4, 4), (4, 2, 4), (3, 7, 5)])
def test_matmul_is_the_fixed_order_sum_bit_for_bit(shape: tuple[int, int, int]) -> None:
    n, k, m = shape
    rng = np.random.default_rng(n * 100 + k * 10 + m)
    a, b = rng.normal(size=(n, k)) * 1e3, rng.normal(size=(k, m)) * 1e-2
    assert np.array_equal(matmul(a, b), _reference_product(a, b))
    # stacked operands broadcast, each slice the same bits as alone
    aa = rng.normal(size=(6, n, k))
    got = matmul(aa, b)
    assert got.shape == (6, n, m)
    for i in range(6):
        assert np.array_equal(got[i], _reference_product(aa[i], b))


def test_matmul_agrees_with_numpy_to_the_rounding_bound() -> None:
    # |fl(sum_k a_ik b_kj) - sum| <= k eps sum_k |a_ik b_kj| (Higham, eq. 3.5), for both
    # the fixed-order sum and BLAS's: their difference is within twice that.
    rng = np.random.default_rng(5)
    for k in (1, 2, 4, 9):
        a, b = rng.normal(size=(20, 5, k)), rng.normal(size=(20, k, 3))
        bound = 2 * k * EPS * (np.abs(a) @ np.abs(b))
        assert np.all(np.abs(matmul(a, b) - a @ b) <= bound)


def test_matmul_vector_shapes_follow_numpy() -> None:
    rng = np.random.default_rng(6)
    a, v, w = rng.normal(size=(3, 4)), rng.normal(size=4), rng.normal(size=3)
    assert matmul(a, v).shape == (3,) and matmul(w, a).shape == (4,)
    assert np.allclose(matmul(a, v), a @ v, rtol=1e-14, atol=0)
    assert np.allclose(matmul(w, a), w @ a, rtol=1e-14, atol=0)
    assert dot(v, v) == pytest.approx(float(v @ v), rel=4 * EPS)
    assert matmul(np.zeros((2, 0)), np.zeros((0, 3))).shape == (2, 3)
    with pytest.raises(ValueError, match="do not align"):
        matmul(a, w)
    out = np.empty((3, 3))
    assert matmul(a, a.T, out=out) is out and np.array_equal(out, matmul(a, a.T))


def test_sandwich_is_symmetric_for_symmetric_p() -> None:
    rng = np.random.default_rng(7)
    a, c = rng.normal(size=(5, 4, 4)), rng.normal(size=(5, 4, 4))
    p = matmul(c, np.swapaxes(c, -1, -2))
    s = sandwich(a, p)
    bound = 2 * 8 * EPS * (np.abs(a) @ np.abs(p) @ np.abs(np.swapaxes(a, -1, -2)))
    assert np.all(np.abs(s - a @ p @ np.swapaxes(a, -1, -2)) <= bound)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_solve_and_inv_within_the_condition_bound(n: int) -> None:
    # a backward-stable solve has relative forward error <= c n cond(A) eps
    rng = np.random.default_rng(n)
    a = rng.normal(size=(50, n, n)) + n * np.eye(n)
    b = rng.normal(size=(50, n, 2))
    x = solve(a, b)
    cond = np.linalg.cond(a)[:, None, None]
    ref = np.linalg.solve(a, b)
    scale = np.max(np.abs(ref), axis=(1, 2), keepdims=True)
    assert np.all(np.abs(x - ref) <= 8 * n * cond * EPS * scale)
    ai = inv(a)
    eye = np.broadcast_to(np.eye(n), a.shape)
    assert np.all(np.abs(matmul(a, ai) - eye) <= 8 * n * cond * EPS)
    v = rng.normal(size=n)
    assert np.allclose(solve(a[0], v), np.linalg.solve(a[0], v), rtol=0,
                       atol=8 * n * float(cond[0, 0, 0]) * EPS * np.max(np.abs(v)) * n)


def test_solve_needs_partial_pivoting_and_finds_it() -> None:
    # a zero leading entry: elimination without row exchanges divides by zero
    a = np.array([[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]])
    b = np.array([1.0, 2.0, 3.0])
    assert np.allclose(matmul(a, solve(a, b)), b, rtol=0, atol=1e-14)


def test_singular_matrices_raise() -> None:
    for a in (np.zeros((1, 1)), np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones((3, 3))):
        with pytest.raises(np.linalg.LinAlgError):
            solve(a, np.ones(len(a)))
        with pytest.raises(np.linalg.LinAlgError):
            inv(a)


def test_cholesky_of_covariances() -> None:
    rng = np.random.default_rng(8)
    for n in (1, 2, 4):
        c = rng.normal(size=(30, n, n))
        a = matmul(c, np.swapaxes(c, -1, -2)) + 0.1 * np.eye(n)
        low = cholesky(a)
        assert np.all(np.triu(low, 1) == 0.0) and np.all(np.diagonal(low, 0, -2, -1) > 0)
        back = matmul(low, np.swapaxes(low, -1, -2))
        assert np.all(np.abs(back - a) <= 4 * n * EPS * (np.abs(low) @ np.abs(
            np.swapaxes(low, -1, -2))))
        assert np.allclose(low, np.linalg.cholesky(a), rtol=0, atol=1e-12 * np.max(np.abs(a)))
    with pytest.raises(np.linalg.LinAlgError, match="positive definite"):
        cholesky(np.array([[1.0, 2.0], [2.0, 1.0]]))


def test_eigh2_decomposes_symmetric_2x2() -> None:
    rng = np.random.default_rng(9)
    c = rng.normal(size=(200, 2, 2))
    a = matmul(c, np.swapaxes(c, -1, -2))
    a[:5] = np.diag([3.0, 3.0])  # repeated eigenvalue: any orthonormal basis
    a[5] = np.diag([1.0, 4.0])
    lam, vec = eigh2(a)
    assert np.all(lam[:, 0] <= lam[:, 1])
    scale = np.max(np.abs(a), axis=(1, 2))[:, None, None]
    assert np.all(np.abs(matmul(a, vec) - vec * lam[:, None, :]) <= 16 * EPS * scale)
    gram = matmul(np.swapaxes(vec, -1, -2), vec)
    assert np.all(np.abs(gram - np.eye(2)) <= 4 * EPS)
    ref = np.linalg.eigvalsh(a)
    assert np.all(np.abs(eigvalsh2(a) - ref) <= 8 * EPS * scale[:, :, 0])
    assert np.array_equal(eigvalsh2(a), lam)


#: numpy functions that call BLAS (or LAPACK) for float64 arrays, whatever their size;
#: np.convolve, np.correlate, np.cov and np.vecdot give other bits under other OpenBLAS
#: kernels too (seen under Haswell, Sandybridge and Prescott).
_BLAS_FUNCTIONS = {"dot", "matmul", "inner", "vdot", "tensordot", "cov", "corrcoef", "polyfit",
                   "convolve", "correlate", "vecdot", "matvec", "vecmat", "lstsq"}
_LINALG_MODULES = ("numpy.linalg", "scipy.linalg", "scipy")


def _blas_calls(path: Path) -> list[str]:
    """`@` and `@=`, ``operator.matmul`` and ``__matmul__``, ``.dot``, numpy's BLAS
    functions (:data:`_BLAS_FUNCTIONS`) however imported, ``np.linalg.*`` and
    ``scipy.linalg`` (but LinAlgError, and a norm along an explicit axis, which numpy sums
    element-wise) and an ``einsum`` that may optimize (which calls tensordot) in one module.
    """
    tree = ast.parse(path.read_text())
    found = []
    by_name = set()  # names bound to a numpy BLAS function by an import
    modules = set()  # names bound to numpy.linalg or scipy.linalg by an import
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            mod = node.module
            for alias in node.names:
                if mod in ("numpy", "numpy.core", "numpy._core") and (
                        alias.name in _BLAS_FUNCTIONS or alias.name == "einsum"):
                    by_name.add(alias.asname or alias.name)
                elif (mod.endswith("linalg") and mod != "hmpc.core.linalg"
                      and alias.name != "LinAlgError") or (mod == "operator"
                                                           and alias.name == "matmul"):
                    found.append(f"{node.lineno}: from {mod} import {alias.name}")
                elif mod in ("numpy", "scipy") and alias.name == "linalg":
                    found.append(f"{node.lineno}: from {mod} import linalg")
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.endswith(".linalg"):
                    found.append(f"{node.lineno}: import {a.name}")
                    modules.add(a.asname or a.name)
    for node in ast.walk(tree):
        if isinstance(node, (ast.BinOp, ast.AugAssign)) and isinstance(node.op, ast.MatMult):
            found.append(f"{node.lineno}: @")
        elif isinstance(node, ast.Attribute) and node.attr == "__matmul__":
            found.append(f"{node.lineno}: __matmul__")
        elif isinstance(node, ast.Attribute) and node.attr == "matmul" and \
                ast.unparse(node.value) == "operator":
            found.append(f"{node.lineno}: operator.matmul")
        elif isinstance(node, ast.Call):
            kw = {k.arg: k.value for k in node.keywords}
            f = node.func
            if isinstance(f, ast.Name) and f.id in by_name:
                if f.id != "einsum" or "optimize" in kw or None in kw:
                    found.append(f"{node.lineno}: {f.id}")
                continue
            if not isinstance(f, ast.Attribute):
                continue
            base, attr = ast.unparse(f.value), f.attr
            if attr == "dot" or (base in ("np", "numpy") and attr in _BLAS_FUNCTIONS):
                found.append(f"{node.lineno}: {base}.{attr}")
            elif (base.endswith("linalg") or base in modules) and attr != "LinAlgError":
                axis = kw.get("axis")
                if attr == "norm" and axis is not None and not (
                        isinstance(axis, ast.Constant) and axis.value is None):
                    continue
                found.append(f"{node.lineno}: {base}.{attr}")
            elif attr == "einsum" and ("optimize" in kw or None in kw):
                found.append(f"{node.lineno}: einsum(optimize=...)")
    return sorted(found, key=lambda c: int(c.split(":")[0]))


def test_no_blas_or_lapack_call_outside_hmpc_linalg() -> None:
    offenders = {p.relative_to(SRC).as_posix(): calls
                 for p in sorted(SRC.rglob("*.py")) if p != SRC / "linalg.py"
                 for calls in [_blas_calls(p)] if calls}
    assert offenders == {}


def test_the_scan_finds_what_it_bans(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text(
        "import numpy as np\nimport numpy.linalg as la\nfrom numpy.linalg import inv\n"
        "from numpy import dot as d2, einsum\nimport operator\n"
        "a = b @ c\na @= b\nd = np.dot(a, a)\ne = a.dot(a)\nf = np.linalg.solve(a, b)\n"
        "g = np.linalg.norm(a)\nh = np.einsum('ij,jk', a, a, optimize=True)\n"
        "i = la.solve(a, b)\nj = d2(a, a)\nk = einsum('ij,jk', a, a, optimize='greedy')\n"
        "m = operator.matmul(a, b)\nn = a.__matmul__(b)\no = np.convolve(a, b)\n"
        "q = np.linalg.norm(a, axis=None)\n"
        "ok = np.linalg.norm(a, axis=-1)\nok2 = einsum('ij,jk', a, a)\n"
        "raise np.linalg.LinAlgError('x')\n")
    assert [c.split(": ")[1] for c in _blas_calls(bad)] == [
        "import numpy.linalg", "from numpy.linalg import inv", "@", "@", "np.dot", "a.dot",
        "np.linalg.solve", "np.linalg.norm", "einsum(optimize=...)", "la.solve", "d2",
        "einsum", "operator.matmul", "__matmul__", "np.convolve", "np.linalg.norm"]


def test_one_system_and_a_batch_are_solved_to_the_same_bits() -> None:
    # a single system runs in Python floats, a batch in numpy: the same operations in the
    # same order, so each batch element equals its own single solve exactly
    rng = np.random.default_rng(10)
    a, b = rng.normal(size=(40, 5, 5)), rng.normal(size=(40, 5, 3))
    batch = solve(a, b)
    assert all(np.array_equal(batch[i], solve(a[i], b[i])) for i in range(40))
    assert np.array_equal(inv(a)[3], inv(a[3]))


def test_solve_spd_is_cholesky_and_falls_back_to_elimination() -> None:
    from hmpc.core.linalg import solve_spd

    rng = np.random.default_rng(11)
    for n in (1, 2, 3, 7):
        c = rng.normal(size=(n, n))
        a = matmul(c, c.T) + 0.5 * np.eye(n)
        b = rng.normal(size=(n, 4))
        x = solve_spd(a, b)
        # forward error of a Cholesky solve <= c n cond(a) eps (Higham, thm 10.4)
        tol = 8 * n * np.linalg.cond(a) * EPS * np.max(np.abs(x))
        assert np.all(np.abs(x - np.linalg.solve(a, b)) <= tol)
        # L L^T x: the same factor as hmpc.core.linalg.cholesky, bit for bit through it
        low = cholesky(a)
        y = solve(low, b)
        assert np.allclose(x, solve(low.T, y), rtol=0, atol=tol)
        assert solve_spd(a, b[:, 0]).shape == (n,)
    indefinite = np.array([[1.0, 2.0], [2.0, 1.0]])  # nonsingular, not positive definite
    assert np.array_equal(solve_spd(indefinite, np.ones(2)), solve(indefinite, np.ones(2)))


def test_edge_cases_follow_numpy() -> None:
    # no equations: the prior passes through a zero-measurement update
    assert solve(np.zeros((0, 0)), np.zeros(0)).shape == (0,)
    assert solve(np.zeros((3, 0, 0)), np.zeros((3, 0, 2))).shape == (3, 0, 2)
    assert inv(np.zeros((0, 0))).shape == (0, 0)
    with pytest.raises(ValueError, match="out of their product's shape"):
        matmul(np.ones((1, 3)), np.ones((3, 4)), out=np.empty((5, 4)))
    # a NaN covariance gives a NaN factor, as numpy's, not an exception
    assert np.isnan(cholesky(np.array([[np.nan, 0.0], [0.0, 1.0]]))).any()
    # the small eigenvalue of an ill-conditioned covariance is not lost to cancellation
    assert eigvalsh2(np.diag([1e8, 1e-8])) == pytest.approx([1e-8, 1e8], rel=4 * EPS)
    assert eigvalsh2(np.diag([1.0, 1e-17]))[0] == pytest.approx(1e-17, rel=4 * EPS)
    assert np.array_equal(eigvalsh2(-np.eye(2)), [-1.0, -1.0])
    assert np.array_equal(eigvalsh2(np.zeros((2, 2))), [0.0, 0.0])
