"""Per-instance records of a draw: the numpy side of interface.INSTANCE, and the agents' colours.

A draw's instances are some of a crowd's agents in draw order (`order`: agent indices; a subset
is fine, as for culled or lower-detail agents). Every record is rebuilt from the crowd's arrays
on every frame, with numpy over the instances, so placements that move each frame cost one
decomposition, one gather and one upload: nothing else is kept between frames.

A placement travels as translation t, uniform scale s and rotation R (a unit quaternion): 8
floats, which a vertex reads in two vec4s instead of the three rows of a 3x4 matrix (on a
software rasteriser every float a vertex reads from its record costs a gather).

A blended instance's vertex is t' + R(s0 q0 + s1 q1), where q0 and q1 are its two cache entries
decoded to local steps. With the slots' bounds (origin o, step h) and blend weight w, the mixed
local position is (1 - w)(o0 + h0 q0) + w (o1 + h1 q1), so s0 = s (1 - w) h0, s1 = s w h1 and
t' = t + s R((1 - w) o0 + w o1). Full-format slots have o = 0 and h = 1.
"""

from __future__ import annotations

import numpy as np

from .interface import INSTANCE

# Clothing-like colours; each agent takes one, a little lighter or darker.
_PALETTE = np.array(
    [
        (0.70, 0.22, 0.20),
        (0.20, 0.33, 0.58),
        (0.86, 0.66, 0.25),
        (0.22, 0.52, 0.46),
        (0.45, 0.50, 0.24),
        (0.52, 0.20, 0.34),
        (0.55, 0.55, 0.58),
        (0.85, 0.80, 0.68),
        (0.42, 0.30, 0.58),
        (0.88, 0.46, 0.20),
        (0.16, 0.18, 0.22),
        (0.40, 0.62, 0.80),
    ],
    dtype=np.float32,
)
# Colour mode "state": blended from the cache, skinned, drawn in the rest pose (static).
_STATE_COLOURS = np.array([(0.20, 0.70, 0.45), (0.90, 0.45, 0.15), (0.55, 0.55, 0.60)], np.float32)
BLENDED, SKINNED, REST = range(3)
# Colour mode "lod": full detail, then each coarser level (core/lod.py), the last repeated.
_LEVEL_COLOURS = np.array(
    [(0.92, 0.92, 0.92), (0.25, 0.62, 0.95), (0.95, 0.80, 0.20), (0.90, 0.30, 0.25)], np.float32
)


def agent_tints(count: int) -> np.ndarray:
    """(count, 3) tints that depend only on the agent's index (so chunked renders agree)."""
    index = np.arange(count, dtype=np.int64)
    colour = _PALETTE[(index * 7) % len(_PALETTE)]
    shade = 0.82 + 0.36 * np.modf(index * 0.6180339887)[0]
    return np.clip(colour * shade[:, None], 0.0, 1.0).astype(np.float32)


def action_colours(action: np.ndarray) -> np.ndarray:
    """Distinct, muted hues for actions: golden-ratio steps around the hue circle keep any number
    of actions apart."""
    hue = np.modf(0.12 + 0.618034 * np.asarray(action, dtype=np.float64))[0]
    rgb = np.clip(np.abs(np.mod(hue[:, None] * 6.0 + [0.0, 4.0, 2.0], 6.0) - 3.0) - 1.0, 0.0, 1.0)
    return (0.55 + 0.65 * (rgb - 0.55)).astype(np.float32)


def colours(
    mode: str, tints: np.ndarray, action: np.ndarray, state: int, level: int = 0
) -> np.ndarray:
    """(n, 3) colours of instances with these tints and actions, all drawn in one `state` and at
    one level of detail, in the diagnostic colour modes ("plain", "action", "state", "lod")."""
    if mode == "action":  # keep a little of the agent's own tint so neighbours stay apart
        return 0.8 * action_colours(action) + 0.2 * tints
    if mode == "state":
        return 0.85 * _STATE_COLOURS[state] + 0.15 * tints
    if mode == "lod":
        return 0.85 * _LEVEL_COLOURS[min(level, len(_LEVEL_COLOURS) - 1)] + 0.15 * tints
    return tints


def rgb8(rgb: np.ndarray) -> np.ndarray:
    """(n, 3) colours in [0, 1] -> (n,) uint32 RGB8, red in the low byte."""
    q = np.floor(np.clip(rgb, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint32)
    return q[:, 0] | (q[:, 1] << 8) | (q[:, 2] << 16)


def placements(transforms: np.ndarray) -> np.ndarray:
    """(n, 3, 4) placements (rotation and uniform scale, then translation) -> (n, 8) float32
    (translation xyz, scale, quaternion xyzw). The scale is the cube root of the 3x3 part's
    determinant. A 3x3 part that is not a scaled rotation (a non-uniformly scaled point object,
    say) gives the normalised quaternion read off it: agents keep their proportions and take
    about its rotation. Made on every draw of a crowd that moves, so column by column in float32
    (what the GPU reads): 0.2 ms for 1,024 agents here."""
    m = np.asarray(transforms, dtype=np.float32)
    n = len(m)
    r00, r01, r02, tx, r10, r11, r12, ty, r20, r21, r22, tz = m.reshape(n, 12).T
    determinant = (
        r00 * (r11 * r22 - r12 * r21)
        - r01 * (r10 * r22 - r12 * r20)
        + r02 * (r10 * r21 - r11 * r20)
    )
    out = np.empty((n, 8), dtype=np.float32)
    out[:, 0], out[:, 1], out[:, 2] = tx, ty, tz
    np.cbrt(np.abs(determinant), out=out[:, 3])
    out[:, 4:] = _quaternions(m[:, :, :3], out[:, 3])
    return out


def _quaternions(m: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations times `scale` -> (n, 4) unit quaternions (x, y, z, w), w >= 0.
    K = 4 scale q q^T holds four ways to read q off the matrix (its rows), each badly conditioned
    where its diagonal element is small: every agent takes the row with the largest one."""
    n = len(m)
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = m.reshape(n, 9).T
    trace = r00 + r11 + r22
    k = np.empty((n, 4, 4), dtype=m.dtype)
    k[:, 0, 0] = scale + 2 * r00 - trace
    k[:, 1, 1] = scale + 2 * r11 - trace
    k[:, 2, 2] = scale + 2 * r22 - trace
    k[:, 3, 3] = scale + trace
    k[:, 0, 1] = k[:, 1, 0] = r01 + r10
    k[:, 0, 2] = k[:, 2, 0] = r02 + r20
    k[:, 1, 2] = k[:, 2, 1] = r12 + r21
    k[:, 0, 3] = k[:, 3, 0] = r21 - r12
    k[:, 1, 3] = k[:, 3, 1] = r02 - r20
    k[:, 2, 3] = k[:, 3, 2] = r10 - r01
    q = k[np.arange(n), np.argmax(k.reshape(n, 16)[:, ::5], axis=1)]
    norm = np.sqrt(np.einsum("ni,ni->n", q, q))
    norm[q[:, 3] < 0] *= -1.0
    norm[norm == 0] = 1.0
    return q / norm[:, None]


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors v rotated by unit quaternions q (x, y, z, w), as lib_agents.glsl rotate() does."""
    u, w = q[..., :3], q[..., 3:4]
    return v + 2.0 * _cross(u, _cross(u, v) + w * v)


def _cross(a, b):
    """np.cross of (..., 3) arrays, without its axis handling (it dominated `records`)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def records(
    placement: np.ndarray,
    order: np.ndarray,
    action: np.ndarray,
    keyframe: np.ndarray,
    weight: np.ndarray,
    colour: np.ndarray,
    slots: tuple[np.ndarray, np.ndarray] | None = None,
    slot_bounds: np.ndarray | None = None,
) -> np.ndarray:
    """INSTANCE records of the agents `order`, in that order. placement (from `placements`),
    action, keyframe and weight are per agent; colour (n,) uint32 RGB8 per instance. With
    `slots` (per agent) and `slot_bounds` (per slot, origin xyz and step) the instances are
    blended from those slots; without, they are skinned (or drawn in the rest pose)."""
    order = np.asarray(order, dtype=np.intp)
    # Filled as (n, 12) words, place and rotation as floats, then viewed as INSTANCE records.
    words = np.zeros((len(order), 12), dtype=np.uint32)
    floats = words.view(np.float32)
    mine = floats[:, :8]
    np.take(placement, order, axis=0, out=mine)
    w = np.asarray(weight, dtype=np.float32)[order]
    colour = np.asarray(colour, dtype=np.uint32) & np.uint32(0xFFFFFF)
    if slots is None:
        words[:, 8] = np.asarray(action)[order].astype(np.uint32)
        words[:, 8] |= np.asarray(keyframe)[order].astype(np.uint32) << 16
        floats[:, 9] = w
        words[:, 11] = colour
        return words.view(INSTANCE.dtype).reshape(len(order))
    slot0, slot1 = (np.asarray(s, dtype=np.intp)[order] for s in slots)
    b0, b1 = slot_bounds[slot0], slot_bounds[slot1]
    scale = mine[:, 3].copy()
    origin = (1.0 - w)[:, None] * b0[:, :3] + w[:, None] * b1[:, :3]
    floats[:, :3] += scale[:, None] * rotate(mine[:, 4:], origin)
    floats[:, 3] = 0.0
    floats[:, 8] = scale * (1.0 - w) * b0[:, 3]
    floats[:, 9] = scale * w * b1[:, 3]
    words[:, 10] = slot0.astype(np.uint32) | (slot1.astype(np.uint32) << 16)
    words[:, 11] = colour | (np.floor(w * 255.0 + 0.5).astype(np.uint32) << 24)
    return words.view(INSTANCE.dtype).reshape(len(order))


def blocks(data: np.ndarray, per_block: int) -> list[np.ndarray]:
    """Records split into whole uniform blocks (the last one padded with zeros)."""
    count = -(-len(data) // per_block)
    padded = np.zeros(count * per_block, dtype=data.dtype)
    padded[: len(data)] = data
    return [padded[i * per_block : (i + 1) * per_block] for i in range(count)]
