"""A finger the live loop loses, filled in while the others arrive (``--on-finger-loss``).

A finger is lost at a key frame when one of the joints its key frame needs has had no
value for ``stale_cycles`` cycle times (its frames stopped, or its sensors are flagged
faulty: :mod:`ocp_hand.glove.decode`) while another finger's key frame is complete. Its key
frame is then made from its **anchor**, the last key frame in which it was measured:

* ``hold``: the anchor's values;
* ``synergy`` (the default): the conditional mean given the present fingers now plus the
  finger's residual at the anchor (measured minus the conditional mean then), so that with
  the ``change`` model the anchor moves by the conditional mean of the finger's change
  given the others' change since (:mod:`ocp_hand.synergy.repair`); a joint the model lacks
  keeps its anchor value.

Either way the values are clipped into the finger's bounds, and the setpoints they give go
through the rig's limiter (bounds and rate limits) as every setpoint does. The whole glove
lost is not a finger loss: the loop holds and ramps as before.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..errors import InputError, unknown_name
from ..model import Hand
from ..synergy.model import SynergyModel, channel_of

ON_FINGER_LOSS: tuple[str, ...] = ("synergy", "hold")
"""What a lost finger's key frames are made of (the first is the default)."""

Angles = dict[str, tuple[float, ...]]
"""``finger -> the key frame's value of each joint`` [deg]."""


class FingerLossRepair:
    """Key frames of lost fingers (see the module docstring).

    Parameters
    ----------
    hand : Hand
        The problem's hand (joints and bounds).
    mode : str
        One of :data:`ON_FINGER_LOSS`.
    model : SynergyModel, optional
        Needed for ``synergy``.
    """

    def __init__(self, hand: Hand, mode: str, model: SynergyModel | None = None):
        if mode not in ON_FINGER_LOSS:
            raise unknown_name("--on-finger-loss", mode, ON_FINGER_LOSS)
        if mode == "synergy" and model is None:
            raise InputError("live: --on-finger-loss synergy needs a synergy model")
        self.mode = mode
        self.model = model
        self.hand = hand
        self._anchor: dict[str, Angles] = {}
        self._gain: dict[tuple[str, tuple[str, ...]], np.ndarray] = {}
        self._lo = {f.name: np.degrees(f.lower_rad) for f in hand.fingers}
        self._hi = {f.name: np.degrees(f.upper_rad) for f in hand.fingers}
        self._channels: dict[str, list[tuple[int, int]]] = {}
        """``finger -> (joint index, model channel)`` of its joints the model has."""
        for f in hand.fingers:
            pairs = []
            if model is not None:
                for k, j in enumerate(f.joints):
                    ch = channel_of(f.name, j, f.dim == 3)
                    if ch in model.channels:
                        pairs.append((k, model.channels.index(ch)))
            self._channels[f.name] = pairs

    def observe(self, angles: Mapping[str, tuple[float, ...]], measured: tuple[str, ...]) -> None:
        """A key frame that was sent: it becomes the anchor of its ``measured`` fingers."""
        snapshot = dict(angles)
        for f in measured:
            self._anchor[f] = snapshot

    def can_fill(self, finger: str) -> bool:
        """Whether ``finger`` was ever measured (a lost finger needs an anchor)."""
        return finger in self._anchor

    def fill(self, present: Mapping[str, tuple[float, ...]], lost: tuple[str, ...]) -> Angles:
        """Key-frame values of the ``lost`` fingers given the ``present`` ones' (measured)."""
        out: Angles = {}
        for f in lost:
            anchor = self._anchor[f]
            own = np.array(anchor[f], dtype=float)
            if self.mode == "synergy" and self._channels[f]:
                own = self._moved(f, own, anchor, present)
            finite = np.isfinite(own)
            own[finite] = np.clip(own[finite], self._lo[f][finite], self._hi[f][finite])
            out[f] = tuple(float(v) for v in own)
        return out

    def _moved(
        self,
        finger: str,
        own: np.ndarray,
        anchor: Mapping[str, tuple[float, ...]],
        present: Mapping[str, tuple[float, ...]],
    ) -> np.ndarray:
        model = self.model
        assert model is not None
        seen_fingers = tuple(g for g in present if g in anchor and self._channels.get(g))
        if not seen_fingers:
            return own
        seen = tuple(c for g in seen_fingers for _, c in self._channels[g])
        lost = tuple(c for _, c in self._channels[finger])
        key = (finger, seen_fingers)
        gain = self._gain.get(key)
        if gain is None:
            gain = self._gain[key] = model.regression(seen, lost)
        now = np.array([present[g][k] for g in seen_fingers for k, _ in self._channels[g]])
        then = np.array([anchor[g][k] for g in seen_fingers for k, _ in self._channels[g]])
        cols = [k for k, _ in self._channels[finger]]
        residual = own[cols] - model.conditional_mean(seen, then, lost, gain)
        out = own.copy()
        out[cols] = model.conditional_mean(seen, now, lost, gain) + residual
        return out


__all__ = ["ON_FINGER_LOSS", "FingerLossRepair"]
