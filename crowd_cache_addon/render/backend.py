"""The small GPU interface the crowd renderer calls; one implementation per graphics API.

The renderer (renderer.py) decides what to draw; a backend only creates, fills, draws and reads.
Handles returned by a backend are opaque to the renderer and go back to the same backend.
Conventions every backend follows:
- Programs are compiled from interface.PROGRAMS[name] plus the shaders/ sources, once per
  backend: the backend owns them (freeing one does nothing; close() releases them all).
- Texture data is numpy, shaped (height, width, c) or (layers, height, width, c), texel row 0
  first (texelFetch y = 0); formats are 'RGBA32F' (float32, c = 4), 'RGBA32UI' (uint32, c = 4)
  and 'RG32UI' (uint32, c = 2).
- Uniform values are converted by the type the program declares (`uniform_value`): one rule for
  every backend. A MAT4 is a (4, 4) array in the usual mathematical convention (column vectors:
  clip = M @ (x, y, z, 1)), which the backend transposes or not as its API needs.
- Uniform blocks hold a whole block of records (interface.UNIFORM_BLOCK_BYTES or less, a multiple
  of 16 bytes); a draw binds them by the names in the program's `blocks`.
- Draws always start at instance 0, enable depth test and depth writes only when asked, never
  cull faces, never blend, and enable program point size for 'POINTS'.
"""

from __future__ import annotations

import contextlib
import signal
from abc import ABC, abstractmethod

import numpy as np


def uniform_value(kind: str, value):
    """A uniform's value as its declared type (interface.py names): int, bool, float, a tuple of
    floats of the vector's length, or a (4, 4) float32 matrix."""
    if kind == "INT":
        return int(value)
    if kind == "BOOL":
        return bool(value)
    if kind == "FLOAT":
        return float(value)
    if kind == "MAT4":
        matrix = np.asarray(value, dtype=np.float32)
        if matrix.shape != (4, 4):
            raise ValueError(f"a MAT4 uniform needs a (4, 4) matrix, got shape {matrix.shape}")
        return matrix
    length = {"VEC3": 3, "VEC4": 4}[kind]
    vector = tuple(float(x) for x in np.ravel(value))
    if len(vector) != length:
        raise ValueError(f"a {kind} uniform needs {length} numbers, got {len(vector)}")
    return vector


@contextlib.contextmanager
def signals_blocked():
    """Hold SIGINT and SIGTERM in the kernel for the block, then deliver them (and so handle them
    as always). For shader compilation: Mesa's compiler does not survive a signal landing in one
    of its system calls (a SIGTERM there crashed the process). Where there is no signal mask
    (Windows) the block runs as it is."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


class Backend(ABC):
    name: str = ""
    max_texture_size: int = 16384
    max_texture_layers: int = 2048
    max_target_size: int = 16384  # the widest and tallest picture a target can have

    def check_errors(self, what: str):
        """Raise GPUError naming `what` if the GPU recorded an error since the last check; the
        renderer calls it after each frame's draws. Where the API cannot tell (Blender's gpu
        module has no glGetError), the backend checks sizes before it creates anything."""

    @abstractmethod
    def program(self, name: str):
        """Compile the program interface.PROGRAMS[name]."""

    @abstractmethod
    def texture(self, data: np.ndarray, format: str, layered: bool = False):
        """A texture holding `data`; layered: a 2D array texture from (layers, h, w, 4) data."""

    @abstractmethod
    def image_texture(self, data: np.ndarray):
        """An RGBA8 2D array texture from (layers, h, w, 4) uint8 data, fetched as k / 255: the
        character's images (core/images.py), sRGB-encoded, which the shaders decode."""

    @abstractmethod
    def update_texture(self, texture, data: np.ndarray):
        """Replace the whole contents of a 2D texture (same shape); returns the handle to use from
        now on (a backend without partial uploads may have to create a new texture)."""

    @abstractmethod
    def block(self, data: np.ndarray):
        """A uniform block holding the bytes of `data` (records, a multiple of 16 bytes)."""

    @abstractmethod
    def update_block(self, block, data: np.ndarray):
        """Replace a block's whole contents (the same number of bytes); returns the handle."""

    @abstractmethod
    def mesh(self, attributes: dict[str, np.ndarray], triangles: np.ndarray, levels=()):
        """Vertex buffers (name -> (V, k) float32, names of interface.MESH_INPUTS) and an index
        buffer of (T, 3) uint32 triangles; `levels`: more index buffers over the same vertices
        (levels of detail), drawn with draw(level=1, 2, ...)."""

    @abstractmethod
    def target(self, width: int, height: int):
        """An offscreen framebuffer: RGBA8 colour plus a depth buffer."""

    @abstractmethod
    def texture_target(self, texture):
        """A framebuffer that draws into `texture` (the cache; no depth)."""

    @abstractmethod
    def clear(self, target, colour=(0.0, 0.0, 0.0, 1.0)):
        """Clear colour (and depth, where the target has one)."""

    @abstractmethod
    def draw(
        self,
        program,
        mesh,
        primitive: str,
        instances: int,
        target,
        textures: dict,
        uniforms: dict,
        depth: bool = True,
        blocks: dict | None = None,
        level: int = 0,
    ):
        """Draw `instances` instances of the mesh: primitive 'TRIS' uses its triangles (level 0)
        or those of `level`, 'POINTS' one point per vertex. `textures` maps sampler names to
        texture handles, `blocks` block names to uniform blocks."""

    @abstractmethod
    def read_pixels(self, target) -> np.ndarray:
        """(height, width, 4) uint8 colour, top row first (as an image file stores it)."""

    @abstractmethod
    def read_texture(self, texture) -> np.ndarray:
        """The texture's contents as (height, width, c) float32 or uint32, exactly."""

    @abstractmethod
    def finish(self):
        """Block until the GPU has executed everything issued so far."""

    def gpu_timer_begin(self):
        """Start timing GPU work (optional; pairs with gpu_timer_end)."""

    def gpu_timer_end(self) -> float | None:
        """GPU milliseconds since gpu_timer_begin, after finish(); None where unsupported."""
        return None

    @abstractmethod
    def free(self, resource):
        """Release one handle this backend returned; freeing None does nothing."""

    def driver_info(self) -> dict:
        """GL_RENDERER, GL_VERSION and GL_VENDOR as the driver reports them (those it can)."""
        return {}

    def close(self):
        """Release the backend's own context, if it owns one."""
