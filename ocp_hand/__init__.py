"""ocp_hand: key frames of a human grasp to smooth, valid, animation-rate joint trajectories.

The public API; see the README for the command line.
"""

from importlib import metadata as _metadata

from . import interpolate
from .errors import InputError, OcpHandError, SolverError, UnknownNameError
from .keyframes import FingerKeyFrames, KeyFrames, read_keyframes, write_keyframes
from .methods import get as get_method
from .methods import names as method_names
from .methods import solve
from .model import JOINTS, POINTS, Finger, Hand, forward_kinematics, make_finger
from .problem import Problem, load_problem, parse_problem
from .trajectory import FingerTrajectory, Trajectory, write_trajectory

try:
    __version__ = _metadata.version("ocp-hand")
except _metadata.PackageNotFoundError:  # pragma: no cover - not installed
    __version__ = "0+unknown"

__all__ = [
    "JOINTS",
    "POINTS",
    "Finger",
    "FingerKeyFrames",
    "FingerTrajectory",
    "Hand",
    "InputError",
    "KeyFrames",
    "OcpHandError",
    "Problem",
    "SolverError",
    "Trajectory",
    "UnknownNameError",
    "__version__",
    "forward_kinematics",
    "get_method",
    "interpolate",
    "load_problem",
    "make_finger",
    "method_names",
    "parse_problem",
    "read_keyframes",
    "solve",
    "write_keyframes",
    "write_trajectory",
]
