"""Bézier algebra against independent references (scipy's BPoly, numpy polynomials)."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BPoly

from planner import bezier

coeff_lists = st.lists(
    st.floats(-100.0, 100.0, allow_nan=False, allow_infinity=False), min_size=1, max_size=12
)
S = np.linspace(0.0, 1.0, 37)


def reference(coeffs, s=S):
    """scipy's Bernstein polynomial on [0, 1]: an independent evaluator."""
    return BPoly(np.asarray(coeffs, dtype=float)[:, None], [0.0, 1.0])(s)


def scale(c):
    return 1.0 + np.max(np.abs(c))


@given(st.integers(0, 15), st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20))
def test_partition_of_unity(n, s):
    basis = bezier.bernstein_basis(n, s)
    np.testing.assert_allclose(basis.sum(axis=1), 1.0, atol=1e-13)
    assert np.all(basis >= -1e-15)


@given(coeff_lists)
def test_evaluate_matches_scipy(c):
    np.testing.assert_allclose(bezier.evaluate(np.array(c), S), reference(c), atol=1e-12 * scale(c))


@given(coeff_lists)
def test_derivative_matches_scipy(c):
    d = bezier.derivative(np.array(c))
    expected = BPoly(np.array(c)[:, None], [0.0, 1.0]).derivative()(S)
    np.testing.assert_allclose(bezier.evaluate(d, S), expected, atol=1e-10 * scale(c) * len(c))


@given(coeff_lists, st.floats(-5, 5), st.floats(0.01, 3.0))
def test_derivative_of_antiderivative_is_identity(c, c0, duration):
    c = np.array(c)
    integral = bezier.antiderivative(c, c0, duration)
    assert bezier.evaluate(integral, [0.0])[0] == pytest.approx(c0, abs=1e-12)
    back = bezier.derivative(integral) / duration
    np.testing.assert_allclose(back, c, atol=1e-11 * scale(c))


@given(coeff_lists)
def test_antiderivative_matches_scipy(c):
    c = np.array(c)
    expected = BPoly(c[:, None], [0.0, 1.0]).antiderivative()(S)
    np.testing.assert_allclose(
        bezier.evaluate(bezier.antiderivative(c), S), expected, atol=1e-12 * scale(c)
    )


@given(coeff_lists, coeff_lists)
def test_product_is_pointwise_product(f, g):
    f, g = np.array(f), np.array(g)
    p = bezier.product(f, g)
    assert bezier.degree(p) == bezier.degree(f) + bezier.degree(g)
    np.testing.assert_allclose(
        bezier.evaluate(p, S), reference(f) * reference(g), atol=1e-11 * scale(f) * scale(g)
    )


@given(coeff_lists, st.integers(1, 6))
def test_elevation_preserves_values(c, r):
    c = np.array(c)
    e = bezier.elevate(c, r)
    assert bezier.degree(e) == bezier.degree(c) + r
    np.testing.assert_allclose(bezier.evaluate(e, S), reference(c), atol=1e-11 * scale(c))


@given(coeff_lists)
def test_monomial_round_trip_and_values(c):
    c = np.array(c)
    a = bezier.to_monomial(c)
    # numpy's polyval is an independent evaluator of the monomial form.
    np.testing.assert_allclose(
        np.polynomial.polynomial.polyval(S, a), reference(c), atol=1e-9 * scale(c) * 2 ** len(c)
    )
    np.testing.assert_allclose(bezier.from_monomial(a), c, atol=1e-9 * scale(c) * 2 ** len(c))


@given(coeff_lists)
def test_mean_is_integral(c):
    c = np.array(c)
    expected = BPoly(c[:, None], [0.0, 1.0]).integrate(0.0, 1.0)
    assert float(bezier.mean(c)) == pytest.approx(float(expected), abs=1e-12 * scale(c))


@given(coeff_lists, st.floats(0.0, 1.0))
def test_evaluate_at_matches_evaluate(c, s):
    c = np.array(c)
    assert bezier.evaluate_at(list(c), s) == pytest.approx(
        bezier.evaluate(c, [s])[0], abs=1e-11 * scale(c)
    )


def test_columns_are_independent_polynomials():
    rng = np.random.default_rng(0)
    f, g = rng.normal(size=(4, 3)), rng.normal(size=(6, 3))
    p = bezier.product(f, g)
    for k in range(3):
        np.testing.assert_allclose(p[:, k], bezier.product(f[:, k], g[:, k]), atol=1e-14)


@settings(max_examples=25, deadline=None)
@given(coeff_lists, coeff_lists, st.floats(0.05, 2.0))
def test_casadi_and_numpy_paths_agree(f, g, duration):
    """The same functions on CasADi symbols give the numbers numpy gives."""
    f, g = np.array(f), np.array(g)
    fs, gs, ts = ca.SX.sym("f", len(f)), ca.SX.sym("g", len(g)), ca.SX.sym("T")
    exprs = [
        bezier.evaluate(fs, S),
        bezier.derivative(fs),
        bezier.antiderivative(fs, 1.5, ts),
        bezier.product(fs, gs),
        bezier.elevate(fs, 2),
        bezier.to_monomial(fs),
        bezier.mean(fs),
        bezier.evaluate_at([fs[i] for i in range(len(f))], ts / 3.0),
    ]
    fun = ca.Function("ops", [fs, gs, ts], exprs)
    got = [np.array(v).reshape(-1) for v in fun(f, g, duration)]
    want = [
        bezier.evaluate(f, S),
        bezier.derivative(f),
        bezier.antiderivative(f, 1.5, duration),
        bezier.product(f, g),
        bezier.elevate(f, 2),
        bezier.to_monomial(f),
        np.atleast_1d(bezier.mean(f)),
        np.atleast_1d(bezier.evaluate_at(list(f), duration / 3.0)),
    ]
    for a, b in zip(got, want, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale(f) * scale(g))


@pytest.mark.parametrize("bad", [-1, 1.5, "3"])
def test_bad_degree_raises(bad):
    with pytest.raises(ValueError, match="degree"):
        bezier.bernstein_basis(bad, [0.5])
