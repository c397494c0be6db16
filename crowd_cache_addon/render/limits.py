"""What one crowd draw can hold on a GPU, computed from the sizes the GPU reports and the
renderer's own layouts, never from a copied number: agents (interface.agent_limit, beside the
per-agent layout it counts), the keyframe cache (cache_layout.py), the animation texture
(core/texture.py), the bake list and the picture. Limits that no GPU decides (frames, rates,
spec sizes) are in core/limits.py; docs/limits.md lists both.

Everyone asks here: the command line before it loads anything, the renderer and the backends
before each allocation (so nothing silently draws empty), the viewport and the playblast. Every
refusal is a LimitError quoting both numbers. Pure Python: no GPU is needed to ask.
"""

from __future__ import annotations

from ..core.errors import LimitError
from ..core.images import MipLayout, layout_for
from ..core.limits import show
from ..core.texture import DEFAULT_MAX_LAYERS, DEFAULT_MAX_SIZE, layout_of
from . import interface
from .cache_layout import DEFAULT_FORMAT, CacheLayout, cache_layout


def _size(max_texture_size) -> int:
    return int(max_texture_size or DEFAULT_MAX_SIZE)


def check_agents(count: int, max_texture_size: int | None = None, what: str = "agents") -> int:
    """Refuse more agents than interface.agent_limit(max_texture_size) (the one agent limit,
    computed beside the per-instance records), quoting both numbers."""
    most = interface.agent_limit(max_texture_size)
    if count > most:
        raise LimitError(
            f"{what}: {show(count)} agents are over the limit of {most} (their per-frame "
            f"records alone would take {most * interface.INSTANCE.nbytes // 2**20} MiB)"
        )
    return count


def check_picture(width: int, height: int, max_size: int, what: str = "--resolution"):
    """Refuse a picture wider or taller than the GPU's largest render target."""
    if max(width, height) > max_size:
        raise LimitError(f"{what}: {width}x{height} exceeds the GPU limit of {max_size} pixels")


def check_texture(
    width: int,
    height: int,
    layers: int = 0,
    max_size: int | None = None,
    max_layers: int | None = None,
    what: str = "texture",
):
    """Refuse a texture the GPU cannot make (backends ask before creating one: Blender raises
    an 'unknown error', OpenGL sets GL_INVALID_VALUE and draws nothing)."""
    size = _size(max_size)
    if min(width, height) < 1 or max(width, height) > size:
        raise LimitError(f"{what}: {width}x{height} texels, the GPU allows 1 to {size} per side")
    most = int(max_layers or DEFAULT_MAX_LAYERS)
    if layers > most:
        raise LimitError(f"{what}: {layers} layers, over the GPU limit of {most}")


def check_library(library, max_size: int | None = None, max_layers: int | None = None):
    """The animation texture's layout within the GPU's limits (which also keep every action and
    keyframe number within the 16 bits a record gives it); returns the layout."""
    return layout_of(library).check(_size(max_size), int(max_layers or DEFAULT_MAX_LAYERS))


def check_cache(
    vertex_count: int, capacity: int, max_size: int | None = None, cache_format: str | None = None
) -> CacheLayout:
    """The keyframe cache's layout within the GPU's limits: cache_layout refuses too many rows
    and more slots than a blend record numbers (cache_layout.MAX_SLOTS)."""
    return cache_layout(vertex_count, capacity, _size(max_size), cache_format or DEFAULT_FORMAT)


def check_renderer(
    character, library, capacity: int, max_size=None, max_layers=None, cache_format=None
):
    """Everything a CrowdRenderer of this character will allocate: (cache layout, animation
    layout)."""
    return (
        check_cache(character.vertex_count, capacity, max_size, cache_format),
        check_library(library, max_size, max_layers),
    )


def check_images(images, max_size: int | None = None, max_layers: int | None = None):
    """(layer layout or None without images, warning or None) of a character's images: one layer
    each, level 0 and its mip chain side by side (core/images.py). Images larger than the GPU's
    texture size allows are drawn smaller, with a warning quoting both sizes; more images than
    it has layers are refused."""
    if not images:
        return None, None
    most = int(max_layers or DEFAULT_MAX_LAYERS)
    if len(images) > most:
        raise LimitError(
            f"character: {len(images)} images need as many texture layers, over the GPU limit "
            f"of {most}"
        )
    size = _size(max_size)
    layout, scale = layout_for(images, size)
    if max(layout.size) > size:  # not even one texel fits
        raise LimitError(f"character images: {size} texels per side on this GPU is too small")
    warning = None
    if scale < 1.0:
        full = MipLayout(int(layout.width / scale), int(layout.height / scale))
        largest = max(images, key=lambda i: i.size[0] * i.size[1])
        warning = (
            f"image '{largest.name}': its {full.width}x{full.height} texels and their mip levels "
            f"({full.size[0]}x{full.size[1]}) exceed the GPU texture limit of {size}; drawn at "
            f"{layout.width}x{layout.height}"
        )
    return layout, warning


def check_variation(texels: int, width: int, max_size: int | None = None, agents: int = 0) -> int:
    """Rows of the colour-variation texture (`width` texels each) that `texels` texels take,
    refused over the GPU's texture height."""
    rows = max(1, -(-texels // width))
    size = _size(max_size)
    if rows > size:
        raise LimitError(
            f"colour variation: {show(agents)} agents take {rows} texture rows, over the GPU "
            f"limit of {size}"
        )
    return rows
