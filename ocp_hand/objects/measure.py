"""How a trajectory meets the objects (:func:`object_metrics`): the deepest any bone goes
into any object at the trajectory's frames, where and when, how many frames are inside;
and at the contacts' key frames, how far each pad is from the surface.

Depths are positive inside [mm] (a bone's capsule's signed distance, negated, :mod:`.scene`);
0 when every bone is clear at every frame.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..trajectory import Trajectory
from .scene import Contact, GraspObject, bone_distances, bone_names, bone_radii, object_distances


def penetration(
    traj: Trajectory,
    objects: tuple[GraspObject, ...],
    radii_override: dict[str, list[float]] | None = None,
) -> dict[str, Any]:
    """The deepest penetration of ``traj`` into ``objects`` at its frames.

    Returns
    -------
    dict
        ``max_depth_mm`` (0 if clear), ``where`` (finger, bone, object, time) of it,
        ``frames_inside`` (frames with some bone inside, over every finger), and
        ``by_finger_mm``.
    """
    deepest = 0.0
    where: dict[str, Any] | None = None
    frames_inside = 0
    by_finger: dict[str, float] = {}
    for f, ft in traj.fingers.items():
        finger = ft.finger
        radii = bone_radii(finger, radii_override)
        d, _ = object_distances(finger, ft.q_rad, objects, radii, ft.time_s)  # (O, n, S)
        depth = np.maximum(-d, 0.0)
        frames_inside += int((depth.max(axis=(0, 2)) > 0).sum())
        worst = float(depth.max()) if depth.size else 0.0
        by_finger[f] = worst
        if worst > deepest:
            o, i, s = np.unravel_index(depth.argmax(), depth.shape)
            deepest = worst
            where = {
                "finger": f,
                "bone": bone_names(finger)[s],
                "object": objects[o].name,
                "time_s": float(ft.time_s[i]),
            }
    return {
        "max_depth_mm": deepest,
        "where": where,
        "frames_inside": frames_inside,
        "by_finger_mm": by_finger,
    }


def contact_errors(
    traj: Trajectory,
    objects: tuple[GraspObject, ...],
    contacts: tuple[Contact, ...],
    radii_override: dict[str, list[float]] | None = None,
) -> dict[str, Any]:
    """How far each contact's pad is from its object's surface at the frames of ``traj``
    at or after its ``from_s`` that are key frames (``traj`` sampled at the key frames).

    Returns
    -------
    dict
        ``max_error_mm`` (the largest absolute signed distance, None without a contact
        key frame), ``by_contact`` (``finger/pad`` -> that contact's largest) and
        ``stay_max_mm`` (a staying contact's largest at every frame after its ``from_s``;
        None without one).
    """
    names = [o.name for o in objects]
    out: dict[str, Any] = {"max_error_mm": None, "by_contact": {}, "stay_max_mm": None}
    for c in contacts:
        ft = traj.fingers.get(c.finger)
        if ft is None:
            continue
        keys = traj.keyframe_s.get(c.finger, np.zeros(0))
        t = ft.time_s
        after = t >= c.from_s - 1e-9
        on = np.isclose(t[:, None], keys[None, :], atol=1e-9).any(axis=1) & after
        radii = bone_radii(ft.finger, radii_override)
        pad = bone_names(ft.finger).index(c.pad)
        obj = objects[names.index(c.object)]
        if c.stay and after.any():  # every frame after from_s, not only the key frames
            d = bone_distances(ft.finger, ft.q_rad[after], obj, radii, t[after])
            stay = float(np.abs(d[:, pad]).max())
            out["stay_max_mm"] = max(stay, out["stay_max_mm"] or 0.0)
        if not on.any():
            continue
        d = bone_distances(ft.finger, ft.q_rad[on], obj, radii, t[on])
        err = float(np.abs(d[:, pad]).max())
        out["by_contact"][f"{c.finger}/{c.pad}"] = err
        out["max_error_mm"] = max(err, out["max_error_mm"] or 0.0)
    return out


def object_metrics(
    traj: Trajectory,
    objects: tuple[GraspObject, ...],
    contacts: tuple[Contact, ...] = (),
    radii_override: dict[str, list[float]] | None = None,
    at_keyframes: Trajectory | None = None,
) -> dict[str, Any]:
    """:func:`penetration` of ``traj`` and :func:`contact_errors` of ``at_keyframes`` (the
    same method sampled at the key frames; ``traj`` when None)."""
    pen = penetration(traj, objects, radii_override)
    con = contact_errors(at_keyframes or traj, objects, contacts, radii_override)
    return {
        "penetration_mm": pen["max_depth_mm"],
        "penetration_where": pen["where"],
        "frames_inside": pen["frames_inside"],
        "contact_error_mm": con["max_error_mm"],
        "contact_by_pad_mm": con["by_contact"],
    }


__all__ = ["contact_errors", "object_metrics", "penetration"]
