"""Colour variation (core/variation.py): palettes, jitter, identity alone decides."""

import numpy as np
import pytest

from crowd_cache_addon.core.errors import SpecError
from crowd_cache_addon.core.variation import Palette, colour_transforms

BASES = [(0.8, 0.2, 0.1), (0.5, 0.5, 0.5)]


def test_without_a_palette_every_agent_keeps_the_base_colour():
    m = colour_transforms(BASES, [None, Palette()], seed=3, ids=np.arange(5))
    assert m.shape == (5, 2, 3, 3) and m.dtype == np.float32
    assert np.allclose(m[:, 0], np.diag(BASES[0])) and np.allclose(m[:, 1], np.diag(BASES[1]))


def test_an_agents_colours_depend_on_the_seed_and_its_identity_only():
    palettes = [
        Palette(hue=0.2, saturation=0.5, value=0.3),
        Palette(colours=((1, 0, 0), (0, 1, 0))),
    ]
    everyone = colour_transforms(BASES, palettes, seed=7, ids=np.arange(100))
    chunk = colour_transforms(BASES, palettes, seed=7, ids=np.arange(40, 60)[::-1])
    assert np.array_equal(chunk, everyone[40:60][::-1])  # any subset, any order: the same
    other = colour_transforms(BASES, palettes, seed=8, ids=np.arange(100))
    assert not np.allclose(other, everyone)
    assert len({m.tobytes() for m in everyone[:, 0]}) == 100  # every agent its own


def test_a_colour_list_picks_by_weight_and_replaces_the_base():
    colours = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    palette = Palette(colours=colours, weights=(3.0, 1.0))
    m = colour_transforms(BASES, [palette, None], seed=1, ids=np.arange(20000))
    white = m[:, 0] @ np.ones(3)  # what an agent draws where the image is white
    red = np.all(np.isclose(white, colours[0]), axis=1)
    blue = np.all(np.isclose(white, colours[1]), axis=1)
    assert (red | blue).all() and abs(red.mean() - 0.75) < 0.02


def test_jitter_stays_in_its_ranges():
    grey = (0.5, 0.5, 0.5)
    hue = colour_transforms([grey], [Palette(hue=0.5)], 2, np.arange(500))[:, 0]
    assert np.allclose(hue @ np.ones(3), grey, atol=1e-6)  # grey has no hue to turn
    colour = (0.6, 0.3, 0.1)
    turned = colour_transforms([colour], [Palette(hue=0.25)], 2, np.arange(500))[:, 0] @ np.ones(3)
    assert np.allclose(turned.sum(axis=1), sum(colour), atol=1e-5)  # a turn about the grey axis
    assert turned.std(axis=0).max() > 0.05
    value = colour_transforms([colour], [Palette(value=0.2)], 2, np.arange(500))[:, 0] @ np.ones(3)
    ratio = value[:, 0] / colour[0]
    assert ratio.min() >= 0.8 - 1e-6 and ratio.max() <= 1.2 + 1e-6 and ratio.std() > 0.05
    assert np.allclose(value / value[:, :1], np.array(colour) / colour[0], atol=1e-5)
    faded = colour_transforms([colour], [Palette(saturation=1.0)], 2, np.arange(500))[:, 0]
    spread = (faded @ np.ones(3)).std(axis=1)
    assert spread.min() < 0.02 and spread.max() > 0.3  # from grey to twice as saturated


def test_a_points_colour_replaces_the_pick_of_the_varied_materials():
    given = np.array([[0.1, 0.9, 0.2], [np.nan] * 3])
    palettes = [Palette(colours=((1.0, 0.0, 0.0),)), None]
    m = colour_transforms(BASES, palettes, seed=0, ids=[4, 5], colours=given)
    assert np.allclose(m[0, 0] @ np.ones(3), given[0])
    assert np.allclose(m[1, 0] @ np.ones(3), (1.0, 0.0, 0.0))
    assert np.allclose(m[:, 1], np.diag(BASES[1]))  # a material without a palette keeps its own


@pytest.mark.parametrize(
    "palette, message",
    [
        (Palette(hue=0.6), "hue jitter 0.6 is outside 0..0.5"),
        (Palette(value=-0.1), "value jitter"),
        (Palette(colours=((1, 0, 0),), weights=(1, 2)), "2 weights for 1 palette colours"),
        (Palette(colours=((1, 0, 0),), weights=(0,)), "all zero"),
        (Palette(colours=((1, 0, 0),) * 9), "9 palette colours, at most 8"),
    ],
)
def test_bad_palettes_are_refused(palette, message):
    with pytest.raises(SpecError, match=f"material 'Shirt': .*{message}"):
        palette.check("material 'Shirt'")
