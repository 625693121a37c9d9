"""A hand-synergy model: one Gaussian over the glove's joint channels, and the rules that
say when to trust it.

Fingers move together: the first few principal components of the joint angles carry most
of a grasp's variance (postural synergies). The model is a mean ``mu`` and covariance ``S``
over the channels (:data:`CHANNELS`, [deg]); a finger whose frames are lost is estimated
from the channels that are present by the Gaussian's conditional mean

    ``x_lost | x_seen = mu_lost + S_lost,seen S_seen,seen^-1 (x_seen - mu_seen)``

plus the finger's own residual (measured minus that mean) at the gap's ends
(:mod:`ocp_hand.synergy.repair`). Two kinds are fitted (:mod:`ocp_hand.synergy.fit`):

* ``change`` (the default): the Gaussian of the channels' *changes* ``x(t + l) - x(t)`` and
  their negatives over lags ``l`` of 80 ms to 1 s (mean 0). With the residual added, a lost
  finger moves from its last frame by the conditional mean of its change given the
  others' change since then; a glove's offsets (uncalibrated, different per subject) cancel.
* ``posture``: the Gaussian of the angles themselves (the simplest synergy model).

``ocp-hand bench repair`` scores both on held-out subjects. The rule fitted with the model
(on the same training subjects) is ``offline_weight[finger][m - 1]``: offline, a gap of
``m`` key frames gets ``w * synergy + (1 - w) * pchip`` (PCHIP through the finger's own key
frames); ``w = 0`` where the model did no better than the interpolation.

The channels are the joints the CAN glove measures (:data:`ocp_hand.glove.keyframes.GLOVE_TO_3D`)
that the CyberGlove recordings also carry: the middle finger's abduction is the glove's
reference (no channel), and the CyberGlove's thumb rotation and palm arch are left out
because the CAN glove does not send them (a model conditioned on them could not be used
live). Key-frame joint names map onto the channels by :func:`channel_of` (the planar hand's
``dip`` of the thumb is its ``ip``).

A model is an ``.npz`` file: ``mean_deg``, ``cov_deg2``, per-finger rules, and a JSON
``meta`` with the channels, the key-frame period the rules were fitted at and the
provenance (data set, command, version, subjects).
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .._io import atomic_write_bytes, read_bytes
from ..anthropometry import FINGERS
from ..errors import InputError

CHANNELS: tuple[str, ...] = (
    "thumb.cmc_abd", "thumb.mcp", "thumb.ip",
    "index.mcp_abd", "index.mcp", "index.pip", "index.dip",
    "middle.mcp", "middle.pip", "middle.dip",
    "ring.mcp_abd", "ring.mcp", "ring.pip", "ring.dip",
    "little.mcp_abd", "little.mcp", "little.pip", "little.dip",
)  # fmt: skip
"""The model's channels, ``finger.joint`` (3D joint names, [deg], flexion positive)."""
FORMAT = "ocp-hand synergy model 1"
"""The ``meta.format`` a model file carries."""
DEFAULT_MODEL = "synergy_model.npz"
"""The shipped model's file name (in ``data/`` and the package's ``synergy`` folder)."""
RIDGE = 1e-6
"""Added to the covariance's diagonal at fitting, times its mean variance, so that the
seen channels' block is invertible (the stored covariance includes it)."""


def channel_of(finger: str, joint: str, three_d: bool = True) -> str:
    """The model channel of a key-frame joint: ``finger.joint``; the planar thumb's DIP is
    its IP (the planar hand's joints are flexion, the same names as in 3D)."""
    if not three_d and finger == "thumb" and joint == "dip":
        joint = "ip"
    return f"{finger}.{joint}"


def finger_channels(finger: str, channels: tuple[str, ...] = CHANNELS) -> tuple[int, ...]:
    """Indices of ``finger``'s channels in ``channels``."""
    return tuple(i for i, c in enumerate(channels) if c.split(".")[0] == finger)


@dataclass(frozen=True)
class SynergyModel:
    """A Gaussian over :attr:`channels` and its repair rules (see the module docstring).

    Attributes
    ----------
    channels : tuple of str
        ``finger.joint`` of each row of :attr:`mean_deg`.
    mean_deg : ndarray, shape (c,)
        Mean of each channel [deg].
    cov_deg2 : ndarray, shape (c, c)
        Covariance [deg^2] (symmetric positive definite).
    period_s : float
        Key-frame period the rules were fitted at [s].
    offline_weight : dict
        ``finger -> (M,)``: the synergy estimate's weight for a gap of ``m`` key frames,
        ``m = 1..M`` (longer gaps use the last).
    provenance : dict
        Data set, command, version, subjects, samples.
    """

    channels: tuple[str, ...]
    mean_deg: np.ndarray
    cov_deg2: np.ndarray
    period_s: float = 0.08
    offline_weight: dict[str, np.ndarray] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)

    def index(self, channel: str) -> int:
        """Row of ``channel``; an error naming the model's channels when it has none."""
        try:
            return self.channels.index(channel)
        except ValueError:
            raise InputError(
                f"synergy model has no channel {channel} (it has {', '.join(self.channels)})"
            ) from None

    def regression(self, seen: tuple[int, ...], lost: tuple[int, ...]) -> np.ndarray:
        """``S_lost,seen S_seen,seen^-1``, shape (len(lost), len(seen)): the conditional
        mean's gain on the seen channels' deviation from their mean."""
        s = self.cov_deg2
        if not seen:
            return np.zeros((len(lost), 0))
        a = s[np.ix_(seen, seen)]
        b = s[np.ix_(seen, lost)]
        return np.linalg.solve(a, b).T

    def conditional_mean(
        self,
        seen: tuple[int, ...],
        values_deg: np.ndarray,
        lost: tuple[int, ...],
        gain: np.ndarray | None = None,
    ) -> np.ndarray:
        """The lost channels' conditional mean [deg] given ``values_deg`` of the seen ones,
        ``(..., len(seen))`` in, ``(..., len(lost))`` out (``gain``: :meth:`regression` of
        these channels, when the caller keeps it)."""
        if gain is None:
            gain = self.regression(seen, lost)
        dev = np.asarray(values_deg, dtype=float) - self.mean_deg[list(seen)]
        return self.mean_deg[list(lost)] + dev @ gain.T

    def components(self) -> tuple[np.ndarray, np.ndarray]:
        """Principal components: the variance fraction of each (descending) and the
        components as rows (unit vectors over :attr:`channels`)."""
        w, v = np.linalg.eigh(self.cov_deg2)
        order = np.argsort(w)[::-1]
        return w[order] / w.sum(), v[:, order].T

    def weight(self, finger: str, m: int) -> float:
        """The synergy estimate's offline weight for a gap of ``m`` key frames of
        ``finger`` (0 when the model has no rule for it)."""
        w = self.offline_weight.get(finger)
        if w is None or w.size == 0:
            return 0.0
        return float(w[min(max(m, 1), w.size) - 1])

    # -- files ---------------------------------------------------------------------------

    def to_bytes(self) -> bytes:
        """The ``.npz`` file's bytes."""
        meta = {
            "format": FORMAT,
            "channels": list(self.channels),
            "period_s": self.period_s,
            "provenance": self.provenance,
        }
        arrays: dict[str, Any] = {
            "meta": np.array(json.dumps(meta, sort_keys=True)),
            "mean_deg": self.mean_deg,
            "cov_deg2": self.cov_deg2,
            **{f"weight_{f}": w for f, w in self.offline_weight.items()},
        }
        buf = io.BytesIO()
        np.savez(buf, allow_pickle=False, **arrays)
        return buf.getvalue()

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the model to ``path`` (atomically)."""
        atomic_write_bytes(path, self.to_bytes())


def _fail(path: str | os.PathLike[str], why: str) -> InputError:
    return InputError(f"{path}: not a synergy model ({why})")


def load_model(path: str | os.PathLike[str]) -> SynergyModel:
    """Read a model written by :meth:`SynergyModel.save`.

    Raises
    ------
    InputError
        A file that does not exist, is not an ``.npz`` archive, or lacks a model's arrays,
        or whose arrays disagree with its channels.
    """
    data = read_bytes(path, "synergy model")
    if not data.startswith(b"PK"):  # an .npz is a zip archive
        raise _fail(path, "not an .npz archive")
    try:
        npz = np.load(io.BytesIO(data), allow_pickle=False)
        files = set(npz.files)
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise _fail(path, f"not an .npz archive: {exc}") from None
    for key in ("meta", "mean_deg", "cov_deg2"):
        if key not in files:
            raise _fail(path, f"no {key!r}")
    try:
        meta = json.loads(str(npz["meta"]))
    except (ValueError, TypeError) as exc:
        raise _fail(path, f"meta is not JSON: {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise _fail(path, f"meta.format is not {FORMAT!r}")
    channels = tuple(str(c) for c in meta.get("channels", ()))
    mean = np.asarray(npz["mean_deg"], dtype=float)
    cov = np.asarray(npz["cov_deg2"], dtype=float)
    c = len(channels)
    if c == 0 or mean.shape != (c,) or cov.shape != (c, c):
        raise _fail(path, f"{c} channels but mean {mean.shape} and covariance {cov.shape}")
    if not (np.all(np.isfinite(cov)) and np.allclose(cov, cov.T)):
        raise _fail(path, "the covariance is not finite and symmetric")
    if np.linalg.eigvalsh(cov).min() <= 0:
        raise _fail(path, "the covariance is not positive definite")
    bad = [ch for ch in channels if ch.split(".")[0] not in FINGERS]
    if bad:
        raise _fail(path, f"channel {bad[0]!r} is not finger.joint")
    weights = {
        k.removeprefix("weight_"): np.asarray(npz[k], dtype=float)
        for k in files
        if k.startswith("weight_")
    }
    return SynergyModel(
        channels,
        mean,
        cov,
        float(meta.get("period_s", 0.08)),
        weights,
        dict(meta.get("provenance", {})),
    )


def default_model_path() -> Path:
    """The shipped model (fitted on every subject of the CyberGlove recordings)."""
    return Path(str(resources.files("ocp_hand.synergy").joinpath(DEFAULT_MODEL)))


def fit_gaussian(samples_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and covariance (with :data:`RIDGE`) of ``(n, c)`` samples [deg]."""
    x = np.asarray(samples_deg, dtype=float)
    if x.ndim != 2 or x.shape[0] <= x.shape[1]:
        raise InputError(f"synergy fit needs more samples than channels, got {x.shape}")
    mean = x.mean(axis=0)
    cov = np.cov(x, rowvar=False)
    cov = cov + RIDGE * float(np.mean(np.diag(cov))) * np.eye(cov.shape[0])
    return mean, cov


__all__ = [
    "CHANNELS",
    "DEFAULT_MODEL",
    "SynergyModel",
    "channel_of",
    "default_model_path",
    "finger_channels",
    "fit_gaussian",
    "load_model",
]
