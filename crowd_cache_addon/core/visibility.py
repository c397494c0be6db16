"""What a camera sees of a crowd: frustum culling of the agents, per frame, in numpy.

This sits between the agents' states and the planner (docs/architecture.md): the planner's bins
count the agents a camera sees, and the renderer draws those agents only (docs/rendering.md,
"Culling").

An agent's bounds are those of its action: the box around every keyframe of that action, skinned
(so a pose that reaches out, or travels with its root, stays inside; a pose between two keyframes
is their blend, inside the same box), placed by the agent's transform. The test is that box's
bounding sphere against the six planes of the clip matrix's frustum (Gribb and Hartmann's planes):
an agent is culled only when its sphere lies wholly outside one plane, so nothing the camera sees
is ever left out, and a culled frame draws the same picture.
"""

from __future__ import annotations

import numpy as np

from . import lod
from .skinning import skin_positions


def action_box(character, library, action: int) -> np.ndarray:
    """(2, 3) float64: the lowest and highest corner of every skinned keyframe of one action, in
    character space."""
    blocks = None if library.dual_quaternions is None else library.dual_quaternions[action]
    poses = skin_positions(character, library.matrices[action], blocks)
    return np.stack([poses.min(axis=(0, 1)), poses.max(axis=(0, 1))]).astype(np.float64)


def frustum_planes(view_projection: np.ndarray) -> np.ndarray:
    """(6, 4) planes (unit normal pointing inside, offset) of a clip matrix's frustum: left,
    right, bottom, top, near, far. A point p is inside where normal . p + offset >= 0 for all."""
    m = np.asarray(view_projection, dtype=np.float64)
    planes = np.array([m[3] + m[i // 2] * (1 - 2 * (i % 2)) for i in range(6)])
    return planes / np.linalg.norm(planes[:, :3], axis=1, keepdims=True)


def spheres(transforms: np.ndarray, action: np.ndarray, boxes: np.ndarray):
    """(centres (N, 3), radii (N,), scales (N,)) float32 in world space of each agent's action
    box: its centre placed by the transform, its half diagonal times the transform's largest axis
    scale (`scales`)."""
    m = np.asarray(transforms, dtype=np.float32)
    centre = np.ones((len(boxes), 4), np.float32)
    centre[:, :3] = (boxes[:, 0] + boxes[:, 1]) / 2.0
    reach = (np.linalg.norm(boxes[:, 1] - boxes[:, 0], axis=1) / 2.0).astype(np.float32)
    # np.take and column-wise maxima: fancy indexing and reductions over a short last axis are
    # several times slower at 100,000 agents.
    centres = np.einsum("nij,nj->ni", m, np.take(centre, action, axis=0))
    squares = np.einsum("nij,nij->jn", m[:, :, :3], m[:, :, :3])
    scale = np.sqrt(np.maximum(np.maximum(squares[0], squares[1]), squares[2]))
    # 0.1% more: float32's rounding of the distances never culls a sphere that touches a plane.
    return centres, 1.001 * np.take(reach, action) * scale, scale


class Visibility:
    """Frustum culling of one character's crowds. An action's box is made the first time an
    agent plays it (a skinning of its keyframes, once): a library's unused actions cost nothing."""

    def __init__(self, character, library):
        self.character, self.library = character, library
        self._boxes = np.zeros((len(library.matrices), 2, 3))
        self._known = np.zeros(len(library.matrices), bool)
        self._spheres_key = self._spheres_of = None

    def boxes(self, actions) -> np.ndarray:
        """(actions, 2, 3) boxes of every action, those of `actions` made if they were not."""
        if not self._known.all():
            used = np.bincount(actions, minlength=len(self._known)) > 0
            for a in np.flatnonzero(used & ~self._known).tolist():  # a loop over actions, once
                self._boxes[a] = action_box(self.character, self.library, a)
                self._known[a] = True
        return self._boxes

    def _spheres(self, crowd):
        """spheres() of the crowd, kept while its arrays stay (culling and the choice of level
        of one frame share them)."""
        key = (crowd.transforms, crowd.action)
        if self._spheres_key is None or any(a is not b for a, b in zip(key, self._spheres_key)):
            self._spheres_of = spheres(crowd.transforms, crowd.action, self.boxes(crowd.action))
            self._spheres_key = key
        return self._spheres_of

    def visible(self, crowd, view_projection) -> np.ndarray:
        """(N,) bool: the agents of `crowd` whose bounds reach into the clip matrix's frustum."""
        if not len(crowd):
            return np.zeros(0, bool)
        centres, radii, _scales = self._spheres(crowd)
        planes = frustum_planes(view_projection).astype(np.float32)
        # Signed distances to the six planes, plus the radius: all >= 0 where the sphere reaches
        # inside every plane.
        distance = planes[:, :3] @ centres.T  # (6, N): a row per plane
        distance += planes[:, 3:4]
        distance += radii
        inside = distance[0] >= 0.0
        for row in distance[1:]:  # five more planes, each over every agent
            inside &= row >= 0.0
        return inside

    def pixels_per_unit(self, crowd, view_projection, size) -> np.ndarray:
        """(N,) float64: how many pixels one unit of the character's own space covers at the near
        side of each agent's bounds, through the clip matrix into a picture of `size` (width,
        height); infinite where the bounds reach the camera's plane."""
        if not len(crowd):
            return np.zeros(0)
        centres, radii, scales = self._spheres(crowd)
        m = np.asarray(view_projection, dtype=np.float64)
        width, height = size
        # Rows 0 and 1 of the clip matrix scale a world length to half the picture's width and
        # height at clip w = 1; w is the depth along the view (perspective) or 1 (orthographic).
        half = max(np.linalg.norm(m[0, :3]) * width, np.linalg.norm(m[1, :3]) * height) / 2.0
        w = centres.astype(np.float64) @ m[3, :3] + m[3, 3]
        nearest = w - radii * np.linalg.norm(m[3, :3])
        with np.errstate(divide="ignore"):
            return np.where(nearest > 1e-6, half * scales / np.maximum(nearest, 1e-6), np.inf)


def needed_levels(seeing, detail, crowd, clip, size, visible, pixel_error=lod.PIXEL_ERROR):
    """(N,) int8: the coarsest level of `detail` each agent of `crowd` may draw in a picture of
    `size` through clip matrix `clip` (core/lod.py); culled agents (not `visible`, None: every
    agent seen) the coarsest, so that they hold no finer level in a history."""
    coarsest = detail.count - 1
    if coarsest == 0:
        return np.zeros(len(crowd), np.int8)
    ppu = seeing.pixels_per_unit(crowd, clip, size)
    need = lod.needed_levels(ppu, detail.errors, pixel_error)
    if visible is not None:
        need[~visible] = coarsest
    return need


def level_stats(levels, visible, agents: int, level_count: int) -> dict:
    """The statistics' 'levels': visible agents per level of detail (`levels` None: every one at
    the full mesh; `visible` None: every agent visible)."""
    if levels is None:
        shown = agents if visible is None else int(np.count_nonzero(visible))
        return {"levels": [shown] + [0] * (level_count - 1)}
    drawn = np.asarray(levels) if visible is None else np.asarray(levels)[visible]
    return {"levels": np.bincount(drawn, minlength=level_count)[:level_count].tolist()}


def culling_stats(visible: np.ndarray | None, agents: int) -> dict:
    """The statistics' 'visible' and 'culled' counts (culling off: every agent visible)."""
    shown = agents if visible is None else int(np.count_nonzero(visible))
    return {"visible": shown, "culled": agents - shown}
