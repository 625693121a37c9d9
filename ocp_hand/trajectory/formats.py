"""Every motion format in one registry: what ``ocp-hand solve -o`` (by the output's suffix),
``ocp-hand export --format`` and ``ocp-hand batch --format`` write.

=========  ==============================================================================
``csv``    one row per frame per finger (:mod:`.text`); read back by ``export``
``json``   the frames, residuals, the typed result and metadata (:mod:`.text`); read back
``bvh``    the hand's skeleton and its motion for animation tools (:mod:`.bvh`)
``gltf``   glTF 2.0 binary (``.glb``): skeleton, skinned mesh, animation (:mod:`.gltf`)
``gif``    an animated picture of every finger (:mod:`.gif`)
``html``   a self-contained player page (:mod:`.player`)
``xrhand``  OpenXR's 26 hand joints per frame, CSV (``.xrhand.csv``; read back) or JSON
``xrhand-json``  (``.xrhand.json``): :mod:`.openxr`, the 3D hand
=========  ==============================================================================

A suffix of two parts (``.xrhand.csv``) chooses its format before the last part alone.

Every file is written atomically (:func:`~ocp_hand._io.atomic_write_bytes`): a target that
is not a regular file is refused before any work, a symlink is written through.
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._io import AtomicFile, atomic_write_text, json_text, output_target
from ..errors import InputError
from ..registry import RECOMMENDED, Registry
from .bvh import bvh_text
from .core import Trajectory
from .gif import write_gif
from .gltf import write_glb
from .motion import FingerMotion, motion_of, read_trajectory
from .openxr import openxr_csv, openxr_json, read_openxr_csv
from .player import player_html
from .text import trajectory_to_csv, trajectory_to_dict

Motion = dict[str, FingerMotion]


@dataclass(frozen=True)
class MotionFormat:
    """How one format is written (and, where it is ours, read back)."""

    suffix: str
    """The file suffix that chooses it for ``solve -o``."""
    text: Callable[[Trajectory, dict[str, Any]], str] | None
    """A trajectory (and the extra metadata of the run) as text; None for a binary format."""
    motion_text: Callable[[Motion, str], str] | None
    """A motion read from a file (and a title) as text; None where ``export`` does not
    write the format from a file (CSV and JSON come from a solve)."""
    motion_file: Callable[[Motion, Path], None] | None = None
    """A binary format's writer of a motion into a temporary file (atomic by the caller)."""
    reader: Callable[[Path], Any] | None = None
    """Its reader, where the format is ours to read back: the trajectory's own (CSV, JSON:
    :func:`~ocp_hand.trajectory.motion.read_trajectory`), OpenXR's joints CSV
    (:func:`~ocp_hand.trajectory.openxr.read_openxr_csv`)."""


def _csv(traj: Trajectory, extra: dict[str, Any]) -> str:
    return trajectory_to_csv(traj)


def _json(traj: Trajectory, extra: dict[str, Any]) -> str:
    return json_text(trajectory_to_dict(traj, extra))


def _bvh(traj: Trajectory, extra: dict[str, Any]) -> str:
    return bvh_text(motion_of(traj))


def _of_motion(write: Callable[[Motion, str], str]) -> Callable[[Trajectory, dict[str, Any]], str]:
    """A writer of a motion as one of a trajectory (its motion, the problem as the title)."""
    return lambda traj, extra: write(motion_of(traj), traj.problem)


def _html(traj: Trajectory, extra: dict[str, Any]) -> str:
    return player_html(motion_of(traj), traj.problem)


FORMATS: Registry[MotionFormat] = Registry("trajectory format")
"""The formats by name (see the module docstring)."""
FORMATS.add(
    "csv",
    "one row per frame per finger (see CSV_COLUMNS)",
    RECOMMENDED,
    MotionFormat(".csv", _csv, None, reader=read_trajectory),
)
FORMATS.add(
    "json",
    "frames, residuals, the typed result and metadata",
    RECOMMENDED,
    MotionFormat(".json", _json, None, reader=read_trajectory),
)
FORMATS.add(
    "bvh",
    "the skeleton and its motion, for animation tools",
    RECOMMENDED,
    MotionFormat(".bvh", _bvh, lambda motion, title: bvh_text(motion)),
)
FORMATS.add(
    "gltf",
    "glTF 2.0 binary: the skeleton, a skinned hand mesh and its animation",
    RECOMMENDED,
    MotionFormat(".glb", None, None, write_glb),
)
FORMATS.add(
    "gif",
    "an animated picture of every finger",
    RECOMMENDED,
    MotionFormat(".gif", None, None, write_gif),
)
FORMATS.add(
    "html",
    "a self-contained player page",
    RECOMMENDED,
    MotionFormat(".html", _html, player_html),
)
FORMATS.add(
    "xrhand",
    "OpenXR's 26 hand joints per frame (XR_EXT_hand_tracking), CSV; the 3D hand",
    RECOMMENDED,
    MotionFormat(".xrhand.csv", _of_motion(openxr_csv), openxr_csv, reader=read_openxr_csv),
)
FORMATS.add(
    "xrhand-json",
    "OpenXR's 26 hand joints per frame (XR_EXT_hand_tracking), JSON; the 3D hand",
    RECOMMENDED,
    MotionFormat(".xrhand.json", _of_motion(openxr_json), openxr_json),
)


def format_names(from_file: bool = False) -> tuple[str, ...]:
    """The formats' names; with ``from_file``, those ``export`` writes from a file."""
    return tuple(
        n
        for n in FORMATS.names()
        if not from_file or FORMATS.get(n).motion_text or FORMATS.get(n).motion_file
    )


def format_of_path(path: str | os.PathLike[str]) -> str:
    """The format a file's suffix names.

    Raises
    ------
    InputError
        A suffix no format has (the known ones listed).
    """
    file = Path(path).name.lower()
    # the longest suffix first: .xrhand.csv before .csv
    for name in sorted(FORMATS.names(), key=lambda n: -len(FORMATS.get(n).suffix)):
        if file.endswith(FORMATS.get(name).suffix):
            return name
    known = ", ".join(FORMATS.get(n).suffix for n in FORMATS.names())
    raise InputError(
        f"{path}: unknown output format {Path(path).suffix or '(none)'!r}; use {known}"
    )


def check_output_path(path: str | os.PathLike[str]) -> Path:
    """The output path, checked before any work: nothing there or a regular file (a symlink
    is written through; see :func:`~ocp_hand._io.output_target`), and a suffix a format
    has (:data:`FORMATS`)."""
    p = Path(path)
    output_target(p)
    format_of_path(p)
    return p


def write_trajectory(
    traj: Trajectory,
    path: str | os.PathLike[str],
    extra: dict[str, Any] | None = None,
    durable: bool = True,
) -> bytes:
    """Write a trajectory atomically, in the format of the file's suffix (:data:`FORMATS`);
    ``durable`` as in :func:`~ocp_hand._io.atomic_write_text`. Returns the bytes written."""
    p = check_output_path(path)
    fmt = FORMATS.get(format_of_path(p))
    if fmt.text is not None:
        text = fmt.text(traj, extra or {})
        atomic_write_text(p, text, durable=durable)
        return text.encode("utf-8")
    assert fmt.motion_file is not None
    with AtomicFile(p, durable) as tmp:
        fmt.motion_file(motion_of(traj), tmp)
        data = tmp.read_bytes()
    return data


def check_export(name: str, path: str | os.PathLike[str]) -> Path:
    """The output of ``export --format name -o path``, checked before any work: a format
    ``export`` writes, an output that can be written, and a suffix that is the format's.

    Raises
    ------
    InputError
        A format that does not exist (with the nearest names), or a suffix of another
        format or of none (naming the one to use).
    """
    names = format_names(from_file=True)
    if name not in names:
        close = difflib.get_close_matches(name, names, n=2, cutoff=0.5)
        hint = f"did you mean {' or '.join(repr(c) for c in close)}? " if close else ""
        raise InputError(f"export: no format {name!r}; {hint}formats: {', '.join(names)}")
    p = Path(path)
    output_target(p)
    want = FORMATS.get(name).suffix
    if format_of_path_or_none(p) != name:  # another format's suffix, or none's
        raise InputError(
            f"{p}: the suffix does not match --format {name}, which writes a *{want} file"
        )
    return p


def format_of_path_or_none(path: Path) -> str | None:
    """:func:`format_of_path`, or None for a suffix no format has."""
    try:
        return format_of_path(path)
    except InputError:
        return None


def export_motion(motion: Motion, path: str | os.PathLike[str], name: str, title: str) -> None:
    """Write a motion read from a file as format ``name`` (one of ``format_names(True)``).

    Raises
    ------
    InputError
        A format ``export`` does not write from a file, or an output that cannot be.
    """
    fmt = FORMATS.get(name)
    if fmt.motion_text is not None:
        atomic_write_text(path, fmt.motion_text(motion, title))
    elif fmt.motion_file is not None:
        with AtomicFile(path) as tmp:
            fmt.motion_file(motion, tmp)
    else:
        raise InputError(
            f"export: {name} is written by `ocp-hand solve -o FILE{fmt.suffix}`, not from a "
            f"file; export writes {', '.join(format_names(True))}"
        )


__all__ = [
    "FORMATS",
    "MotionFormat",
    "check_output_path",
    "export_motion",
    "format_names",
    "format_of_path",
    "write_trajectory",
]
