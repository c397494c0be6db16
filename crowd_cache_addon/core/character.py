"""A character as the renderer needs it, and its sampled animation.

`Character` is the rest mesh in one shared space (the source scene's world space), with the top-4
bone influences of every vertex. `AnimationLibrary` holds, for every action and keyframe, the
skinning matrix of every bone (3x4, pose times inverse bind, in the same space), so that a vertex
at keyframe k is  sum_i weight_i * M[k, bone_i] @ (position, 1)  (core/skinning.py; vertices with
Blender's Preserve Volume blend dual quaternions instead, core/dual_quaternion.py).

What is the same in every pose is beside the rest mesh: the materials (`Material`, each with its
base colour and at most one `Image`) and the draw vertices (`DrawVertices`): one per distinct
(vertex, UV, material) corner of the mesh, each showing the skinned vertex it came from, so that a
UV seam or a material border splits what is drawn and never what is skinned or cached
(docs/rendering.md, "Materials").

A character whose vertices partly or wholly stay put (as Blender leaves unweighted vertices), or
that has meshes carried by the armature object itself, has one more bone than its armature: the
object bone, last, whose matrix is the armature object's own motion. docs/characters.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .animation import Action, ActionTable
from .lod import DetailLevels
from .root_motion import Motion

INFLUENCES = 4
OBJECT_BONE = "(armature object)"  # the name of the object bone in bone_names


@dataclass
class WeightReport:
    """What fitting every vertex to four influences cost."""

    vertices_trimmed: int = 0  # vertices that had more than four influences
    max_dropped_weight: float = 0.0  # largest weight dropped, as a fraction of its vertex's total
    vertices_unweighted: int = 0  # vertices with no bone weight: they stay put, as in Blender


@dataclass(frozen=True)
class Image:
    """The pixels of one image a material uses, read at extraction."""

    name: str
    # (height, width, 4) uint8 RGBA: sRGB-encoded colour, straight (unpremultiplied) alpha; row 0
    # is v = 0, the bottom, as Blender and OpenGL store images
    pixels: np.ndarray

    @property
    def size(self) -> tuple[int, int]:
        """(width, height)."""
        return int(self.pixels.shape[1]), int(self.pixels.shape[0])


@dataclass(frozen=True)
class Material:
    """How one material of the character looks, as Solid mode draws it (docs/characters.md,
    "Materials"): its base colour times its image, lit with its roughness and metallic."""

    name: str
    colour: tuple[float, float, float] = (0.8, 0.8, 0.8)  # linear base colour
    image: int = -1  # index into Character.images, -1: none
    alpha_clip: float | None = None  # fragments whose image alpha is below it are not drawn
    closest: bool = False  # the image is sampled without filtering (Closest interpolation)
    extend: bool = False  # the image's edge repeats outside 0..1 (Extend), else it tiles
    roughness: float = 0.4  # the material's viewport display settings, as Workbench reads them
    metallic: float = 0.0


# What a mesh without a material looks like in Solid mode (Workbench's default material).
DEFAULT_MATERIAL = Material("(no material)")


@dataclass(frozen=True)
class DrawVertices:
    """The vertices the draws rasterise: one per distinct (skinned vertex, UV, material) corner.
    Skinning and the keyframe cache work on skinned vertices; each draw vertex reads its
    `source` there. The one layer an index buffer over the mesh points into."""

    source: np.ndarray  # (D,) uint32 index of the skinned vertex each draw vertex shows
    uv: np.ndarray  # (D, 2) float32 texture coordinates (0 where its material has no image)
    material: np.ndarray  # (D,) uint16 index into Character.materials
    triangles: np.ndarray  # (T, 3) uint32 draw-vertex indices, in Character.triangles' order

    @property
    def count(self) -> int:
        return len(self.source)

    @classmethod
    def of_corners(cls, source, uv, material) -> DrawVertices:
        """Draw vertices of (T, 3) triangle corners: their skinned vertex, (T, 3, 2) UV and
        material; corners that agree on all three share one draw vertex, numbered in order of
        their skinned vertex (so a mesh with no seam keeps its vertex order)."""
        source = np.asarray(source, dtype=np.uint32)
        corners = len(source.reshape(-1))
        keys = np.empty((corners, 4), dtype=np.uint32)
        keys[:, 0] = source.reshape(-1)
        keys[:, 1] = np.asarray(material, dtype=np.uint32).reshape(-1)
        # The UV's bits: corners split only where their UVs differ at all.
        keys[:, 2:] = np.ascontiguousarray(uv, dtype=np.float32).reshape(-1, 2).view(np.uint32)
        unique, inverse = np.unique(keys, axis=0, return_inverse=True)
        return cls(
            source=unique[:, 0].copy(),
            uv=np.ascontiguousarray(unique[:, 2:]).view(np.float32).copy(),
            material=unique[:, 1].astype(np.uint16),
            triangles=inverse.reshape(-1, 3).astype(np.uint32),
        )

    @classmethod
    def plain(cls, vertex_count: int, triangles: np.ndarray) -> DrawVertices:
        """One draw vertex per skinned vertex, one material, no UVs."""
        return cls(
            source=np.arange(vertex_count, dtype=np.uint32),
            uv=np.zeros((vertex_count, 2), dtype=np.float32),
            material=np.zeros(vertex_count, dtype=np.uint16),
            triangles=np.asarray(triangles, dtype=np.uint32),
        )


@dataclass
class Character:
    name: str
    positions: np.ndarray  # (V, 3) float32 rest positions
    normals: np.ndarray  # (V, 3) float32 unit rest normals
    triangles: np.ndarray  # (T, 3) uint32 vertex indices
    bone_indices: np.ndarray  # (V, 4) uint16, unused influences point at bone 0 with weight 0
    bone_weights: np.ndarray  # (V, 4) float32, rows sum to 1
    bone_names: list[str]
    # (B, 4, 4) float32, inverse of each bone's rest matrix in character space
    inverse_bind: np.ndarray
    weights: WeightReport = field(default_factory=WeightReport)
    warnings: list[str] = field(default_factory=list)
    # (V,) bool: skinned with dual quaternions (Blender's Preserve Volume); None: no vertex is
    dual_quaternion: np.ndarray | None = None
    object_bone: int | None = None  # index of the object bone in bone_names, if there is one
    # Levels of detail over these vertices (core/lod.py), made at extraction; None: the mesh only
    detail: DetailLevels | None = None
    materials: list[Material] = field(default_factory=lambda: [DEFAULT_MATERIAL])
    images: list[Image] = field(default_factory=list)
    # None: one draw vertex per skinned vertex, all of materials[0] (DrawVertices.plain)
    draw: DrawVertices | None = None

    @property
    def draw_vertices(self) -> DrawVertices:
        if self.draw is None:
            self.draw = DrawVertices.plain(self.vertex_count, self.triangles)
        return self.draw

    @property
    def uses_dual_quaternions(self) -> bool:
        return self.dual_quaternion is not None and bool(self.dual_quaternion.any())

    @property
    def vertex_count(self) -> int:
        return len(self.positions)

    @property
    def bone_count(self) -> int:
        return len(self.bone_names)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.positions.min(axis=0), self.positions.max(axis=0)

    @property
    def diagonal(self) -> float:
        lo, hi = self.bounds()
        return float(np.linalg.norm(hi - lo))


@dataclass
class AnimationLibrary:
    table: ActionTable
    bone_names: list[str]
    matrices: list[np.ndarray]  # per action: (keyframes, B, 3, 4) float32 skinning matrices
    # per action: (keyframes, B, 5, 4) float32 dual quaternion blocks (core/dual_quaternion.py),
    # or None when no vertex of the character uses them
    dual_quaternions: list[np.ndarray] | None = None
    motions: list[Motion] = field(default_factory=list)  # per action (core/root_motion.py)

    def __post_init__(self):
        for action, m in zip(self.table.actions, self.matrices):
            assert m.shape == (action.keyframes, len(self.bone_names), 3, 4), (action.name, m.shape)
        for action, d in zip(self.table.actions, self.dual_quaternions or []):
            assert d.shape == (action.keyframes, len(self.bone_names), 5, 4), (action.name, d.shape)
        if not self.motions:  # a library made without extraction: nothing travels
            self.motions = [Motion(duration=a.duration) for a in self.table.actions]

    @property
    def actions(self) -> tuple[Action, ...]:
        return self.table.actions

    @property
    def speeds(self) -> np.ndarray:
        """(actions,) metres per second each action travels at playback speed 1 (0: in place)."""
        return np.array([m.speed for m in self.motions], dtype=np.float64)

    @property
    def directions(self) -> np.ndarray:
        """(actions, 2) unit direction of each action's travel in character space."""
        return np.array([m.direction for m in self.motions], dtype=np.float64).reshape(-1, 2)
