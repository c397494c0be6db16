"""A character as the renderer needs it, and its sampled animation.

`Character` is the rest mesh in one shared space (the source scene's world space), with the top-4
bone influences of every vertex. `AnimationLibrary` holds, for every action and keyframe, the
skinning matrix of every bone (3x4, pose times inverse bind, in the same space), so that a vertex
at keyframe k is  sum_i weight_i * M[k, bone_i] @ (position, 1)  (core/skinning.py; vertices with
Blender's Preserve Volume blend dual quaternions instead, core/dual_quaternion.py).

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
