"""Segment lengths and joint positions of the hand.

Two sources of segment lengths:

* the seed paper's proportion L1:L2:L3:L4 = 2:3:5:8 (distal : middle :
  proximal : metacarpal), scaled to a given total finger length [mm];
* Buchholz, Armstrong and Goldstein (1992), "Anthropometric data for describing
  the kinematics of the human hand", Ergonomics 35(3), 261-273: segment lengths
  as fractions of hand length (wrist crease to middle fingertip).

The planar model's thumb has no middle phalanx: it uses the same four-link chain with a
zero-length ``middle`` link and the ``pip`` joint fixed at 0 deg (``cmc`` the thumb's CMC
flexion, ``mcp`` its MCP, ``dip`` its IP joint). The 3D model's thumb has its three real
bones (metacarpal, proximal, distal).

Joint positions on the palm (the 3D model, :data:`PALM_POSITIONS`) follow the form of
Buchholz et al. (1992)'s models: the axial location of each finger's MCP joint and of the
thumb's CMC joint from the distal wrist crease in proportion to hand length, their
radio-ulnar location from the long axis of the third metacarpal in proportion to hand
breadth. The coefficients here have that form; their values are this project's estimate
(placed so that the middle finger's MCP plus its three segments reach the hand length,
and the MCPs span about 0.67 hand breadths), not a transcription of the paper's table.
"""

from __future__ import annotations

from .errors import InputError, unknown_name

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "little")
"""Finger names, radial to ulnar."""

LINKS: tuple[str, ...] = ("metacarpal", "proximal", "middle", "distal")
"""Link names, proximal to distal (the paper's L4, L3, L2, L1)."""

PAPER_RATIO: tuple[float, float, float, float] = (8.0, 5.0, 3.0, 2.0)
"""The paper's L4:L3:L2:L1 (metacarpal : proximal : middle : distal)."""

BUCHHOLZ_1992: dict[str, tuple[float, float, float, float]] = {
    # fraction of hand length: (metacarpal MC, proximal PP, middle MP, distal DP)
    "thumb": (0.251, 0.196, 0.0, 0.158),  # no middle phalanx: zero-length link
    "index": (0.374, 0.265, 0.143, 0.097),
    "middle": (0.373, 0.277, 0.170, 0.108),
    "ring": (0.336, 0.259, 0.165, 0.107),
    "little": (0.295, 0.206, 0.117, 0.093),
}
"""Buchholz et al. 1992 segment lengths as fractions of hand length."""

PALM_POSITIONS: dict[str, tuple[float, float, float]] = {
    # (palmar x / hand breadth, axial y / hand length, radio-ulnar z / hand breadth) of the
    # finger's MCP joint (the thumb: its CMC joint), and the radio-ulnar place of the
    # finger's CMC joint / hand breadth as the fourth value (where its metacarpal starts)
    "thumb": (0.10, 0.120, -0.30),
    "index": (0.0, 0.435, -0.25),
    "middle": (0.0, 0.445, 0.0),
    "ring": (0.0, 0.425, 0.22),
    "little": (0.0, 0.390, 0.42),
}
"""Joint positions on the palm in hand dimensions: (x / breadth, y / length, z / breadth)
of each finger's MCP joint and of the thumb's CMC joint (see the module docstring)."""

CMC_SPREAD: dict[str, float] = {"index": -0.13, "middle": 0.0, "ring": 0.11, "little": 0.22}
"""Radio-ulnar place z / hand breadth of each long finger's CMC joint: the metacarpals
converge toward the wrist."""

PHALANX_RADIUS_MM: dict[str, dict[str, float]] = {
    "thumb": {"metacarpal": 11.0, "proximal": 10.0, "distal": 9.0},
    **{
        f: {k: r * scale for k, r in
            (("metacarpal", 10.0), ("proximal", 9.5), ("intermediate", 8.5), ("distal", 7.5))}
        for f, scale in (("index", 1.0), ("middle", 1.0), ("ring", 0.95), ("little", 0.85))
    },
}  # fmt: skip
"""Each bone's radius as a capsule [mm] (:mod:`ocp_hand.objects`): half the breadth of an
adult's digit over that bone (finger joint breadths are of the order of 16-23 mm in
Greiner (1991), *Hand anthropometry of U.S. Army personnel*, Natick TR-92/011; the
metacarpals' radius is half the palm's thickness about their axes). This project's
estimates of that order, not a transcription of the survey's tables; a problem sets its own
with ``[hand] phalanx_radius_mm``."""

HAND_BREADTH_RATIO = 0.46
"""Hand breadth (across the MCP joints) over hand length when no breadth is given
(87 mm for the 189 mm default hand)."""

DEFAULT_FINGER_LENGTH_MM = 90.0
"""Total finger length [mm] for the paper's 2:3:5:8 model when none is given."""

DEFAULT_HAND_LENGTH_MM = 189.0
"""Hand length [mm] used when none is given (adult male 50th percentile, approx.)."""


def paper_lengths(total_mm: float) -> tuple[float, float, float, float]:
    """Link lengths [mm] in the paper's 2:3:5:8 ratio.

    Parameters
    ----------
    total_mm : float
        Sum of the four link lengths [mm].

    Returns
    -------
    tuple of float
        (metacarpal, proximal, middle, distal) lengths [mm].
    """
    if not total_mm > 0:
        raise InputError(f"finger length must be positive, got {total_mm} mm")
    s = sum(PAPER_RATIO)
    return tuple(total_mm * r / s for r in PAPER_RATIO)  # type: ignore[return-value]


def buchholz_lengths(finger: str, hand_length_mm: float) -> tuple[float, float, float, float]:
    """Link lengths [mm] of one finger from the hand length (Buchholz et al. 1992).

    Parameters
    ----------
    finger : str
        One of :data:`FINGERS`.
    hand_length_mm : float
        Hand length, wrist crease to middle fingertip [mm].

    Returns
    -------
    tuple of float
        (metacarpal, proximal, middle, distal) lengths [mm]; the thumb's middle
        link is 0.
    """
    if finger not in BUCHHOLZ_1992:
        raise unknown_name("finger", finger, FINGERS)
    if not hand_length_mm > 0:
        raise InputError(f"hand length must be positive, got {hand_length_mm} mm")
    return tuple(hand_length_mm * f for f in BUCHHOLZ_1992[finger])  # type: ignore[return-value]
