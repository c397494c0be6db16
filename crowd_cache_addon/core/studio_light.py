"""Blender's studio lights: what Solid mode's Studio lighting lights a scene with.

A studio light is up to four lights fixed to the view (Workbench turns them with the camera:
directions in view space, x right, y up, z towards the viewer) and an ambient colour. Each light
has a diffuse and a specular colour and a "smooth" amount, which wraps its diffuse light round the
surface and softens its highlight (shaders/lib_studio.glsl does what Workbench's world lighting
does with them). DEFAULT is Blender's built-in "Default", the studio light a new scene's Solid
mode uses and the one the crowd lights with (tests/bpy/test_look.py checks it against Blender's
own preferences). docs/rendering.md, "Materials".
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SolidLight:
    direction: tuple[float, float, float]  # towards the light, view space
    smooth: float  # 0: a sharp light; towards 1 its diffuse light wraps round
    diffuse: tuple[float, float, float]
    specular: tuple[float, float, float]


@dataclass(frozen=True)
class StudioLight:
    name: str
    lights: tuple[SolidLight, ...]  # the lights that are on, at most four
    ambient: tuple[float, float, float] = (0.0, 0.0, 0.0)
    specular_highlights: bool = True  # Solid mode's Specular Lighting option


DEFAULT = StudioLight(
    "Default",
    (
        SolidLight(
            (-0.352546, 0.170931, -0.920051),
            0.526620,
            (0.033103, 0.033103, 0.033103),
            (0.266761, 0.266761, 0.266761),
        ),
        SolidLight(
            (-0.408163, 0.346939, 0.844415),
            0.0,
            (0.521083, 0.538226, 0.538226),
            (0.599030, 0.599030, 0.599030),
        ),
        SolidLight(
            (0.521739, 0.826087, 0.212999),
            0.478261,
            (0.038403, 0.034357, 0.049530),
            (0.106102, 0.125981, 0.158523),
        ),
        SolidLight(
            (0.624519, -0.562067, -0.542269),
            0.2,
            (0.090838, 0.082080, 0.072255),
            (0.106535, 0.084771, 0.066080),
        ),
    ),
)
