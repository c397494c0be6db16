"""Levels of detail: coarser meshes of a character over its own vertices, and which one each agent
draws (docs/rendering.md, "Levels of detail").

The levels are made at extraction by a mesh simplifier handed in as a function (the project's is
crowd_cache_addon/simplify.py, meshoptimizer), each from the one before: the simplifier keeps a
subset of its input's vertices, so each level's vertices are a subset of the finer level's, and
one vertex order (`DetailLevels.order`, coarsest level's vertices first) makes every level use a
prefix of the finer one's. Every level indexes the same vertex buffer, so one baked cache slot
serves every level: detail costs no cache memory and changes nothing the planner decides.

Each level carries its geometric error in character units: the largest distance of the full
mesh's vertices from the level's surface, in the rest pose and in skinned keyframes of its
actions (measured, not the simplifier's own estimate, which leaves out what collapsing a limb
costs and what the coarse triangles do once a joint bends). An agent draws the coarsest level whose
error, projected at the near side of its bounds, is at most `pixel_error` pixels (1 by default).
Hysteresis: an agent draws the finest level it needed at any of the last WINDOW frames, so one
that hovers at a threshold does not flicker between two levels, and a level depends only on the
frame number and the frames before it (a chunk of a shot fills its window first).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

# Each level's share of the full mesh's triangles; a level that would not halve the one before is
# left out (a small mesh has fewer levels).
LEVEL_SHARES = (1.0, 1 / 4, 1 / 16, 1 / 64)
LEAST_TRIANGLES = 48  # no level below this
PIXEL_ERROR = 1.0  # the default bound of the projected error, in pixels
WINDOW = 8  # frames over which an agent keeps the finest level it needed


@dataclass
class DetailLevels:
    """A character's levels: level 0 is its own mesh."""

    triangles: list  # per level: (T_l, 3) uint32 triangles over the character's vertices
    errors: np.ndarray  # (L,) float64: each level's distance from the full mesh at most, 0 first
    order: np.ndarray  # (V,) int64: the drawing order of the vertices, coarsest level's first
    prefixes: list  # per level: how many vertices of `order` its triangles use

    @property
    def count(self) -> int:
        return len(self.triangles)

    @property
    def triangle_counts(self) -> list:
        return [len(t) for t in self.triangles]

    def drawn_triangles(self) -> list:
        """Each level's triangles over the vertices in drawing order (`order`)."""
        place = np.empty(len(self.order), np.uint32)
        place[self.order] = np.arange(len(self.order), dtype=np.uint32)
        return [place[t] for t in self.triangles]


def full_mesh(triangles: np.ndarray, vertex_count: int) -> DetailLevels:
    """One level, the mesh itself, in the character's own vertex order."""
    triangles = np.ascontiguousarray(triangles, dtype=np.uint32).reshape(-1, 3)
    return DetailLevels([triangles], np.zeros(1), np.arange(vertex_count), [vertex_count])


def make_levels(
    positions: np.ndarray,
    triangles: np.ndarray,
    simplify: Callable[..., tuple[np.ndarray, float]],
    poses=(),
    shares=LEVEL_SHARES,
) -> DetailLevels:
    """The levels of a mesh, each simplified from the one before by `simplify(positions,
    triangles, target) -> (triangles over a subset of their vertices, its own error estimate)`
    to its share of the full mesh's triangles; `poses`: (K, V, 3) skinned positions of some
    keyframes (core/skinning.keyframe_poses). A level's error is measured here,
    not the simplifier's estimate: the largest distance of the full mesh's vertices from the
    level's surface in the rest pose and every one of `poses` (surface_errors), never less than
    the finer level's."""
    full = np.ascontiguousarray(triangles, dtype=np.uint32).reshape(-1, 3)
    levels, errors = [full], [0.0]
    for share in shares[1:]:
        target = max(LEAST_TRIANGLES, int(round(len(full) * share)))
        if 2 * target > len(levels[-1]):
            continue
        coarse, _ = simplify(positions, levels[-1], target)
        coarse = np.ascontiguousarray(coarse, dtype=np.uint32).reshape(-1, 3)
        if not len(coarse) or 2 * len(coarse) > len(levels[-1]):
            break  # the simplifier cannot halve this level: no use drawing it
        if not np.isin(coarse, levels[-1]).all():
            raise ValueError("simplifier: a level uses vertices the level before does not")
        levels.append(coarse)
        used = np.unique(full)
        every = np.concatenate(
            [np.asarray(positions)[None], np.asarray(poses).reshape(-1, *np.shape(positions))]
        )
        error = surface_errors(every[:, used], every, coarse)
        errors.append(max(errors[-1], error))
    order, prefixes = _prefix_order(levels, len(positions))
    return DetailLevels(levels, np.array(errors), order, prefixes)


NEAREST = 3  # kept vertices whose triangles are searched for a point's distance
MOST_TRIANGLES = 12  # of each kept vertex's triangles, at most this many are searched


def _point_triangle_distance(p, a, b, c):
    """(..., ) distances of points p to triangles (a, b, c), all (..., 3) (Ericson's closest point
    by regions, without branches: the nearest of the face and its three edges)."""
    ab, ac = b - a, c - a
    normal = np.cross(ab, ac)
    area2 = np.maximum((normal * normal).sum(axis=-1), 1e-30)
    ap = p - a
    height = (ap * normal).sum(axis=-1) / area2
    foot = ap - height[..., None] * normal
    d00, d01, d11 = (ab * ab).sum(-1), (ab * ac).sum(-1), (ac * ac).sum(-1)
    d20, d21 = (foot * ab).sum(-1), (foot * ac).sum(-1)
    denominator = np.maximum(d00 * d11 - d01 * d01, 1e-30)
    v = (d11 * d20 - d01 * d21) / denominator
    w = (d00 * d21 - d01 * d20) / denominator
    inside = (v >= 0) & (w >= 0) & (v + w <= 1)

    def to_edge(start, end):
        along = end - start
        t = ((p - start) * along).sum(-1) / np.maximum((along * along).sum(-1), 1e-30)
        return np.linalg.norm(p - (start + np.clip(t, 0, 1)[..., None] * along), axis=-1)

    edges = np.minimum(np.minimum(to_edge(a, b), to_edge(b, c)), to_edge(c, a))
    return np.where(inside, np.abs(height) * np.sqrt(area2), edges)


def _incident(triangles: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """(len(kept), MOST_TRIANGLES) triangles of each kept vertex (rows padded with the last)."""
    corner_of = np.repeat(np.arange(len(triangles)), 3)
    by_vertex = np.argsort(triangles.reshape(-1), kind="stable")
    vertex_sorted = triangles.reshape(-1)[by_vertex]
    starts = np.searchsorted(vertex_sorted, kept)
    counts = np.searchsorted(vertex_sorted, kept, side="right") - starts
    slots = np.minimum(np.arange(MOST_TRIANGLES)[None, :], counts[:, None] - 1)
    return corner_of[by_vertex][starts[:, None] + slots]


def surface_errors(points_per_pose, vertices_per_pose, triangles: np.ndarray) -> float:
    """The largest distance from any point to the surface of `triangles`, over poses: points
    (K, P, 3) and the surface's vertices (K, V, 3) in each pose (a missing limb counts its whole
    reach). Exact, and cheap: each point's distance to the triangles round its NEAREST nearest
    vertices of the surface (in the first pose) bounds its true distance from above; the true
    distance to every triangle is then found for the points of the largest bounds only, until a
    bound falls below the largest distance found."""
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    kept = np.unique(triangles)
    incident = _incident(triangles, kept)
    rest = np.asarray(vertices_per_pose[0], dtype=np.float64)
    first_points = np.asarray(points_per_pose[0], dtype=np.float64)
    nearest = min(NEAREST, len(kept))
    candidates = []
    for first in range(0, len(first_points), 512):  # chunks of points
        p = first_points[first : first + 512]
        to_kept = ((p[:, None, :] - rest[kept][None, :, :]) ** 2).sum(axis=2)
        closest = np.argpartition(to_kept, nearest - 1, axis=1)[:, :nearest]
        candidates.append(incident[closest].reshape(len(p), -1))
    candidates = np.concatenate(candidates)  # (P, NEAREST * MOST_TRIANGLES)
    worst = 0.0
    for points, vertices in zip(points_per_pose, vertices_per_pose):  # a loop over poses
        # float32: a bound of pixels needs no more, and it halves the memory traffic
        points = np.asarray(points, dtype=np.float32)
        corners = np.asarray(vertices, dtype=np.float32)[triangles]  # (T, 3, 3)
        near = corners[candidates]  # (P, n, 3, 3)
        bound = _point_triangle_distance(
            points[:, None, :], near[:, :, 0], near[:, :, 1], near[:, :, 2]
        ).min(axis=1)
        for chunk in np.array_split(np.argsort(-bound), max(1, len(bound) // 64)):
            if bound[chunk[0]] <= worst:
                break  # no point left can be farther than the farthest found
            exact = _point_triangle_distance(
                points[chunk, None, :],
                corners[None, :, 0],
                corners[None, :, 1],
                corners[None, :, 2],
            ).min(axis=1)
            worst = max(worst, float(exact.max()))
    return worst * (1 + 1e-5)  # float32's rounding, upwards


def _prefix_order(levels, vertex_count):
    """The vertices the coarsest level uses, then those each finer level adds, then the unused
    ones, each group in the character's order; and how many each level uses (a prefix)."""
    rank = np.full(vertex_count, -1, np.int64)  # the coarsest level that uses the vertex
    for level, triangles in enumerate(levels):  # a loop over levels; each uses a subset
        rank[np.unique(triangles)] = level
    order = np.argsort(-rank, kind="stable")
    return order, [int(np.count_nonzero(rank >= level)) for level in range(len(levels))]


def needed_levels(pixels_per_unit: np.ndarray, errors: np.ndarray, pixel_error: float):
    """(N,) int8: the coarsest level each agent may draw, its error times the agent's pixels per
    character unit at most `pixel_error`."""
    ppu = np.asarray(pixels_per_unit, dtype=np.float64)
    need = np.zeros(len(ppu), np.int8)
    for error in np.asarray(errors, dtype=np.float64)[1:]:  # a loop over levels; errors grow
        need += error * ppu <= pixel_error
    return need


class DetailHistory:
    """The levels agents needed at the frames drawn, for hysteresis: `levels(frame, need)` is the
    finest level each agent needed at any frame of (frame - window * step, frame]. A new agent
    count forgets every frame (they were other agents)."""

    def __init__(self, window: int = WINDOW):
        self.window = int(window)
        self._needs: dict = {}

    def missing(self, frame: float, step: float = 1.0) -> list:
        """The frames of the window before `frame` that this history lacks, oldest first."""
        wanted = [frame - i * step for i in range(self.window - 1, 0, -1)]
        return [f for f in wanted if f not in self._needs]

    def add(self, frame: float, need: np.ndarray):
        need = np.asarray(need, dtype=np.int8)
        if any(len(n) != len(need) for n in self._needs.values()):
            self._needs.clear()
        self._needs[frame] = need

    def levels(self, frame: float, need: np.ndarray, step: float = 1.0) -> np.ndarray:
        self.add(frame, need)
        first = frame - self.window * step
        for f in [f for f in self._needs if not first < f <= frame]:  # out of the window
            del self._needs[f]
        return np.minimum.reduce(list(self._needs.values()))

    def clear(self):
        self._needs.clear()
