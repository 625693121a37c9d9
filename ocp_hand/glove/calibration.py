"""Calibration of glove readings to anatomical angles: a gain and an offset per joint.

Raw glove readings are not anatomical angles (the CyberGlove recordings in
../shared/data read MCP from -85 to 142 deg). The wearer holds known poses (a flat
hand, a fist, ...) while the glove is recorded; a poses file names each pose's time
span in the log and its angles::

    [poses.flat]
    from_s = 0.5                  # seconds from the log's first glove sample
    to_s = 2.5
    angles_deg = { mcp = 0.0, pip = 0.0, dip = 0.0, abd = 0.0 }   # every finger

    [poses.fist]
    from_s = 4.0
    to_s = 6.0
    angles_deg = { mcp = 90.0, pip = 100.0, dip = 70.0 }
    fingers.thumb = { mcp = 45.0, pip = 60.0 }                     # per-finger override

For each joint, ``anatomical = gain * reading + offset`` is fitted by least squares
over every sample inside the spans of the poses that give that joint an angle. Two
poses with angles at least 1 deg apart fit both; one pose (or poses with nearly the
same angle) fits the offset only (gain 1); none
leaves the joint as read. The calibration file names the layout (and the glove's
serial number, when its status message gives one) it was made for, and is refused
for another.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._io import atomic_write_text, read_text
from ..anthropometry import FINGERS
from ..errors import InputError
from .layout import GLOVE_JOINTS, GloveLayout

FORMAT = "ocp_hand.glove.calibration"
MIN_SPREAD_DEG = 1.0
"""Poses must give a joint angles at least this far apart [deg] for its gain to be fitted
(closer, the gain is ill-determined and only the offset is fitted)."""


@dataclass(frozen=True)
class JointCalibration:
    """``anatomical = gain * reading + offset`` for one joint, and how well it fitted."""

    gain: float = 1.0
    offset: float = 0.0
    rms_deg: float = float("nan")
    """RMS residual over the pose samples [deg] (NaN when not fitted)."""
    poses: int = 0
    """Poses the fit used."""


@dataclass(frozen=True)
class Calibration:
    """Per-joint gains and offsets for one glove layout."""

    layout: str
    """Fingerprint of the layout it was made for (:attr:`GloveLayout.fingerprint`)."""
    layout_name: str
    joints: dict[tuple[str, str], JointCalibration]
    serial: int | None = None
    source: str = "<calibration>"
    notes: tuple[str, ...] = field(default=())

    def gain_offset(self, finger: str, joint: str) -> tuple[float, float]:
        """``(gain, offset)`` of one joint, ``(1, 0)`` when not calibrated."""
        c = self.joints.get((finger, joint))
        return (1.0, 0.0) if c is None else (c.gain, c.offset)

    def check_layout(self, layout: GloveLayout) -> None:
        """Raise :class:`InputError` unless this calibration was made for ``layout``."""
        if self.layout != layout.fingerprint:
            raise InputError(
                f"{self.source}: calibration made for glove layout {self.layout_name!r} "
                f"({self.layout}), not this one {layout.name!r} ({layout.fingerprint}); "
                f"calibrate this glove with `ocp-hand glove calibrate`"
            )

    def check_serial(self, serial: int | None) -> None:
        """Raise :class:`InputError` when the glove's serial differs from the calibration's."""
        if self.serial is not None and serial is not None and serial != self.serial:
            raise InputError(
                f"{self.source}: calibration made for glove serial {self.serial}, "
                f"but this glove reports serial {serial}"
            )


@dataclass(frozen=True)
class Pose:
    """A known pose held over ``[from_s, to_s]`` [s from the first sample]."""

    name: str
    from_s: float
    to_s: float
    angles_deg: dict[tuple[str, str], float]


def parse_poses(text: str, source: str, fingers: tuple[str, ...]) -> tuple[Pose, ...]:
    """Poses from POSES.toml text (see the module docstring), for the given fingers."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: not valid TOML: {exc}") from None
    table = doc.get("poses")
    if set(doc) - {"poses"} or not isinstance(table, dict) or not table:
        raise InputError(f"{source}: needs [poses.NAME] tables and nothing else")
    out = []
    for name, spec in table.items():
        w = f"{source}: poses.{name}"
        if not isinstance(spec, dict):
            raise InputError(f"{w}: must be a table")
        unknown = set(spec) - {"from_s", "to_s", "angles_deg", "fingers"}
        if unknown:
            raise InputError(f"{w}: unknown key {sorted(unknown)[0]!r}")
        try:
            t0, t1 = float(spec["from_s"]), float(spec["to_s"])
        except KeyError as exc:
            raise InputError(f"{w}: missing {exc.args[0]}") from None
        except (TypeError, ValueError):
            raise InputError(f"{w}: from_s and to_s must be numbers") from None
        if not t1 > t0:
            raise InputError(f"{w}: to_s {t1:g} must be after from_s {t0:g}")
        angles: dict[tuple[str, str], float] = {}

        def take(
            d: Any, where: str, fs: tuple[str, ...], angles: dict[tuple[str, str], float]
        ) -> None:
            if not isinstance(d, dict):
                raise InputError(f"{where}: must be a table of joint angles")
            for j, v in d.items():
                if j not in GLOVE_JOINTS:
                    raise InputError(f"{where}: unknown joint {j!r} (known: {GLOVE_JOINTS})")
                if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                    raise InputError(f"{where}.{j}: must be a finite number of degrees")
                for f in fs:
                    angles[(f, j)] = float(v)

        take(spec.get("angles_deg", {}), f"{w}.angles_deg", fingers, angles)
        per = spec.get("fingers", {})
        if not isinstance(per, dict):
            raise InputError(f"{w}.fingers: must be a table of fingers")
        for f, d in per.items():
            if f not in FINGERS:
                raise InputError(f"{w}.fingers: unknown finger {f!r}")
            take(d, f"{w}.fingers.{f}", (f,), angles)
        out.append(Pose(name, t0, t1, angles))
    return tuple(out)


def fit_calibration(
    series: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]],
    poses: tuple[Pose, ...],
    layout: GloveLayout,
    serial: int | None = None,
    min_samples: int = 5,
) -> Calibration:
    """Fit gain and offset per joint.

    Parameters
    ----------
    series : dict
        ``(finger, joint) -> (t_s, reading_deg)``: the uncalibrated readings and their
        times [s from the first sample].
    poses : tuple of Pose
        The known poses.
    layout : GloveLayout
        The glove's layout (its fingerprint goes into the calibration).
    serial : int, optional
        The glove's serial number, from its status message.
    min_samples : int
        Samples a pose needs inside its span, per joint.

    Raises
    ------
    InputError
        A pose whose span holds fewer than ``min_samples`` samples of a joint it names.
    """
    joints: dict[tuple[str, str], JointCalibration] = {}
    uncalibrated: list[str] = []
    offset_only: list[str] = []
    for key, (t, raw) in series.items():
        xs, ys, n_poses, targets = [], [], 0, set()
        for pose in poses:
            if key not in pose.angles_deg:
                continue
            inside = (t >= pose.from_s) & (t <= pose.to_s)
            if inside.sum() < min_samples:
                raise InputError(
                    f"pose {pose.name!r} ({pose.from_s:g}-{pose.to_s:g} s): "
                    f"{int(inside.sum())} samples of {key[0]} {key[1]} in its span, "
                    f"at least {min_samples} needed"
                )
            xs.append(raw[inside])
            ys.append(np.full(int(inside.sum()), pose.angles_deg[key]))
            n_poses += 1
            targets.add(pose.angles_deg[key])
        if not n_poses:
            uncalibrated.append(f"{key[0]} {key[1]}")
            continue
        x, y = np.concatenate(xs), np.concatenate(ys)
        if max(targets) - min(targets) >= MIN_SPREAD_DEG:
            gain, offset = np.polyfit(x, y, 1)
        else:
            gain, offset = 1.0, float(np.mean(y - x))
            offset_only.append(f"{key[0]} {key[1]}")
        rms = float(np.sqrt(np.mean((gain * x + offset - y) ** 2)))
        joints[key] = JointCalibration(float(gain), float(offset), rms, n_poses)
    notes = []
    if offset_only:
        notes.append(f"one pose angle only, offset fitted, gain 1: {', '.join(offset_only)}")
    if uncalibrated:
        notes.append(f"no pose gives an angle, left as read: {', '.join(uncalibrated)}")
    return Calibration(layout.fingerprint, layout.name, joints, serial, "<fitted>", tuple(notes))


def calibration_to_toml(cal: Calibration, comment: str = "") -> str:
    """TOML text of a calibration (readable by :func:`parse_calibration`)."""
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    lines += [
        f'format = "{FORMAT}"',
        "version = 1",
        "",
        "[glove]",
        f'layout = "{cal.layout}"',
        f"name = {_toml_string(cal.layout_name)}",
    ]
    if cal.serial is not None:
        lines.append(f"serial = {int(cal.serial)}")
    for f in FINGERS:
        keys = [j for j in GLOVE_JOINTS if (f, j) in cal.joints]
        if not keys:
            continue
        lines += ["", f"[joints.{f}]"]
        for j in keys:
            c = cal.joints[(f, j)]
            rms = f", rms_deg = {c.rms_deg!r}" if math.isfinite(c.rms_deg) else ""
            lines.append(
                f"{j} = {{ gain = {c.gain!r}, offset = {c.offset!r}{rms}, poses = {c.poses} }}"
            )
    return "\n".join(lines) + "\n"


def _toml_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def parse_calibration(text: str, source: str = "<calibration>") -> Calibration:
    """A :class:`Calibration` from its TOML text."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: not valid TOML: {exc}") from None
    if doc.get("format") != FORMAT:
        raise InputError(f"{source}: not a glove calibration (format = {FORMAT!r} missing)")
    glove = doc.get("glove")
    if not isinstance(glove, dict) or not isinstance(glove.get("layout"), str):
        raise InputError(f"{source}: [glove] layout missing")
    joints: dict[tuple[str, str], JointCalibration] = {}
    table = doc.get("joints", {})
    if not isinstance(table, dict):
        raise InputError(f"{source}: [joints] must be tables per finger")
    for f, per in table.items():
        if f not in FINGERS or not isinstance(per, dict):
            raise InputError(f"{source}: joints.{f}: unknown finger")
        for j, c in per.items():
            w = f"{source}: joints.{f}.{j}"
            if j not in GLOVE_JOINTS or not isinstance(c, dict):
                raise InputError(f"{w}: unknown joint")
            try:
                gain, offset = float(c["gain"]), float(c["offset"])
            except (KeyError, TypeError, ValueError):
                raise InputError(f"{w}: needs numbers gain and offset") from None
            if not (math.isfinite(gain) and math.isfinite(offset)) or gain == 0:
                raise InputError(f"{w}: gain must be finite and non-zero, offset finite")
            joints[(f, j)] = JointCalibration(
                gain, offset, float(c.get("rms_deg", float("nan"))), int(c.get("poses", 0))
            )
    serial = glove.get("serial")
    return Calibration(
        glove["layout"],
        str(glove.get("name", "")),
        joints,
        int(serial) if serial is not None else None,
        source,
    )


def read_calibration(path: str | os.PathLike[str]) -> Calibration:
    """Read a calibration TOML file."""
    return parse_calibration(read_text(path, "calibration file"), str(path))


def write_calibration(cal: Calibration, path: str | os.PathLike[str], comment: str = "") -> None:
    """Write a calibration TOML file atomically."""
    atomic_write_text(path, calibration_to_toml(cal, comment))


__all__ = [
    "Calibration",
    "JointCalibration",
    "Pose",
    "calibration_to_toml",
    "fit_calibration",
    "parse_calibration",
    "parse_poses",
    "read_calibration",
    "write_calibration",
]
