"""The image layers (core/images.py): power-of-two size, the mip chain beside level 0."""

import numpy as np
import pytest

from crowd_cache_addon.core.character import Image
from crowd_cache_addon.core.images import MipLayout, decode, encode, image_layers, layout_for


def _image(width, height, seed=0):
    rng = np.random.default_rng(seed)
    return Image("i", rng.integers(0, 256, size=(height, width, 4), dtype=np.uint8))


@pytest.mark.parametrize("width, height", [(8, 8), (16, 4), (4, 16), (1, 1), (2, 1)])
def test_levels_tile_the_layer_without_overlap(width, height):
    layout = MipLayout(width, height)
    assert layout.levels == max(width, height).bit_length()
    taken = np.zeros(layout.size[::-1], dtype=int)
    for level in range(layout.levels):
        x, y, w, h = layout.level(level)
        assert (w, h) == (max(1, width >> level), max(1, height >> level))
        taken[y : y + h, x : x + w] += 1
    assert taken.max() == 1 and taken.sum() == sum(
        max(1, width >> k) * max(1, height >> k) for k in range(layout.levels)
    )


def test_level_zero_is_the_image_and_each_level_averages_the_one_before_in_linear_light():
    image = _image(8, 4)
    layout, scale = layout_for([image], 1 << 14)
    assert (layout.width, layout.height, scale) == (8, 4, 1.0)
    (layer,) = image_layers([image], layout)
    assert np.array_equal(layer[:4, :8], image.pixels)
    x, y, w, h = layout.level(1)
    expected = encode(decode(image.pixels).reshape(2, 2, 4, 2, 4).mean(axis=(1, 3)))
    assert np.array_equal(layer[y : y + h, x : x + w], expected)
    x, y, w, h = layout.level(layout.levels - 1)
    assert (w, h) == (1, 1)
    mean = encode(decode(image.pixels).mean(axis=(0, 1)))
    assert np.abs(layer[y, x].astype(int) - mean.astype(int)).max() <= 1


def test_other_sizes_are_resampled_to_one_power_of_two_and_a_limit_halves_it():
    small, wide = _image(3, 5), _image(20, 2)
    layout, scale = layout_for([small, wide], 1 << 14)
    assert (layout.width, layout.height, scale) == (32, 8, 1.0)
    layers = image_layers([small, wide], layout)
    assert layers.shape == (2, layout.size[1], layout.size[0], 4)
    flat = Image("flat", np.full((5, 3, 4), 77, dtype=np.uint8))
    assert (image_layers([flat], layout)[0, :8, :32] == 77).all()  # resampling keeps a flat one
    limited, scale = layout_for([_image(64, 64)], 60)  # 64 + 32 wide is over 60
    assert max(limited.size) <= 60 and scale == 0.5 and limited.width == 32
