"""Fitting a synergy model and its offline rule from CyberGlove recordings.

The Gaussian is fitted on a :data:`RESAMPLE_S` resampling of every training repetition
(so that cells sampled every 6 ms and every 30 ms weigh alike): the ``change`` kind on the
differences at :data:`LAGS_S` and their negatives, the ``posture`` kind on the angles.

The offline rule (:attr:`~ocp_hand.synergy.model.SynergyModel.offline_weight`) is fitted on
the same training subjects' gaps (:mod:`ocp_hand.synergy.evaluate`): for each finger and
gap length of ``m`` key frames in :data:`RULE_FRAMES`, the weight ``w`` in
:data:`WEIGHTS` whose blend ``w * synergy + (1 - w) * pchip`` has the least median error;
a length between two fitted ones takes the shorter one's weight (the more cautious: the
weight grows with the gap).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .._versions import ocp_hand_version
from ..anthropometry import FINGERS
from ..errors import InputError, unknown_name
from ..sources.cyberglove import SUBJECTS, Repetition
from .evaluate import FIT_MAX_FRAMES, clip_of, gap_errors, resampled
from .model import CHANNELS, SynergyModel, fit_gaussian

RESAMPLE_S = 0.02
"""Resampling step of the training recordings [s]."""
LAGS_S: tuple[float, ...] = (0.08, 0.24, 0.48, 1.0)
"""Lags of the ``change`` model's differences [s]."""
KINDS: tuple[str, ...] = ("change", "posture")
"""Kinds of model (see :mod:`ocp_hand.synergy.model`)."""
RULE_FRAMES: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 8, 10, 13, FIT_MAX_FRAMES)
"""Gap lengths [key frames] the offline rule is fitted at."""
WEIGHTS = np.linspace(0.0, 1.0, 11)
"""Synergy weights the offline rule chooses from."""
DATA_SET = "West and Hogan, CyberGlove reach-to-grasp (Zenodo 10.5281/zenodo.14532969)"


def training_samples(reps: Sequence[Repetition], kind: str) -> np.ndarray:
    """The rows the Gaussian of ``kind`` is fitted on, ``(n, len(CHANNELS))`` [deg]."""
    if kind not in KINDS:
        raise unknown_name("synergy model kind", kind, KINDS)
    xs = [resampled(r, RESAMPLE_S) for r in reps]
    if kind == "posture":
        return np.vstack(xs)
    lags = [round(lag / RESAMPLE_S) for lag in LAGS_S]
    d = [x[k:] - x[:-k] for x in xs for k in lags if x.shape[0] > k]
    stacked = np.vstack(d)
    return np.vstack([stacked, -stacked])


def fit_rule(
    model: SynergyModel, reps: Sequence[Repetition], frames: Sequence[int] = RULE_FRAMES
) -> dict[str, np.ndarray]:
    """The offline rule of ``model`` fitted on the gaps of ``reps`` (see the module
    docstring): ``finger -> (FIT_MAX_FRAMES,)`` weights."""
    clips = [clip_of(r, model.period_s) for r in reps]
    out = {}
    for finger in FINGERS:
        fitted: dict[int, float] = {}
        for m in frames:
            _, est = gap_errors(model, clips, finger, m)
            truth = est["truth"]
            if not truth:
                continue
            syn = np.stack(est["synergy"])
            pch = np.stack(est["pchip"])
            tr = np.stack(truth)
            med = [
                float(np.median(np.sqrt(np.mean((w * syn + (1 - w) * pch - tr) ** 2, axis=(1, 2)))))
                for w in WEIGHTS
            ]
            fitted[m] = float(WEIGHTS[int(np.argmin(med))])
        w = np.zeros(FIT_MAX_FRAMES)
        last = 0.0
        for m in range(1, FIT_MAX_FRAMES + 1):
            last = fitted.get(m, last)
            w[m - 1] = last
        out[finger] = w
    return out


def fit_model(
    reps: Sequence[Repetition],
    exclude_subject: int | None = None,
    kind: str = "change",
    period_s: float = 0.08,
    command: str = "",
    rule: bool = True,
) -> SynergyModel:
    """A model fitted on ``reps`` without ``exclude_subject`` (1-7), with its offline rule
    (unless ``rule`` is False: then every weight is 1).

    Raises
    ------
    InputError
        A subject out of range, an unknown kind, or no repetition left to fit on.
    """
    if exclude_subject is not None and not 1 <= exclude_subject <= SUBJECTS:
        raise InputError(
            f"--exclude-subject must be a subject of the recordings, 1 to {SUBJECTS}; "
            f"got {exclude_subject}"
        )
    train = [r for r in reps if r.subject != exclude_subject]
    if not train:
        raise InputError("synergy fit: no repetition to fit on")
    x = training_samples(train, kind)
    mean, cov = fit_gaussian(x)
    if kind == "change":
        mean = np.zeros_like(mean)  # the differences and their negatives: 0 exactly
    subjects = sorted({r.subject for r in train})
    provenance: dict[str, Any] = {
        "data_set": DATA_SET,
        "kind": kind,
        "lags_s": list(LAGS_S) if kind == "change" else [],
        "resample_s": RESAMPLE_S,
        "subjects": subjects,
        "excluded_subject": exclude_subject,
        "repetitions": len(train),
        "rows": int(x.shape[0]),
        "command": command,
        "ocp_hand": ocp_hand_version(),
    }
    model = SynergyModel(CHANNELS, mean, cov, period_s, {}, provenance)
    weights = fit_rule(model, train) if rule else {f: np.ones(FIT_MAX_FRAMES) for f in FINGERS}
    return SynergyModel(CHANNELS, mean, cov, period_s, weights, provenance)


__all__ = ["KINDS", "LAGS_S", "RESAMPLE_S", "RULE_FRAMES", "fit_model", "fit_rule"]
