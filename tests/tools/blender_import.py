"""Run by a Python that has Blender's `bpy` module (not the project's): import a glTF file with
Blender's own importer and print, as one JSON line after "RESULT", what it made of it.

    python-with-bpy tests/tools/blender_import.py FILE.glb T0,T1,...

The line holds the objects ([name, type]), the armature's bones ([name, parent name]), its
action's name and frame range, the scene's frame rate, and the world positions of the bone heads
(metres, Blender's Z-up axes) at each time T (seconds), the scene evaluated at that time.
"""

import json
import sys

import bpy


def main(path: str, times: list[float]) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=path)
    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    out = {
        "version": bpy.app.version_string,
        "objects": [[o.name, o.type] for o in bpy.data.objects],
        "armatures": len(armatures),
    }
    if not armatures:
        return out
    arma = armatures[0]
    scene = bpy.context.scene
    fps = scene.render.fps / scene.render.fps_base
    action = arma.animation_data.action if arma.animation_data else None
    out.update(
        {
            "bones": [[b.name, b.parent.name if b.parent else None] for b in arma.data.bones],
            "action": action.name if action else None,
            "frame_range": list(action.frame_range) if action else None,
            "fps": fps,
            "heads": [],
        }
    )
    for t in times:
        frame = t * fps
        scene.frame_set(int(frame), subframe=frame - int(frame))
        out["heads"].append({b.name: list(arma.matrix_world @ b.head) for b in arma.pose.bones})
    return out


if __name__ == "__main__":
    times = [float(t) for t in sys.argv[2].split(",")] if len(sys.argv) > 2 else []
    print("RESULT" + json.dumps(main(sys.argv[1], times)))
