"""The few entry points that operators, the command line and tests call.

Each section is owned by the part of the project it names; keep a section's helpers inside it.
"""

from __future__ import annotations

# =================================================================================================
# Characters: load, verify, export the animation texture (blender/extract.py, docs/characters.md)
# =================================================================================================

VERIFY_THRESHOLD = 1e-4  # largest keyframe error allowed, as a fraction of the bbox diagonal


def load_character(source: str, armature: str | None = None, rate: float = 8.0,
                   actions: list[str] | None = None, rates: dict[str, float] | None = None):
    """(Character, AnimationLibrary) of `source`: "demo", a .blend (its current scene), or a
    .glb/.gltf/.fbx imported with Blender's own importer.

    Loading REPLACES the current Blender file (the demo is built in a new empty file): call it
    from the command line or tests, or use blender.extract.extract() on a file you must keep.
    `armature` picks one character when the file holds several; `rate` is keyframes per second,
    overridden per action by `rates` and then by the action's "crowd_cache_rate" property.
    """
    from .blender import extract, sources

    scene = sources.open_source(source)
    rig = extract.find_armature(scene, armature)
    return extract.extract(rig, rate=rate, actions=actions, rates=rates)


def verify_character(source: str, armature: str | None = None, rate: float = 8.0,
                     actions: list[str] | None = None, rates: dict[str, float] | None = None) -> dict:
    """Reference skinning against Blender's own deformed mesh, at every keyframe of every action
    and half-way between keyframes; errors are fractions of the rest bbox diagonal. Loads
    `source` like load_character (replacing the current file). Shape keys are pinned to their
    basis on the Blender side, since matrix-palette skinning leaves them out."""
    import numpy as np

    from .blender import extract, sampling, snapshot, sources
    from .core import skinning

    scene = sources.open_source(source)
    rig_object = extract.find_armature(scene, armature)
    report = {"source": source, "armature": rig_object.name, "threshold": VERIFY_THRESHOLD, "actions": []}
    with snapshot.preserved():
        rig = extract.Rig(rig_object)
        character = rig.character()
        plans = rig.samplings(rate, actions, rates)
        pinned = extract.pin_shape_keys(rig.parts)
        diagonal = character.diagonal
        for plan in plans:
            blender = []
            m = rig.sample(plan, lambda k, dg: blender.append(extract.deformed_positions(rig.parts, dg)))
            errors = [np.linalg.norm(skinning.skin(character, m[k])[0] - blender[k], axis=1).max()
                      for k in range(len(plan.frames))]
            halfway = []
            for k in range(len(plan.frames) - 1):  # keys of the interpolation between keyframes
                sampling.go_to(scene, 0.5 * (plan.frames[k] + plan.frames[k + 1]))
                truth = extract.deformed_positions(rig.parts, bpy_depsgraph())
                mixed = 0.5 * (skinning.skin(character, m[k])[0] + skinning.skin(character, m[k + 1])[0])
                halfway.append(np.linalg.norm(mixed - truth, axis=1).max())
            report["actions"].append({
                "name": plan.action.name,
                "keyframes": len(plan.frames),
                "rate": plan.rate,
                "duration": plan.duration,
                "keyframes_checked": len(errors),
                "vertices": character.vertex_count,
                "max_error": float(max(errors) / diagonal),
                "halfway_max_deviation": float(max(halfway) / diagonal),
            })
    report.update({
        "vertices": character.vertex_count,
        "bones": character.bone_count,
        "diagonal": diagonal,
        "warnings": list(character.warnings),
        "shape_keys_left_out": pinned,
        "passed": all(a["max_error"] <= VERIFY_THRESHOLD for a in report["actions"]),
    })
    return report


def bpy_depsgraph():
    import bpy

    return bpy.context.evaluated_depsgraph_get()
