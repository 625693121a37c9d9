"""Method options, declared once as dataclasses and validated from TOML and the CLI.

Each method family declares its options here: :class:`JointOptions` (none),
:class:`IkOptions` (the ``[ik]`` table) and :class:`OcpOptions` (the ``[ocp]``
table). :func:`parse_options` builds one from a mapping (a TOML table, or
``--option KEY=VALUE`` pairs), checking every key, type and value from the
dataclass's own fields, so the schema is written nowhere else.
"""

from __future__ import annotations

import math
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any, TypeVar

from . import interpolate
from .errors import InputError, unknown_name
from .model import coupling_ratio

Opts = TypeVar("Opts")

START_POLICIES: tuple[str, ...] = ("warm", "keyframe", "mid", "zero")
"""IK initial points: previous frame, key frame before, mid-range of the bounds, zero."""
KEYFRAME_MODES: tuple[str, ...] = ("tip", "joint", "both")
"""How key frames constrain the trajectory optimisation."""
OCP_SOLVERS: tuple[str, ...] = ("auto", "fast", "ipopt")
OCP_KERNELS: tuple[str, ...] = ("auto", "numba", "numpy")
"""Solvers of the trajectory optimisation: ``fast`` (structure-exploiting), ``ipopt``
(CasADi nlpsol on the same formulation), ``auto`` (fast, IPOPT when it fails)."""


def _opt(default: Any, doc: str, **checks: Any) -> Any:
    return field(default=default, metadata={"doc": doc, **checks})


@dataclass(frozen=True)
class JointOptions:
    """The joint-space methods (``joint-*``) take no options."""


@dataclass(frozen=True)
class IkOptions:
    """Options of the paper's pipelines, interpolation + frame-wise IK (``[ik]``).

    Attributes
    ----------
    start : str
        Initial point of each frame's IK: ``warm`` (latest known pose), ``keyframe``
        (the key frame before), ``mid`` (mid-range), ``zero`` (the paper's far start).
    max_iter : int or None
        Iteration cap; None: the IK method's own (sd 20000, newton 500, dfp 2000, ...).
    tol_mm : float
        Fingertip tolerance of convergence [mm].
    regularise : float
        Weight of the pull toward the start point [mm^2/rad^2]; 0 in the paper.
    couple_dip_pip : float or None
        dip = k pip (``true`` in a file means k = 2/3); off in the paper.
    on_nonmonotonic : str
        When the key-frame X is not monotonic, interpolate X(t), Y(t) in ``time``,
        or raise an ``error``.
    on_non_descent : str
        Newton only: on a non-descent direction take the ``gradient`` or ``stop``.
    """

    start: str = _opt("warm", "IK initial point", choices=START_POLICIES)
    max_iter: int | None = _opt(None, "iteration cap (default: per IK method)", minimum=0)
    tol_mm: float = _opt(1e-7, "fingertip tolerance [mm]", positive=True)
    regularise: float = _opt(0.0, "pull toward the start point [mm^2/rad^2]", minimum=0.0)
    couple_dip_pip: float | None = _opt(None, "dip = k pip; true means k = 2/3", coupling=True)
    on_nonmonotonic: str = _opt("time", "non-monotonic key-frame X", choices=("time", "error"))
    on_non_descent: str = _opt(
        "gradient", "Newton on a non-descent step", choices=("gradient", "stop")
    )


@dataclass(frozen=True)
class OcpOptions:
    """Options of the trajectory optimisation (``[ocp]``).

    Attributes
    ----------
    keyframe_mode : {"tip", "joint", "both"}
        ``tip``: fingertip equality at key frames; ``joint``: the key-frame angles as
        equalities; ``both``: fingertip equality plus the angles as a soft target.
    w_jerk : float
        Weight of the integrated squared jerk (time in units of 0.1 s).
    w_track : float
        Weight of fingertip tracking of the paper's in-between path.
    w_angles : float
        Weight of the soft key-frame angle target in mode ``both`` [1/rad^2].
    w_reg : float
        Weight of the pull toward the joint-space interpolation [1/(rad^2 s)].
    solver : {"auto", "fast", "ipopt"}
        ``auto`` (default): the structure-exploiting solver, IPOPT on the same
        formulation when it fails (counted); ``fast`` alone; ``ipopt`` alone (also used
        whenever ``w_track > 0``, which the fast solver does not take).
    couple_dip_pip : float or None
        k in dip = k * pip, or None.
    max_velocity_deg_s, max_acceleration_deg_s2 : float or None
        Symmetric bounds on joint velocity [deg/s] and acceleration [deg/s^2].
    interpolation : str
        Interpolant of the fingertip tracking path (``w_track``); the regulariser's
        reference and the cold start are the PCHIP of the key-frame angles.
    max_iter : int
        Iteration cap of the solver (SQP iterations, or IPOPT's).
    kernel : {"auto", "numba", "numpy"}
        How the fast solver runs: ``numba``, its compiled kernel (mode ``both``; the
        numpy solver otherwise); ``numpy``, the numpy solver always; ``auto`` (default),
        the compiled kernel when numba is installed, from a solver object's second solve
        on or from its first when the process has loaded numba already (importing it
        costs more than one solve saves), the numpy solver before.
    exact_touches : bool
        Where a spline touches a bound inside a segment, move the bound's row onto the
        touch itself and solve on until it stays (default; both solvers: the compiled
        kernel after each QP of its SQP, the numpy path inside its QP's exchange, IPOPT
        between its rounds). Without it the exchange leaves each touch held by a cluster
        of points, each violation under 1e-12 rad, and the answer is off the exact one by
        up to about 1e-5 deg. Measured on the tests' 200 random grasps, the fast solver
        and IPOPT more than 1e-6 deg apart on 5 with it, 32 without. It costs the
        solves where a joint touches a bound a few SQP iterations (bench blocks
        ``ocp_*`` with it, ``ocp_touches_off`` without; see the README); the live loop keeps
        it off (:data:`ocp_hand.live.solver.LIVE_EXACT_TOUCHES`).
    long_clip_keyframes : int
        A finger with more key frames than this is solved in overlapping windows and
        stitched (:mod:`ocp_hand.ocp.windows`: the whole clip's solution to round-off, at a
        cost linear in the clip); 0: every clip in one solve. Default 256 (an 11 s
        CyberGlove repetition, 150 key frames, is one solve).
    threads : int
        Threads the fingers are solved on at once (default 1; fingers are independent
        problems, and the compiled kernel runs without Python's interpreter lock). The
        answers are the same on any number. The live loop takes two where the machine
        has two cores (:data:`ocp_hand.live.solver.LIVE_THREADS`).
    """

    keyframe_mode: str = _opt("both", "key-frame constraints", choices=KEYFRAME_MODES)
    w_jerk: float = _opt(1.0, "weight of the squared jerk", minimum=0.0)
    w_track: float = _opt(0.0, "weight of fingertip path tracking", minimum=0.0)
    w_angles: float = _opt(1e4, "weight of the soft key-frame angles [1/rad^2]", minimum=0.0)
    w_reg: float = _opt(1e-4, "weight of the pull toward the interpolation", minimum=0.0)
    solver: str = _opt("auto", "NLP solver", choices=OCP_SOLVERS)
    couple_dip_pip: float | None = _opt(None, "dip = k pip; true means k = 2/3", coupling=True)
    max_velocity_deg_s: float | None = _opt(None, "joint velocity bound [deg/s]", positive=True)
    max_acceleration_deg_s2: float | None = _opt(
        None, "joint acceleration bound [deg/s^2]", positive=True
    )
    interpolation: str = _opt("pchip", "tracking path interpolant", registry="interpolation")
    max_iter: int = _opt(200, "solver iteration cap", minimum=1)
    kernel: str = _opt("auto", "fast solver's kernel", choices=OCP_KERNELS)
    exact_touches: bool = _opt(True, "bound rows moved onto the touches themselves")
    long_clip_keyframes: int = _opt(
        256, "key frames beyond which a finger is solved in windows (0: never)", minimum=0
    )
    threads: int = _opt(1, "threads the fingers are solved on at once", minimum=1)

    def __post_init__(self) -> None:
        if self.w_jerk + self.w_reg <= 0:
            raise InputError("OCP needs w_jerk > 0 or w_reg > 0 to be well posed")


OPTION_CLASSES: dict[str, type] = {"joint": JointOptions, "ik": IkOptions, "ocp": OcpOptions}
"""Options class of each method family (the problem file's table has the family's name)."""


def option_names(cls: type) -> tuple[str, ...]:
    """The option names a class declares."""
    return tuple(f.name for f in fields(cls))


def _type_error(where: str, expected: str, value: Any) -> InputError:
    return InputError(f"{where}: expected {expected}, got {type(value).__name__} {value!r}")


def _check_value(cls: type, name: str, value: Any, where: str) -> Any:
    """One option value, type-checked and normalised from the field's annotation."""
    f = next(x for x in fields(cls) if x.name == name)
    hint = typing.get_type_hints(cls)[name]
    args = set(typing.get_args(hint)) if isinstance(hint, types.UnionType) else {hint}
    meta = f.metadata
    if value is None:
        if type(None) in args:
            return None
        raise _type_error(where, "a value", value)
    if meta.get("coupling"):
        if isinstance(value, bool | int | float):
            try:
                return coupling_ratio(value)
            except InputError as exc:
                raise InputError(f"{where}: {exc}") from None
        raise _type_error(where, "true, false or a ratio >= 0", value)
    if float in args:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise _type_error(where, "a number", value)
        value = float(value)
        if not math.isfinite(value):
            raise InputError(f"{where}: value is not finite")
    elif int in args:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _type_error(where, "an integer", value)
    elif bool in args:
        if not isinstance(value, bool):
            raise _type_error(where, "true or false", value)
    elif str in args:
        if not isinstance(value, str):
            raise _type_error(where, "a string", value)
    if "choices" in meta and value not in meta["choices"]:
        raise InputError(f"{where}: {unknown_name(name, value, meta['choices'])}")
    if meta.get("registry") == "interpolation" and value not in interpolate.REGISTRY:
        raise InputError(f"{where}: {interpolate.REGISTRY.unknown(value)}")
    if "minimum" in meta and not value >= meta["minimum"]:
        raise InputError(f"{where}: must be >= {meta['minimum']}, got {value!r}")
    if meta.get("positive") and not value > 0:
        raise InputError(f"{where}: must be > 0, got {value!r}")
    return value


def parse_options(
    cls: type[Opts], values: Mapping[str, Any], where: str = "", base: Opts | None = None
) -> Opts:
    """Options of ``cls`` from ``values`` over ``base`` (the defaults if None).

    Parameters
    ----------
    cls : type
        An options dataclass of :data:`OPTION_CLASSES`.
    values : mapping
        Option name -> value (a TOML table, or parsed ``--option`` pairs).
    where : str
        Prefix naming the source, e.g. ``"problems/p.toml: key ocp."``; the option's
        name is appended.

    Raises
    ------
    InputError
        For an unknown option (closest names suggested), a wrong type or a bad value.
    """
    known = option_names(cls)
    kw: dict[str, Any] = {}
    for name, value in values.items():
        if name not in known:
            if not known:
                raise InputError(f"{where.rstrip('.: ')}: takes no options, got {name!r}")
            hint = f"known: {', '.join(known)}"  # a short list: name them all
            raise InputError(f"{where.rstrip('.: ')}: {unknown_name('option', name, known, hint)}")
        kw[name] = _check_value(cls, name, value, f"{where}{name}")
    try:
        return replace(base, **kw) if base is not None else cls(**kw)  # type: ignore[type-var]
    except InputError as exc:
        raise InputError(f"{where.rstrip('.: ') or 'options'}: {exc}") from None


def parse_assignment(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` from the command line; VALUE in TOML syntax, or a bare string.

    >>> parse_assignment("w_jerk=2")
    ('w_jerk', 2)
    >>> parse_assignment("keyframe_mode=tip")
    ('keyframe_mode', 'tip')
    """
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise InputError(f"--option {text!r}: expected KEY=VALUE")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


__all__ = [
    "KEYFRAME_MODES",
    "OCP_KERNELS",
    "OCP_SOLVERS",
    "OPTION_CLASSES",
    "START_POLICIES",
    "IkOptions",
    "JointOptions",
    "OcpOptions",
    "option_names",
    "parse_assignment",
    "parse_options",
]
