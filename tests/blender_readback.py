"""Read a BVH or glTF file back with Blender's own importers (run by the Python that has
``bpy``, not the test's): every bone's world head and tail at every frame, the scene's
frame rate and range, as JSON on stdout.

Usage: ``python blender_readback.py bvh|gltf FILE FPS``. Positions are in the file's own
axes: the BVH is imported with Blender's axis conversion off (forward Y, up Z: the
identity), the glTF's Z-up world is turned back to glTF's Y-up (x, z, -y); units as
imported (BVH: the file's, scale 1; glTF: metres).
"""

from __future__ import annotations

import json
import sys

import bpy  # type: ignore[import-not-found]


def main() -> None:
    kind, path, fps, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = round(fps)
    scene.render.fps_base = round(fps) / fps
    if kind == "bvh":
        bpy.ops.import_anim.bvh(
            filepath=path, global_scale=1.0, frame_start=1, use_fps_scale=False,
            update_scene_fps=True, update_scene_duration=True, rotate_mode="NATIVE",
            axis_forward="Y", axis_up="Z",
        )  # fmt: skip
    else:
        bpy.ops.import_scene.gltf(filepath=path)
    arm = next(o for o in scene.objects if o.type == "ARMATURE")
    action = arm.animation_data.action if arm.animation_data else None
    keys = sorted({round(k.co[0], 6) for fc in _fcurves(action) for k in fc.keyframe_points})
    first, last = round(keys[0]), round(keys[-1])
    heads: dict[str, list[list[float]]] = {b.name: [] for b in arm.pose.bones}
    tails: dict[str, list[list[float]]] = {b.name: [] for b in arm.pose.bones}
    for frame in range(first, last + 1):
        scene.frame_set(frame)
        for pb in arm.pose.bones:
            h = arm.matrix_world @ pb.head
            t = arm.matrix_world @ pb.tail
            if kind == "gltf":  # Blender's Z up back to glTF's Y up
                h, t = (h.x, h.z, -h.y), (t.x, t.z, -t.y)
            heads[pb.name].append(list(h))
            tails[pb.name].append(list(t))
    with open(out, "w") as fh:
        json.dump(
            {
                "fps": scene.render.fps / scene.render.fps_base,
                "frame_start": scene.frame_start,
                "frame_end": scene.frame_end,
                "keys": [first, last, len(keys)],
                "heads": heads,
                "tails": tails,
            },
            fh,
        )


def _fcurves(action):  # Blender 5: an action's curves are in its layers' channelbags
    if action is None:
        return []
    if hasattr(action, "fcurves") and len(action.fcurves):
        return list(action.fcurves)
    out = []
    for layer in getattr(action, "layers", []):
        for strip in layer.strips:
            for bag in strip.channelbags:
                out.extend(bag.fcurves)
    return out


if __name__ == "__main__":
    main()
