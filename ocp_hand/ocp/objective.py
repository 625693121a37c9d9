"""The trajectory optimisation's objective, as named quadratic terms.

The objective of one finger is one constant quadratic form ``1/2 z'Hz + g'z + c`` in the
spline's unknowns (:mod:`ocp_hand.ocp.formulation`), the weighted sum of the registered
terms (:data:`TERMS`), each of the form ``w * |L z - R v|^2`` with ``v`` the glove's
reference (each joint's key-frame angles and their PCHIP slopes, values first). A term
gives, once per key-frame shape and without its weight:

* its Hessian: a 6 x 6 block a segment (``integral (L q)^2`` over the segment, in the
  segment's end values (q0, v0, a0, q1, v1, a1)) and/or a 3 x 3 block a knot;
* its reference bands: ``L'R`` (``cross_band``, the linear term ``g = -2 cross v``) and
  ``R'R`` (``gram_band``, the constant ``c = v' gram v``), by bands, since a knot meets only
  its neighbours.

:func:`objective_shape` sums the active terms, weighted, into the Hessian's entries and
one pair of bands, which the numpy path (:func:`linear_term`), the compiled kernel
(:func:`ocp_hand.ocp.kernel.linear_term`) and IPOPT (through the formulation's ``H``,
``g``, ``c``) all read. Adding a quadratic term is one :class:`QuadraticTerm` subclass and
:func:`register_term`.

Band layout: ``cross_band[k, d, t, m]`` is the entry of row (knot k, order d) and column
(knot k + t - 1, value m = 0 or slope m = 1); ``gram_band[k, m, t, m2]`` that of (knot k,
m) and (knot k + t - 1, m2) (:func:`band_times`).

The fingertip tracking term (``w_track``) is not quadratic in ``z``; IPOPT alone takes it
(:data:`NON_QUADRATIC`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar

import numpy as np

from ..options import OcpOptions
from . import spline

Weights = tuple[tuple[str, float], ...]
"""The active terms and their weights, ``((name, weight), ...)`` in registry order."""


class QuadraticTerm(ABC):
    """One term ``w * |L z - R v|^2`` of the objective, without its weight ``w``."""

    name: ClassVar[str]
    """Its name in :data:`TERMS`."""

    @abstractmethod
    def weight(self, options: OcpOptions) -> float:
        """Its weight under ``options`` (0: not in the objective)."""

    def segment_block(self, h: np.ndarray) -> np.ndarray | None:
        """``(S, 6, 6)``: its ``integral (L q)^2`` over each segment of scaled length
        ``h`` (S,), in the segment's (q0, v0, a0, q1, v1, a1), one joint; None: none."""
        return None

    def knot_block(self) -> np.ndarray | None:
        """``(3, 3)``: its block at every knot in (q, v, a), one joint; None: none."""
        return None

    def reference_bands(self, h: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Its ``L'R`` (K, 3, 3, 2) and ``R'R`` (K, 2, 3, 2) for knots ``h`` apart (see the
        module docstring for the layout); None: the term has no reference."""
        return None


class Jerk(QuadraticTerm):
    """``w_jerk * integral (d^3 q / dt^3)^2 dt`` (exact: Gauss-Legendre)."""

    name = "jerk"

    def weight(self, options: OcpOptions) -> float:
        return float(options.w_jerk)

    def segment_block(self, h: np.ndarray) -> np.ndarray:
        return spline.gram(h, 3)


class Regulariser(QuadraticTerm):
    """``w_reg * integral (q - q_ref)^2 dt``, ``q_ref`` the PCHIP of the key frames (a
    cubic Hermite spline of the values and slopes at the knots)."""

    name = "regulariser"

    def weight(self, options: OcpOptions) -> float:
        return float(options.w_reg)

    def segment_block(self, h: np.ndarray) -> np.ndarray:
        return spline.gram(h, 0)

    def reference_bands(self, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _pchip_bands(h)


class AngleTarget(QuadraticTerm):
    """``w_angles * sum_k |q(t_k) - q_glove_k|^2``: the soft key-frame angles, in mode
    ``both`` only."""

    name = "angles"

    def weight(self, options: OcpOptions) -> float:
        return float(options.w_angles) if options.keyframe_mode == "both" else 0.0

    def knot_block(self) -> np.ndarray:
        block = np.zeros((3, 3))
        block[0, 0] = 1.0
        return block

    def reference_bands(self, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        K = h.size + 1
        cross, gram = np.zeros((K, 3, 3, 2)), np.zeros((K, 2, 3, 2))
        cross[:, 0, 1, 0] = 1.0  # the knot's value against its own glove angle
        gram[:, 0, 1, 0] = 1.0
        return cross, gram


TERMS: dict[str, QuadraticTerm] = {t.name: t for t in (Jerk(), Regulariser(), AngleTarget())}
"""The objective's quadratic terms, by name."""

NON_QUADRATIC = ("w_track",)
"""Options of the terms that are not quadratic in the unknowns (IPOPT only)."""


def register_term(term: QuadraticTerm) -> None:
    """Add ``term`` to the objective (under its name); every solver then takes it."""
    TERMS[term.name] = term


def active_terms(options: OcpOptions) -> Weights:
    """The terms in the objective under ``options`` and their weights."""
    weights = ((name, term.weight(options)) for name, term in TERMS.items())
    return tuple((name, w) for name, w in weights if w > 0.0)


def angle_weight(terms: Weights) -> float:
    """The angle target's weight in ``terms`` (0: none, so that ``H`` is only positive
    semidefinite: the key frames' redundant directions are free)."""
    return dict(terms).get(AngleTarget.name, 0.0)


def non_quadratic(options: OcpOptions) -> tuple[str, ...]:
    """The non-quadratic terms in the objective under ``options``."""
    return tuple(name for name in NON_QUADRATIC if getattr(options, name) > 0)


@dataclass(frozen=True)
class ObjectiveShape:
    """What a key-frame shape fixes of the weighted objective."""

    rows: np.ndarray
    """The Hessian's nonzero entries: rows (m,)."""
    cols: np.ndarray
    """Their columns (m,)."""
    vals: np.ndarray
    """Their values (m,)."""
    cross_band: np.ndarray
    """The weighted ``L'R`` bands (K, 3, 3, 2): ``g = -2 cross v``."""
    gram_band: np.ndarray
    """The weighted ``R'R`` bands (K, 2, 3, 2): ``c = v' gram v``."""


@lru_cache(maxsize=64)
def objective_shape(h_key: bytes, nj: int, terms: Weights) -> ObjectiveShape:
    """The weighted sum of ``terms`` for knots spaced ``h_key`` (scaled lengths as
    :func:`~ocp_hand.ocp.formulation.knot_spacing` gives them) and ``nj`` free joints."""
    hv = np.frombuffer(h_key)
    S, K = hv.size, hv.size + 1
    B = 3 * nj
    n = K * B
    segment = np.zeros((S, 6, 6))
    knot = np.zeros((3, 3))
    cross_band, gram_band = np.zeros((K, 3, 3, 2)), np.zeros((K, 2, 3, 2))
    for name, w in terms:
        term = TERMS[name]
        if (block := term.segment_block(hv)) is not None:
            segment += w * block
        if (diag := term.knot_block()) is not None:
            knot += w * diag
        if (bands := term.reference_bands(hv)) is not None:
            cross_band += w * bands[0]
            gram_band += w * bands[1]
    seg = np.repeat(np.arange(S), nj)
    jj = np.tile(np.arange(nj), S)
    k = seg[:, None] + np.array([0, 0, 0, 1, 1, 1])[None, :]
    seg_idx = k * B + 3 * jj[:, None] + np.array([0, 1, 2, 0, 1, 2])[None, :]
    rows = np.repeat(seg_idx[:, :, None], 6, axis=2).ravel()
    cols = np.repeat(seg_idx[:, None, :], 6, axis=1).ravel()
    vals = 2.0 * np.repeat(segment, nj, axis=0).ravel()
    d_row, d_col = np.nonzero(knot)
    if d_row.size:
        base = (np.arange(K)[:, None] * B + 3 * np.arange(nj)[None, :]).ravel()
        rows = np.concatenate([rows, (base[:, None] + d_row[None, :]).ravel()])
        cols = np.concatenate([cols, (base[:, None] + d_col[None, :]).ravel()])
        vals = np.concatenate([vals, np.tile(2.0 * knot[d_row, d_col], base.size)])
    key = rows * n + cols
    uniq, inv = np.unique(key, return_inverse=True)
    return ObjectiveShape(
        uniq // n,
        uniq % n,
        np.bincount(inv, weights=vals, minlength=uniq.size),
        cross_band,
        gram_band,
    )


def _pchip_bands(hv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The regulariser's reference bands: ``integral r' herm`` and ``integral herm'
    herm`` over each segment (Gauss-Legendre), ``r`` the spline's value rows and ``herm``
    the cubic Hermite basis of the PCHIP, gathered by knot."""
    S, K = hv.size, hv.size + 1
    x, w = spline.gauss_legendre(spline.GAUSS_POINTS)
    tau = 0.5 * (x + 1.0)
    weights = 0.5 * w[None, :] * hv[:, None]
    r = spline.rows(np.tile(tau, (S, 1)), np.repeat(hv[:, None], tau.size, axis=1), 0)
    u = tau[None, :]
    hs = hv[:, None]
    herm = np.stack(
        np.broadcast_arrays(
            (1 + 2 * u) * (1 - u) ** 2,
            hs * u * (1 - u) ** 2,
            u**2 * (3 - 2 * u),
            hs * u**2 * (u - 1),
        ),
        axis=-1,
    )
    proj = np.einsum("sgi,sgb->sbi", r * weights[:, :, None], herm)  # (S, 4, 6)
    # where (y0, d0, y1, d1) of segment s sit in v, and where its end values sit in z
    seg = np.arange(S)
    v_col = np.stack([seg, K + seg, seg + 1, K + seg + 1], axis=1)  # (S, 4)
    z_row = np.concatenate(
        [3 * seg[:, None] + np.arange(3), 3 * (seg[:, None] + 1) + np.arange(3)], axis=1
    )
    # by bands: segment s joins knots s and s + 1, so every entry is of a knot and itself
    # or a neighbour (linear in the clip, where the dense (3K, 2K) product is quadratic)
    z_knot, z_order = np.divmod(z_row, 3)  # (S, 6)
    v_knot, v_kind = v_col % K, v_col // K  # (S, 4)
    cross_band = np.zeros((K, 3, 3, 2))
    np.add.at(
        cross_band,
        (
            z_knot[:, None, :],
            z_order[:, None, :],
            (v_knot[:, :, None] - z_knot[:, None, :] + 1),
            v_kind[:, :, None],
        ),
        proj,
    )
    pair = np.einsum("sgb,sgc,sg->sbc", herm, herm, weights)  # (S, 4, 4)
    gram_band = np.zeros((K, 2, 3, 2))
    np.add.at(
        gram_band,
        (
            v_knot[:, :, None],
            v_kind[:, :, None],
            (v_knot[:, None, :] - v_knot[:, :, None] + 1),
            v_kind[:, None, :],
        ),
        pair,
    )
    return cross_band, gram_band


def band_times(band: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A reference band (``cross_band`` or ``gram_band``, shape (K, rows, 3, 2)) times
    ``v`` (2 K, nj): the K values, then the K slopes, of each joint.

    Returns
    -------
    ndarray, shape (K, rows, nj)
        Entry ``[k, d, j]``: row (knot k, d) of the product, column j.
    """
    K = band.shape[0]
    vv = np.zeros((2, K + 2, v.shape[1]))
    vv[:, 1:-1] = v.reshape(2, K, -1)  # zero past either end
    return sum(
        (np.einsum("kdm,mkj->kdj", band[:, :, t, :], vv[:, t : t + K]) for t in range(3)),
        start=np.zeros((K, band.shape[1], v.shape[1])),
    )


def linear_term(
    shape: ObjectiveShape, q_glove: np.ndarray, slopes: np.ndarray
) -> tuple[np.ndarray, float]:
    """The objective's linear term ``g`` (n,) and constant for the glove's angles
    ``q_glove`` (K, nj) [rad] and the reference's slopes (K, nj) (scaled time)."""
    K = q_glove.shape[0]
    v = np.concatenate([q_glove, slopes])  # (2 K, nj)
    g = -2.0 * band_times(shape.cross_band, v).transpose(0, 2, 1)
    gram_v = band_times(shape.gram_band, v).transpose(1, 0, 2).reshape(2 * K, -1)
    return g.ravel(), float(np.sum(v * gram_v))


__all__ = [
    "NON_QUADRATIC",
    "TERMS",
    "AngleTarget",
    "Jerk",
    "ObjectiveShape",
    "QuadraticTerm",
    "Regulariser",
    "Weights",
    "active_terms",
    "angle_weight",
    "band_times",
    "linear_term",
    "non_quadratic",
    "objective_shape",
    "register_term",
]
