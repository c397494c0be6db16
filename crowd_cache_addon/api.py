"""The few entry points that operators, the command line and tests call.

Each section belongs to one layer; functions import bpy lazily, so importing this module from the
command line costs nothing and needs no Blender.
"""

from __future__ import annotations

from .core.errors import CrowdCacheError


# --- Add-on: crowd settings (Scene.crowd_cache) -> runtime data for the draw handler ------------
# Operators and the draw handler (crowd_cache_addon/ui) call these; tests call them directly.

BAKED_VERTEX_BYTES = 32  # one baked vertex in the keyframe cache: position + normal, 2 RGBA32F texels


def add_crowd(scene, character=None, name: str = "Crowd"):
    """Add a crowd to `scene`; with an armature `character`, pick it and the actions it plays."""
    from .ui import props

    crowd = props.new_crowd(scene.crowd_cache, name)
    if character is not None:
        if character.type != 'ARMATURE':
            raise CrowdCacheError(f"'{character.name}' is a {character.type.lower()}, not an armature")
        crowd.character = character
        for action in character_actions(character):
            crowd.actions.add().action = action
    return crowd


def character_actions(character) -> list:
    """The actions an armature plays: its active action, then those on its NLA strips, once each."""
    found = []
    data = character.animation_data
    if data is not None:
        candidates = [data.action] + [s.action for t in data.nla_tracks for s in t.strips]
        for action in candidates:
            if action is not None and action not in found:
                found.append(action)
    return found


def extract_key(crowd) -> tuple:
    """What the extracted character depends on: a change means extracting again."""
    character = crowd.character
    return (character.name if character else "", character.session_uid if character else 0,
            tuple(item.action.name if item.action else "" for item in crowd.actions),
            round(float(crowd.keyframe_rate), 6))


def rebuild_crowd(scene, crowd):
    """Extract the crowd's character and actions again and reset its cache (raises CrowdCacheError).

    The error, if any, is also kept for the panel; GPU data is freed and rebuilt on the next draw.
    """
    from .ui import state
    from .ui.validate import crowd_problem

    rt = state.runtime(scene, crowd)
    rt.free_gpu()
    rt.key, rt.dirty = extract_key(crowd), False
    rt.character = rt.library = rt.crowd = rt.planner = rt.plan = rt.agents = rt.frame = None
    rt.crowd_key = rt.planner_key = ()
    rt.stats = {}
    state.counters["rebuilds"] += 1
    try:
        problem = crowd_problem(scene, crowd)
        if problem:
            raise CrowdCacheError(f"Crowd '{crowd.name}': {problem}")
        load = globals().get("load_character")
        if load is None:
            raise CrowdCacheError("Character extraction is not available yet (api.load_character)")
        rt.character, rt.library = load(crowd.character,
                                        [item.action for item in crowd.actions],
                                        rate=float(crowd.keyframe_rate))
    except CrowdCacheError as error:
        rt.error = str(error)
        raise
    rt.error = ""
    return rt


def make_planner(crowd, library, character):
    from .core.planner import Planner

    return Planner(library.table, int(crowd.cache_size), crowd.policy.lower(), crowd.planner.lower(),
                   bytes_per_key=character.vertex_count * BAKED_VERTEX_BYTES)


def render_plan(context, crowd, rt, plan, agents):
    """Draw one planned frame; a no-op until the renderer (crowd_cache_addon/render) plugs in."""
    return False


def clear_cache(scene, crowd):
    """Empty the crowd's keyframe cache and free its GPU data; the next draw bakes afresh."""
    from .ui import state

    rt = state.runtime(scene, crowd)
    rt.free_gpu()
    if rt.planner is not None:
        rt.planner.reset()
    rt.plan = rt.frame = rt.agents = None
    rt.stats = {}


def cache_bytes(scene, crowd) -> int:
    """GPU memory the crowd's keyframe cache takes at its size (an estimate before extraction)."""
    from .ui import state
    from .ui.validate import deforming_meshes

    rt = state.peek(scene, crowd)
    if rt is not None and rt.character is not None:
        vertices = rt.character.vertex_count
    elif crowd.character is not None and crowd.character.type == 'ARMATURE':
        vertices = sum(len(obj.data.vertices) for obj in deforming_meshes(scene, crowd.character))
    else:
        vertices = 0
    return int(crowd.cache_size) * vertices * BAKED_VERTEX_BYTES


# --- end of the add-on section -------------------------------------------------------------------
