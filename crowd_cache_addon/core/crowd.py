"""A crowd: per-agent action, time offset, playback speed, placement and tint, as flat arrays.

The crowd's animation state at scene time T (seconds) is each agent's action sampled at local time
offset + speed * T (see animation.ActionTable.states_at). Placement is a 3x4 affine transform per
agent, mapping character space to world space. A crowd that moves is a new Crowd every frame
(core/locomotion.py): placements change, and the offset and speed are chosen so that the formula
gives that frame's phase (the speed is then the current rate, used only to look ahead).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .animation import ActionTable, AgentStates
from .errors import SpecError


@dataclass
class Crowd:
    action: np.ndarray  # (N,) int32
    offset: np.ndarray  # (N,) float64 seconds
    speed: np.ndarray  # (N,) float64 playback speed
    transforms: np.ndarray  # (N, 3, 4) float32
    ids: np.ndarray | None = None  # (N,) int64 point identities of followers (core/locomotion.py)
    # (N, 3) linear colours from the points' crowd_colour attribute (NaN rows: none), or None
    colours: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.action)

    def states_at(self, table: ActionTable, seconds: float) -> AgentStates:
        return table.states_at(self.action, self.offset + self.speed * seconds)


def placement(positions, yaw=None, scale=None) -> np.ndarray:
    """3x4 transforms from (N, 3) positions, optional yaw (radians about +Z) and uniform scale."""
    positions = np.asarray(positions, dtype=np.float64)
    n = len(positions)
    yaw = np.zeros(n) if yaw is None else np.asarray(yaw, dtype=np.float64)
    scale = np.ones(n) if scale is None else np.asarray(scale, dtype=np.float64)
    c, s = np.cos(yaw) * scale, np.sin(yaw) * scale
    m = np.zeros((n, 3, 4))
    m[:, 0, 0], m[:, 0, 1] = c, -s
    m[:, 1, 0], m[:, 1, 1] = s, c
    m[:, 2, 2] = scale
    m[:, :, 3] = positions
    return m.astype(np.float32)


def grid_side(count: int) -> int:
    """Agents per row of scatter's square grid."""
    return max(1, int(np.ceil(np.sqrt(max(count, 1)))))


def scatter(
    table: ActionTable,
    count: int,
    seed: int = 0,
    spacing: float = 1.0,
    action_weights=None,
    offset_randomness: float = 1.0,
    speed_range: tuple[float, float] = (1.0, 1.0),
) -> Crowd:
    """Agents on a square grid with jitter: random actions, time offsets, speeds and headings.

    offset_randomness 1 spreads offsets over each agent's whole action, 0 starts everyone together.
    """
    if count < 0:
        raise SpecError(f"agents: must be zero or more, got {count}")
    lo, hi = speed_range
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
        raise SpecError(f"speed range: need 0 <= min <= max, got {lo}..{hi}")
    rng = np.random.default_rng(seed)
    p = None
    if action_weights is not None:
        p = np.asarray(action_weights, dtype=np.float64)
        if len(p) != len(table) or np.any(p < 0) or not p.sum() > 0:
            raise SpecError("action weights: need one non-negative weight per action, not all zero")
        p = p / p.sum()
    action = rng.choice(len(table), size=count, p=p).astype(np.int32)
    durations = np.array([a.duration for a in table.actions])[action]
    offset = rng.random(count) * durations * offset_randomness
    speed = lo + (hi - lo) * rng.random(count)
    side = grid_side(count)
    ij = np.stack([np.arange(count) % side, np.arange(count) // side], axis=1).astype(np.float64)
    xy = (ij - (side - 1) / 2.0 + rng.uniform(-0.25, 0.25, (count, 2))) * spacing
    positions = np.concatenate([xy, np.zeros((count, 1))], axis=1)
    yaw = rng.uniform(-np.pi, np.pi, count)
    return Crowd(action, offset, speed, placement(positions, yaw))
