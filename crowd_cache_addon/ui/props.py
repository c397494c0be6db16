"""The crowd settings saved in the .blend file: a Scene-level list of crowds.

Scene.crowd_cache holds every crowd of that scene (a scene can have several, each drawn on its own).
Settings live on the Scene rather than on the character so that one character can feed several
crowds and deleting the character does not delete the crowd (the panel then says what is missing).
Only settings live here; everything derived (extracted character, cache, GPU data) is rebuilt from
them on demand and never stored in the file.
"""

import uuid

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..core.limits import LOD_ERROR_RANGE
from .polls import has_points, is_armature  # see polls.py for why they live there

POLICIES = [
    ("LRU", "LRU", "Evict the key used least recently"),
    (
        "NFU",
        "NFU",
        "Evict the key required on the fewest frames since it was baked (a plain count, no aging)",
    ),
    ("CLOCK", "CLOCK", "Second-chance clock: an approximation of LRU"),
    (
        "OPT",
        "OPT lookahead",
        "Evict the key needed furthest in the future (looks ahead a few frames)",
    ),
]
PLANNERS = [
    ("PAPER", "Paper", "The paper's planner: bake the keys the most agents need"),
    (
        "COHERENT",
        "Coherent",
        "Bake the keys that save the most skinning this frame per slot: resident keys cost "
        "nothing, runs of neighbouring keyframes share keys",
    ),
]
COLOUR_MODES = [
    (
        "MATERIAL",
        "Material",
        "The character's materials and images, lit as Solid mode's Studio lighting",
    ),
    ("FLAT", "Flat", "The character's materials and images, unlit (as Flat lighting)"),
    ("ACTION", "By action", "One colour per action"),
    ("CACHE", "By cache state", "Blended agents in one colour, skinned agents in another"),
    ("PLAIN", "Plain", "One neutral colour"),
    ("LOD", "By LOD", "Full detail white, then blue, yellow and red for each coarser level"),
]
SOURCES = [
    ("SCATTER", "Scatter", "Agents on a jittered grid, with random actions, offsets and speeds"),
    (
        "POINTS",
        "Points from object",
        "One agent per point of a mesh or point cloud, after its modifiers",
    ),
]


MOTIONS = [
    (
        "AUTO",
        "Auto",
        "Travel where the action clearly travels (its root, or its feet for a cycle made on the "
        "spot); play in place otherwise",
    ),
    ("IN_PLACE", "In Place", "Take the root's horizontal travel out; the agent does not travel"),
    ("ROOT_MOTION", "Root Motion", "The agent travels by the action's root motion, however small"),
]
BOUNDARIES = [
    ("WRAP", "Wrap Around", "Walkers leaving the area come back in on the other side"),
    ("TURN", "Turn Back", "Walkers turn back at the edge of the area"),
    ("FREE", "Free", "Walkers walk on, out of the area"),
]


def _new_uid() -> str:
    return uuid.uuid4().hex


class CrowdCacheAction(bpy.types.PropertyGroup):
    action: PointerProperty(
        name="Action",
        type=bpy.types.Action,
        description="An action of the character that agents may play",
    )
    weight: FloatProperty(
        name="Weight",
        default=1.0,
        min=0.0,
        soft_max=10.0,
        description="Relative share of agents given this action at random",
    )
    motion: EnumProperty(
        name="Motion",
        items=MOTIONS,
        default="AUTO",
        description="How the action's root motion moves the agent (docs/characters.md)",
    )
    use_speed_range: BoolProperty(
        name="Speed Range",
        default=False,
        description="Agents on points moving at a speed in this range play this action",
    )
    speed_min: FloatProperty(name="From", default=0.0, min=0.0, soft_max=10.0, unit="VELOCITY")
    speed_max: FloatProperty(name="To", default=100.0, min=0.0, soft_max=10.0, unit="VELOCITY")


class CrowdCachePaletteColour(bpy.types.PropertyGroup):
    colour: FloatVectorProperty(
        name="Colour",
        subtype="COLOR",
        size=3,
        min=0.0,
        soft_max=1.0,
        default=(0.8, 0.8, 0.8),
        description="A base colour agents may take in place of the material's own",
    )
    weight: FloatProperty(
        name="Weight",
        default=1.0,
        min=0.0,
        soft_max=10.0,
        description="Relative share of agents given this colour",
    )


class CrowdCacheVariation(bpy.types.PropertyGroup):
    """How one material's colour varies between agents (its name is the material's)."""

    colours: CollectionProperty(type=CrowdCachePaletteColour)
    hue: FloatProperty(
        name="Hue",
        default=0.0,
        min=0.0,
        max=0.5,
        subtype="FACTOR",
        description="Each agent's hue turns by up to this share of a full turn either way",
    )
    saturation: FloatProperty(
        name="Saturation",
        default=0.0,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
        description="Each agent's saturation is scaled by up to 1 +- this",
    )
    value: FloatProperty(
        name="Value",
        default=0.0,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
        description="Each agent's brightness is scaled by up to 1 +- this",
    )


class CrowdCacheCrowd(bpy.types.PropertyGroup):
    # A stable identity for the add-on's runtime caches: names change, pointers change across undo.
    uid: StringProperty(name="Identifier", options={"HIDDEN"})
    enabled: BoolProperty(name="Show", default=True, description="Draw this crowd in the viewport")
    character: PointerProperty(
        name="Character",
        type=bpy.types.Object,
        poll=is_armature,
        description="The armature whose deforming meshes are drawn per agent",
    )
    actions: CollectionProperty(type=CrowdCacheAction)
    active_action: IntProperty(name="Active Action", default=0, min=0)
    keyframe_rate: FloatProperty(
        name="Keyframe Rate",
        default=8.0,
        min=0.5,
        soft_max=60.0,
        description="Keyframes sampled per second of each action",
    )

    source: EnumProperty(name="Agents", items=SOURCES, default="SCATTER")
    agent_count: IntProperty(
        name="Count", default=100, min=0, soft_max=10000, description="Number of agents"
    )
    area: FloatProperty(
        name="Area",
        default=20.0,
        min=0.0,
        soft_max=500.0,
        subtype="DISTANCE",
        description="Side of the square the agents are scattered over",
    )
    seed: IntProperty(name="Seed", default=0, min=0)
    offset_randomness: FloatProperty(
        name="Offset Randomness",
        default=1.0,
        min=0.0,
        max=1.0,
        subtype="FACTOR",
        description="0 starts every agent together, 1 spreads them over the whole action",
    )
    speed_randomness: FloatProperty(
        name="Speed Randomness",
        default=0.0,
        min=0.0,
        max=0.9,
        subtype="FACTOR",
        description="Playback speeds drawn from 1 - r to 1 + r",
    )
    point_object: PointerProperty(
        name="Points",
        type=bpy.types.Object,
        poll=has_points,
        description="Mesh or point cloud whose points (after modifiers) place the agents",
    )
    boundary: EnumProperty(
        name="Walkers",
        items=BOUNDARIES,
        default="WRAP",
        description="What scattered agents that walk do at the edge of the area",
    )
    follow_points: BoolProperty(
        name="Follow Points",
        default=True,
        description="Agents face where their point moves, play by its speed (speed ranges) and "
        "keep their phase from frame to frame; off: each frame's attributes only",
    )
    match_speed: BoolProperty(
        name="Match Speed",
        default=True,
        description="Travelling actions play at the point's speed over the action's stride "
        "speed, so feet do not slide (off: at their own speed)",
    )

    cache_size: IntProperty(
        name="Cache Size",
        default=64,
        min=0,
        soft_max=1024,
        description="Keyframe cache slots: baked (action, keyframe) meshes kept on the GPU",
    )
    policy: EnumProperty(name="Policy", items=POLICIES, default="LRU")
    lookahead: IntProperty(
        name="Lookahead", default=8, min=1, max=240, description="Frames OPT looks ahead"
    )
    planner: EnumProperty(name="Planner", items=PLANNERS, default="PAPER")
    prefetch: BoolProperty(
        name="Prefetch",
        default=False,
        description="Fill empty cache slots ahead of need with the other keyframes of the actions "
        "in use: a costlier first frame, nothing left to bake when the cache holds them all",
    )
    cull: BoolProperty(
        name="Cull",
        default=True,
        description="Plan and draw only the agents the view sees (their bounds over all their "
        "actions against the view's frustum); the picture does not change",
    )
    lod: BoolProperty(
        name="Levels of Detail",
        default=True,
        description="Each agent draws the coarsest level of detail whose error stays within "
        "LOD Error pixels of the view (levels made at extraction)",
    )
    lod_error: FloatProperty(
        name="LOD Error",
        default=1.0,
        min=LOD_ERROR_RANGE[0],
        max=LOD_ERROR_RANGE[1],
        subtype="PIXEL",
        description="Quality of the levels of detail: how many pixels of the view a level's "
        "surface may be away from the full mesh's (lower: finer levels, slower)",
    )
    colour_mode: EnumProperty(name="Colour", items=COLOUR_MODES, default="MATERIAL")
    # Palettes by material name; each agent picks its colours from the crowd's seed and its own
    # identity (core/variation.py), so farm chunks and redraws agree.
    variations: CollectionProperty(type=CrowdCacheVariation)


class CrowdCacheSceneSettings(bpy.types.PropertyGroup):
    crowds: CollectionProperty(type=CrowdCacheCrowd)
    active_index: IntProperty(name="Active Crowd", default=0, min=0)


CLASSES = (
    CrowdCacheAction,
    CrowdCachePaletteColour,
    CrowdCacheVariation,
    CrowdCacheCrowd,
    CrowdCacheSceneSettings,
)
# (owner type, attribute, property factory): attached after CLASSES are registered.
POINTERS = (
    (bpy.types.Scene, "crowd_cache", lambda: PointerProperty(type=CrowdCacheSceneSettings)),
)


def new_crowd(scene_settings: CrowdCacheSceneSettings, name: str = "Crowd") -> CrowdCacheCrowd:
    crowd_settings = scene_settings.crowds.add()
    crowd_settings.name = name
    crowd_settings.uid = _new_uid()
    scene_settings.active_index = len(scene_settings.crowds) - 1
    return crowd_settings


def active_crowd(scene):
    """The scene's selected crowd, or None (never raises, for panels and polls)."""
    scene_settings = getattr(scene, "crowd_cache", None)
    if scene_settings is None or not scene_settings.crowds:
        return None
    return scene_settings.crowds[min(scene_settings.active_index, len(scene_settings.crowds) - 1)]
