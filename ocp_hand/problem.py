"""Problems: hand, bounds, key-frame source, output rate and methods, from TOML.

Schema (every key optional unless marked; unknown keys are errors)::

    name = "paper_single_finger"           # default: the file's stem
    description = "..."

    [hand]
    fingers = ["index"]                    # required; thumb, index, middle, ring, little
    model = "planar"                       # "planar" (the paper's) | "3d" (the hand on a palm)
    lengths = "paper"                      # "paper" (2:3:5:8) | "anthropometric" (Buchholz 1992)
    finger_length_mm = 90.0                # total length for "paper"
    hand_length_mm = 189.0                 # hand length for "anthropometric"
    fixed_deg = { cmc = 45.0 }             # joints held fixed [deg]
    [hand.lengths_mm]                      # explicit lengths override the model, per finger
    index = [40.0, 25.0, 15.0, 10.0]       # metacarpal, proximal, middle, distal [mm]
                                           # (the 3D thumb: metacarpal, proximal, distal)
    # 3D only (model = "3d"; lengths are Buchholz 1992's unless given):
    hand_breadth_mm = 87.0                 # across the MCPs; default 0.46 x hand length
    palm_arch = true                       # ring and little metacarpal flexion free

In 3D, joints are each finger's own (``ocp_hand.model``: the thumb ``cmc, cmc_abd, mcp,
ip``, the others ``cmc, mcp_abd, mcp, pip, dip``); a ``[bounds_deg]`` or ``fixed_deg`` key
applies to the fingers that have that joint, and a finger's own table takes only its
joints. Bounds default to ``ocp_hand.model.BOUNDS_3D_DEG``.

    [bounds_deg]                           # [low, high] per joint, all fingers; paper's by default
    mcp = [0.0, 60.0]
    [bounds_deg.thumb]                     # per-finger overrides
    mcp = [0.0, 50.0]

    [keyframes]
    file = "../data/paper_grasp_keyframes.csv"   # relative to this file; or, instead:
    # cyberglove = "../../shared/data/cyberglove-reach-to-grasp"   # a recording as source
    # can_log = "session.blf"   # a CAN log of the glove (with dbc, map, calibration, period_s)
    # subject = 1, object = "scissors", repetition = 1, step_s = 0.08

    [output]
    fps = 24.0                             # output frame rate [1/s]
    start_s = 0.0                          # default: first key frame
    end_s = 0.96                           # default: last key frame
    include_end = false                    # also emit a frame exactly at end_s

    [methods]
    default = "joint-linear"               # method `solve` uses without --method
    compare = ["joint-linear", "joint-spline"]   # methods the report compares

    [rig]                                  # the lab rig the live loop drives
    actuated = "all"                       # "all" | "flexion" | ["mcp", "pip", ...]
                                           # (ocp_hand.actuation: which joints it drives)

    [repair]                               # a finger's missing key frames filled in
    method = "synergy"                     # "synergy" (ocp_hand.synergy) | "none"
    model = "my_model.npz"                 # default: the shipped model

    [ik]                                   # ocp_hand.options.IkOptions
    [ocp]                                  # ocp_hand.options.OcpOptions
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ._io import read_text
from .actuation import actuated_joints
from .anthropometry import DEFAULT_FINGER_LENGTH_MM, DEFAULT_HAND_LENGTH_MM, FINGERS
from .errors import InputError, unknown_name
from .model import (
    FINGER_JOINTS_3D,
    JOINTS,
    PAPER_BOUNDS_DEG,
    THUMB_JOINTS_3D,
    Hand,
    make_finger,
    make_finger_3d,
)
from .objects.scene import Contact, GraspObject, parse_contacts, parse_objects, parse_radii
from .options import IkOptions, OcpOptions, parse_options


@dataclass(frozen=True)
class Problem:
    """A grasp problem: the hand, its bounds, where key frames come from, the output grid.

    Attributes
    ----------
    name : str
        Problem name.
    hand : Hand
        Fingers with link lengths [mm], bounds [deg] and fixed joints.
    keyframes_path : Path or None
        Key-frame file.
    cyberglove : dict or None
        A CyberGlove recording as the key-frame source: ``directory``, ``subject``,
        ``object``, ``repetition``, ``step_s``.
    can_log : dict or None
        A CAN log of the glove as the key-frame source: ``log``, ``dbc``, ``map``,
        ``calibration`` (paths or None) and ``period_s``.
    fps : float
        Output frame rate [1/s].
    start_s, end_s : float or None
        Output span [s]; None means the key-frame span.
    include_end : bool
        Whether a frame is added exactly at ``end_s``.
    default_method : str
        Method used when none is named.
    compare : tuple of str
        Methods a report compares.
    ik : IkOptions
        Options of the paper's pipelines (``[ik]``).
    ocp : OcpOptions
        Options of the trajectory optimisation (``[ocp]``).
    rig_actuated : str or tuple of str
        The joints a rig drives (``[rig] actuated``): ``"all"``, ``"flexion"`` or joint
        names (:mod:`ocp_hand.actuation`).
    source : str
        File the problem came from.
    objects : tuple of GraspObject
        Grasped objects (``[[objects]]``, :mod:`ocp_hand.objects`).
    contacts : tuple of Contact
        Where fingers touch them (``[[contacts]]``).
    phalanx_radius_mm : dict
        ``finger -> radius per bone [mm]`` over the anthropometric default
        (``[hand] phalanx_radius_mm``).
    repair : dict or None
        ``[repair]``: ``{"method": "synergy", "model": Path or None}`` (None: the shipped
        model) fills in a finger's missing key frames from the others
        (:mod:`ocp_hand.synergy.repair`); None: no repair.
    """

    name: str
    hand: Hand
    keyframes_path: Path | None
    cyberglove: dict[str, Any] | None = None
    can_log: dict[str, Any] | None = None
    fps: float = 24.0
    start_s: float | None = None
    end_s: float | None = None
    include_end: bool = False
    default_method: str = "ocp"
    compare: tuple[str, ...] = ()
    ik: IkOptions = field(default_factory=IkOptions)
    ocp: OcpOptions = field(default_factory=OcpOptions)
    description: str = ""
    rig_actuated: str | tuple[str, ...] = "all"
    source: str = "<memory>"
    objects: tuple[GraspObject, ...] = ()
    contacts: tuple[Contact, ...] = ()
    phalanx_radius_mm: dict[str, list[float]] = field(default_factory=dict)
    repair: dict[str, Any] | None = None


def _check_keys(src: str, where: str, table: Any, known: dict[str, Any]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise InputError(f"{src}: key {where}: must be a table")
    for k, v in table.items():
        key = f"{where}.{k}" if where else k
        if k not in known:
            raise InputError(f"{src}: unknown key {key!r}; known: {', '.join(known)}")
        typ = known[k]
        if typ is None:
            continue
        if isinstance(v, bool) and typ in (int, float, (int, float)):
            raise InputError(f"{src}: key {key}: expected a number, got {v!r}")
        if not isinstance(v, typ):
            names = " or ".join(t.__name__ for t in typ) if isinstance(typ, tuple) else typ.__name__
            raise InputError(f"{src}: key {key}: expected {names}, got {type(v).__name__} {v!r}")
        if isinstance(v, float) and not math.isfinite(v):
            raise InputError(f"{src}: key {key}: value is not finite")
    return table


def _pair(src: str, key: str, v: Any) -> tuple[float, float]:
    if (
        not isinstance(v, list)
        or len(v) != 2
        or any(isinstance(x, bool) or not isinstance(x, int | float) for x in v)
    ):
        raise InputError(f"{src}: key {key}: expected [low, high] in degrees, got {v!r}")
    lo, hi = float(v[0]), float(v[1])
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise InputError(f"{src}: key {key}: need finite low <= high, got {v!r}")
    return lo, hi


TOP_LEVEL = {
    "name": str,
    "description": str,
    "hand": dict,
    "bounds_deg": dict,
    "keyframes": dict,
    "output": dict,
    "methods": dict,
    "ik": dict,
    "ocp": dict,
    "rig": dict,
    "objects": list,
    "contacts": list,
    "repair": dict,
}
"""The problem file's top-level keys and their TOML types."""

HAND_KEYS = {
    "fingers": list,
    "model": str,
    "hand_breadth_mm": (int, float),
    "palm_arch": bool,
    "lengths": str,
    "finger_length_mm": (int, float),
    "hand_length_mm": (int, float),
    "fixed_deg": dict,
    "lengths_mm": dict,
    "phalanx_radius_mm": dict,
}
"""The keys of ``[hand]``."""

KEYFRAME_KEYS = {
    "file": str,
    "cyberglove": str,
    "subject": int,
    "object": str,
    "repetition": int,
    "step_s": (int, float),
    "can_log": str,
    "dbc": str,
    "map": str,
    "calibration": str,
    "period_s": (int, float),
}
"""The keys of ``[keyframes]``."""

OUTPUT_KEYS = {
    "fps": (int, float),
    "start_s": (int, float),
    "end_s": (int, float),
    "include_end": bool,
}
"""The keys of ``[output]``."""


def parse_problem(text: str, source: str = "<text>", base_dir: Path | None = None) -> Problem:
    """Parse problem TOML text.

    Parameters
    ----------
    text : str
        TOML content.
    source : str
        Name used in messages.
    base_dir : Path, optional
        Directory that relative paths are taken from (the file's directory).
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: not valid TOML: {exc}") from None
    _check_keys(source, "", doc, TOP_LEVEL)
    hand = _parse_hand(source, doc)
    kf_t = _check_keys(source, "keyframes", doc.get("keyframes", {}), KEYFRAME_KEYS)
    sources = _parse_keyframe_source(source, kf_t, base_dir)
    output = _parse_output(source, doc.get("output", {}))
    meth_t = _check_keys(
        source, "methods", doc.get("methods", {}), {"default": str, "compare": list}
    )
    radii = parse_radii(source, doc["hand"].get("phalanx_radius_mm", {}), hand)
    objects: tuple[GraspObject, ...] = ()
    if "objects" in doc:
        objects = parse_objects(source, doc["objects"], hand, base_dir, radii)
    contacts = parse_contacts(source, doc.get("contacts", []), hand, objects)
    return Problem(
        name=doc.get("name", Path(source).stem),
        description=doc.get("description", ""),
        hand=hand,
        keyframes_path=sources["file"],
        cyberglove=sources["cyberglove"],
        can_log=sources["can_log"],
        **output,
        default_method=meth_t.get("default", "ocp"),
        compare=tuple(str(m) for m in meth_t.get("compare", [])),
        ik=parse_options(IkOptions, doc.get("ik", {}), f"{source}: key ik."),
        ocp=parse_options(OcpOptions, doc.get("ocp", {}), f"{source}: key ocp."),
        rig_actuated=_parse_rig(source, doc.get("rig", {}), hand),
        source=source,
        objects=objects,
        contacts=contacts,
        phalanx_radius_mm=radii,
        repair=_parse_repair(source, doc.get("repair"), base_dir),
    )


REPAIR_METHODS: tuple[str, ...] = ("synergy", "none")
"""``[repair] method`` values."""


def _parse_repair(source: str, table: Any, base_dir: Path | None) -> dict[str, Any] | None:
    """``[repair]``: ``method`` (``synergy`` or ``none``) and ``model`` (a path, relative
    to the problem file; default the shipped model)."""
    if table is None:
        return None
    t = _check_keys(source, "repair", table, {"method": str, "model": str})
    method = t.get("method", "synergy")
    if method not in REPAIR_METHODS:
        raise unknown_name("repair method", method, REPAIR_METHODS, where=f"{source}: repair")
    if method == "none":
        if "model" in t:
            raise InputError(f"{source}: key repair.model: given with method 'none'")
        return None
    model = t.get("model")
    path = None if model is None else (base_dir or Path(".")) / model
    return {"method": method, "model": path}


def _parse_rig(source: str, table: Any, hand: Hand) -> str | tuple[str, ...]:
    """``[rig] actuated``: ``"all"``, ``"flexion"`` or a list of joint names, checked
    against the hand (:func:`ocp_hand.actuation.actuated_joints`)."""
    rig_t = _check_keys(source, "rig", table, {"actuated": (str, list)})
    actuated = rig_t.get("actuated", "all")
    if isinstance(actuated, list):
        if not actuated or not all(isinstance(j, str) for j in actuated):
            raise InputError(
                f"{source}: key rig.actuated: expected a non-empty list of joint names, "
                f"got {actuated!r}"
            )
        actuated = tuple(actuated)
    try:
        actuated_joints(hand, actuated)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    return actuated


def _parse_hand(source: str, doc: dict[str, Any]) -> Hand:
    """``[hand]`` and ``[bounds_deg]``: the fingers with their lengths and bounds."""
    if "hand" not in doc:
        raise InputError(f"{source}: missing table [hand]")
    hand_t = _check_keys(source, "hand", doc["hand"], HAND_KEYS)
    if "fingers" not in hand_t:
        raise InputError(f"{source}: missing key hand.fingers")
    fingers = hand_t["fingers"]
    for f in fingers:
        if f not in FINGERS:
            raise InputError(
                f"{source}: key hand.fingers: unknown finger {f!r}; known: {', '.join(FINGERS)}"
            )
    model = hand_t.get("model", "planar")
    if model not in ("planar", "3d"):
        raise InputError(f"{source}: key hand.model: {model!r}; known: planar, 3d")
    if len(set(fingers)) != len(fingers):
        raise InputError(f"{source}: key hand.fingers: a finger is listed twice")
    if model == "3d":
        return _parse_hand_3d(source, doc, hand_t, fingers)
    for key in ("hand_breadth_mm", "palm_arch"):
        if key in hand_t:
            raise InputError(f'{source}: key hand.{key}: only the 3D hand has it (model = "3d")')
    lengths_model = hand_t.get("lengths", "paper")
    if lengths_model not in ("paper", "anthropometric"):
        raise InputError(
            f"{source}: key hand.lengths: {lengths_model!r}; known: paper, anthropometric"
        )
    for key in ("finger_length_mm", "hand_length_mm"):
        if key in hand_t and not hand_t[key] > 0:
            raise InputError(f"{source}: key hand.{key}: must be > 0, got {hand_t[key]!r}")
    fixed = _check_keys(
        source, "hand.fixed_deg", hand_t.get("fixed_deg", {}), dict.fromkeys(JOINTS, (int, float))
    )
    explicit = _check_keys(
        source, "hand.lengths_mm", hand_t.get("lengths_mm", {}), dict.fromkeys(FINGERS, list)
    )
    bounds = _parse_bounds(source, doc.get("bounds_deg", {}))
    built = []
    for f in (f for f in FINGERS if f in fingers):
        lengths: Any = lengths_model
        if f in explicit:
            lengths = _explicit_lengths(source, f, explicit[f])
        finger_bounds = bounds(f)  # its own errors name the key, outside make_finger's
        try:
            built.append(
                make_finger(
                    f,
                    lengths=lengths,
                    total_mm=float(hand_t.get("finger_length_mm", DEFAULT_FINGER_LENGTH_MM)),
                    hand_length_mm=float(hand_t.get("hand_length_mm", DEFAULT_HAND_LENGTH_MM)),
                    bounds_deg=finger_bounds,
                    fixed_deg={k: float(v) for k, v in fixed.items()},
                )
            )
        except InputError as exc:
            raise InputError(f"{source}: [hand] {exc}") from None
    if len(set(fingers)) != len(fingers):
        raise InputError(f"{source}: key hand.fingers: a finger is listed twice")
    if not built:
        raise InputError(f"{source}: key hand.fingers: no fingers")
    return Hand(tuple(built))


def _parse_hand_3d(
    source: str, doc: dict[str, Any], hand_t: dict[str, Any], fingers: list[str]
) -> Hand:
    """``[hand]`` and ``[bounds_deg]`` of the 3D hand (see the module docstring)."""
    if hand_t.get("lengths", "anthropometric") != "anthropometric":
        raise InputError(
            f"{source}: key hand.lengths: the 3D hand takes Buchholz 1992's lengths "
            f'("anthropometric") or hand.lengths_mm, not {hand_t["lengths"]!r}'
        )
    if "finger_length_mm" in hand_t:
        raise InputError(f"{source}: key hand.finger_length_mm: the 3D hand has no use for it")
    for key in ("hand_length_mm", "hand_breadth_mm"):
        if key in hand_t and not hand_t[key] > 0:
            raise InputError(f"{source}: key hand.{key}: must be > 0, got {hand_t[key]!r}")
    joints = tuple(dict.fromkeys((*THUMB_JOINTS_3D, *FINGER_JOINTS_3D)))
    fixed = _check_keys(
        source, "hand.fixed_deg", hand_t.get("fixed_deg", {}), dict.fromkeys(joints, (int, float))
    )
    explicit = _check_keys(
        source, "hand.lengths_mm", hand_t.get("lengths_mm", {}), dict.fromkeys(FINGERS, list)
    )
    bounds_t = _check_keys(
        source,
        "bounds_deg",
        doc.get("bounds_deg", {}),
        {**dict.fromkeys(joints, list), **dict.fromkeys(FINGERS, dict)},
    )
    built = []
    for f in (f for f in FINGERS if f in fingers):
        own = THUMB_JOINTS_3D if f == "thumb" else FINGER_JOINTS_3D
        b = {j: _pair(source, f"bounds_deg.{j}", v) for j, v in bounds_t.items() if j in own}
        if f in bounds_t:
            over = _check_keys(source, f"bounds_deg.{f}", bounds_t[f], dict.fromkeys(own, list))
            b.update({j: _pair(source, f"bounds_deg.{f}.{j}", v) for j, v in over.items()})
        lengths = None
        if f in explicit:
            n = 3 if f == "thumb" else 4
            v = explicit[f]
            if len(v) != n or any(
                isinstance(x, bool) or not isinstance(x, int | float) or x <= 0 for x in v
            ):
                raise InputError(
                    f"{source}: key hand.lengths_mm.{f}: expected {n} bone lengths > 0 mm in 3D, "
                    f"got {v!r}"
                )
            lengths = [float(x) for x in v]
        try:
            built.append(
                make_finger_3d(
                    f,
                    hand_length_mm=float(hand_t.get("hand_length_mm", DEFAULT_HAND_LENGTH_MM)),
                    hand_breadth_mm=(
                        float(hand_t["hand_breadth_mm"]) if "hand_breadth_mm" in hand_t else None
                    ),
                    lengths_mm=lengths,
                    bounds_deg=b,
                    fixed_deg={k: float(v) for k, v in fixed.items() if k in own},
                    palm_arch=bool(hand_t.get("palm_arch", True)),
                )
            )
        except InputError as exc:
            raise InputError(f"{source}: [hand] {exc}") from None
    if not built:
        raise InputError(f"{source}: key hand.fingers: no fingers")
    return Hand(tuple(built))


def _parse_bounds(
    source: str, table: dict[str, Any]
) -> Callable[[str], dict[str, tuple[float, float]]]:
    """``[bounds_deg]``: the joints' bounds common to every finger, each finger's own
    over them; returns the bounds of a finger by name (a finger's own table checked when
    it is asked for)."""
    bounds_t = _check_keys(
        source, "bounds_deg", table, {**dict.fromkeys(JOINTS, list), **dict.fromkeys(FINGERS, dict)}
    )
    common = dict(PAPER_BOUNDS_DEG)
    for j in JOINTS:
        if j in bounds_t:
            common[j] = _pair(source, f"bounds_deg.{j}", bounds_t[j])

    def of(f: str) -> dict[str, tuple[float, float]]:
        b = dict(common)
        if f in bounds_t:
            over = _check_keys(source, f"bounds_deg.{f}", bounds_t[f], dict.fromkeys(JOINTS, list))
            for j, v in over.items():
                b[j] = _pair(source, f"bounds_deg.{f}.{j}", v)
        return b

    return of


def _explicit_lengths(source: str, finger: str, v: list[Any]) -> list[float]:
    """``hand.lengths_mm.<finger>``: four link lengths >= 0 [mm]."""
    if len(v) != 4 or any(
        isinstance(x, bool) or not isinstance(x, int | float) or x < 0 for x in v
    ):
        raise InputError(
            f"{source}: key hand.lengths_mm.{finger}: expected 4 lengths >= 0 mm "
            f"(metacarpal, proximal, middle, distal), got {v!r}"
        )
    return [float(x) for x in v]


def _parse_keyframe_source(
    source: str, kf_t: dict[str, Any], base_dir: Path | None
) -> dict[str, Any]:
    """``[keyframes]``: one of a key-frame file, a CyberGlove recording or a CAN log (paths
    relative to ``base_dir``); returns ``file``, ``cyberglove`` and ``can_log`` (None but
    the one given)."""

    def rel(key: str) -> Path:
        p = Path(kf_t[key])
        return base_dir / p if not p.is_absolute() and base_dir is not None else p

    given = [k for k in ("file", "cyberglove", "can_log") if k in kf_t]
    if len(given) > 1:
        raise InputError(
            f"{source}: [keyframes] takes one of 'file', 'cyberglove', 'can_log', "
            f"not {' and '.join(repr(g) for g in given)}"
        )
    out: dict[str, Any] = {"file": None, "cyberglove": None, "can_log": None}
    if "can_log" in kf_t:
        out["can_log"] = {
            "log": rel("can_log"),
            **{k: rel(k) if k in kf_t else None for k in ("dbc", "map", "calibration")},
            "period_s": float(kf_t.get("period_s", 0.08)),
        }
        if not out["can_log"]["period_s"] > 0:
            raise InputError(f"{source}: key keyframes.period_s: must be > 0")
    elif any(k in kf_t for k in ("dbc", "map", "calibration", "period_s")):
        raise InputError(f"{source}: [keyframes] dbc/map/calibration/period_s need 'can_log'")
    if "file" in kf_t:
        out["file"] = rel("file")
    if "cyberglove" in kf_t:
        out["cyberglove"] = {
            "directory": rel("cyberglove"),
            "subject": int(kf_t.get("subject", 1)),
            "object": str(kf_t.get("object", "scissors")),
            "repetition": int(kf_t.get("repetition", 1)),
            "step_s": float(kf_t.get("step_s", 0.08)),
        }
        if not out["cyberglove"]["step_s"] > 0:
            raise InputError(f"{source}: key keyframes.step_s: must be > 0")
    elif any(k in kf_t for k in ("subject", "object", "repetition", "step_s")):
        raise InputError(
            f"{source}: [keyframes] subject/object/repetition/step_s need 'cyberglove'"
        )
    return out


def _parse_output(source: str, table: dict[str, Any]) -> dict[str, Any]:
    """``[output]``: the frame rate [fps] and the span; returns the Problem's ``fps``,
    ``start_s``, ``end_s`` and ``include_end``."""
    out_t = _check_keys(source, "output", table, OUTPUT_KEYS)
    fps = float(out_t.get("fps", 24.0))
    if not fps > 0:
        raise InputError(f"{source}: key output.fps: must be > 0, got {fps!r}")
    start = out_t.get("start_s")
    end = out_t.get("end_s")
    if start is not None and end is not None and not end > start:
        raise InputError(f"{source}: key output.end_s: must be after output.start_s")
    return {
        "fps": fps,
        "start_s": None if start is None else float(start),
        "end_s": None if end is None else float(end),
        "include_end": bool(out_t.get("include_end", False)),
    }


def load_problem(path: str | os.PathLike[str]) -> Problem:
    """Read and validate a problem TOML file."""
    p = Path(path)
    text = read_text(p, "problem file")
    return parse_problem(text, str(p), p.parent)
