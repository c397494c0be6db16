"""View and projection matrices, and a camera that frames a whole crowd (world +Z is up).

Matrices are 4x4 float32 in the mathematical convention (clip = projection @ view @ (x, y, z, 1)),
OpenGL clip space. The key light is fixed relative to the camera (above, left and a little behind
it), handed to the shaders as a world-space direction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Towards the light, in view space (x right, y up, z towards the viewer).
LIGHT_IN_VIEW = np.array([-0.45, 0.55, 0.70])

VIEWS = {
    # name: (elevation of the camera above the crowd centre in degrees, azimuth in degrees)
    "eye": (9.0, -62.0),  # a little above head height, looking across the crowd
    "above": (42.0, -62.0),  # a three-quarter view from above: every agent visible
    "top": (89.0, -90.0),  # straight down
}


@dataclass(frozen=True)
class Camera:
    view: np.ndarray  # (4, 4) world -> view
    projection: np.ndarray  # (4, 4) view -> clip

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


def frame_crowd(transforms: np.ndarray, character_bounds, aspect: float, view: str = "above",
                fov_y_degrees: float = 35.0) -> Camera:
    """A camera that sees every agent of the crowd: (N, 3, 4) placements of a character whose
    rest bounds are (lo, hi); `view` is one of VIEWS."""
    elevation, azimuth = (np.radians(a) for a in VIEWS[view])
    lo, hi = (np.asarray(b, dtype=np.float64) for b in character_bounds)
    reach = float(np.linalg.norm(hi - lo)) / 2.0  # any agent fits a sphere this big
    positions = np.asarray(transforms, dtype=np.float64)[:, :, 3] if len(transforms) else np.zeros((1, 3))
    centre = (positions.min(axis=0) + positions.max(axis=0)) / 2.0
    centre[2] += (lo[2] + hi[2]) / 2.0
    radius = float(np.linalg.norm(positions - positions.mean(axis=0), axis=1).max()) + reach
    # Distance at which the bounding sphere fits the narrower field of view.
    half_fov = np.radians(fov_y_degrees) / 2.0
    half_fov = min(half_fov, np.arctan(np.tan(half_fov) * aspect))
    distance = radius / np.sin(half_fov)
    direction = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                          np.sin(elevation)])
    eye = centre + distance * direction
    near = max(distance - radius, 1e-3 * distance) * 0.5
    far = distance + radius * 1.5
    return Camera(look_at(eye, centre), perspective(fov_y_degrees, aspect, near, far))
