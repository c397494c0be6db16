"""FramePlan: everything the renderer executes for one frame, decided by the planner.

The renderer makes no caching decisions: it bakes `bake_keys` into `bake_slots`, draws the agents
where `blended` is true by mixing cache slots `slot0` and `slot1` with `weight`, and skins the rest
from the animation texture with (action, keyframe, weight).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class FrameStats:
    cache_updates: int  # keys baked this frame
    skinned: int  # agents skinned directly
    blended: int  # agents drawn by blending two cached keys
    hits: int  # required keys already resident
    misses: int  # required keys that had to be baked
    resident: int  # keys resident after the frame's updates
    bytes_resident: int  # cache memory holding those keys
    visible: int = 0  # agents the camera sees, all drawn (every agent when nothing is culled)
    culled: int = 0  # agents outside its view (core/visibility.py): counted nowhere else

    @property
    def skin_ops(self) -> int:
        """The paper's cost: every bake and every skinned agent is one skinning operation."""
        return self.cache_updates + self.skinned

    @property
    def hit_rate(self) -> float:
        total = self.hits + self.misses
        return self.hits / total if total else 1.0

    def as_dict(self) -> dict:
        return {
            "visible": self.visible,
            "culled": self.culled,
            "cache_updates": self.cache_updates,
            "skinned": self.skinned,
            "blended": self.blended,
            "skin_ops": self.skin_ops,
            "hit_rate": self.hit_rate,
            "resident": self.resident,
            "bytes_resident": self.bytes_resident,
        }


@dataclass
class FramePlan:
    action: np.ndarray  # (N,) int32
    keyframe: np.ndarray  # (N,) int32
    weight: np.ndarray  # (N,) float32
    blended: np.ndarray  # (N,) bool
    slot0: np.ndarray  # (N,) int32 cache slot of (action, keyframe), -1 when not blended
    slot1: np.ndarray  # (N,) int32 cache slot of (action, keyframe + 1), -1 when not blended
    bake_keys: np.ndarray  # (m,) int32 global key ids to bake this frame, before drawing
    bake_slots: np.ndarray  # (m,) int32 the slot each of them goes to
    evicted_keys: np.ndarray  # (e,) int32 keys whose slots were taken
    resident_keys: np.ndarray  # (r,) int32 sorted keys resident after the updates
    stats: FrameStats
