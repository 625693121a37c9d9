"""ocp_hand: key frames of a human grasp to smooth, valid, animation-rate joint trajectories.

The public API; see the README for the command line::

    from ocp_hand import load_problem, load_keyframes, solve
    problem = load_problem("problems/paper_single_finger.toml")
    traj = solve(problem, load_keyframes(problem), "ocp")
    traj.result.keyframe_error_mm, traj.result.statuses
"""

from typing import Any

from . import interpolate
from ._versions import ocp_hand_version
from .errors import (
    InputError,
    InputWarning,
    OcpHandError,
    QualityWarning,
    SolverError,
    UnknownNameError,
)
from .keyframes import FingerKeyFrames, KeyFrames, read_keyframes, write_keyframes
from .methods import REGISTRY as METHODS
from .methods import solve
from .model import JOINTS, POINTS, Finger, Hand, forward_kinematics, make_finger
from .options import IkOptions, JointOptions, OcpOptions
from .problem import Problem, load_problem, parse_problem
from .registry import Registry
from .result import FingerResult, FrameResult, SolverResult, TrajectoryResult
from .sources import load_keyframes
from .trajectory import FingerTrajectory, Trajectory, write_trajectory


def __getattr__(name: str) -> Any:
    """``__version__``, read from the installed metadata when first asked for."""
    if name == "__version__":
        return ocp_hand_version()
    raise AttributeError(f"module 'ocp_hand' has no attribute {name!r}")


__all__ = [
    "JOINTS",
    "METHODS",
    "POINTS",
    "Finger",
    "FingerKeyFrames",
    "FingerResult",
    "FingerTrajectory",
    "FrameResult",
    "Hand",
    "IkOptions",
    "InputError",
    "InputWarning",
    "JointOptions",
    "KeyFrames",
    "OcpHandError",
    "OcpOptions",
    "Problem",
    "QualityWarning",
    "Registry",
    "SolverError",
    "SolverResult",
    "Trajectory",
    "TrajectoryResult",
    "UnknownNameError",
    "__version__",
    "forward_kinematics",
    "interpolate",
    "load_keyframes",
    "load_problem",
    "make_finger",
    "parse_problem",
    "read_keyframes",
    "solve",
    "write_keyframes",
    "write_trajectory",
]
