"""Where key frames come from, by name: key-frame files and CyberGlove recordings.

A problem's ``[keyframes]`` table names one source; :func:`load_keyframes` reads
it (or the file given on the command line). Sources are a
:class:`~ocp_hand.registry.Registry`; the CAN-bus glove's logs and live bus will
join it.
"""

from __future__ import annotations

import os
from collections.abc import Callable

from ..errors import InputError
from ..keyframes import KeyFrames, read_keyframes
from ..problem import Problem
from ..registry import BASELINE, RECOMMENDED, Registry
from .cyberglove import find_repetition

Source = Callable[[Problem], KeyFrames]


def _from_file(problem: Problem) -> KeyFrames:
    assert problem.keyframes_path is not None
    return read_keyframes(problem.keyframes_path)


def _from_cyberglove(problem: Problem) -> KeyFrames:
    cg = problem.cyberglove
    assert cg is not None
    rep = find_repetition(cg["directory"], cg["subject"], cg["object"], cg["repetition"])
    return rep.keyframes(cg["step_s"], problem.hand.names, cmc_deg=problem.hand.fingers[0].cmc_deg)


SOURCES: Registry[Source] = Registry("key-frame source")
"""Key-frame sources by the ``[keyframes]`` key that selects them."""
SOURCES.add("file", "a key-frame CSV or JSON file", RECOMMENDED, _from_file)
SOURCES.add(
    "cyberglove",
    "a CyberGlove reach-to-grasp repetition (West and Hogan), key frames every step_s",
    BASELINE,
    _from_cyberglove,
)


def load_keyframes(problem: Problem, override: str | os.PathLike[str] | None = None) -> KeyFrames:
    """The problem's key frames: ``override`` if given, else its ``[keyframes]`` source.

    Raises
    ------
    InputError
        When the problem names no source and none is given, or the source is bad.
    """
    if override is not None:
        return read_keyframes(override)
    if problem.keyframes_path is not None:
        return SOURCES.get("file")(problem)
    if problem.cyberglove is not None:
        return SOURCES.get("cyberglove")(problem)
    raise InputError(f"{problem.source}: no [keyframes] source and no --keyframes given")


__all__ = ["SOURCES", "load_keyframes"]
