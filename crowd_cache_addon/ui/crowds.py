"""The add-on's crowd service: a crowd's settings (Scene.crowd_cache) to runtime data, and back.

Operators, panels and the draw handler call these (and tests call them directly); they turn a
crowd's settings into an extracted character, a planner and a renderer kept in ui/state.py, and
never keep a Blender reference between calls. render/ is imported inside the functions that draw,
so enabling the add-on loads nothing of the renderer (nothing GPU-related at register time).
"""

from __future__ import annotations

import bpy
import numpy as np

from .. import api
from ..blender import extract
from ..blender.binding import character_meshes
from ..blender.sampling import armature_actions
from ..core import forecast
from ..core.errors import CrowdCacheError
from ..core.planner import Planner
from ..core.variation import MAX_PALETTE_COLOURS, Palette
from . import convert, props, sources, state
from .sources import action_weights
from .validate import crowd_problem

VIEWPORT_COLOURS = {
    "MATERIAL": "material",
    "FLAT": "flat",
    "ACTION": "action",
    "CACHE": "state",
    "PLAIN": "plain",
    "LOD": "lod",
}  # ui enum -> renderer


def add_crowd(scene, character=None, name: str = "Crowd"):
    """Add a crowd to `scene`; with an armature `character`, pick it and the actions it plays."""
    if character is not None and character.type != "ARMATURE":
        raise CrowdCacheError(f"'{character.name}' is a {character.type.lower()}, not an armature")
    crowd_settings = props.new_crowd(scene.crowd_cache, name)
    if character is not None:
        crowd_settings.character = character
        for action, _slot in armature_actions(character):
            crowd_settings.actions.add().action = action
        meshes = [part.object for part in character_meshes(character, scene)]
        if meshes:  # the scatter follows the character's size (docs/user-guide.md)
            crowd_settings.area = sources.scatter_area(meshes, crowd_settings.agent_count)
    return crowd_settings


def extract_key(crowd_settings) -> tuple:
    """What the extracted character depends on: a change means extracting again."""
    character = crowd_settings.character
    return (
        character.name if character else "",
        character.session_uid if character else 0,
        tuple(item.action.name if item.action else "" for item in crowd_settings.actions),
        tuple(item.motion for item in crowd_settings.actions),
        round(float(crowd_settings.keyframe_rate), 6),
    )


def rebuild_crowd(scene, crowd_settings, progress=None):
    """Extract the crowd's character and actions again and restart its cache; raises
    CrowdCacheError, whose message is also kept for the panel. GPU data is rebuilt on the next draw.
    progress(done, total) is called after each action is sampled."""
    rt = state.runtime(scene, crowd_settings)
    rt.free_gpu()
    rt.extract_key, rt.dirty = extract_key(crowd_settings), False
    rt.character = rt.library = rt.scatter_crowd = rt.planner = rt.plan = rt.plan_crowd = (
        rt.frame
    ) = None
    rt.followers = None
    rt.agents_key = rt.planner_key = rt.followers_key = ()
    rt.stats = {}
    state.counters["rebuilds"] += 1
    try:
        problem = crowd_problem(scene, crowd_settings)
        if problem:
            raise CrowdCacheError(f"Crowd '{crowd_settings.name}': {problem}")
        rt.character, rt.library = extract.extract(
            crowd_settings.character,
            rate=float(crowd_settings.keyframe_rate),
            actions=[item.action.name for item in crowd_settings.actions],
            progress=progress,
            motions={item.action.name: item.motion for item in crowd_settings.actions},
        )
    except CrowdCacheError as error:
        rt.error = str(error)
        raise
    rt.error = ""
    return rt


def make_planner(crowd_settings, library, character):
    from ..render.cache_layout import BYTES_PER_ENTRY

    return Planner(
        library.table,
        int(crowd_settings.cache_size),
        crowd_settings.policy.lower(),
        crowd_settings.planner.lower(),
        bytes_per_key=character.vertex_count * BYTES_PER_ENTRY,
        prefetch=bool(crowd_settings.prefetch),
    )


def new_viewport_renderer(crowd_settings, rt):
    """The crowd's renderer, owner of its GPU objects (made lazily on its first draw)."""
    from ..render import viewport

    renderer = viewport.new_renderer(rt.character, rt.library, int(crowd_settings.cache_size))
    # What the GPU changed (images drawn smaller than they are) shows with the character's own.
    rt.character.warnings.extend(w for w in renderer.warnings if w not in rt.character.warnings)
    return renderer


def palettes(crowd_settings, character) -> list:
    """A core.variation.Palette (or None) per material of the extracted character, from the
    crowd's variations by material name."""
    found = {item.name: item for item in crowd_settings.variations}
    out = []
    for material in character.materials:
        item = found.get(material.name)
        if item is None:
            out.append(None)
            continue
        out.append(
            Palette(
                colours=tuple(tuple(c.colour) for c in item.colours),
                weights=tuple(c.weight for c in item.colours),
                hue=float(item.hue),
                saturation=float(item.saturation),
                value=float(item.value),
            ).check(f"Crowd '{crowd_settings.name}', material '{material.name}'")
        )
    return out


def add_variation(crowd_settings, material: str, colour: bool = False):
    """The crowd's variation of `material` (made if it has none), with one more palette colour
    when `colour` (at most MAX_PALETTE_COLOURS)."""
    item = crowd_settings.variations.get(material)
    if item is None:
        item = crowd_settings.variations.add()
        item.name = material
    if colour:
        if len(item.colours) >= MAX_PALETTE_COLOURS:
            raise CrowdCacheError(
                f"Material '{material}': at most {MAX_PALETTE_COLOURS} palette colours"
            )
        item.colours.add()
    return item


def remove_variation(crowd_settings, material: str, colour: int = -1):
    """Remove one palette colour of `material`'s variation, or (colour -1) the variation."""
    index = crowd_settings.variations.find(material)
    if index < 0:
        return
    if colour < 0:
        crowd_settings.variations.remove(index)
    elif colour < len(crowd_settings.variations[index].colours):
        crowd_settings.variations[index].colours.remove(colour)


def drawing_size() -> tuple[int, int] | None:
    """(width, height) of what is being drawn into now (the bound framebuffer's viewport)."""
    from ..render import viewport

    return viewport.drawing_size()


def render_plan(crowd_settings, rt, plan, crowd, camera=None, visible=None, levels=None):
    """Draw one planned frame into the bound framebuffer (camera None: the current 3D view's);
    `visible`: the agents to draw (None: all); `levels`: each one's level of detail."""
    from ..render import viewport

    rt.renderer.set_variation(palettes(crowd_settings, rt.character), int(crowd_settings.seed))

    reason = viewport.draw_plan(
        rt.renderer,
        plan,
        crowd,
        mode="cache",
        colour_mode=VIEWPORT_COLOURS[crowd_settings.colour_mode],
        camera=camera,
        visible=visible,
        levels=levels,
    )
    if reason:
        raise CrowdCacheError(reason)


def clear_cache(scene, crowd_settings):
    """Empty the crowd's keyframe cache and free its GPU data; the next draw bakes afresh."""
    rt = state.runtime(scene, crowd_settings)
    rt.free_gpu()
    if rt.planner is not None:
        rt.planner.reset()
    rt.plan = rt.frame = rt.plan_crowd = None
    rt.stats = {}


def cache_bytes(scene, crowd_settings) -> int:
    """GPU memory the crowd's keyframe cache takes at its size (an estimate before extraction: the
    meshes' own vertices, before modifiers that add some)."""
    from ..render.cache_layout import BYTES_PER_ENTRY

    rt = state.peek(scene, crowd_settings)
    if rt is not None and rt.character is not None:
        vertices = rt.character.vertex_count
    elif crowd_settings.character is not None and crowd_settings.character.type == "ARMATURE":
        meshes = character_meshes(crowd_settings.character, scene)
        vertices = sum(len(part.object.data.vertices) for part in meshes)
    else:
        vertices = 0

    return int(crowd_settings.cache_size) * vertices * BYTES_PER_ENTRY


def travel_label(scene, crowd_settings, index: int) -> str:
    """What the action's extraction found (core/root_motion.py), for its row in the panel:
    the speed it travels at and where it came from, or 'in place'; a dash before extraction."""
    rt = state.peek(scene, crowd_settings)
    if rt is None or rt.library is None or not 0 <= index < len(rt.library.motions):
        return state.PLACEHOLDER
    motion = rt.library.motions[index]
    if motion.travels:
        return f"{motion.speed:.2f} m/s ({motion.source})"
    if motion.detected_speed > 0:
        return f"in place ({motion.detected_speed:.2f} m/s)"
    return "in place"


SUGGESTION_TARGET = 0.1  # skinning operations per frame, as a share of the agents
IN_STEP = 3.0  # dispersion above which the crowd is far from the forecast's random one


def suggested_cache_size(scene, crowd_settings) -> int | None:
    """The smallest cache size the forecast (core/forecast.py) expects to keep a random crowd of
    this one's size, action shares and playback rates at most SUGGESTION_TARGET skinned per
    frame; None before the crowd is built. The shares and rates are the last planned frame's
    (agents on points play by their speed), else the action weights. Remembered per setting, so
    a panel redraw costs nothing."""
    rt = state.peek(scene, crowd_settings)
    if rt is None or rt.library is None:
        return None
    table = rt.library.table
    crowd = rt.plan_crowd
    agent_count = len(crowd) if crowd is not None else int(crowd_settings.agent_count)
    speed = 1.0
    if crowd is not None and len(crowd):
        weights = forecast.action_shares(table, crowd)
        speed = tuple(np.round(forecast.mean_rates(table, crowd), 2))
    else:
        weights = action_weights(crowd_settings)
        if len(weights) != len(table) or not weights.sum() > 0:
            weights = None
    weights = None if weights is None else tuple(np.round(weights / np.sum(weights), 2))
    key = (agent_count, weights, speed, rt.extract_key)
    if rt.suggestion[:1] != (key,):
        rt.suggestion = (
            key,
            forecast.suggest_cache_size(table, agent_count, SUGGESTION_TARGET, weights, speed),
        )
    return rt.suggestion[1]


def built_crowd(scene, crowd_settings):
    """The crowd's runtime data, extracting first when it is stale (raises CrowdCacheError)."""
    rt = state.runtime(scene, crowd_settings)
    if rt.dirty or rt.library is None or rt.extract_key != extract_key(crowd_settings):
        rebuild_crowd(scene, crowd_settings)
    return rt


def export_crowd_texture(scene, crowd_settings, out: str) -> dict:
    """Write the animation texture of the crowd's character and actions to `out` (.exr) and its
    layout beside it (.json), as export_texture does for a file; returns a summary."""
    layout_path = api.check_texture_outputs(out, option="file")  # before anything is built
    rt = built_crowd(scene, crowd_settings)
    description = api.write_animation_texture(rt.character, rt.library, out, layout_path)
    return {"image": out, "layout": layout_path, "texture_bytes": description["texture_bytes"]}


def convert_to_objects(scene, crowd_settings, progress=None):
    """The crowd as real armature and mesh copies in a new collection, for final renders: each
    agent walks and plays as the crowd draws it on every frame of the scene (agents from points
    with Follow Points off are taken as they stand at the current frame). Returns the
    collection. progress(done, total) is called after each agent; returning False cancels (and
    nothing is kept, as when it fails halfway)."""
    return convert.convert(
        scene, crowd_settings, *_conversion_inputs(scene, crowd_settings), progress
    )


def convert_to_objects_steps(scene, crowd_settings):
    """convert_to_objects one agent per step, for a modal operator: a generator yielding
    (done, total) and returning the collection; closing it early keeps nothing."""
    return convert.convert_steps(scene, crowd_settings, *_conversion_inputs(scene, crowd_settings))


def _conversion_inputs(scene, crowd_settings):
    """(character, library, [(Crowd, seconds)] for every frame of the scene)."""
    rt = built_crowd(scene, crowd_settings)
    frames = range(int(scene.frame_start), int(scene.frame_end) + 1)
    timeline = [
        (
            sources.crowd_at(bpy.context, crowd_settings, rt, frame),
            sources.scene_seconds(scene, frame),
        )
        for frame in frames  # one-off: the frames of the shot, each vectorised over agents
    ]
    return rt.character, rt.library, timeline


def benchmark_crowd(scene, crowd_settings, frames: int = 12, resolution=(256, 256)) -> dict:
    """Median ms per draw mode (cache, skin, baked, static) for the crowd's character, agent count
    and cache size, drawn side by side offscreen on Blender's GPU (render.timing.time_modes)."""
    from ..render import viewport
    from ..render.timing import time_modes

    rt = built_crowd(scene, crowd_settings)
    agent_count = (
        len(rt.plan_crowd) if rt.plan_crowd is not None else int(crowd_settings.agent_count)
    )
    return time_modes(
        rt.character,
        rt.library,
        viewport.blender_backend(),
        agents=max(1, agent_count),
        resolution=tuple(resolution),
        frames=int(frames),
        cache_size=int(crowd_settings.cache_size),
        warmup=1,
    )
