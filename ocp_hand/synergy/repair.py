"""Estimates of a lost finger's joints from the others (the synergy model) and from its own
key frames (PCHIP), offline across a gap and live after a loss.

Offline, a gap of ``m`` lost key frames between the finger's key frames at ``t0`` and ``t1``
gets ``w * synergy + (1 - w) * pchip`` with ``w`` the model's rule
(:meth:`~ocp_hand.synergy.model.SynergyModel.weight`), where

* ``synergy(t) = cond(t) + r0 + (r1 - r0) (t - t0) / (t1 - t0)``: the conditional mean given
  the other fingers at ``t``, plus the finger's residual (measured minus conditional mean)
  at the gap's ends, interpolated linearly (one end held at the clip's start or end);
* ``pchip(t)``: PCHIP through the finger's own key frames.

Live, a finger lost since its last key frame at ``t0`` gets ``cond(t) + r0``: with the
``change`` model, its last frame moved by the conditional mean of its change given the
others' change since ``t0``.
"""

from __future__ import annotations

import numpy as np

from .model import SynergyModel


def residual_bridge(
    t_s: np.ndarray,
    t0: float | None,
    r0: np.ndarray | None,
    t1: float | None,
    r1: np.ndarray | None,
) -> np.ndarray:
    """The residual at times ``t_s`` inside a gap: linear from ``r0`` at ``t0`` to ``r1`` at
    ``t1``, the one end held where the other is None (both None: 0), ``(k, j)``."""
    t = np.asarray(t_s, dtype=float)[:, None]
    if r0 is not None and r1 is not None and t0 is not None and t1 is not None:
        w = (t - t0) / (t1 - t0)
        return np.asarray(r0) + (np.asarray(r1) - np.asarray(r0)) * w
    r = r0 if r0 is not None else r1
    if r is None:
        return np.zeros((t.shape[0], 0))
    return np.broadcast_to(np.asarray(r, dtype=float), (t.shape[0], np.size(r))).copy()


def pchip_across(t_known: np.ndarray, y_known: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """PCHIP through ``(t_known, y_known)`` (``(n, j)``, n >= 2) at ``t_s``, held constant
    outside the known span (a gap at a clip's start or end)."""
    from scipy.interpolate import PchipInterpolator

    t = np.clip(np.asarray(t_s, dtype=float), t_known[0], t_known[-1])
    return np.asarray(PchipInterpolator(t_known, y_known, axis=0)(t))


class LiveRepair:
    """Live estimates of lost fingers from the others' newest key frame.

    Parameters
    ----------
    model : SynergyModel
        The model and its live rule.
    seen : tuple of int
        Model channels present in a key frame (every channel the glove sends).
    """

    def __init__(self, model: SynergyModel, seen: tuple[int, ...]):
        self.model = model
        self.seen = seen
        self._gain: dict[tuple[tuple[int, ...], tuple[int, ...]], np.ndarray] = {}

    def gain(self, seen: tuple[int, ...], lost: tuple[int, ...]) -> np.ndarray:
        """The conditional mean's gain for these channels (cached)."""
        key = (seen, lost)
        g = self._gain.get(key)
        if g is None:
            g = self._gain[key] = self.model.regression(seen, lost)
        return g

    def conditional(
        self, seen: tuple[int, ...], values: np.ndarray, lost: tuple[int, ...]
    ) -> np.ndarray:
        """Conditional mean of ``lost`` given ``values`` of ``seen`` [deg]."""
        m = self.model.mean_deg
        return m[list(lost)] + (np.asarray(values) - m[list(seen)]) @ self.gain(seen, lost).T


__all__ = ["LiveRepair", "pchip_across", "residual_bridge"]
