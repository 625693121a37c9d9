"""Hand model: the closed-form forward kinematics, the paper's matrix product, lengths."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import closed_form_points
from hypothesis import given, settings
from hypothesis import strategies as st

from ocp_hand.anthropometry import BUCHHOLZ_1992, FINGERS, paper_lengths
from ocp_hand.errors import InputError, UnknownNameError
from ocp_hand.model import (
    fk_expression,
    forward_kinematics,
    make_finger,
    paper_matrix_product_tip,
    tips_and_jacobians,
)

LENGTHS = paper_lengths(180.0)


def test_paper_ratio():
    assert LENGTHS == pytest.approx((80.0, 50.0, 30.0, 20.0))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-180, 180), min_size=4, max_size=4))
def test_fk_matches_independent_closed_form(q_deg):
    pts = forward_kinematics(np.radians(q_deg), LENGTHS).ravel()
    np.testing.assert_allclose(pts, closed_form_points(np.array(q_deg), LENGTHS)[0], atol=1e-9)


def test_fk_vectorised_over_frames():
    rng = np.random.default_rng(1)
    q = rng.uniform(-1, 2, size=(37, 4))
    pts = forward_kinematics(q, LENGTHS)
    assert pts.shape == (37, 4, 2)
    np.testing.assert_allclose(
        pts.reshape(37, 8), closed_form_points(np.degrees(q), LENGTHS), atol=1e-9
    )


def test_link_lengths_are_preserved():
    q = np.radians([45, 30, 60, 20])
    tip, dip, pip, mcp = forward_kinematics(q, LENGTHS)
    seg = [
        np.linalg.norm(mcp),
        np.linalg.norm(pip - mcp),
        np.linalg.norm(dip - pip),
        np.linalg.norm(tip - dip),
    ]
    np.testing.assert_allclose(seg, LENGTHS, atol=1e-12)


def test_paper_matrix_product_does_not_give_closed_form():
    """The paper's printed 4x4 product differs from its closed form; we use the closed form."""
    th = np.radians([20.0, 30.0, 40.0, 45.0])  # paper order th1..th4 (dip, pip, mcp, cmc)
    l_paper = (20.0, 30.0, 50.0, 80.0)  # L1..L4
    product = paper_matrix_product_tip(th, l_paper)
    ours = forward_kinematics(np.radians([45.0, 40.0, 30.0, 20.0]), LENGTHS)[0]
    assert np.linalg.norm(product - ours) > 1.0  # mm: they disagree by far more than rounding
    # and it is the closed form of section 2.3 that ours reproduces
    np.testing.assert_allclose(ours, closed_form_points(np.array([45, 40, 30, 20]), LENGTHS)[0, :2])


@pytest.mark.parametrize("finger", FINGERS)
def test_anthropometric_lengths(finger):
    f = make_finger(finger, lengths="anthropometric", hand_length_mm=200.0)
    np.testing.assert_allclose(f.lengths_mm, [200.0 * v for v in BUCHHOLZ_1992[finger]])
    if finger == "thumb":
        assert f.lengths_mm[2] == 0.0
        assert f.fixed_deg["pip"] == 0.0
        assert 2 not in f.free_joints()
    else:
        assert "pip" not in f.fixed_deg


def test_finger_errors():
    with pytest.raises(UnknownNameError, match="known: thumb, index"):
        make_finger("pinky")
    with pytest.raises(InputError, match="outside its bounds"):
        make_finger("index", fixed_deg={"mcp": 90.0})
    with pytest.raises(UnknownNameError, match="length model"):
        make_finger("index", lengths="giant")


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=4, max_size=4))
def test_numpy_tips_and_jacobians_are_the_casadi_expression(q):
    """The vectorised closed form equals the FK expression and its CasADi Jacobian."""
    lengths = (80.0, 50.0, 30.0, 20.0)
    x = ca.SX.sym("q", 4)
    tip = fk_expression(x, ca.DM(list(lengths)))[0:2]
    f = ca.Function("f", [x], [tip, ca.jacobian(tip, x)])
    ref_tip, ref_jac = (np.asarray(v) for v in f(q))
    tips, jac = tips_and_jacobians(np.array([q]), lengths)
    np.testing.assert_allclose(tips[0], ref_tip.ravel(), atol=1e-10)
    np.testing.assert_allclose(jac[0], ref_jac, atol=1e-10)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=4, max_size=4))
def test_numpy_forward_kinematics_is_the_casadi_expression(q):
    lengths = (80.0, 50.0, 30.0, 20.0)
    x = ca.SX.sym("q", 4)
    ref = np.asarray(ca.Function("f", [x], [fk_expression(x, ca.DM(list(lengths)))])(q))
    np.testing.assert_allclose(
        forward_kinematics(np.array(q), lengths), ref.reshape(4, 2), atol=1e-10
    )
    np.testing.assert_allclose(
        forward_kinematics(np.array([q, q]), lengths)[1], ref.reshape(4, 2), atol=1e-10
    )


@pytest.mark.slow
@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-2.0, 2.0), min_size=4, max_size=4),
    st.sampled_from([None, 0.5, 1.0]),
)
def test_the_kernels_fingertip_and_jacobian_are_the_casadi_expression(q, couple):
    """The compiled kernel's fingertip and Jacobian in the free joints (cmc fixed; dip free
    or coupled, dip = couple * pip) equal the FK expression and its CasADi Jacobian through
    the same elimination."""
    from ocp_hand.ocp.kernel.kinematics import _fk

    lengths = np.array([80.0, 50.0, 30.0, 20.0])
    free = np.array([1, 2] if couple is not None else [1, 2, 3], dtype=np.int64)
    nj = free.size
    u = ca.SX.sym("u", nj)
    full = [ca.DM(q[0]), u[0], u[1], couple * u[1] if couple is not None else u[2]]
    tip = fk_expression(ca.vertcat(*full), ca.DM(list(lengths)))[0:2]
    f = ca.Function("f", [u], [tip, ca.jacobian(tip, u)])
    values = [q[1], q[2]] + ([q[3]] if couple is None else [])
    ref_tip, ref_jac = (np.asarray(v) for v in f(values))
    B = 3 * nj
    z = np.zeros(2 * B)  # two knots; the second one's values
    z[B + 3 * np.arange(nj)] = values
    fixed = np.array([q[0], 0.0, 0.0, 0.0])
    jac = np.zeros((2, nj))
    work = np.full(20, np.nan)  # scratch whose old contents are never read
    x, y = _fk(z, 1, B, nj, free, fixed, np.nan if couple is None else couple, lengths, jac, work)
    np.testing.assert_allclose([x, y], ref_tip.ravel(), atol=1e-10)
    np.testing.assert_allclose(jac, ref_jac, atol=1e-10)
