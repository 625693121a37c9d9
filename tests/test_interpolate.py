"""Interpolation registry: laws, scipy oracles, the paper's in-between scheme."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.interpolate import BarycentricInterpolator, KroghInterpolator

from ocp_hand import interpolate
from ocp_hand.errors import InputError, UnknownNameError

ALL = interpolate.names()
EQUIDISTANT_ONLY = {"newton-forward"}


def well_spaced_nodes(draw_n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.sort(rng.uniform(-1, 1, draw_n))
    x = np.linspace(-1, 1, draw_n) + 0.3 * (x - np.linspace(-1, 1, draw_n)) / draw_n
    return x, rng.normal(size=draw_n)


@pytest.mark.parametrize("name", ALL)
def test_passes_through_nodes(name):
    x = np.linspace(0.0, 0.96, 13)
    y = np.sin(3 * x) + x**2
    np.testing.assert_allclose(interpolate.get(name)(x, y, x), y, atol=1e-9)


@pytest.mark.parametrize("name", ALL)
def test_reproduces_lines(name):
    x = np.linspace(0.0, 1.0, 7)
    q = np.linspace(0.0, 1.0, 41)
    np.testing.assert_allclose(interpolate.get(name)(x, 3 * x - 2, q), 3 * q - 2, atol=1e-9)


@pytest.mark.parametrize("seed", range(20))
def test_newton_matches_krogh(seed):
    x, y = well_spaced_nodes(8, seed)
    q = np.linspace(-1, 1, 57)
    ours = interpolate.get("newton")(x, y, q)
    ref = KroghInterpolator(x, y)(q)
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())


@pytest.mark.parametrize("seed", range(10))
def test_lagrange_matches_barycentric(seed):
    x, y = well_spaced_nodes(9, seed)
    q = np.linspace(-1, 1, 33)
    ref = BarycentricInterpolator(x, y)(q)
    np.testing.assert_allclose(interpolate.get("lagrange")(x, y, q), ref, rtol=1e-9, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-5, 5), min_size=2, max_size=7, unique=True),
    st.lists(st.floats(-10, 10), min_size=7, max_size=7),
)
def test_newton_equals_lagrange(xs, ys):
    x = np.array(xs)
    assume(np.min(np.diff(np.sort(x))) > 0.2)
    y = np.array(ys[: x.size])
    q = np.linspace(x.min(), x.max(), 11)
    a = interpolate.get("newton")(x, y, q)
    b = interpolate.get("lagrange")(x, y, q)
    np.testing.assert_allclose(a, b, rtol=1e-7, atol=1e-7 * (1 + np.abs(b).max()))


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-5, 5), min_size=2, max_size=10, unique=True),
    st.lists(st.floats(-10, 10), min_size=10, max_size=10),
    st.floats(-6, 6),
)
def test_linear_stays_within_node_bounds(xs, ys, q):
    x = np.array(xs)
    assume(np.min(np.diff(np.sort(x))) > 1e-9)  # closer nodes are refused (NODE_SPACING)
    y = np.array(ys[: x.size])
    v = interpolate.get("linear")(x, y, np.array([q]))[0]
    assert y.min() - 1e-12 <= v <= y.max() + 1e-12


def test_forward_differences_equal_divided_on_equidistant_nodes():
    x = np.linspace(0, 0.96, 13)
    y = np.cos(4 * x)
    q = np.linspace(0, 0.96, 50)
    np.testing.assert_allclose(
        interpolate.get("newton-forward")(x, y, q), interpolate.get("newton")(x, y, q), atol=1e-9
    )


def test_forward_differences_refuse_unequal_spacing():
    with pytest.raises(InputError, match="equidistant"):
        interpolate.get("newton-forward")(np.array([0.0, 0.1, 0.3]), np.ones(3), np.array([0.2]))


def test_incremental_newton_keeps_coefficients():
    x = np.array([0.0, 0.3, 0.5, 0.9, 1.4])
    y = np.exp(x)
    poly = interpolate.NewtonPolynomial()
    seen = []
    for xi, yi in zip(x, y, strict=True):
        poly.add(xi, yi)
        assert poly.coefficients[: len(seen)] == seen  # earlier coefficients untouched
        seen = list(poly.coefficients)
    np.testing.assert_allclose(poly.coefficients, interpolate.divided_differences(x, y))
    q = np.linspace(0, 1.4, 9)
    np.testing.assert_allclose(poly(q), KroghInterpolator(x, y)(q), rtol=1e-12)


def test_global_polynomial_oscillates_and_windowed_does_not():
    """Runge: a degree-12 polynomial through 13 nodes of a smooth step overshoots a lot."""
    x = np.linspace(-1, 1, 13)
    y = 1 / (1 + 25 * x**2)
    q = np.linspace(-1, 1, 401)
    glob = interpolate.get("newton")(x, y, q)
    local = interpolate.get("local-cubic")(x, y, q)
    assert glob.max() > 3.0 or glob.min() < -3.0
    assert -0.1 < local.min() and local.max() < 1.1


def test_unknown_name_lists_known():
    with pytest.raises(UnknownNameError, match="known: linear, lagrange"):
        interpolate.get("quintic")


def test_paper_midpoint_rule():
    t = np.linspace(0, 0.96, 13)
    tip = np.column_stack([10 + 50 * t, 100 - 30 * t**2])
    mids = interpolate.paper_midpoints(t)
    got, mode = interpolate.paper_inbetween(t, tip, mids, "newton")
    assert mode == "y-of-x"
    np.testing.assert_allclose(got[:, 0], 0.5 * (tip[:-1, 0] + tip[1:, 0]), atol=1e-12)
    x = got[:, 0]
    np.testing.assert_allclose(got[:, 1], 100 - 30 * ((x - 10) / 50) ** 2, atol=1e-9)


def test_paper_scheme_nonmonotonic_x():
    t = np.linspace(0, 1, 6)
    tip = np.column_stack([np.sin(3 * t), t])  # X rises then falls
    with pytest.raises(InputError, match="not monotonic"):
        interpolate.paper_inbetween(t, tip, t, "linear", on_nonmonotonic="error")
    got, mode = interpolate.paper_inbetween(t, tip, t, "newton")
    assert mode == "time"
    np.testing.assert_allclose(got, tip, atol=1e-9)
