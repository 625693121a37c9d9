"""Hand synergies: a model of how fingers move together, fitted from recordings, that fills
in a finger the glove loses (offline across a gap, live after a loss).

=================  ==============================================================
``model``          :mod:`ocp_hand.synergy.model`: the Gaussian, its rule, its file
``fit``            :mod:`ocp_hand.synergy.fit`: fitting both from recordings
``evaluate``       :mod:`ocp_hand.synergy.evaluate`: gaps on recordings, scored
``repair``         :mod:`ocp_hand.synergy.repair`: the estimates, on key frames
=================  ==============================================================
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from .model import CHANNELS, SynergyModel, channel_of, default_model_path, load_model

if TYPE_CHECKING:
    from ..keyframes import KeyFrames


def needed_channels(keyframes: KeyFrames) -> tuple[str, ...]:
    """The model channels (:data:`~ocp_hand.synergy.model.CHANNELS`) that ``keyframes``
    give a value of (their joints with angles)."""
    out = []
    for name, kf in keyframes.fingers.items():
        if kf.angles_deg is None:
            continue
        for col, joint in enumerate(kf.joints):
            ch = channel_of(name, joint, kf.three_d)
            if ch in CHANNELS and not bool(np.all(np.isnan(kf.angles_deg[:, col]))):
                out.append(ch)
    return tuple(out)


def load_checked(
    path: str | os.PathLike[str] | None, needed: Iterable[str], whose: str
) -> tuple[SynergyModel, str]:
    """The model at ``path`` (None: the shipped one) and its name, checked to have every
    channel of ``needed`` (what ``whose`` gives values of).

    Raises
    ------
    InputError
        A file that is not a model, or a model without some of the needed channels.
    """
    p = default_model_path() if path is None else path
    model = load_model(p)
    lacks = [c for c in needed if c not in model.channels]
    if lacks:
        raise InputError(
            f"{p}: the synergy model is for other channels ({', '.join(model.channels)}); "
            f"{whose} needs {', '.join(lacks)}"
        )
    return model, "shipped model" if path is None else str(p)


def load_for_keyframes(
    path: str | os.PathLike[str] | None, keyframes: KeyFrames
) -> tuple[SynergyModel, str]:
    """:func:`load_checked` for the channels ``keyframes`` give (:func:`needed_channels`)."""
    return load_checked(path, needed_channels(keyframes), keyframes.source)


__all__ = ["load_checked", "load_for_keyframes", "needed_channels"]
