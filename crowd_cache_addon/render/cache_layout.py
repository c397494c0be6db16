"""The keyframe cache in GPU memory: its two entry formats, the slot -> texel mapping, and the numpy
twin of the shaders' packing (shaders/lib_cache.glsl), for tests and tools.

One texel per cached vertex. Slot s holds one baked keyframe mesh as the run of texels
s * V .. s * V + V - 1 (V vertices), laid row after row. Usually the texture is V texels wide and
a slot is one row, so a blend reads texel (vertex, slot) with no arithmetic at all; a character
wider than the GPU allows (or a cache of more slots than it has rows) wraps instead: the width a
power of two up to the limit (the shaders mask and shift), and a slot need not start at a row.
Either way no texel is wasted between slots.

- `compact` (8 bytes, RG32UI, the default): the position quantised to 14 bits per axis within the
  key's bounds, a cube of side `step` x 16383 from `origin` (the key's smallest corner; step = its
  longest extent / 16383), so a position is off by at most sqrt(3) / 2 steps, 5.3e-5 of the key's
  bounding-box diagonal; the unit normal hemi-octahedral: its upper or lower half of the
  octahedron turned 45 degrees onto the square, 9 signed bits per component and the half's sign
  (at most 0.28 degrees off), which decodes in a few operations and mixes linearly. Bits:
  x = qx | qy << 14 | (z < 0) << 31, y = qz | (u & 511) << 14 | v << 23 (u, v two's complement).
- `full` (16 bytes, RGBA32UI): xyz the exact float32 position bits, w the octahedral normal in
  two signed 16-bit halves (x in the low half).

A compact entry means nothing without its key's bounds: `key_bounds` computes them (on the CPU,
from the reference skinning), the bake pass reads them from its records and every draw receives
them folded into its instance records (instances.py). A full entry's bounds are the identity:
origin 0, step 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import LimitError, SpecError

MAX_SLOTS = 1 << 16  # a blend record holds both of an agent's slots in one 32-bit word
POSITION_BITS = 14
NORMAL_BITS = 9
POSITION_LEVELS = (1 << POSITION_BITS) - 1  # 16383 steps across the longest extent
NORMAL_HALF_RANGE = (1 << (NORMAL_BITS - 1)) - 1  # 255: -1, 0 and +1 are exact


@dataclass(frozen=True)
class CacheFormat:
    name: str
    bytes_per_entry: int
    texture_format: str  # a backend texture format (backend.py)
    compact: bool


FORMATS = {
    "compact": CacheFormat("compact", 8, "RG32UI", True),
    "full": CacheFormat("full", 16, "RGBA32UI", False),
}
DEFAULT_FORMAT = "compact"
BYTES_PER_ENTRY = FORMATS[DEFAULT_FORMAT].bytes_per_entry  # per cached vertex, by default
IDENTITY_BOUNDS = np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32)  # a full entry's


def cache_format(name: str) -> CacheFormat:
    if name not in FORMATS:
        raise SpecError(f"cache format: unknown '{name}', choose one of {', '.join(FORMATS)}")
    return FORMATS[name]


@dataclass(frozen=True)
class CacheLayout:
    vertex_count: int
    capacity: int  # slots
    width: int  # texels
    height: int  # rows
    format: CacheFormat = FORMATS[DEFAULT_FORMAT]

    @property
    def bytes_per_slot(self) -> int:
        return self.vertex_count * self.format.bytes_per_entry

    @property
    def nbytes(self) -> int:
        """Bytes of cache entries (the texture's padding in the last row is not counted)."""
        return self.capacity * self.bytes_per_slot

    @property
    def texture_bytes(self) -> int:
        return self.width * self.height * self.format.bytes_per_entry

    @property
    def one_row_per_slot(self) -> bool:
        """Slot s is texel row s (the blend reads texel (vertex, slot)); otherwise slots wrap."""
        return self.width == self.vertex_count

    @property
    def channels(self) -> int:
        return self.format.bytes_per_entry // 4

    def texel(self, slot, vertex):
        """(x, y) of the entry of `vertex` in `slot` (numpy broadcasting)."""
        index = np.asarray(slot, dtype=np.int64) * self.vertex_count + np.asarray(
            vertex, dtype=np.int64
        )
        return index % self.width, index // self.width

    def slot_entries(self, texels: np.ndarray, slot: int) -> np.ndarray:
        """(V, channels) uint32 entries of one slot from the (height, width, c) texture contents."""
        flat = np.asarray(texels)
        flat = flat.reshape(-1, flat.shape[-1])[:, : self.channels]
        start = slot * self.vertex_count
        return flat[start : start + self.vertex_count]


def cache_layout(
    vertex_count: int, capacity: int, max_size: int, format: str = DEFAULT_FORMAT
) -> CacheLayout:
    """A layout of `capacity` slots within the GPU limit, one row per slot where the limit allows
    (V wide, `capacity` rows), else wrapped; one texel when empty."""
    if capacity < 0:
        raise SpecError(f"cache size: must be zero or more, got {capacity}")
    texels = vertex_count * capacity
    if not texels:
        width = height = 1
    elif vertex_count <= max_size and capacity <= max_size:
        width, height = vertex_count, capacity
    else:
        widest = 1 << (int(max_size).bit_length() - 1)  # the largest power of two within it
        width = min(widest, 1 << max(0, (texels - 1).bit_length()))
        height = max(1, -(-texels // width))
    if height > max_size:
        most = (max_size * max_size) // vertex_count
        raise LimitError(
            f"cache size: {capacity} slots of {vertex_count} vertices need {height} "
            f"texel rows, over the GPU limit of {max_size} (at most {most} slots)"
        )
    if capacity > MAX_SLOTS:
        raise LimitError(f"cache size: {capacity} slots, over the limit of {MAX_SLOTS}")
    return CacheLayout(vertex_count, capacity, width, height, cache_format(format))


# -- bounds -----------------------------------------------------------------------------------


def bounds_of(positions: np.ndarray) -> np.ndarray:
    """(..., V, 3) positions -> (..., 4) float32 quantisation bounds (origin xyz, step)."""
    positions = np.asarray(positions, dtype=np.float64)
    lo, hi = positions.min(axis=-2), positions.max(axis=-2)
    step = (hi - lo).max(axis=-1) / POSITION_LEVELS
    # A mesh of one point (or none wide) still gets a usable step.
    step = np.maximum(step, np.finfo(np.float32).tiny)
    return np.concatenate([lo, step[..., None]], axis=-1).astype(np.float32)


def key_bounds(character, library, keys) -> np.ndarray:
    """(len(keys), 4) bounds of global keys' baked meshes, from the reference skinning (a loop
    over keys to gather their poses, once per renderer)."""
    from ..core.skinning import skin_positions

    table = library.table
    keys = np.asarray(keys, dtype=np.int64)
    if not len(keys):
        return np.zeros((0, 4), dtype=np.float32)
    where = list(zip(table.key_action[keys].tolist(), table.key_keyframe[keys].tolist()))
    matrices = np.stack([library.matrices[a][k] for a, k in where])
    blocks = library.dual_quaternions
    if blocks is not None:
        blocks = np.stack([blocks[a][k] for a, k in where])
    return bounds_of(skin_positions(character, matrices, blocks))


# -- the numpy twin of lib_cache.glsl ----------------------------------------------------------


def _sign_not_zero(v):
    return np.where(v >= 0.0, 1.0, -1.0).astype(np.float32)


def _octahedral(normals: np.ndarray) -> np.ndarray:
    """(n, 3) unit normals -> (n, 2) points of [-1, 1]^2."""
    n = np.asarray(normals, dtype=np.float32)
    n = n / np.abs(n).sum(axis=1, keepdims=True)
    folded = (1.0 - np.abs(n[:, 1::-1])) * _sign_not_zero(n[:, :2])
    return np.clip(np.where(n[:, 2:3] >= 0.0, n[:, :2], folded), -1.0, 1.0)


def _from_octahedral(p: np.ndarray) -> np.ndarray:
    n = np.concatenate([p, 1.0 - np.abs(p).sum(axis=1, keepdims=True)], axis=1)
    folded = (1.0 - np.abs(n[:, 1::-1])) * _sign_not_zero(n[:, :2])
    n[:, :2] = np.where(n[:, 2:3] < 0.0, folded, n[:, :2])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def pack_normals(normals: np.ndarray) -> np.ndarray:
    """(n, 3) unit normals -> (n,) uint32 of a full entry, as pack_normal16 does."""
    q = np.floor(_octahedral(normals) * 32767.0 + 0.5).astype(np.int32)
    return ((q[:, 0] & 0xFFFF) | ((q[:, 1] & 0xFFFF) << 16)).astype(np.uint32)


def unpack_normals(bits: np.ndarray) -> np.ndarray:
    """(n,) uint32 of a full entry -> (n, 3) unit normals, as unpack_normal16 does."""
    bits = np.asarray(bits, dtype=np.uint32)
    halves = np.stack([bits & 0xFFFF, bits >> 16], axis=1).astype(np.uint16).view(np.int16)
    return _from_octahedral(halves.astype(np.float32) / 32767.0)


def quantise_positions(positions: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """(n, 3) positions in a key's bounds -> (n, 3) uint32 steps, as the bake does."""
    bounds = np.asarray(bounds, dtype=np.float32)
    steps = (np.asarray(positions, dtype=np.float32) - bounds[:3]) / bounds[3]
    return np.clip(np.floor(steps + np.float32(0.5)), 0, POSITION_LEVELS).astype(np.uint32)


def _hemi_octahedral(normals: np.ndarray) -> np.ndarray:
    """(n, 3) unit normals -> (n, 2) points of [-1, 1]^2: the normal's half of the octahedron
    (the sign of z says which) turned 45 degrees onto the square."""
    n = np.asarray(normals, dtype=np.float32)
    n = n / np.abs(n).sum(axis=1, keepdims=True)
    return np.clip(np.stack([n[:, 0] + n[:, 1], n[:, 0] - n[:, 1]], axis=1), -1.0, 1.0)


def quantise_normals(normals: np.ndarray) -> np.ndarray:
    """(n, 3) unit normals -> (n, 3) int32 codes of a compact entry: u, v in [-255, 255] and
    1 where the normal points down (z < 0)."""
    p = _hemi_octahedral(normals) * np.float32(NORMAL_HALF_RANGE)
    q = np.floor(p + np.float32(0.5)).astype(np.int32)
    down = (np.asarray(normals)[:, 2] < 0.0).astype(np.int32)
    return np.concatenate([q, down[:, None]], axis=1)


def normal_directions(codes: np.ndarray) -> np.ndarray:
    """(n, 3) codes (u, v, down) -> (n, 3) float32 vectors that mix linearly, as the shader's
    decode_entry gives them (u, v and the signed height of the octahedron)."""
    p = codes[:, :2].astype(np.float32)
    z = np.float32(NORMAL_HALF_RANGE) - np.abs(p).max(axis=1)
    return np.stack([p[:, 0], p[:, 1], np.where(codes[:, 2] != 0, -z, z)], axis=1)


def direction_normals(directions: np.ndarray) -> np.ndarray:
    """(n, 3) mixed directions -> (n, 3) unit normals, as the shader's entry_normal does."""
    d = np.asarray(directions, dtype=np.float32)
    n = np.stack([d[:, 0] + d[:, 1], d[:, 0] - d[:, 1], 2.0 * d[:, 2]], axis=1)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def pack_entries(positions, normals, bounds=None, format: str = DEFAULT_FORMAT) -> np.ndarray:
    """(V, 3) positions and unit normals of one baked key -> (V, channels) uint32 entries."""
    if not cache_format(format).compact:
        position_bits = np.ascontiguousarray(positions, dtype=np.float32).view(np.uint32)
        return np.concatenate([position_bits, pack_normals(normals)[:, None]], axis=1)
    q = quantise_positions(positions, bounds)
    n = quantise_normals(normals)
    u, v = (n[:, i].astype(np.uint32) & np.uint32(0x1FF) for i in (0, 1))
    low = q[:, 0] | (q[:, 1] << 14) | (n[:, 2].astype(np.uint32) << 31)
    high = q[:, 2] | (u << 14) | (v << 23)
    return np.stack([low, high], axis=1).astype(np.uint32)


def entry_steps(entries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, 2) compact entries -> (V, 3) uint32 position steps and (V, 3) int32 normal codes
    (u, v, down)."""
    e = np.ascontiguousarray(entries, dtype=np.uint32)
    low, high = e[:, 0], e[:, 1]
    mask = np.uint32(POSITION_LEVELS)
    q = np.stack([low & mask, (low >> 14) & mask, high & mask], axis=1)
    signed = high.view(np.int32)
    n = np.stack([(signed << 9) >> 23, signed >> 23, (low >> 31).astype(np.int32)], axis=1)
    return q, n


def decode_entries(entries: np.ndarray, bounds=None) -> tuple[np.ndarray, np.ndarray]:
    """(V, channels) uint32 entries -> (V, 3) float32 positions and (V, 3) unit normals.
    Compact entries (two channels) need their key's bounds."""
    entries = np.ascontiguousarray(entries, dtype=np.uint32)
    if entries.shape[1] == 4:
        return entries[:, :3].view(np.float32), unpack_normals(entries[:, 3])
    q, n = entry_steps(entries)
    bounds = np.asarray(bounds, dtype=np.float32)
    positions = bounds[:3] + bounds[3] * q.astype(np.float32)
    return positions, direction_normals(normal_directions(n))
