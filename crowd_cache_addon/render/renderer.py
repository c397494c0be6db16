"""CrowdRenderer: owns every GPU resource of one character's crowd and executes FramePlans.

Resources are created on the first draw that needs them and live until free(): the animation
texture, the mesh buffers, the keyframe cache and the uniform blocks are made once and never
re-created between frames (programs belong to the backend). Per frame the per-instance records
are rebuilt and uploaded into the blocks (instances.py), and the keys to bake with them. A frame
is: bake the plan's keys into their cache slots, draw the blended agents from the cache, draw the
others skinned, all instanced, one draw per uniform block of records.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..core import lod
from ..core.character import AnimationLibrary, Character
from ..core.errors import SpecError
from ..core.images import image_layers
from ..core.plan import FramePlan, FrameStats
from ..core.texture import animation_texture
from ..core.variation import colour_transforms
from . import instances, look
from .cache_layout import DEFAULT_FORMAT, IDENTITY_BOUNDS, key_bounds
from .instances import BLENDED, REST, SKINNED, agent_tints
from .interface import (
    BAKE,
    COLOUR_MODES,
    INSTANCE,
    VARIATION_TEXELS,
    VARIATION_WIDTH,
    blend_program,
    skinning_program,
)
from .limits import (
    check_agents,
    check_cache,
    check_images,
    check_picture,
    check_renderer,
    check_variation,
)

MODES = ("cache", "skin", "baked", "static")
MATERIAL_MODES = ("material", "flat")  # the colour modes that draw the character's materials
BACKGROUND = (0.58, 0.62, 0.66, 1.0)
GROUND = (0.44, 0.43, 0.40, 1.0)


def reference_plan(library: AnimationLibrary, states, mode: str, visible=None) -> FramePlan:
    """The plan of a reference mode that has no cache decisions: 'skin' and 'static' draw
    everyone from the animation (or rest) directly, 'baked' blends everyone from a cache holding
    every key. `visible`: the agents a camera sees (the statistics count only them)."""
    n = len(states)
    shown = n if visible is None else int(np.count_nonzero(visible))
    blended = np.full(n, mode == "baked")
    slot0 = np.where(blended, states.key0, -1).astype(np.int32)
    none = np.zeros(0, dtype=np.int32)
    stats = FrameStats(
        cache_updates=0,
        skinned=int(shown if mode == "skin" else 0),
        blended=int(shown if mode == "baked" else 0),
        hits=0,
        misses=0,
        resident=0,
        bytes_resident=0,
        visible=shown,
        culled=n - shown,
    )
    slot1 = np.where(blended, slot0 + 1, -1).astype(np.int32)
    return FramePlan(
        action=states.action,
        keyframe=states.keyframe,
        weight=states.weight,
        blended=blended,
        slot0=slot0,
        slot1=slot1,
        bake_keys=none,
        bake_slots=none,
        evicted_keys=none,
        resident_keys=none,
        stats=stats,
    )


@dataclass
class DrawTiming:
    cpu_ms: float  # wall time of the whole draw call: lists, uploads, issuing draws; no GPU wait
    issue_ms: float  # wall time inside the backend's draw calls (llvmpipe: the vertex stage too)
    prepare_ms: float  # CPU time of this thread outside the draw calls: the renderer's own work
    gpu_ms: float | None  # GPU time of the frame's work (when timed), else None


def _dual_quaternion_flags(character: Character) -> np.ndarray:
    """(V, 1) float32: 1 where the vertex is skinned with dual quaternions (Preserve Volume)."""
    flags = np.zeros((character.vertex_count, 1), dtype=np.float32)
    if character.dual_quaternion is not None:
        flags[character.dual_quaternion, 0] = 1.0
    return flags


def _draw_attributes(character: Character, place: np.ndarray) -> dict:
    """The draw mesh's vertex attributes: each draw vertex's source vertex data, and a_draw,
    whose w is where its source sits in a cache slot (`place`: per skinned vertex)."""
    draw = character.draw_vertices
    source = draw.source.astype(np.intp)
    a_draw = np.empty((draw.count, 4), dtype=np.float32)
    a_draw[:, :2] = draw.uv
    a_draw[:, 2] = draw.material
    a_draw[:, 3] = place[source]
    return {
        "a_position": character.positions[source],
        "a_normal": character.normals[source],
        "a_bones": character.bone_indices[source].astype(np.float32),
        "a_weights": character.bone_weights[source],
        "a_dual_quaternion": _dual_quaternion_flags(character)[source],
        "a_draw": a_draw,
    }


def _same(key, other) -> bool:
    """Two keys of objects and values: the same objects (identity), equal values."""
    if other is None or len(key) != len(other):
        return False
    objects = (FramePlan, np.ndarray)
    return all(
        a is b if isinstance(a, objects) or isinstance(b, objects) else a == b
        for a, b in zip(key, other)
    )


def _whole_blocks(records: np.ndarray) -> np.ndarray:
    """Records padded with zeros to whole uniform blocks."""
    padded = np.zeros(-(-len(records) // INSTANCE.per_block) * INSTANCE.per_block, records.dtype)
    padded[: len(records)] = records
    return padded


class CrowdRenderer:
    def __init__(
        self,
        backend,
        character: Character,
        library: AnimationLibrary,
        capacity: int,
        ground: bool = False,
        cache_format: str = DEFAULT_FORMAT,
    ):
        """ground: also draw a ground quad under the crowd (offscreen renders; a viewport has
        its own floor). cache_format: 'compact' (8 bytes per cached vertex) or 'full' (16),
        cache_layout.FORMATS."""
        self.backend = backend
        self.ground = ground
        self.character = character
        self.library = library
        self.capacity = int(capacity)
        # Refuse impossible sizes before any GPU work (LimitError quotes both numbers).
        self.cache_layout, self.animation_layout = check_renderer(
            character,
            library,
            self.capacity,
            backend.max_texture_size,
            backend.max_texture_layers,
            cache_format,
        )
        self.cache_format = self.cache_layout.format
        self._programs: dict = {}
        self._resources: dict = {}  # name -> backend handle
        self._blocks: dict = {}  # pool name -> uniform blocks, reused frame after frame
        self._issue_s = self._issue_cpu_s = 0.0
        self._crowd_key = None
        self._baked_all = False
        self._target_size = None
        self._baked_plan = None  # the last plan whose keys were baked
        self._records_key = None  # what the instance blocks hold now
        self._look_bytes = None  # what the look block holds now
        self._tints = np.zeros((0, 3), np.float32)
        self._placements = np.zeros((0, 8), np.float32)
        self._linear = None  # the 3x3 parts _placements was made from, (n, 9)
        self._key_bounds = None  # (keys, 4) quantisation bounds, an action at a time (key_bounds)
        self._bounded = None  # per action: its keys' bounds are in _key_bounds
        self._rest_bounds = None  # the character's, for the ground
        self._detail = None  # core.lod.DetailLevels, made on first use (self.detail)
        self.slot_bounds = np.tile(IDENTITY_BOUNDS, (max(self.capacity, 1), 1))
        # The look: every image's layer layout (refused or downscaled before any GPU work) and
        # the colour variation (set_variation).
        self.image_layout, image_warning = check_images(
            character.images, backend.max_texture_size, backend.max_texture_layers
        )
        self.warnings = [image_warning] if image_warning else []
        self.palettes = [None] * len(character.materials)
        self.seed = 0
        self._variation_key = None
        self._variation_rows = 1
        self._variation_height = 0
        # Rows as wide as the GPU allows, up to VARIATION_WIDTH (a power of two: the shaders
        # mask and shift).
        most = int(backend.max_texture_size or VARIATION_WIDTH)
        self.variation_width = min(VARIATION_WIDTH, 1 << (most.bit_length() - 1))

    # -- resources, created on first use ------------------------------------------------------

    def _program(self, name):
        if name not in self._programs:
            self._programs[name] = self.backend.program(name)
        return self._programs[name]

    def _resource(self, name, create):
        if name not in self._resources:
            self._resources[name] = create()
        return self._resources[name]

    def _anim(self):
        def create():
            backend = self.backend
            texels = animation_texture(
                self.library, backend.max_texture_size, backend.max_texture_layers
            )
            return backend.texture(texels, "RGBA32F", layered=True)

        return self._resource("anim", create)

    @property
    def detail(self):
        """The character's levels of detail (core/lod.py); one level, its own mesh, without."""
        if self._detail is None:
            c = self.character
            self._detail = c.detail or lod.full_mesh(c.triangles, c.vertex_count)
        return self._detail

    @property
    def vertex_order(self) -> np.ndarray:
        """(V,) the character's vertex at each place of the vertex buffer and of a cache slot:
        the coarsest level's vertices first (core/lod.py)."""
        return self.detail.order

    def in_character_order(self, per_vertex: np.ndarray) -> np.ndarray:
        """Rows of the vertex buffer's (or a cache slot's) order in the character's own order."""
        out = np.empty_like(per_vertex)
        out[self.vertex_order] = per_vertex
        return out

    def _mesh(self):
        """The skinned vertices, one bake point each."""
        c = self.character

        def create():
            order = self.detail.order
            return self.backend.mesh(
                {
                    "a_position": c.positions[order],
                    "a_normal": c.normals[order],
                    "a_bones": c.bone_indices[order].astype(np.float32),
                    "a_weights": c.bone_weights[order],
                    "a_dual_quaternion": _dual_quaternion_flags(c)[order],
                },
                # The bake draws these vertices as points: the triangles are never drawn.
                self.detail.drawn_triangles()[0],
            )

        return self._resource("mesh", create)

    def _draw_mesh(self):
        """The draw vertices (core.character.DrawVertices) and their triangles at every level of
        detail: what every draw rasterises. Each carries its source vertex's skinning data and the
        place the blend draw reads the cache at."""
        c = self.character
        draw = c.draw_vertices

        def create():
            detail = self.detail
            place = np.empty(c.vertex_count, np.int64)
            place[detail.order] = np.arange(c.vertex_count)
            # The coarser levels are over skinned vertices: each corner shows its vertex's first
            # draw vertex (a coarse triangle across a UV seam takes one side's UVs; such levels
            # are drawn only where the error is below a pixel or so).
            first = np.zeros(c.vertex_count, np.uint32)
            first[draw.source[::-1]] = np.arange(draw.count, dtype=np.uint32)[::-1]
            levels = [draw.triangles] + [first[t] for t in detail.triangles[1:]]
            # Triangles in order of their first vertex: neighbouring triangles share vertices, so
            # drivers that shade vertices in batches (llvmpipe) shade each one fewer times.
            levels = [t[np.argsort(t.min(axis=1), kind="stable")] for t in levels]
            return self.backend.mesh(_draw_attributes(c, place), levels[0], levels[1:])

        return self._resource("draw_mesh", create)

    def _images(self):
        """Every image of the character, one sRGB8 layer each with its mip chain (one white
        texel where there is none)."""

        def create():
            if self.image_layout is None:
                return self.backend.image_texture(np.full((1, 1, 1, 4), 255, dtype=np.uint8))
            return self.backend.image_texture(
                image_layers(self.character.images, self.image_layout)
            )

        return self._resource("images", create)

    def _look_block(self, camera):
        """The look block of a draw through `camera`, uploaded only when it changes (a redraw
        from the same view uploads nothing)."""
        record = look.look_record(
            camera, camera.studio, self.image_layout, len(self.character.materials)
        )
        if record.tobytes() != self._look_bytes or "look" not in self._blocks:
            self._upload_blocks("look", record, 1)
            self._look_bytes = record.tobytes()
        return self._blocks["look"][0]

    def _materials(self):
        return self._resource(
            "materials", lambda: self.backend.block(look.material_records(self.character.materials))
        )

    def set_variation(self, palettes, seed: int):
        """The colour variation (core/variation.py): a Palette or None per material, and the
        seed agents draw their colours from."""
        palettes = list(palettes)
        if len(palettes) != len(self.character.materials):
            raise SpecError(
                f"colour variation: {len(palettes)} palettes for "
                f"{len(self.character.materials)} materials"
            )
        if (palettes, int(seed)) != (self.palettes, self.seed):
            self.palettes, self.seed = palettes, int(seed)
            self._variation_key = None

    def _variation(self, crowd):
        """The colour variation texture: one 3x3 matrix per (row, material), a row per agent.
        Without a palette that varies (and no point colours) every agent shares row 0. Made
        again only when the agents' identities or colours change (by value: followers hand
        over new arrays every frame)."""
        colours = crowd.colours
        varies = colours is not None or any(p is not None and p.varies for p in self.palettes)
        key = (varies, len(crowd) if varies else 0)
        if varies:
            ids = np.arange(len(crowd)) if crowd.ids is None else np.asarray(crowd.ids)
            key += (ids.tobytes(), None if colours is None else np.asarray(colours).tobytes())
        if self._variation_key is not None and key == self._variation_key:
            return self._resources["variation"]
        bases = [m.colour for m in self.character.materials]
        if varies:
            matrices = colour_transforms(bases, self.palettes, self.seed, ids, colours)
        else:
            matrices = colour_transforms(bases, [None] * len(bases), 0, np.zeros(1))
        texels = matrices.reshape(-1, 3)  # matrix rows, in (row, material, k) order
        assert VARIATION_TEXELS == matrices.shape[2]
        height = check_variation(
            len(texels), self.variation_width, self.backend.max_texture_size, len(crowd)
        )
        data = np.zeros((height, self.variation_width, 4), dtype=np.float32)
        data.reshape(-1, 4)[: len(texels), :3] = texels
        old = self._resources.get("variation")
        if old is not None and self._variation_height == height:
            self._resources["variation"] = self.backend.update_texture(old, data)
        else:
            self.backend.free(self._resources.pop("variation", None))
            self._resources["variation"] = self.backend.texture(data, "RGBA32F")
        self._variation_key, self._variation_rows = key, len(matrices)
        self._variation_height = height
        return self._resources["variation"]

    def _cache(self, name="cache", layout=None):
        layout = layout or self.cache_layout
        texture = self._resource(
            name,
            lambda: self.backend.texture(
                np.zeros((layout.height, layout.width, layout.channels), dtype=np.uint32),
                layout.format.texture_format,
            ),
        )
        target = self._resource(name + "_target", lambda: self.backend.texture_target(texture))
        return texture, target, layout

    def _upload_blocks(self, pool: str, records: np.ndarray, per_block: int) -> list:
        """Records into the pool's uniform blocks, growing it when a frame needs more."""
        handles = self._blocks.setdefault(pool, [])
        for i, data in enumerate(instances.blocks(records, per_block)):
            if i < len(handles):
                handles[i] = self.backend.update_block(handles[i], data)
            else:
                handles.append(self.backend.block(data))
        return handles

    def key_bounds(self, keys) -> np.ndarray:
        """(len(keys), 4) quantisation bounds of global keys. The first time a key of an action is
        asked, every key of that action is computed, in one pass: a frame that bakes keys of
        actions already seen costs nothing more on the CPU, and a library's unused actions
        nothing at all."""
        keys = np.asarray(keys, dtype=np.int64)
        if not self.cache_format.compact:
            return np.tile(IDENTITY_BOUNDS, (len(keys), 1))
        table = self.library.table
        if self._key_bounds is None:
            self._key_bounds = np.zeros((table.key_count, 4), np.float32)
            self._bounded = np.zeros(len(table.keyframe_counts), bool)  # per action
        actions = np.unique(table.key_action[keys])
        new = actions[~self._bounded[actions]]
        if len(new):
            every = np.concatenate(
                [table.key_offset[a] + np.arange(table.keyframe_counts[a]) for a in new]
            )
            self._key_bounds[every] = key_bounds(self.character, self.library, every)
            self._bounded[new] = True
        return self._key_bounds[keys]

    def target(self, width: int, height: int):
        """The renderer's own offscreen colour + depth target of this size."""
        if self._target_size != (width, height):
            check_picture(width, height, self.backend.max_target_size, "picture")
            self.backend.free(self._resources.pop("target", None))
            self._target_size = (width, height)
        return self._resource("target", lambda: self.backend.target(width, height))

    @property
    def gpu_objects(self) -> int:
        """How many GPU resources this renderer holds now (0 after free())."""
        return len(self._resources) + sum(len(pool) for pool in self._blocks.values())

    def free(self):
        """Release every GPU resource; the renderer can draw again afterwards (it re-creates).
        The cache comes back empty: reset the planner too, or it will blend keys never baked."""
        for handle in reversed(list(self._resources.values())):  # framebuffers before textures
            self.backend.free(handle)
        for pool in self._blocks.values():
            for handle in pool:
                self.backend.free(handle)
        self._resources.clear()
        self._blocks.clear()
        self._programs.clear()  # the backend's: it keeps them for the next renderer
        self._crowd_key = None
        self._baked_all = False
        self._target_size = None
        self._baked_plan = None
        self._records_key = None
        self._look_bytes = None
        self._variation_key = None
        self.slot_bounds[:] = IDENTITY_BOUNDS

    # -- one frame --------------------------------------------------------------------------

    def _crowd_changed(self, crowd):
        # The ground's place and the placements' decomposition depend only on the crowd's
        # arrays: redo them when those are new objects (a crowd that moves every frame brings
        # new arrays every frame). The key holds the array itself: an id alone could be a freed
        # array's, reused.
        if self._crowd_key is not None and self._crowd_key[0] is crowd.transforms:
            if self._crowd_key[1] == len(crowd):
                return
        check_agents(len(crowd), self.backend.max_texture_size, "crowd")
        self._crowd_key = (crowd.transforms, len(crowd))
        if len(self._tints) != len(crowd):  # they depend on the count alone
            self._tints = agent_tints(len(crowd))
        self._placements = self._new_placements(crowd.transforms)
        if self.ground:
            self._ground_extent = self._ground_place(crowd)

    def _new_placements(self, transforms):
        """instances.placements of these transforms. Only agents whose rotation or scale changed
        since the last crowd are decomposed again (walkers that keep their heading move only);
        the translations are copied."""
        m = np.asarray(transforms, dtype=np.float32)
        linear = m[:, :, :3].reshape(len(m), 9)
        previous, self._linear = self._linear, linear.copy()
        if previous is None or len(previous) != len(m):
            return instances.placements(m)
        out = self._placements
        out[:, :3] = m[:, :, 3]
        changed = np.flatnonzero((linear != previous).any(axis=1))
        if len(changed):
            out[changed] = instances.placements(m[changed])
        return out

    def _ground_place(self, crowd):
        """u_ground_extent of a square under the crowd, a little below the character's feet,
        fading out far away (shaders/ground_vert.glsl sizes and places the unit square)."""
        if self._rest_bounds is None:
            self._rest_bounds = self.character.bounds()
        lo, hi = self._rest_bounds
        # One column at a time: a reduction over axis 0 of an (n, 2) view is several times slower.
        low = np.array([crowd.transforms[:, i, 3].min() for i in (0, 1)], dtype=np.float64)
        high = np.array([crowd.transforms[:, i, 3].max() for i in (0, 1)], dtype=np.float64)
        centre = (low + high) / 2.0
        height = float(hi[2] - lo[2])
        radius = float(np.linalg.norm(high - low)) / 2.0 + 4.0 * height
        z = float(lo[2]) - 0.002 * height
        # Large enough to reach the bottom of a low camera's view; it fades out by 2.5 radii.
        return np.array([centre[0], centre[1], 2.5 * radius, z], dtype=np.float32)

    def _ground_mesh(self):
        def create():
            square = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
            indices = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
            return self.backend.mesh({"a_position": square}, indices)

        return self._resource("ground", create)

    def _issue(self, *args, **kwargs):
        start, start_cpu = time.perf_counter(), time.thread_time()
        self.backend.draw(*args, **kwargs)
        self._issue_s += time.perf_counter() - start
        self._issue_cpu_s += time.thread_time() - start_cpu

    def _bake_records(self, keys, slots) -> np.ndarray:
        table = self.library.table
        records = np.zeros(len(keys), dtype=BAKE.dtype)
        records["bounds"] = self.key_bounds(keys)
        records["key"][:, 0] = table.key_action[keys] | (table.key_keyframe[keys] << 16)
        records["key"][:, 1] = slots
        return records

    def _bake(self, handles, count, cache_name="cache", layout=None):
        """Bake `count` keys whose records are in `handles`: instanced POINTS draws."""
        texture, target, layout = self._cache(cache_name, layout)
        program = skinning_program(
            f"bake_{self.cache_format.name}", self.character.uses_dual_quaternions
        )
        for i, handle in enumerate(handles[: -(-count // BAKE.per_block)]):
            self._issue(
                self._program(program),
                self._mesh(),
                "POINTS",
                min(BAKE.per_block, count - i * BAKE.per_block),
                target,
                textures={"u_anim": self._anim()},
                uniforms={
                    "u_vertex_count": self.character.vertex_count,
                    "u_target_width": layout.width,
                    "u_target_height": layout.height,
                },
                depth=False,
                blocks={"u_bakes": handle},
            )

    def _baked_layout(self):
        return check_cache(
            self.character.vertex_count,
            self.library.table.key_count,
            self.backend.max_texture_size,
            self.cache_format.name,
        )

    def _baked_cache(self):
        """The 'baked' reference: every key of every action baked once into its own slot."""
        table = self.library.table
        layout = self._baked_layout()
        if not self._baked_all:
            keys = np.arange(table.key_count, dtype=np.int64)
            handles = self._upload_blocks("bakes", self._bake_records(keys, keys), BAKE.per_block)
            self._bake(handles, len(keys), "baked", layout)
            self._baked_all = True
        return self._cache("baked", layout)[0]

    def _instance_records(self, plan, crowd, mode, colour_mode, visible, levels):
        """[(state, level, records)]: the records of this mode's blended instances and of the
        rest (skinned or static), of the `visible` agents only (None: every agent), one group per
        level of detail drawn (`levels`: each agent's; None: the full mesh)."""
        table = self.library.table
        if mode == "cache":
            blended = plan.blended
        else:
            blended = np.full(len(crowd), mode == "baked")
        drawn = np.ones(len(crowd), bool) if visible is None else visible
        if mode == "baked":
            key0 = table.key_id(plan.action, plan.keyframe)
            slots, bounds = (key0, key0 + 1), self.key_bounds(np.arange(table.key_count))
        else:
            slots, bounds = (plan.slot0, plan.slot1), self.slot_bounds
        count = self.detail.count if levels is not None else 1
        groups = []
        for state, blend, chosen in (
            (BLENDED, True, blended & drawn),
            (REST if mode == "static" else SKINNED, False, ~blended & drawn),
        ):
            for level in range(count):  # a loop over levels, each vectorised over its agents
                order = np.flatnonzero(chosen if count == 1 else chosen & (levels == level))
                if not len(order):
                    continue
                if blend:
                    # Agents that read the same cache rows drawn one after another: their
                    # fetches hit the texture cache (on llvmpipe 0.89x -> 0.91x static). Slots
                    # fit 16 bits, so numpy sorts them by radix; the second slot follows the first.
                    order = order[np.argsort(slots[0][order].astype(np.uint16), kind="stable")]
                if colour_mode in MATERIAL_MODES:  # the agent's row of the colour variation
                    many = self._variation_rows > 1
                    colour = order.astype(np.uint32) if many else np.zeros(len(order), np.uint32)
                else:
                    tints, action = self._tints[order], plan.action[order]
                    colour = instances.rgb8(
                        instances.colours(colour_mode, tints, action, state, level)
                    )
                records = instances.records(
                    self._placements,
                    order,
                    plan.action,
                    plan.keyframe,
                    plan.weight,
                    colour,
                    slots if blend else None,
                    bounds if blend else None,
                )
                groups.append((state, level, records))
        return groups

    def draw(
        self,
        plan: FramePlan,
        crowd,
        camera,
        mode: str = "cache",
        colour_mode: str = "material",
        target=None,
        timed: bool = False,
        clear: bool = True,
        visible: np.ndarray | None = None,
        levels: np.ndarray | None = None,
    ) -> DrawTiming:
        """Execute one frame's plan into `target` (None: the renderer's own last target).
        clear=False draws over what the target holds (a viewport's own framebuffer). `visible`:
        (N,) bool, the agents to draw (core/visibility.py culls them); None: every agent.
        `levels`: (N,) the level of detail each agent draws (core/lod.py); None: the full mesh."""
        if mode not in MODES:
            raise SpecError(f"mode: unknown '{mode}', choose one of {', '.join(MODES)}")
        if colour_mode not in COLOUR_MODES:
            raise SpecError(
                f"colour mode: unknown '{colour_mode}', choose one of {', '.join(COLOUR_MODES)}"
            )
        if len(plan.action) != len(crowd):
            raise SpecError(f"plan: {len(plan.action)} agents, the crowd has {len(crowd)}")
        if visible is not None and len(visible) != len(crowd):
            raise SpecError(f"visible: {len(visible)} agents, the crowd has {len(crowd)}")
        if levels is not None and len(levels) != len(crowd):
            raise SpecError(f"levels: {len(levels)} agents, the crowd has {len(crowd)}")
        if mode == "cache" and len(plan.bake_slots) and int(plan.bake_slots.max()) >= self.capacity:
            raise SpecError(
                f"plan: slot {int(plan.bake_slots.max())} is outside the renderer's "
                f"cache of {self.capacity} slots (planner and renderer sizes differ)"
            )
        # Thread CPU time as well as wall time: on a software driver the GPU's own threads share
        # the CPU cores, so wall time outside the draw calls would count their work too.
        start, start_cpu = time.perf_counter(), time.thread_time()
        self._issue_s = self._issue_cpu_s = 0.0
        backend = self.backend
        target = target if target is not None else self._resources["target"]
        if timed:
            backend.gpu_timer_begin()

        # Every upload comes before the first draw of the frame: a software driver (llvmpipe)
        # waits for queued draws that may read a buffer before it lets the buffer change.
        self._crowd_changed(crowd)
        variation = self._variation(crowd)
        look_block = self._look_block(camera)
        # One plan per scene frame serves every redraw and viewport: bake it only once.
        bake = mode == "cache" and plan is not self._baked_plan and len(plan.bake_keys) > 0
        if bake:
            bake_blocks = self._upload_blocks(
                "bakes", self._bake_records(plan.bake_keys, plan.bake_slots), BAKE.per_block
            )
            self.slot_bounds[plan.bake_slots] = self.key_bounds(plan.bake_keys)
        if mode == "cache":
            self._baked_plan = plan
        cache = self._baked_cache() if mode == "baked" else None
        # The records change with the plan, the placements, the mode and the colours; a redraw
        # of the same frame (another viewport) uploads nothing.
        # The key holds the plan and the placements themselves: the id of a freed plan can come
        # back with the next one.
        records_key = (
            plan,
            crowd.transforms,
            len(crowd),
            mode,
            colour_mode,
            visible,
            levels,
            self._variation_rows,
        )
        if not _same(records_key, self._records_key):
            # Each group (blended or not, at one level) starts a block of its own: every draw
            # reads its records from index 0 of its block.
            groups = self._instance_records(plan, crowd, mode, colour_mode, visible, levels)
            records = [_whole_blocks(records) for _, _, records in groups]
            self._instance_blocks = self._upload_blocks(
                "instances",
                np.concatenate(records) if records else np.zeros(0, INSTANCE.dtype),
                INSTANCE.per_block,
            )
            self._groups = [(state, level, len(records)) for state, level, records in groups]
            self._records_key = records_key
        if bake:
            self._bake(bake_blocks, len(plan.bake_keys))
        if mode == "cache":
            cache = self._cache()[0]

        if clear:
            backend.clear(target, BACKGROUND)
        uniforms = {
            "u_view_projection": camera.view_projection,
            "u_colour_mode": COLOUR_MODES.index(colour_mode),
            "u_variation_width": self.variation_width,
            "u_vertex_count": self.character.vertex_count,
        }
        shared_textures = {"u_images": self._images(), "u_variation": variation}
        shared_blocks = {"u_look": look_block, "u_materials": self._materials()}
        mesh = self._draw_mesh()
        if self.ground:
            self._issue(
                self._program("ground"),
                self._ground_mesh(),
                "TRIS",
                1,
                target,
                {},
                {
                    "u_view_projection": camera.view_projection,
                    "u_light": camera.light,
                    "u_ground_colour": np.array(GROUND, np.float32),
                    "u_background": np.array(BACKGROUND, np.float32),
                    "u_ground_extent": self._ground_extent,
                },
            )
        if mode != "static":
            layout = self._baked_layout() if mode == "baked" else self.cache_layout
            uniforms = dict(uniforms, u_cache_width=layout.width)
            blend = blend_program(self.cache_format.name, not layout.one_row_per_slot)
        first_block = 0
        for state, level, count in self._groups:
            if state == BLENDED:
                name, textures = blend, {"u_cache": cache}
            elif state == SKINNED:
                name = skinning_program("skin", self.character.uses_dual_quaternions)
                textures = {"u_anim": self._anim()}
            else:
                name, textures = "static", {}
            for i in range(-(-count // INSTANCE.per_block)):
                self._issue(
                    self._program(name),
                    mesh,
                    "TRIS",
                    min(INSTANCE.per_block, count - i * INSTANCE.per_block),
                    target,
                    dict(shared_textures, **textures),
                    uniforms,
                    blocks=dict(shared_blocks, u_instances=self._instance_blocks[first_block + i]),
                    level=level,
                )
            first_block += -(-count // INSTANCE.per_block)
        cpu_ms = (time.perf_counter() - start) * 1e3
        prepare_ms = (time.thread_time() - start_cpu - self._issue_cpu_s) * 1e3
        # Never ignored, and outside the timings: a failed upload or draw leaves a GL error flag.
        backend.check_errors(f"drawing a frame of {len(crowd)} agents ({mode})")
        gpu_ms = None
        if timed:
            backend.finish()
            gpu_ms = backend.gpu_timer_end()
        return DrawTiming(cpu_ms, self._issue_s * 1e3, prepare_ms, gpu_ms)

    def render(
        self,
        plan,
        crowd,
        camera,
        size,
        mode="cache",
        colour_mode="material",
        visible=None,
        levels=None,
    ):
        """Draw into the renderer's own (width, height) target and read the picture back:
        ((height, width, 4) uint8 RGBA, DrawTiming)."""
        target = self.target(*size)
        timing = self.draw(
            plan,
            crowd,
            camera,
            mode,
            colour_mode,
            target,
            timed=True,
            visible=visible,
            levels=levels,
        )
        return self.backend.read_pixels(target), timing

    def cache_texels(self, name="cache") -> np.ndarray:
        """The cache texture's contents (tests and tools)."""
        return self.backend.read_texture(self._resources[name])
