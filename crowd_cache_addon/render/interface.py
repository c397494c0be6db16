"""The one description of every shader program's resources, for both backends.

shaders/*.glsl hold only functions and main() bodies; each backend declares what a program uses
from the `Program` entries below (Blender through GPUShaderCreateInfo, moderngl through generated
GLSL, see shader_source.py), so the two can never disagree about a name, a type or a binding.

Types use Blender's create-info names: samplers FLOAT_2D, FLOAT_2D_ARRAY, UINT_2D; uniforms
(push constants) BOOL, INT, FLOAT, VEC4, MAT4; vertex inputs and varyings UINT, VEC2, VEC3, VEC4,
UVEC4; outputs VEC4, UVEC4. Sampler bindings are the positions in `samplers`, uniform-block
bindings the positions in `blocks`.

Per-instance data lives in uniform blocks: arrays of records (`Struct`, std140, every member
16 bytes), UNIFORM_BLOCK_BYTES per block, declared as flat uvec4 arrays and read through
`Struct.reader` (`u_instances_record(i)`); a draw covers the instances of one block and a vertex
reads its own record, indexed by its instance (docs/rendering.md, "Per-instance data"). One
record per instance of a draw, in draw order (a crowd's agents, or only some of them):
- INSTANCE: `place` = (world translation xyz, uniform scale), `rotation` = a unit quaternion
  (x, y, z, w), `state` per program:
  skin: (action | keyframe << 16, bits of the float blend weight w, 0, colour);
  blend: (bits of s0, bits of s1, slot0 | slot1 << 16, colour | round(255 w) << 24), where the two
  cache entries decode to local steps q0, q1 and the vertex is place.xyz + R(s0 q0 + s1 q1): the
  scale, the weight and both slots' quantisation bounds are folded into s0, s1 and the
  translation (instances.py), so no draw reads a per-slot table;
  static: (0, 0, 0, colour). Colours are RGB8, red in the low byte.
- BAKE: one per key baked this frame: `bounds` = (origin xyz, step) of the key's quantisation,
  `key` = (action | keyframe << 16, slot, 0, 0).
The cache itself (u_cache) is described in cache_layout.py.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .cache_layout import FORMATS

# Every Blender-supported GPU binds at least 64 KiB per uniform block: Blender's own draw manager
# sizes its per-object blocks on that minimum (512 records of 128 bytes).
UNIFORM_BLOCK_BYTES = 65536
# The most agents one crowd may have: a cap that refuses a typing slip before anything is read or
# allocated (the per-frame records of this many agents alone are 192 MiB), not a GPU limit.
MAX_AGENTS = 1 << 22


def agent_limit(max_texture_size: int | None = None) -> int:
    """The most agents one crowd can have, on any GPU (max_texture_size does not change it):
    per-instance records travel in uniform blocks, one draw per block, so no texture holds them
    and MAX_AGENTS is the one agent limit. The command line, the renderer, the viewport and the
    playblast all ask it (through render/limits.py)."""
    return MAX_AGENTS


_GLSL = {"VEC4": "vec4", "UVEC4": "uvec4"}
_NUMPY = {"VEC4": "<f4", "UVEC4": "<u4"}


@dataclass(frozen=True)
class Struct:
    """A record of 16-byte members (std140 lays them out back to back, no padding)."""

    name: str
    fields: tuple[tuple[str, str], ...]  # (member, VEC4 | UVEC4)
    records: int = 0  # records a block holds; 0: as many as UNIFORM_BLOCK_BYTES holds

    @property
    def nbytes(self) -> int:
        return 16 * len(self.fields)

    @property
    def per_block(self) -> int:
        """Records in one uniform block."""
        return self.records or UNIFORM_BLOCK_BYTES // self.nbytes

    @property
    def glsl(self) -> str:
        members = " ".join(f"{_GLSL[kind]} {name};" for name, kind in self.fields)
        return f"struct {self.name} {{ {members} }};"

    @property
    def words(self) -> int:
        """uvec4 elements of the block's array: one per member of every record."""
        return self.per_block * len(self.fields)

    def reader(self, array: str) -> str:
        """GLSL `<Struct> <array>_record(int i)`: record i of a block declared as a flat array of
        uvec4 (`uvec4 <array>[words]`). A block of structs would be the same bytes, but the GLSL
        linker makes an active uniform of every member of every record (4,095 for INSTANCE):
        Mesa took 25 ms more per program to link one, at every start."""
        count = len(self.fields)
        members = " ".join(
            f"r.{name} = {'uintBitsToFloat' if kind == 'VEC4' else ''}({array}[i * {count} + {j}]);"
            for j, (name, kind) in enumerate(self.fields)
        )
        return f"{self.name} {array}_record(int i) {{ {self.name} r; {members} return r; }}"

    @property
    def dtype(self) -> np.dtype:
        """The numpy twin: a structured dtype with the GLSL struct's layout."""
        return np.dtype([(name, _NUMPY[kind], 4) for name, kind in self.fields])


INSTANCE = Struct("Instance", (("place", "VEC4"), ("rotation", "VEC4"), ("state", "UVEC4")))
BAKE = Struct("Bake", (("bounds", "VEC4"), ("key", "UVEC4")))
# The look of a draw (render/look.py): one record. The eye (xyz; w = 1 for a perspective camera,
# 0 for an orthographic one, whose eye direction xyz is then the view's back axis), the studio
# light's ambient colour (w: 1 where specular highlights are on), the image layers (level-0 width,
# height, mip levels, material count), then the four lights' world-space directions towards them
# (w: Blender's "smooth", the wrap), diffuse and specular colours.
LOOK = Struct(
    "Look",
    (("eye", "VEC4"), ("ambient", "VEC4"), ("images", "VEC4"))
    + tuple((f"{what}{i}", "VEC4") for what in ("light", "diffuse", "specular") for i in range(4)),
    records=1,
)
# Per material: image = (layer or -1, alpha clip or -1, 1 for Closest, 1 for Extend), shading =
# (roughness and metallic as Workbench reads them, 0, 0).
MATERIAL_RECORDS = 512
MATERIAL = Struct("Surface", (("image", "VEC4"), ("shading", "VEC4")), records=MATERIAL_RECORDS)
assert all(s.dtype.itemsize == s.nbytes for s in (INSTANCE, BAKE, LOOK, MATERIAL))

# Colour modes (u_colour_mode): the character's materials lit as Solid mode's Studio lighting, the
# same unlit (as Flat lighting shows them), then the diagnostic tints of render/instances.py.
COLOUR_MODES = ("material", "flat", "plain", "action", "state", "lod")
# Per (variation row, material) of the colour variation texture u_variation: the three rows of a
# 3x3 linear-RGB matrix (core/variation.py), row-wrapped VARIATION_WIDTH texels wide, or as wide
# as the GPU's texture size allows where that is less (u_variation_width).
VARIATION_TEXELS = 3
VARIATION_WIDTH = 1024

DEFINES = {
    "INSTANCES_PER_BLOCK": INSTANCE.per_block,
    "BAKES_PER_BLOCK": BAKE.per_block,
    "COLOUR_MATERIAL": COLOUR_MODES.index("material"),
    "COLOUR_FLAT": COLOUR_MODES.index("flat"),
    "VARIATION_TEXELS": VARIATION_TEXELS,
}


@dataclass(frozen=True)
class Varying:
    name: str
    type: str
    interpolation: str = "smooth"  # or "flat"


@dataclass(frozen=True)
class Program:
    name: str
    vertex: tuple[str, ...]  # shaders/ files, libraries first, the main() body last
    fragment: tuple[str, ...]
    samplers: tuple[tuple[str, str], ...]  # (name, type); binding = position
    uniforms: tuple[tuple[str, str], ...]  # (name, type)
    inputs: tuple[tuple[str, str], ...]  # vertex attributes (name, type), location = position
    varyings: tuple[Varying, ...]
    outputs: tuple[tuple[str, str], ...]  # fragment outputs (name, type), location = position
    interface_name: str = "crowd_iface"  # Blender's GPUStageInterfaceInfo name
    blocks: tuple[tuple[str, Struct], ...] = ()  # uniform blocks (array name, record); binding
    defines: tuple[tuple[str, int], ...] = ()  # this program's own, after DEFINES

    @property
    def structs(self) -> tuple[Struct, ...]:
        return tuple(dict.fromkeys(struct for _name, struct in self.blocks))

    def block_length(self, name: str) -> int:
        return dict(self.blocks)[name].per_block


# Vertex attributes of the skinned mesh (bone indices travel as floats: exact below 2^24);
# a_dual_quaternion is 1 on Preserve Volume vertices (shaders/lib_skinning.glsl), else 0.
MESH_INPUTS = (
    ("a_position", "VEC3"),
    ("a_normal", "VEC3"),
    ("a_bones", "VEC4"),
    ("a_weights", "VEC4"),
    ("a_dual_quaternion", "FLOAT"),
)
# What a draw vertex adds (core.character.DrawVertices): (u, v, material, source vertex), all
# exact as floats below 2^24; the draw mesh also carries its source's MESH_INPUTS.
DRAW_INPUT = ("a_draw", "VEC4")

_DRAW_UNIFORMS = (
    ("u_view_projection", "MAT4"),
    ("u_colour_mode", "INT"),  # COLOUR_MODES
    ("u_variation_width", "INT"),  # the colour variation texture's width, a power of two
    # Blender's own name: Blender sets it when the framebuffer encodes sRGB itself (its viewport
    # overlay); nothing sets it elsewhere, so it stays false.
    ("srgbTarget", "BOOL"),
)
# The colour stays packed (RGB8, or the variation row in the material modes) until the fragment
# stage: vertices far outnumber the pixels a vertex-bound crowd covers.
_DRAW_VARYINGS = (
    Varying("v_normal", "VEC3"),
    Varying("v_colour", "UINT", "flat"),
    Varying("v_position", "VEC3"),  # world space, for the view direction of highlights
    Varying("v_uv", "VEC2"),
    Varying("v_material", "UINT", "flat"),
)
_DRAW_OUTPUTS = (("frag_colour", "VEC4"),)
_DRAW_FRAGMENT = (
    "lib_common.glsl",
    "lib_shading.glsl",
    "lib_studio.glsl",
    "lib_material.glsl",
    "crowd_frag.glsl",
)
_DRAW_SAMPLERS = (("u_images", "FLOAT_2D_ARRAY"), ("u_variation", "FLOAT_2D"))
_DRAW_BLOCKS = (("u_instances", INSTANCE), ("u_look", LOOK), ("u_materials", MATERIAL))
_VERTEX_LIBS = ("lib_common.glsl", "lib_agents.glsl")


def _cache_programs(cache_format) -> tuple[Program, ...]:
    """The bake and blend programs of one cache format (cache_layout.FORMATS)."""
    defines = (("CACHE_COMPACT", int(cache_format.compact)), ("DUAL_QUATERNIONS", 0))
    return (
        Program(
            name=f"bake_{cache_format.name}",
            vertex=("lib_common.glsl", "lib_cache.glsl", "lib_skinning.glsl", "bake_vert.glsl"),
            fragment=("bake_frag.glsl",),
            samplers=(("u_anim", "FLOAT_2D_ARRAY"),),
            uniforms=(
                ("u_vertex_count", "INT"),
                ("u_target_width", "INT"),
                ("u_target_height", "INT"),
            ),
            inputs=MESH_INPUTS,
            varyings=(Varying("v_entry", "UVEC4", "flat"),),
            outputs=(("frag_entry", "UVEC4"),),
            interface_name="bake_iface",
            blocks=(("u_bakes", BAKE),),
            defines=defines,
        ),
        *(
            Program(
                name=blend_program(cache_format.name, wrapped),
                vertex=_VERTEX_LIBS + ("lib_cache.glsl", "blend_vert.glsl"),
                fragment=_DRAW_FRAGMENT,
                samplers=(("u_cache", "UINT_2D"),) + _DRAW_SAMPLERS,
                # The cache's width as a uniform: a texture-size query per vertex costs more.
                uniforms=_DRAW_UNIFORMS + (("u_vertex_count", "INT"), ("u_cache_width", "INT")),
                inputs=(DRAW_INPUT,),  # the rest comes from the cache, at the source vertex
                varyings=_DRAW_VARYINGS,
                outputs=_DRAW_OUTPUTS,
                blocks=_DRAW_BLOCKS,
                defines=defines[:1] + (("CACHE_WRAPPED", int(wrapped)),),
            )
            for wrapped in (False, True)
        ),
    )


def blend_program(cache_format: str, wrapped: bool) -> str:
    """The blend program of a cache format and layout: a slot per row (the usual case, a texel
    fetch with no address arithmetic) or wrapped rows (cache_layout.py)."""
    return f"blend_{cache_format}" + ("_wrapped" if wrapped else "")


_PROGRAMS = (
    *(program for f in FORMATS.values() for program in _cache_programs(f)),
    Program(
        name="skin",
        vertex=_VERTEX_LIBS + ("lib_skinning.glsl", "skin_vert.glsl"),
        fragment=_DRAW_FRAGMENT,
        samplers=(("u_anim", "FLOAT_2D_ARRAY"),) + _DRAW_SAMPLERS,
        uniforms=_DRAW_UNIFORMS,
        inputs=MESH_INPUTS + (DRAW_INPUT,),
        varyings=_DRAW_VARYINGS,
        outputs=_DRAW_OUTPUTS,
        blocks=_DRAW_BLOCKS,
        defines=(("DUAL_QUATERNIONS", 0),),
    ),
    Program(
        name="ground",
        vertex=("ground_vert.glsl",),
        fragment=("lib_shading.glsl", "ground_frag.glsl"),
        samplers=(),
        uniforms=(
            ("u_view_projection", "MAT4"),
            ("u_light", "VEC4"),
            ("u_ground_colour", "VEC4"),
            ("u_background", "VEC4"),
            ("u_ground_extent", "VEC4"),  # centre x, y, fade radius, height (z)
            ("srgbTarget", "BOOL"),
        ),
        inputs=(("a_position", "VEC3"),),
        varyings=(Varying("v_ground_position", "VEC3"),),
        outputs=_DRAW_OUTPUTS,
        interface_name="ground_iface",
    ),
    Program(
        name="static",
        vertex=_VERTEX_LIBS + ("static_vert.glsl",),
        fragment=_DRAW_FRAGMENT,
        samplers=_DRAW_SAMPLERS,
        uniforms=_DRAW_UNIFORMS,
        inputs=(("a_position", "VEC3"), ("a_normal", "VEC3"), DRAW_INPUT),
        varyings=_DRAW_VARYINGS,
        outputs=_DRAW_OUTPUTS,
        blocks=_DRAW_BLOCKS,
    ),
)
# The bake and skin programs of characters with Preserve Volume vertices: the same sources with
# the dual-quaternion path compiled in. A separate program rather than a branch in one, because
# an untaken per-vertex branch still cost linear characters about 1.6x on llvmpipe.
DUAL_QUATERNION_SUFFIX = "_dual_quaternion"
_DUAL_QUATERNION_PROGRAMS = tuple(
    replace(
        p,
        name=p.name + DUAL_QUATERNION_SUFFIX,
        defines=tuple((n, 1 if n == "DUAL_QUATERNIONS" else v) for n, v in p.defines),
    )
    for p in _PROGRAMS
    if dict(p.defines).get("DUAL_QUATERNIONS") == 0
)
PROGRAMS = {p.name: p for p in _PROGRAMS + _DUAL_QUATERNION_PROGRAMS}


def skinning_program(name: str, dual_quaternions: bool) -> str:
    """The name of the bake or skin program a character uses."""
    return name + DUAL_QUATERNION_SUFFIX if dual_quaternions else name
