"""Real CyberGlove reach-to-grasp recordings as key frames and as scoring data.

The data set (West and Hogan, "Kinematic Hand Synergies Differ Between
Reach-and-Grasp and Functional Object Manipulation"; Zenodo 10.5281/zenodo.14532969)
holds a 7 x 5 cell array (subjects x objects) of n x 23 joint-angle samples in
radians, flexion negative, with several repetitions concatenated in each cell
(the time stamps drop back where a new repetition starts). Only the planar
flexion joints are used here: MCP, PIP and DIP of the index, middle, ring and
little fingers (the thumb's CMC rotation and abduction do not fit the planar
model). Angles become degrees, flexion positive. Repeated time stamps within a
repetition are dropped (the first sample is kept).

Key frames are the recorded samples nearest to ``t0, t0 + 80 ms, ...`` (a glove
key frame is a sample, so key-frame times are the samples' own, slightly uneven
times); the samples in between are what methods are scored against.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import InputError, unknown_name
from ..keyframes import FingerKeyFrames, KeyFrames
from ..model import DEFAULT_CMC_DEG

OBJECTS: tuple[str, ...] = (
    "scissors",
    "zip_tie",
    "screwdriver",
    "wire_harness_tied",
    "wire_harness_untied",
)
"""Objects of the 5 cell columns, in order."""
SUBJECTS = 7
FINGER_COLUMNS: dict[str, tuple[int, int, int]] = {
    "index": (4, 5, 6),
    "middle": (8, 9, 10),
    "ring": (12, 13, 14),
    "little": (16, 17, 18),
}
"""Columns (MCP, PIP, DIP) of each finger in the 23-column sample rows."""
X_FILE = "X_R2G_SUBJECTbyOBJECT_raw.mat"
T_FILE = "t_R2G_SUBJECTbyOBJECT_raw.mat"


@dataclass(frozen=True)
class Repetition:
    """One reach-to-grasp repetition.

    Attributes
    ----------
    subject : int
        Subject number, 1-7.
    object : str
        One of :data:`OBJECTS`.
    repetition : int
        Repetition number within the cell, from 1.
    time_s : ndarray, shape (n,)
        Strictly increasing sample times [s].
    angles_deg : dict
        ``finger -> (n, 3)`` MCP, PIP, DIP flexion [deg], flexion positive.
    """

    subject: int
    object: str
    repetition: int
    time_s: np.ndarray
    angles_deg: dict[str, np.ndarray]

    @property
    def label(self) -> str:
        """``s<subject>-<object>-r<repetition>``."""
        return f"s{self.subject}-{self.object}-r{self.repetition}"

    def keyframe_indices(self, step_s: float = 0.08) -> np.ndarray:
        """Sample indices nearest to every ``step_s`` from the first sample (unique, sorted)."""
        if not step_s > 0:
            raise InputError(f"key-frame step must be > 0 s, got {step_s}")
        ticks = np.arange(self.time_s[0], self.time_s[-1] + 1e-9, step_s)
        idx = np.clip(np.searchsorted(self.time_s, ticks), 0, self.time_s.size - 1)
        prev = np.clip(idx - 1, 0, self.time_s.size - 1)
        pick = np.where(
            np.abs(self.time_s[prev] - ticks) <= np.abs(self.time_s[idx] - ticks), prev, idx
        )
        return np.unique(pick)

    def keyframes(
        self,
        step_s: float = 0.08,
        fingers: tuple[str, ...] | None = None,
        cmc_deg: float = DEFAULT_CMC_DEG,
    ) -> KeyFrames:
        """Key frames every ``step_s`` [s]: the samples nearest to those times."""
        idx = self.keyframe_indices(step_s)
        out = {}
        for f in fingers or tuple(FINGER_COLUMNS):
            if f not in self.angles_deg:
                raise unknown_name("CyberGlove finger", f, tuple(FINGER_COLUMNS))
            a = self.angles_deg[f][idx]
            angles = np.column_stack([np.full(idx.size, cmc_deg), a])
            out[f] = FingerKeyFrames(
                f, self.time_s[idx].copy(), angles, None, tuple(int(i) for i in idx)
            )
        return KeyFrames(out, f"cyberglove {self.label}", row_label="sample")

    def between(self, step_s: float = 0.08) -> np.ndarray:
        """Indices of the samples strictly between the first and last key frame that are
        not key frames themselves (the scoring samples)."""
        idx = self.keyframe_indices(step_s)
        mask = np.zeros(self.time_s.size, dtype=bool)
        mask[idx[0] : idx[-1] + 1] = True
        mask[idx] = False
        return np.flatnonzero(mask)


def _load_mat(path: Path, var: str) -> np.ndarray:
    from scipy.io import loadmat

    if not path.exists():
        raise InputError(f"{path}: CyberGlove file does not exist")
    try:
        return loadmat(str(path))[var]
    except (ValueError, KeyError, OSError) as exc:
        raise InputError(f"{path}: cannot read variable {var!r}: {exc}") from None


@lru_cache(maxsize=4)
def _load_all(directory: str) -> tuple[Repetition, ...]:
    d = Path(directory)
    x = _load_mat(d / X_FILE, "X_R2G_SUBJECTbyOBJECT")
    t = _load_mat(d / T_FILE, "t_R2G_SUBJECTbyOBJECT")
    reps: list[Repetition] = []
    for s in range(x.shape[0]):
        for o in range(x.shape[1]):
            xs = np.asarray(x[s, o], dtype=float)
            ts = np.asarray(t[s, o], dtype=float).ravel()
            if xs.ndim != 2 or xs.shape[1] != 23 or xs.shape[0] != ts.size:
                raise InputError(f"{d / X_FILE}: cell ({s + 1}, {o + 1}) is not n x 23")
            starts = np.concatenate([[0], np.flatnonzero(np.diff(ts) < 0) + 1, [ts.size]])
            for r in range(starts.size - 1):
                sl = slice(starts[r], starts[r + 1])
                tr, xr = ts[sl], xs[sl]
                keep = np.concatenate([[True], np.diff(tr) > 0])  # drop repeated stamps
                tr, xr = tr[keep], xr[keep]
                if tr.size < 10:
                    continue
                angles = {f: -np.degrees(xr[:, list(c)]) for f, c in FINGER_COLUMNS.items()}
                reps.append(Repetition(s + 1, OBJECTS[o], r + 1, tr, angles))
    return tuple(reps)


def load_repetitions(directory: str | os.PathLike[str]) -> tuple[Repetition, ...]:
    """Every repetition in the data set at ``directory`` (cached per directory)."""
    return _load_all(str(Path(directory).resolve()))


def find_repetition(
    directory: str | os.PathLike[str], subject: int, obj: str, repetition: int
) -> Repetition:
    """One repetition by subject (1-7), object name and repetition number (from 1)."""
    if obj not in OBJECTS:
        raise unknown_name("CyberGlove object", obj, OBJECTS)
    for rep in load_repetitions(directory):
        if (rep.subject, rep.object, rep.repetition) == (subject, obj, repetition):
            return rep
    raise InputError(f"{directory}: no repetition {repetition} of subject {subject} with {obj}")


def angle_range_deg(directory: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Per finger, (3, 2) min and max of MCP, PIP, DIP over all repetitions [deg]."""
    reps = load_repetitions(directory)
    out = {}
    for f in FINGER_COLUMNS:
        a = np.vstack([r.angles_deg[f] for r in reps])
        out[f] = np.column_stack([a.min(axis=0), a.max(axis=0)])
    return out
