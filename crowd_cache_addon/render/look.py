"""The numpy side of the draw programs' look: interface.LOOK and interface.MATERIAL records.

LOOK is made for every draw from the camera and the studio light (core/studio_light.py): the
studio light's directions are in view space, so they turn with the camera; the shaders get them in
world space, beside the eye, and light in world space (the same dot products). MATERIAL holds what
each material needs besides its colour (that is in the colour variation, core/variation.py): its
image layer, its alpha clip, how its image is sampled, and roughness and metallic as Workbench
reads them (the square root of the viewport roughness, both in 8 bits).
"""

from __future__ import annotations

import numpy as np

from ..core.character import Material
from ..core.errors import LimitError
from ..core.images import MipLayout
from ..core.studio_light import StudioLight
from .interface import LOOK, MATERIAL


def workbench_unit(value: float) -> float:
    """A value in [0, 1] as Workbench packs it for its shaders: eight bits."""
    return float(np.floor(np.clip(value, 0.0, 1.0) * 255.0 + 0.5)) / 255.0


def material_records(materials: list[Material]) -> np.ndarray:
    """MATERIAL records of a character's materials (a whole block, zeros after the last)."""
    if len(materials) > MATERIAL.per_block:
        raise LimitError(
            f"character: {len(materials)} materials, over the limit of {MATERIAL.per_block} "
            "one draw can hold"
        )
    records = np.zeros(MATERIAL.per_block, dtype=MATERIAL.dtype)
    for i, material in enumerate(materials):
        clip = -1.0 if material.alpha_clip is None else float(material.alpha_clip)
        records["image"][i] = (material.image, clip, material.closest, material.extend)
        records["shading"][i] = (
            workbench_unit(np.sqrt(material.roughness)),  # Workbench's "Disney" roughness
            workbench_unit(material.metallic),
            0.0,
            0.0,
        )
    return records


def look_record(
    camera, studio: StudioLight, layout: MipLayout | None, material_count: int
) -> np.ndarray:
    """The LOOK record of one draw through `camera` (render/camera.Camera)."""
    view = np.asarray(camera.view, dtype=np.float64)
    rotation = view[:3, :3]
    record = np.zeros(1, dtype=LOOK.dtype)
    if float(camera.projection[3, 3]) == 0.0:  # perspective: the eye is a point
        record["eye"][0] = (*(-rotation.T @ view[:3, 3]), 1.0)
    else:  # orthographic: every view ray runs along the view's back axis
        record["eye"][0] = (*rotation[2], 0.0)
    record["ambient"][0] = (*studio.ambient, float(studio.specular_highlights))
    if layout is not None:
        record["images"][0] = (layout.width, layout.height, layout.levels, material_count)
    else:
        record["images"][0] = (1, 1, 1, material_count)
    for i in range(4):
        if i < len(studio.lights):
            light = studio.lights[i]
            direction = rotation.T @ np.asarray(light.direction, dtype=np.float64)
            record[f"light{i}"][0] = (*direction, light.smooth)
            record[f"diffuse{i}"][0] = (*light.diffuse, 0.0)
            record[f"specular{i}"][0] = (*light.specular, 0.0)
        else:  # as Workbench fills an unused light: facing +x, black
            record[f"light{i}"][0] = (*(rotation.T @ (1.0, 0.0, 0.0)), 0.0)
    return record
