"""Bernstein-basis (Bézier) polynomial algebra on s ∈ [0, 1].

A polynomial of degree n is held as its n + 1 Bézier coefficients along the
first axis: a 1-D numpy array, a 2-D numpy array whose columns are several
polynomials, or a CasADi ``SX``/``MX``/``DM`` column. Every operation is a
constant matrix applied to the coefficients (or, for the product, to their
Kronecker product), so the same code serves numeric evaluation and the
symbolic construction of the jump NLP; the only backend-specific primitive is
:func:`_kron`.

References: Farouki, "The Bernstein polynomial basis: a centennial
retrospective", CAGD 2012 (the formulas for derivative, integral, product
and degree elevation used here; the paper's reference [5]).
"""

from __future__ import annotations

from functools import cache
from math import comb
from typing import Any

import casadi as ca
import numpy as np

Coeffs = Any  # np.ndarray | ca.SX | ca.MX | ca.DM, coefficients along axis 0


def is_symbolic(value: Any) -> bool:
    """Return True for CasADi matrices (SX, MX, DM)."""
    return isinstance(value, ca.SX | ca.MX | ca.DM)


def degree(coeffs: Coeffs) -> int:
    """Degree of the polynomial whose coefficients are given."""
    return int(coeffs.shape[0]) - 1


def _check_degree(n: int) -> int:
    if not isinstance(n, int | np.integer) or n < 0:
        raise ValueError(f"degree must be a non-negative integer, got {n!r}")
    return int(n)


def bernstein_basis(n: int, s: Any) -> np.ndarray:
    """Bernstein basis b_{i,n}(s) = C(n, i) s^i (1 − s)^(n−i) (eq. 15).

    Args:
        n: Degree.
        s: Normalised times, scalar or 1-D array (need not lie in [0, 1]).

    Returns:
        Array of shape (len(s), n + 1).
    """
    n = _check_degree(n)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    if s.ndim != 1:
        raise ValueError(f"s must be a scalar or 1-D array, got shape {s.shape}")
    # Running products give s^i and (1 − s)^(n−i) without calls to pow (and 0^0 = 1), the
    # same products in the same order as a cumprod along the row, column by column (a
    # row-wise cumprod over (len(s), n) was most of the verification's time).
    up = np.empty((n + 1, s.size))
    down = np.empty((n + 1, s.size))
    up[0] = 1.0
    down[n] = 1.0
    r = 1.0 - s
    for i in range(1, n + 1):
        np.multiply(up[i - 1], s, out=up[i])
        np.multiply(down[n - i + 1], r, out=down[n - i])
    return (_binomials(n)[:, None] * up * down).T


@cache
def _binomials(n: int) -> np.ndarray:
    return np.array([comb(n, k) for k in range(n + 1)], dtype=float)


def evaluate(coeffs: Coeffs, s: Any) -> Coeffs:
    """Evaluate a Bézier polynomial at normalised times s.

    Args:
        coeffs: Coefficients (n + 1, ...) or a CasADi column.
        s: Scalar or 1-D array of normalised times.

    Returns:
        Values of shape (len(s), ...) (numpy) or a CasADi column of len(s).
    """
    return bernstein_basis(degree(coeffs), s) @ coeffs


@cache
def derivative_matrix(n: int) -> np.ndarray:
    """Matrix D (n × (n + 1)) with d/ds coefficients = D @ c: n (c_{k+1} − c_k)."""
    n = _check_degree(n)
    if n == 0:
        return np.zeros((1, 1))
    mat = np.zeros((n, n + 1))
    idx = np.arange(n)
    mat[idx, idx] = -n
    mat[idx, idx + 1] = n
    return mat


def derivative(coeffs: Coeffs) -> Coeffs:
    """Coefficients of d/ds of the polynomial (degree n − 1; a constant stays degree 0)."""
    return derivative_matrix(degree(coeffs)) @ coeffs


@cache
def antiderivative_matrix(n: int) -> np.ndarray:
    """Matrix L ((n + 2) × (n + 1)): c_{k+1} = c_k + β_k / (n + 1), c_0 = 0."""
    n = _check_degree(n)
    return np.tril(np.ones((n + 2, n + 1)), k=-1) / (n + 1)


def antiderivative(coeffs: Coeffs, initial: Any = 0.0, scale: Any = 1.0) -> Coeffs:
    """Coefficients of c(s) = initial + scale · ∫_0^s f(σ) dσ (degree n + 1).

    With ``scale = T`` (a piece's duration) this integrates a time derivative:
    if f holds the coefficients of dx/dt on a piece of duration T, the result
    is x, with x(0) = ``initial``.

    Args:
        coeffs: Coefficients of f.
        initial: Value at s = 0 (scalar, or one per column).
        scale: Factor applied to the integral (scalar or CasADi expression).

    Returns:
        Coefficients of the antiderivative.
    """
    return initial + scale * (antiderivative_matrix(degree(coeffs)) @ coeffs)


@cache
def elevation_matrix(n: int, r: int = 1) -> np.ndarray:
    """Matrix E ((n + r + 1) × (n + 1)) raising the degree from n to n + r exactly."""
    n = _check_degree(n)
    r = _check_degree(r)
    m = n + r
    mat = np.zeros((m + 1, n + 1))
    for k in range(m + 1):
        for i in range(max(0, k - r), min(n, k) + 1):
            mat[k, i] = comb(n, i) * comb(r, k - i) / comb(m, k)
    return mat


def elevate(coeffs: Coeffs, r: int = 1) -> Coeffs:
    """Coefficients of the same polynomial expressed with degree n + r."""
    return elevation_matrix(degree(coeffs), r) @ coeffs


@cache
def product_matrix(m: int, n: int) -> np.ndarray:
    """Matrix W ((m + n + 1) × (m + 1)(n + 1)) with (f g) = W @ kron(f, g).

    (f g)_k = Σ_{i + j = k} C(m, i) C(n, j) / C(m + n, k) f_i g_j.
    """
    m = _check_degree(m)
    n = _check_degree(n)
    mat = np.zeros((m + n + 1, (m + 1) * (n + 1)))
    for i in range(m + 1):
        for j in range(n + 1):
            mat[i + j, i * (n + 1) + j] = comb(m, i) * comb(n, j) / comb(m + n, i + j)
    return mat


def _kron(f: Coeffs, g: Coeffs) -> Coeffs:
    """Kronecker product of two coefficient vectors, in either backend."""
    if is_symbolic(f) or is_symbolic(g):
        return ca.kron(f, g)
    f = np.asarray(f, dtype=float)
    g = np.asarray(g, dtype=float)
    if f.ndim == 1 and g.ndim == 1:
        return np.outer(f, g).ravel()  # np.kron is ~10x slower on short vectors
    # Columns are independent polynomials: pair column k of f with column k of g.
    f2 = f.reshape(f.shape[0], -1)
    g2 = g.reshape(g.shape[0], -1)
    out = (f2[:, None, :] * g2[None, :, :]).reshape(f2.shape[0] * g2.shape[0], -1)
    return out.reshape((out.shape[0], *np.broadcast_shapes(f.shape[1:], g.shape[1:])))


def product(f: Coeffs, g: Coeffs) -> Coeffs:
    """Coefficients of the pointwise product f · g (degree m + n)."""
    return product_matrix(degree(f), degree(g)) @ _kron(f, g)


@cache
def monomial_matrix(n: int) -> np.ndarray:
    """Matrix M with monomial coefficients a = M @ c (a_k multiplies s^k)."""
    n = _check_degree(n)
    mat = np.zeros((n + 1, n + 1))
    for k in range(n + 1):
        for i in range(k + 1):
            mat[k, i] = comb(n, k) * comb(k, i) * (-1.0) ** (k - i)
    return mat


def to_monomial(coeffs: Coeffs) -> Coeffs:
    """Monomial coefficients a_0..a_n (p(s) = Σ a_k s^k) of a Bézier polynomial."""
    return monomial_matrix(degree(coeffs)) @ coeffs


@cache
def bezier_from_monomial_matrix(n: int) -> np.ndarray:
    """Inverse of :func:`monomial_matrix`: c = M⁻¹ a, exact in closed form."""
    n = _check_degree(n)
    mat = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for k in range(i + 1):
            mat[i, k] = comb(i, k) / comb(n, k)
    return mat


def from_monomial(monomial: Coeffs) -> Coeffs:
    """Bézier coefficients of the polynomial Σ a_k s^k."""
    return bezier_from_monomial_matrix(degree(monomial)) @ monomial


def mean(coeffs: Coeffs) -> Coeffs:
    """Mean value of the polynomial over s ∈ [0, 1]: the mean of its coefficients.

    This is what makes impulses cheap (Sec. V-D): ∫_0^T u dt = T · mean(β).
    """
    out = np.full((1, coeffs.shape[0]), 1.0 / coeffs.shape[0]) @ coeffs
    return out if is_symbolic(out) else np.asarray(out)[0]


def evaluate_at(points: Any, s: Any) -> Any:
    """Evaluate a Bézier curve at s, where s and the points may be symbolic.

    :func:`evaluate` needs numeric s (it builds a basis matrix); this form
    sums the Bernstein terms directly, so it accepts a CasADi expression for s
    (e.g. a normalised time that depends on a free flight duration) and a
    list of control values that mix numbers and expressions.

    Args:
        points: Sequence of n + 1 scalar control values.
        s: Normalised time: float, numpy array, or CasADi expression.

    Returns:
        The curve's value, of the type and shape of ``s``.
    """
    n = len(points) - 1
    return sum(comb(n, i) * s**i * (1 - s) ** (n - i) * points[i] for i in range(n + 1))
