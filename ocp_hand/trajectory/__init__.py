"""The trajectory every method returns, and every motion format it is written in.

* :mod:`.core`: :class:`Trajectory`, :class:`FingerTrajectory`, :class:`MethodRun`;
* :mod:`.formats`: the one registry of formats (:data:`FORMATS`: CSV, JSON, BVH, GIF, the
  HTML player) behind ``solve -o``, ``export`` and ``batch --format``;
* :mod:`.text` (CSV, JSON), :mod:`.bvh`, :mod:`.gif`, :mod:`.player`: the writers;
* :mod:`.motion`: a written trajectory read back (:func:`read_trajectory`).
"""

from .core import CSV_COLUMNS, FingerTrajectory, MethodRun, Trajectory
from .formats import FORMATS, check_output_path, export_motion, format_names, write_trajectory
from .motion import FingerMotion, read_trajectory
from .text import trajectory_to_csv, trajectory_to_dict

__all__ = [
    "CSV_COLUMNS",
    "FORMATS",
    "FingerMotion",
    "FingerTrajectory",
    "MethodRun",
    "Trajectory",
    "check_output_path",
    "export_motion",
    "format_names",
    "read_trajectory",
    "trajectory_to_csv",
    "trajectory_to_dict",
    "write_trajectory",
]
