"""A character's images as the GPU holds them: one layer each, every mip level in the layer.

Every image becomes one layer of a 2D array texture (sRGB8 with straight alpha). All layers share
one size, the smallest power of two at least as large as every image on each axis (an image of
another size is resampled to it), and each layer holds its whole mip chain side by side:
level 0 at (0, 0), levels 1 and up stacked in a column to its right (`MipLayout`). The draw
programs filter it themselves (shaders/lib_material.glsl: bilinear within a level, linear
between two levels, the wrap done on texel indices): Blender's gpu module gives a texture one
level and clamps at its edges, so hardware filtering could not tile or mip, and the same
arithmetic on both backends keeps their pictures the same. docs/rendering.md, "Materials".

Mip levels and resampling average in linear light (sRGB decoded, alpha straight), as OpenGL
does for sRGB textures.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .character import Image


@dataclass(frozen=True)
class MipLayout:
    """Where each mip level of a width x height image sits in its layer."""

    width: int  # level 0, powers of two
    height: int

    @property
    def levels(self) -> int:
        return max(self.width, self.height).bit_length()

    def level(self, level: int) -> tuple[int, int, int, int]:
        """(x, y, width, height) of one level in the layer."""
        width, height = max(1, self.width >> level), max(1, self.height >> level)
        if level == 0:
            return 0, 0, width, height
        y = sum(max(1, self.height >> k) for k in range(1, level))
        return self.width, y, width, height

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of a whole layer."""
        below = [self.level(k) for k in range(1, self.levels)]
        width = self.width + max((w for _, _, w, _ in below), default=0)
        height = max([self.height] + [y + h for _, y, _, h in below])
        return width, height

    @property
    def nbytes_per_layer(self) -> int:
        width, height = self.size
        return width * height * 4


def power_of_two(n: int) -> int:
    return 1 << max(0, int(n) - 1).bit_length()


def layout_for(images: list[Image], max_size: int) -> tuple[MipLayout, float]:
    """The layer layout for these images within max_size texels per side of a layer, and the
    scale it had to take (1.0: every image at its own size or larger)."""
    width = power_of_two(max(i.size[0] for i in images))
    height = power_of_two(max(i.size[1] for i in images))
    layout = MipLayout(width, height)
    scale = 1.0
    while max(layout.size) > max_size and max(layout.width, layout.height) > 1:
        layout = MipLayout(max(1, layout.width // 2), max(1, layout.height // 2))
        scale /= 2.0
    return layout, scale


def decode(pixels: np.ndarray) -> np.ndarray:
    """uint8 sRGB8 + alpha -> float linear RGB + alpha."""
    x = pixels.astype(np.float64) / 255.0
    rgb = x[..., :3]
    x[..., :3] = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    return x


def encode(linear: np.ndarray) -> np.ndarray:
    x = np.clip(linear, 0.0, 1.0)
    rgb = x[..., :3]
    x = x.copy()
    x[..., :3] = np.where(rgb <= 0.0031308, rgb * 12.92, 1.055 * rgb ** (1.0 / 2.4) - 0.055)
    return np.floor(x * 255.0 + 0.5).astype(np.uint8)


def _halve(linear: np.ndarray) -> np.ndarray:
    """A 2 x 2 box average (1 x 2 or 2 x 1 where one side is already 1)."""
    height, width = linear.shape[:2]
    if height > 1:
        linear = 0.5 * (linear[0::2] + linear[1::2]) if height % 2 == 0 else linear
    if width > 1:
        linear = 0.5 * (linear[:, 0::2] + linear[:, 1::2]) if width % 2 == 0 else linear
    return linear


def _resample(linear: np.ndarray, width: int, height: int) -> np.ndarray:
    """Bilinear resampling to width x height (texel centres to texel centres), after halving
    while the image is at least twice the size, so that shrinking averages every texel."""
    while linear.shape[1] >= 2 * width or linear.shape[0] >= 2 * height:
        halved = _halve(linear)
        if halved.shape == linear.shape:
            break
        linear = halved
    source_height, source_width = linear.shape[:2]
    if (source_width, source_height) == (width, height):
        return linear
    ys = np.clip((np.arange(height) + 0.5) * source_height / height - 0.5, 0, source_height - 1)
    xs = np.clip((np.arange(width) + 0.5) * source_width / width - 0.5, 0, source_width - 1)
    y0, x0 = np.floor(ys).astype(int), np.floor(xs).astype(int)
    y1, x1 = np.minimum(y0 + 1, source_height - 1), np.minimum(x0 + 1, source_width - 1)
    fy, fx = (ys - y0)[:, None, None], (xs - x0)[None, :, None]
    top = linear[y0][:, x0] * (1 - fx) + linear[y0][:, x1] * fx
    bottom = linear[y1][:, x0] * (1 - fx) + linear[y1][:, x1] * fx
    return top * (1 - fy) + bottom * fy


def layer(image: Image, layout: MipLayout) -> np.ndarray:
    """(height, width, 4) uint8 layer of one image: its mip chain placed by `layout`."""
    width, height = layout.size
    out = np.zeros((height, width, 4), dtype=np.uint8)
    if image.size == (layout.width, layout.height):
        base = image.pixels
        linear = decode(base)
    else:
        linear = _resample(decode(image.pixels), layout.width, layout.height)
        base = encode(linear)
    out[: layout.height, : layout.width] = base
    for level in range(1, layout.levels):
        linear = _halve(linear)
        x, y, w, h = layout.level(level)
        out[y : y + h, x : x + w] = encode(linear)
    return out


def image_layers(images: list[Image], layout: MipLayout) -> np.ndarray:
    """(layers, height, width, 4) uint8: every image's layer, in order."""
    return np.stack([layer(image, layout) for image in images])
