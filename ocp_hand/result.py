"""Result records: the one record every optimiser returns, and the typed result of a solve.

:class:`SolverResult` is what every optimiser reports (an IK frame, the whole-grasp
trajectory optimisation). :class:`TrajectoryResult` is what every method's solve
reports: its status, the per-finger and per-frame records, the key-frame and
in-between fingertip errors, bound violation, roughness, timings and warnings. The
CLI's summary line, the JSON writer, the bench, the report and the scoring read its
fields.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

CONVERGED = "converged"
"""Reached the tolerance."""
MAX_ITER = "max_iter"
"""Stopped at the iteration or evaluation cap."""
LINE_SEARCH_FAILED = "line_search_failed"
"""The line search found no acceptable step."""
NON_DESCENT = "non_descent"
"""The Newton (or quasi-Newton) direction was not a descent direction and the method stopped."""
UNREACHABLE = "unreachable"
"""The target is beyond the finger's reach, or reachable only outside the joint bounds;
the closest point found is returned."""
LOCAL_MINIMUM = "local_minimum"
"""A strict local minimum of the error short of a target that is reachable elsewhere."""
SADDLE = "saddle"
"""A stationary point that is not a strict minimum (a saddle, or a singular configuration
such as the fully stretched finger): the target may be reachable, the method is stuck."""
FAILED = "failed"
"""The solver reported failure."""

KEYFRAME = "keyframe"
"""Frame status: a frame on a key frame, which takes the key frame's own angles."""
INTERPOLATED = "interpolated"
"""Frame status: joint angles interpolated in time (the joint-space methods)."""
OPTIMISED = "optimised"
"""Frame status: sampled from a converged trajectory optimisation."""
DEGRADED = "degraded"
"""Trajectory status: written, but some frames did not converge or targets left the
workspace (a warning says which)."""

GOOD_FRAME_STATUSES: tuple[str, ...] = (CONVERGED, KEYFRAME, INTERPOLATED, OPTIMISED)
"""Frame statuses that are a usable answer."""

STATUSES = (
    CONVERGED,
    MAX_ITER,
    LINE_SEARCH_FAILED,
    NON_DESCENT,
    UNREACHABLE,
    LOCAL_MINIMUM,
    SADDLE,
    FAILED,
)


@dataclass
class SolverResult:
    """What every optimiser reports.

    Attributes
    ----------
    method : str
        Method name.
    status : str
        One of :data:`STATUSES`.
    message : str
        Human-readable detail (the solver's own words where it has them).
    success : bool
        True when ``status == "converged"``.
    iterations : int
        Iterations taken.
    nfev, ngev, nhev : int
        Objective, gradient and Hessian evaluations.
    wall_time_s : float
        Wall time [s].
    residual_mm : float
        Final fingertip error [mm] (largest over key frames for a trajectory).
    extra : dict
        Method-specific counters (e.g. non-descent Newton steps).
    """

    method: str
    status: str
    message: str = ""
    iterations: int = 0
    nfev: int = 0
    ngev: int = 0
    nhev: int = 0
    wall_time_s: float = 0.0
    residual_mm: float = float("nan")
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return self.status == CONVERGED

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dict of the record (with ``success``)."""
        d = asdict(self)
        d["success"] = self.success
        for k, v in list(d.items()):
            if isinstance(v, np.generic):
                d[k] = v.item()
        return d


@dataclass(frozen=True)
class FrameResult:
    """One output frame of one finger.

    Attributes
    ----------
    time_s : float
        Frame time [s].
    status : str
        ``keyframe``, ``interpolated``, ``optimised``, or an IK status of :data:`STATUSES`.
    solver : SolverResult or None
        The frame's own solver record (frame-wise IK), if it had a solve.
    """

    time_s: float
    status: str
    solver: SolverResult | None = None

    @property
    def ok(self) -> bool:
        """Whether the frame is a usable answer."""
        return self.status in GOOD_FRAME_STATUSES

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        d: dict[str, Any] = {"time_s": self.time_s, "status": self.status}
        if self.solver is not None:
            d["solver"] = self.solver.as_dict()
        return d


@dataclass(frozen=True)
class FingerResult:
    """What a solve achieved for one finger.

    Attributes
    ----------
    finger : str
        Finger name.
    statuses : dict
        Frame status -> number of output frames.
    keyframe_error_mm : float
        Largest fingertip distance to a key-frame target, at the key-frame times [mm].
    inbetween_error_mm : float
        Largest fingertip distance to an in-between target (the paper's pipelines;
        NaN for methods without in-between targets) [mm].
    bound_violation_deg : float
        Largest amount any output angle leaves its bounds [deg].
    roughness_deg : float
        Largest second difference of any joint angle between consecutive output
        frames [deg]: the frame-to-frame fluctuation the paper saw.
    targets_beyond_reach : int
        In-between fingertip targets outside the finger's reach (a global
        polynomial's overshoot).
    beyond_reach_mm : float
        How far the worst of them lies past the reach [mm] (0 if none).
    inbetween_mode : str or None
        ``y-of-x`` (the paper's scheme) or ``time`` (its fallback), for the pipelines.
    clipped_frames : int
        Output frames whose interpolated angles were clipped to the bounds.
    frames : tuple of FrameResult
        One per output frame.
    """

    finger: str
    statuses: dict[str, int]
    keyframe_error_mm: float
    inbetween_error_mm: float
    bound_violation_deg: float
    roughness_deg: float
    targets_beyond_reach: int = 0
    beyond_reach_mm: float = 0.0
    inbetween_mode: str | None = None
    clipped_frames: int = 0
    frames: tuple[FrameResult, ...] = ()

    @property
    def not_converged(self) -> int:
        """Output frames that are not a usable answer."""
        return sum(n for s, n in self.statuses.items() if s not in GOOD_FRAME_STATUSES)


@dataclass(frozen=True)
class Timings:
    """Where the time of a solve went [s]."""

    wall_s: float = 0.0
    """The whole solve, validation and sampling included."""
    solve_s: float = 0.0
    """The solver(s) alone."""
    build_s: float = 0.0
    """Building a solver for a new problem shape (0 when reused)."""
    startup_s: float = 0.0
    """Importing the method's code on its first use in a process, not in ``wall_s``."""


def _nanmax(values: list[float]) -> float:
    finite = [v for v in values if np.isfinite(v)]
    return float(max(finite)) if finite else float("nan")


@dataclass(frozen=True)
class TrajectoryResult:
    """The typed result of one method on one problem.

    Attributes
    ----------
    method : str
        Registered method name.
    status : str
        ``converged`` (every frame a usable answer, every target within reach) or
        ``degraded`` (a trajectory was made; :attr:`warnings` say what is wrong).
    message : str
        One line on how it went.
    fingers : dict
        ``finger -> FingerResult``.
    solver : SolverResult or None
        The whole-grasp solver record (the trajectory optimisation).
    timings : Timings
        Wall, solve and build time [s].
    iterations, nfev : int
        Solver iterations and objective evaluations, summed over frames.
    sample_at : str
        ``grid``, ``keyframes`` or ``given``.
    fallback : str or None
        Why a fallback solver took over, if one did.
    warnings : tuple of str
        Quality warnings (frames not converged, targets beyond reach).
    notes : tuple of str
        Other remarks (clipped key frames, targets moved onto the reach).
    details : dict
        Method-specific record for the JSON file (options, solver sizes); code reads
        the typed fields, not this.
    """

    method: str
    status: str
    message: str
    fingers: dict[str, FingerResult]
    solver: SolverResult | None = None
    timings: Timings = field(default_factory=Timings)
    iterations: int = 0
    nfev: int = 0
    sample_at: str = "grid"
    fallback: str | None = None
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """True when the status is ``converged``."""
        return self.status == CONVERGED

    @property
    def statuses(self) -> dict[str, int]:
        """Frame status -> count over every finger."""
        total: Counter[str] = Counter()
        for f in self.fingers.values():
            total.update(f.statuses)
        return dict(sorted(total.items()))

    @property
    def keyframe_error_mm(self) -> float:
        """Largest key-frame fingertip error over the fingers [mm]."""
        return _nanmax([f.keyframe_error_mm for f in self.fingers.values()])

    @property
    def inbetween_error_mm(self) -> float:
        """Largest in-between fingertip error over the fingers [mm] (NaN if none)."""
        return _nanmax([f.inbetween_error_mm for f in self.fingers.values()])

    @property
    def bound_violation_deg(self) -> float:
        """Largest bound violation over the fingers [deg]."""
        return _nanmax([f.bound_violation_deg for f in self.fingers.values()])

    @property
    def roughness_deg(self) -> float:
        """Largest roughness over the fingers [deg]."""
        return _nanmax([f.roughness_deg for f in self.fingers.values()])

    @property
    def not_converged(self) -> int:
        """Output frames, over every finger, that are not a usable answer."""
        return sum(f.not_converged for f in self.fingers.values())

    @property
    def targets_beyond_reach(self) -> int:
        """In-between targets beyond reach, over every finger."""
        return sum(f.targets_beyond_reach for f in self.fingers.values())

    def status_summary(self) -> str:
        """``"converged 20, saddle 3"``: the frame statuses, most frequent first."""
        items = sorted(self.statuses.items(), key=lambda kv: (-kv[1], kv[0]))
        return ", ".join(f"{s} {n}" for s, n in items)

    def as_dict(self, frames: bool = True) -> dict[str, Any]:
        """A JSON-ready dict of the record (``frames=False`` leaves out per-frame records)."""
        fingers = {}
        for name, f in self.fingers.items():
            d = {k: v for k, v in asdict(f).items() if k != "frames"}
            if frames:
                d["frames"] = [fr.as_dict() for fr in f.frames]
            fingers[name] = d
        return {
            "method": self.method,
            "status": self.status,
            "success": self.success,
            "message": self.message,
            "statuses": self.statuses,
            "keyframe_error_mm": self.keyframe_error_mm,
            "inbetween_error_mm": self.inbetween_error_mm,
            "bound_violation_deg": self.bound_violation_deg,
            "roughness_deg": self.roughness_deg,
            "iterations": self.iterations,
            "nfev": self.nfev,
            "timings": asdict(self.timings),
            "sample_at": self.sample_at,
            "fallback": self.fallback,
            "solver": None if self.solver is None else self.solver.as_dict(),
            "warnings": list(self.warnings),
            "notes": list(self.notes),
            "details": self.details,
            "fingers": fingers,
        }
