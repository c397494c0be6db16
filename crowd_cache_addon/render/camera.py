"""View and projection matrices, and a camera that frames a whole crowd (world +Z is up).

Matrices are 4x4 float32 in the mathematical convention (clip = projection @ view @ (x, y, z, 1)),
OpenGL clip space. The key light is fixed relative to the camera (above, left and a little behind
it), handed to the shaders as a world-space direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.studio_light import DEFAULT, StudioLight

# Towards the light, in view space (x right, y up, z towards the viewer).
LIGHT_IN_VIEW = np.array([-0.45, 0.55, 0.70])

VIEWS = {
    # name: (elevation above the crowd centre in degrees, azimuth in degrees, zoom)
    "eye": (8.0, -62.0, 1.8),  # low, looking into the crowd, which runs out of the picture
    "above": (35.0, -62.0, 1.0),  # a three-quarter view from above: every agent visible
    "top": (89.0, -90.0, 1.0),  # straight down
}


@dataclass(frozen=True)
class Camera:
    view: np.ndarray  # (4, 4) world -> view
    projection: np.ndarray  # (4, 4) view -> clip
    # What the material colour mode lights with: Solid mode's studio light, fixed to this view.
    studio: StudioLight = DEFAULT

    @property
    def view_projection(self) -> np.ndarray:
        return (self.projection.astype(np.float64) @ self.view).astype(np.float32)

    @property
    def light(self) -> np.ndarray:
        """Unit direction towards the key light in world space, as a VEC4 (w = 0)."""
        direction = self.view[:3, :3].T.astype(np.float64) @ LIGHT_IN_VIEW
        direction /= np.linalg.norm(direction)
        return np.append(direction, 0.0).astype(np.float32)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:  # looking straight along `up`
        right = np.cross(forward, (0.0, 1.0, 0.0))
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, true_up, -forward
    view[:3, 3] = -view[:3, :3] @ eye
    return view.astype(np.float32)


def perspective(fov_y_degrees: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / np.tan(np.radians(fov_y_degrees) / 2.0)
    p = np.zeros((4, 4))
    p[0, 0], p[1, 1] = f / aspect, f
    p[2, 2] = (far + near) / (near - far)
    p[2, 3] = 2.0 * far * near / (near - far)
    p[3, 2] = -1.0
    return p.astype(np.float32)


def frame_crowd(
    transforms: np.ndarray,
    character_bounds,
    aspect: float,
    view: str = "above",
    fov_y_degrees: float = 35.0,
    margin: float = 1.04,
) -> Camera:
    """A camera that just sees every agent of the crowd (zoomed in by the view's factor):
    (N, 3, 4) placements of a character whose rest bounds are (lo, hi); `view` is one of VIEWS."""
    elevation, azimuth, zoom = VIEWS[view]
    elevation, azimuth = np.radians(elevation), np.radians(azimuth)
    lo, hi = (np.asarray(b, dtype=np.float64) for b in character_bounds)
    reach = float(np.linalg.norm(hi[:2] - lo[:2])) / 2.0  # an agent's reach from its position
    positions = np.asarray(transforms, dtype=np.float64)[:, :, 3]
    if not len(positions):
        positions = np.zeros((1, 3))
    box_lo = positions.min(axis=0) + [-reach, -reach, lo[2]]
    box_hi = positions.max(axis=0) + [reach, reach, hi[2]]
    centre = (box_lo + box_hi) / 2.0
    corners = (
        np.array(
            [
                [x, y, z]
                for x in (box_lo[0], box_hi[0])
                for y in (box_lo[1], box_hi[1])
                for z in (box_lo[2], box_hi[2])
            ]
        )
        - centre
    )
    forward = -np.array(
        [
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    basis = look_at(-forward, np.zeros(3))[:3, :3].astype(np.float64)  # rows: right, up, -forward
    tan_y = np.tan(np.radians(fov_y_degrees) / 2.0)
    tan_x = tan_y * aspect
    target = np.zeros(3)  # relative to the box centre; slides in the image plane to centre the box
    for _ in range(4):
        p = corners - target
        right, up, depth = p @ basis[0], p @ basis[1], p @ forward
        # The nearest distance at which every corner is inside the frustum...
        fit = np.maximum(np.abs(right) / tan_x, np.abs(up) / tan_y) - depth
        distance = margin * float(fit.max())
        # ...then move sideways by the off-centre part of the box's projection.
        z = distance + depth
        x, y = right / (z * tan_x), up / (z * tan_y)
        target = target + distance * (
            basis[0] * tan_x * (x.max() + x.min()) / 2 + basis[1] * tan_y * (y.max() + y.min()) / 2
        )
    p = corners - target
    depth = p @ forward
    centre = centre + target
    eye = centre - distance * forward
    # Room in front of and behind the crowd for a ground plane that runs out of the picture.
    near = max(distance + float(depth.min()), 1e-3 * distance) * 0.2
    far = (distance + float(depth.max())) * 4.0
    # Zoom by narrowing the field of view about the framed centre.
    zoomed_fov = 2.0 * np.degrees(np.arctan(tan_y / zoom))
    return Camera(look_at(eye, centre), perspective(zoomed_fov, aspect, near, far))


def inside_crowd(
    transforms: np.ndarray, character_bounds, aspect: float, fov_y_degrees: float = 50.0
) -> Camera:
    """An eye-level camera standing inside the crowd: at a character's eye height, a fifth of
    the way in from the crowd's -y edge, looking along +y across it, so that most agents are far
    away or off to the sides (the `lod` bench section's eye-level view)."""
    lo, hi = (np.asarray(b, dtype=np.float64) for b in character_bounds)
    height = float(hi[2] - lo[2])
    positions = np.asarray(transforms, dtype=np.float64)[:, :, 3]
    low, high = positions.min(axis=0), positions.max(axis=0)
    centre_x = (low[0] + high[0]) / 2.0
    eye = np.array([centre_x, low[1] + 0.2 * (high[1] - low[1]), low[2] + 0.92 * height])
    target = np.array([centre_x, high[1], low[2] + 0.6 * height])
    reach = float(np.linalg.norm(high[:2] - low[:2])) + 2.0 * height
    return Camera(
        look_at(eye, target), perspective(fov_y_degrees, aspect, 0.05 * height, 1.5 * reach)
    )
