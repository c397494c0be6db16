"""Add Crowd on CesiumMan (in metres, then the same figure modelled in centimetres) and on the
demo character: each crowd is built, drawn in the 3D view, and spaced by its character's size
rather than overlapping."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))  # guitest

import bpy
import guitest
import numpy as np
from guitest import check, op


def character_size(rig):
    """Largest side of the world-space bounding box of the meshes the armature deforms."""
    meshes = guitest.character_meshes(rig)
    corners = np.array([obj.matrix_world @ v.co for obj in meshes for v in obj.data.vertices])
    return float((corners.max(axis=0) - corners.min(axis=0)).max())


def nearest_neighbours(crowd):
    """Each agent's distance to its nearest neighbour, on the ground."""
    xy = guitest.runtime(crowd).plan_crowd.transforms[:, :2, 3].astype(np.float64)
    distances = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=2)
    np.fill_diagonal(distances, np.inf)
    return distances.min(axis=1)


def new_scene(name):
    op(bpy.ops.scene.new, type="NEW")
    bpy.context.window.scene.name = name
    yield 0.3


def add_and_look(rig, name):
    crowd = guitest.add_crowd(rig)
    yield from guitest.crowd_drawn(crowd)
    guitest.frame_crowd(crowd)
    pixels = yield from guitest.crowd_pixels(crowd)
    size = character_size(rig)
    gaps = nearest_neighbours(crowd)
    guitest.record[name] = {
        "character_size": size,
        "area": crowd.area,
        "agents": len(gaps),
        "nearest_neighbour_min": float(gaps.min()),
        "crowd_pixels": pixels,
    }
    guitest.screenshot(f"add_crowd_{name}")
    view = guitest.view3d()[2]
    check(pixels > 0.02 * view.width * view.height, f"{name}: the crowd covers {pixels} pixels")
    check(len(gaps) == crowd.agent_count, f"{name}: {len(gaps)} agents drawn")
    # Agents of a scatter stand at least half a grid step apart (the grid's jitter is a quarter).
    check(
        gaps.min() >= 0.6 * size,
        f"{name}: agents {gaps.min():.3g} apart for a character {size:.3g} in size: they overlap",
    )
    return crowd


def steps():
    yield from guitest.install_extension()
    guitest.delete_startup_cube()
    yield from guitest.open_crowd_tab()

    rig = guitest.import_character("CesiumMan")
    metres = yield from add_and_look(rig, "cesium_metres")

    yield from new_scene("Centimetres")
    rig = guitest.import_character("CesiumMan")
    guitest.select_only(rig)
    # Modelled in centimetres: the same figure a hundred times larger, its scale applied.
    rig.scale = (100.0, 100.0, 100.0)
    with guitest.in_view3d():
        bpy.ops.object.select_grouped(extend=True, type="CHILDREN_RECURSIVE")
        bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    centimetres = yield from add_and_look(rig, "cesium_centimetres")
    check(
        abs(centimetres.area / metres.area - 100.0) < 0.5,
        f"areas {metres.area:.3g} and {centimetres.area:.3g}: not a hundred times wider",
    )

    yield from new_scene("Demo")
    rig = guitest.demo_character()
    yield from add_and_look(rig, "demo")


guitest.run(steps)
