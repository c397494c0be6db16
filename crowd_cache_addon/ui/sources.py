"""Where agents come from: a seeded scatter, or the points of an object after its modifiers.

Point attributes (all optional, on the point domain): crowd_action (int, index into the crowd's
action list, taken modulo its length), crowd_offset (float, seconds), crowd_speed (float),
crowd_scale (float), rotation (quaternion, or a float vector read as XYZ Euler radians), id (int,
the point's identity from frame to frame; else its index), velocity (float vector, object space
units per second), crowd_colour (colour or float vector: the agent's colour, in place of its
palette's pick). A point without an attribute gets a random value seeded by the crowd's seed and
the point's identity (core/locomotion.hashed_uniform). Everything is read with foreach_get into
numpy: no Python loop over points.

Each frame's agents: scattered ones walk (core/locomotion.walking); agents on points either
follow them (core/locomotion.Followers, with the points at other frames from the probe scene of
blender/timeprobe.py) or, with Follow Points off, take each frame's attributes as they are.
"""

from __future__ import annotations

import numpy as np

from ..blender import timeprobe
from ..core import locomotion
from ..core.crowd import Crowd, grid_side, scatter
from ..core.errors import CrowdCacheError

SPACING_PER_SIZE = 1.4  # a scatter's grid step, in character sizes: 2 m for a 1.46 m CesiumMan


def scatter_area(meshes, count: int) -> float:
    """Side of the square that scatters `count` agents SPACING_PER_SIZE character sizes apart,
    the size being the largest side of the meshes' world-space bounding box: a character modelled
    in centimetres gets a square a hundred times wider, not overlapping giants."""
    corners = [np.asarray(obj.matrix_world) @ np.c_[obj.bound_box, np.ones(8)].T for obj in meshes]
    points = np.concatenate(corners, axis=1)[:3]
    size = float((points.max(axis=1) - points.min(axis=1)).max())
    return SPACING_PER_SIZE * size * grid_side(count)


def _spacing(crowd_settings) -> float:
    return float(crowd_settings.area) / grid_side(int(crowd_settings.agent_count))


def scatter_crowd(crowd_settings, table) -> Crowd:
    """The scattered agents where they start (time 0); walkers_at moves them."""
    r = float(crowd_settings.speed_randomness)
    return scatter(
        table,
        int(crowd_settings.agent_count),
        seed=int(crowd_settings.seed),
        spacing=_spacing(crowd_settings),
        action_weights=action_weights(crowd_settings),
        offset_randomness=float(crowd_settings.offset_randomness),
        speed_range=(1.0 - r, 1.0 + r),
    )


def walkers_at(crowd_settings, library, base: Crowd, seconds: float) -> Crowd:
    """The scattered crowd at `seconds`: agents whose action travels walk (area kept by the
    crowd's boundary setting)."""
    bounds = locomotion.area_bounds(int(crowd_settings.agent_count), _spacing(crowd_settings))
    return locomotion.walking(
        base, library.speeds, library.directions, seconds, bounds, crowd_settings.boundary
    )


def action_weights(crowd_settings) -> np.ndarray:
    return np.array([item.weight for item in crowd_settings.actions], dtype=np.float64)


def evaluated_point_count(obj, depsgraph) -> int:
    geometry = obj.evaluated_get(depsgraph).data
    position = geometry.attributes.get("position")
    return len(position.data) if position is not None else 0


_SCALARS = {"FLOAT", "INT", "INT8"}
_ROTATIONS = {"QUATERNION", "FLOAT_VECTOR"}
_COLOURS = {"FLOAT_COLOR", "BYTE_COLOR", "FLOAT_VECTOR"}


def _point_attribute(geometry, name, types, n):
    """(values, data type) of a point attribute of one of `types`, else (None, None)."""
    attribute = geometry.attributes.get(name)
    if (
        attribute is None
        or attribute.domain != "POINT"
        or attribute.data_type not in types
        or len(attribute.data) != n
    ):
        return None, None
    field = {"FLOAT_VECTOR": "vector", "FLOAT_COLOR": "color", "BYTE_COLOR": "color"}.get(
        attribute.data_type, "value"
    )
    size = {"FLOAT_VECTOR": 3, "QUATERNION": 4, "FLOAT_COLOR": 4, "BYTE_COLOR": 4}.get(
        attribute.data_type, 1
    )
    floats = {"FLOAT", "FLOAT_VECTOR", "QUATERNION", "FLOAT_COLOR", "BYTE_COLOR"}
    dtype = np.float32 if attribute.data_type in floats else np.int32
    values = np.empty(n * size, dtype=dtype)
    attribute.data.foreach_get(field, values)
    return (values.reshape(n, size) if size > 1 else values), attribute.data_type


def _colours(geometry, n) -> np.ndarray | None:
    """(N, 3) linear colours of the crowd_colour attribute (a colour, byte colour or vector;
    Blender hands colours over in linear light), or None without one. A non-finite or negative
    colour means none: that agent keeps its palette's pick (docs/points.md)."""
    values = _point_attribute(geometry, "crowd_colour", _COLOURS, n)[0]
    if values is None:
        return None
    colours = values[:, :3].astype(np.float64)
    colours[~(np.isfinite(colours).all(axis=1) & (colours >= 0).all(axis=1))] = np.nan
    return colours


def _rotation_matrices(values, data_type) -> np.ndarray:
    v = values.astype(np.float64)
    if data_type == "QUATERNION":  # (w, x, y, z)
        v = v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
        w, x, y, z = v.T
        return np.stack(
            [
                np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
            ],
            axis=1,
        )
    cx, cy, cz = np.cos(v).T  # Euler XYZ: R = Rz @ Ry @ Rx, Blender's default order
    sx, sy, sz = np.sin(v).T
    return np.stack(
        [
            np.stack([cy * cz, sx * sy * cz - cx * sz, cx * sy * cz + sx * sz], -1),
            np.stack([cy * sz, sx * sy * sz + cx * cz, cx * sy * sz - sx * cz], -1),
            np.stack([-sy, sx * cy, cx * cy], -1),
        ],
        axis=1,
    )


def _yaw(rotation: np.ndarray, world: np.ndarray) -> np.ndarray:
    """Heading about Z of rotation matrices placed by `world`: where their -Y (a character's
    front) points, as an angle from -Y."""
    front = np.einsum("ij,njk,k->ni", world[:3, :3], rotation, np.array([0.0, -1.0, 0.0]))
    return np.arctan2(front[:, 1], front[:, 0]) + np.pi / 2


def read_points(evaluated) -> tuple[locomotion.Points, np.ndarray]:
    """(Points in world space, (N, 3, 3) rotation per point) of an evaluated point object."""
    geometry = evaluated.data
    attribute = geometry.attributes.get("position")
    n = len(attribute.data) if attribute is not None else 0
    positions = np.empty(n * 3, dtype=np.float32)
    if n:
        attribute.data.foreach_get("vector", positions)
    world = np.array(evaluated.matrix_world, dtype=np.float64)
    local = positions.reshape(n, 3).astype(np.float64)
    placed = local @ world[:3, :3].T + world[:3, 3]

    def scalar(name):
        values = _point_attribute(geometry, name, _SCALARS, n)[0]
        return None if values is None else values.astype(np.float64)

    ids = _point_attribute(geometry, "id", {"INT"}, n)[0]
    velocity = _point_attribute(geometry, "velocity", {"FLOAT_VECTOR"}, n)[0]
    if velocity is not None:
        velocity = velocity.astype(np.float64) @ world[:3, :3].T
    rotation = np.broadcast_to(np.eye(3), (n, 3, 3))
    values, data_type = _point_attribute(geometry, "rotation", _ROTATIONS, n)
    if values is not None:
        rotation = _rotation_matrices(values, data_type)
    action = _point_attribute(geometry, "crowd_action", _SCALARS, n)[0]
    scale = scalar("crowd_scale")
    world_scale = float(np.cbrt(abs(np.linalg.det(world[:3, :3]))))
    points = locomotion.Points(
        ids=np.arange(n) if ids is None else ids.astype(np.int64),
        positions=placed,
        velocity=velocity,
        action=None if action is None else action.astype(np.int64),
        offset=scalar("crowd_offset"),
        speed=scalar("crowd_speed"),
        scale=(np.ones(n) if scale is None else scale) * world_scale,
        yaw=_yaw(rotation, world) if values is not None else None,
        colours=_colours(geometry, n),
    )
    finite = np.isfinite(placed).all(axis=1)
    for values in (points.offset, points.speed, points.scale, points.yaw):
        if values is not None:
            finite &= np.isfinite(values)
    if velocity is not None:
        finite &= np.isfinite(velocity).all(axis=1)
    if not finite.all():  # NaN or infinity must never reach a GPU buffer
        raise CrowdCacheError(
            f"Point object '{evaluated.original.name}': {np.count_nonzero(~finite)} points have "
            "a position, rotation, scale, offset, speed or velocity that is NaN or infinite"
        )
    return points, rotation


def seeded(crowd_settings, table, ids):
    """(action, offset, speed, yaw) per point identity, from the crowd's seed and settings."""
    return locomotion.seeded(table, ids, follow_settings(crowd_settings))


def points_crowd(crowd_settings, table, obj, depsgraph) -> Crowd:
    """One agent per evaluated point of `obj` at the depsgraph's frame, placed in world space by
    its attributes alone (Follow Points off, and Convert to Objects of such a crowd)."""
    evaluated = obj.evaluated_get(depsgraph)
    points, rotation = read_points(evaluated)
    n = len(points)
    action, offset, speed, _ = seeded(crowd_settings, table, points.ids)
    if points.action is not None:
        action = np.mod(points.action, len(table)).astype(np.int32)
    offset = points.offset if points.offset is not None else offset
    speed = points.speed if points.speed is not None else speed
    world = np.array(evaluated.matrix_world, dtype=np.float64)
    local = np.zeros((n, 3, 4))
    own_scale = points.scale / float(np.cbrt(abs(np.linalg.det(world[:3, :3]))))
    local[:, :, :3] = rotation * own_scale[:, None, None]
    transforms = np.einsum("ij,njk->nik", world[:3, :3], local)
    transforms[:, :, 3] = points.positions
    return Crowd(
        np.asarray(action, np.int32),
        np.asarray(offset, np.float64),
        np.asarray(speed, np.float64),
        transforms.astype(np.float32),
        points.ids,
        points.colours,
    )


def follow_settings(crowd_settings, scene=None) -> locomotion.FollowSettings:
    r = float(crowd_settings.speed_randomness)
    weights = action_weights(crowd_settings)
    fps = scene.render.fps / scene.render.fps_base if scene is not None else 24.0
    return locomotion.FollowSettings(
        fps=fps,
        start_frame=int(scene.frame_start) if scene is not None else 1,
        seed=int(crowd_settings.seed),
        weights=tuple(weights) if len(weights) and weights.sum() > 0 else None,
        offset_randomness=float(crowd_settings.offset_randomness),
        speed_range=(1.0 - r, 1.0 + r),
        speed_ranges=tuple(
            (float(item.speed_min), float(item.speed_max)) if item.use_speed_range else None
            for item in crowd_settings.actions
        ),
        match_speed=bool(crowd_settings.match_speed),
    )


PREFETCH = 32  # frames the probe evaluates at once when the integral needs one it has not got


class ProbeTrack:
    """track(frame) for core.locomotion.Followers: the point object at whole frames, read in the
    probe scene a batch at a time (blender/timeprobe.py). Keeps names, never Blender objects."""

    def __init__(self, scene, obj):
        self.scene_name, self.object_name = scene.name, obj.name
        self.cache: dict[int, locomotion.Points] = {}

    def __call__(self, frame: int) -> locomotion.Points:
        import bpy

        if frame not in self.cache:
            scene = bpy.data.scenes[self.scene_name]
            obj = bpy.data.objects[self.object_name]
            wanted = [f for f in range(frame, frame + PREFETCH) if f not in self.cache]
            self.cache.update(
                timeprobe.evaluate_at(scene, obj, wanted, lambda ev: read_points(ev)[0])
            )
            while len(self.cache) > 4 * PREFETCH:  # the integral goes forwards: drop the oldest
                self.cache.pop(next(iter(self.cache)))
        return self.cache[frame]


def followers(crowd_settings, scene, library, obj) -> locomotion.Followers:
    """The crowd's agents following the points of `obj` (kept by the caller between frames)."""
    return locomotion.Followers(
        library.table,
        library.speeds,
        library.directions,
        ProbeTrack(scene, obj),
        follow_settings(crowd_settings, scene),
    )


def _check_point_count(crowd_settings, depsgraph):
    from ..render.interface import agent_limit  # render/ loads on the first draw only

    count = evaluated_point_count(crowd_settings.point_object, depsgraph)
    if count == 0:
        raise CrowdCacheError(f"Point object '{crowd_settings.point_object.name}' has no points")
    if count > agent_limit():  # refused before anything is read or allocated
        raise CrowdCacheError(
            f"Point object '{crowd_settings.point_object.name}': {count} points are over "
            f"the limit of {agent_limit()} agents"
        )


def agents_key(crowd_settings) -> tuple:
    """The settings the agents come from (a point source's seeded defaults included)."""
    points = crowd_settings.point_object if crowd_settings.source == "POINTS" else None
    return (
        crowd_settings.source,
        points.name if points is not None else "",
        crowd_settings.agent_count,
        round(crowd_settings.area, 6),
        crowd_settings.seed,
        round(crowd_settings.offset_randomness, 6),
        round(crowd_settings.speed_randomness, 6),
        tuple(round(item.weight, 6) for item in crowd_settings.actions),
        crowd_settings.boundary,
        crowd_settings.follow_points,
        crowd_settings.match_speed,
        tuple(
            (item.use_speed_range, round(item.speed_min, 6), round(item.speed_max, 6))
            for item in crowd_settings.actions
        ),
    )


def scene_seconds(scene, frame: float) -> float:
    return frame * scene.render.fps_base / scene.render.fps


def crowd_at(context, crowd_settings, rt, frame=None):
    """The crowd's agents at the scene's current frame (or `frame`): scattered ones walk from
    where they start; point ones follow their object (or take its attributes as they stand).
    rt (ui/state.py) keeps what lasts between frames."""
    key = agents_key(crowd_settings)
    scene = context.scene
    frame = scene.frame_current + scene.frame_subframe if frame is None else frame
    seconds = scene_seconds(scene, frame)
    if crowd_settings.source == "POINTS":
        _check_point_count(crowd_settings, context.evaluated_depsgraph_get())
        rt.scatter_crowd, rt.agents_key = None, key
        if not crowd_settings.follow_points:
            depsgraph = context.evaluated_depsgraph_get()
            return points_crowd(
                crowd_settings, rt.library.table, crowd_settings.point_object, depsgraph
            )
        follow_key = (key, scene.frame_start, scene.render.fps, scene.render.fps_base)
        if rt.followers is None or rt.followers_key != follow_key:
            rt.followers = followers(crowd_settings, scene, rt.library, crowd_settings.point_object)
            rt.followers_key = follow_key
        return rt.followers.at(frame, seconds)
    if rt.scatter_crowd is None or rt.agents_key != key:
        rt.scatter_crowd, rt.agents_key = scatter_crowd(crowd_settings, rt.library.table), key
    return walkers_at(crowd_settings, rt.library, rt.scatter_crowd, seconds)
