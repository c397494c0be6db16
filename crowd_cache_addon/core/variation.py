"""Colour variation: how each agent's materials differ from the character's, from a seed.

Each material may have a `Palette`: a list of colours with weights, one of which replaces the
material's base colour, and jitter ranges of hue, saturation and value applied after it. Every
agent draws its own numbers from (seed, identity, material) alone (`hashed_uniform`), so an agent
keeps its colours however the crowd is split into farm chunks and whatever other points come and
go; a point's `crowd_colour` attribute replaces the palette's pick, for every material that has a
palette, even one that is otherwise empty (docs/points.md).

What the draw programs get per (agent, material) is one 3x3 matrix in linear RGB, applied to the
material's image colour (white without an image): value times saturation times hue about the grey
axis times diag(base colour). All three are linear, so the whole variation is one matrix, and
materials without a palette keep diag(base colour) for every agent (docs/rendering.md,
"Materials").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import SpecError
from .locomotion import hashed_uniform

MAX_PALETTE_COLOURS = 8
# Streams of hashed_uniform, per material (stream = STREAMS * material + one of these).
_PICK, _HUE, _SATURATION, _VALUE = range(4)
STREAMS = 8


@dataclass(frozen=True)
class Palette:
    """How one material's colour varies between agents."""

    colours: tuple[tuple[float, float, float], ...] = ()  # linear RGB; empty: the material's own
    weights: tuple[float, ...] = ()  # one per colour (empty: equal)
    hue: float = 0.0  # up to this many turns either way (0 to 0.5)
    saturation: float = 0.0  # saturation times 1 +- this (0 to 1)
    value: float = 0.0  # brightness times 1 +- this (0 to 1)

    @property
    def varies(self) -> bool:
        return bool(self.colours) or self.hue > 0 or self.saturation > 0 or self.value > 0

    def check(self, what: str) -> Palette:
        """Refuse what cannot be drawn, one line naming `what` (the material)."""
        if len(self.colours) > MAX_PALETTE_COLOURS:
            raise SpecError(
                f"{what}: {len(self.colours)} palette colours, at most {MAX_PALETTE_COLOURS}"
            )
        if self.weights and len(self.weights) != len(self.colours):
            raise SpecError(
                f"{what}: {len(self.weights)} weights for {len(self.colours)} palette colours"
            )
        weights = np.asarray(self.weights, dtype=np.float64)
        if self.weights and (not np.isfinite(weights).all() or (weights < 0).any()):
            raise SpecError(f"{what}: palette weights must be finite and not negative")
        if self.weights and self.colours and not weights.sum() > 0:
            raise SpecError(f"{what}: palette weights are all zero")
        for name, value, most in (
            ("hue", self.hue, 0.5),
            ("saturation", self.saturation, 1.0),
            ("value", self.value, 1.0),
        ):
            if not (math.isfinite(value) and 0.0 <= value <= most):
                raise SpecError(f"{what}: {name} jitter {value} is outside 0..{most:g}")
        colours = np.asarray(self.colours, dtype=np.float64).reshape(-1, 3)
        if not np.isfinite(colours).all() or (colours < 0).any():
            raise SpecError(f"{what}: palette colours must be finite and not negative")
        return self


def _hue_rotation(turns: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations about the grey axis (1, 1, 1) by `turns` of a full turn."""
    angle = 2.0 * np.pi * np.asarray(turns, dtype=np.float64)
    c, s = np.cos(angle)[:, None, None], np.sin(angle)[:, None, None]
    axis = np.full(3, 1.0 / math.sqrt(3.0))
    outer = np.outer(axis, axis)
    cross = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return c * np.eye(3) + s * cross + (1.0 - c) * outer


def _saturation(scale: np.ndarray) -> np.ndarray:
    """(N, 3, 3): the distance from grey (the mean of the channels) times `scale`."""
    grey = np.full((3, 3), 1.0 / 3.0)
    s = np.asarray(scale, dtype=np.float64)[:, None, None]
    return s * np.eye(3) + (1.0 - s) * grey


def colour_transforms(bases, palettes, seed: int, ids, colours=None) -> np.ndarray:
    """(N, M, 3, 3) float32 matrix per agent and material: bases (M, 3) linear base colours,
    palettes (M,) Palette or None, ids (N,) agent identities, colours (N, 3) linear colours that
    replace the palette's pick of every material that has a palette (NaN rows: no colour), or
    None."""
    bases = np.asarray(bases, dtype=np.float64).reshape(-1, 3)
    ids = np.asarray(ids, dtype=np.int64)
    n, m = len(ids), len(bases)
    out = np.empty((n, m, 3, 3))
    given = None
    if colours is not None:
        colours = np.asarray(colours, dtype=np.float64).reshape(n, 3)
        given = np.isfinite(colours).all(axis=1)
    for material, (base, palette) in enumerate(zip(bases, palettes)):  # a loop over materials
        if palette is None or not (palette.varies or given is not None):
            out[:, material] = np.diag(base)
            continue
        stream = STREAMS * material
        chosen = np.tile(base, (n, 1))
        if palette.colours:
            weights = np.asarray(palette.weights or [1.0] * len(palette.colours), np.float64)
            cumulative = np.cumsum(weights / weights.sum())
            pick = np.searchsorted(cumulative, hashed_uniform(seed, ids, stream + _PICK), "right")
            chosen = np.asarray(palette.colours, np.float64)[np.minimum(pick, len(weights) - 1)]
        if given is not None:
            chosen = np.where(given[:, None], colours, chosen)
        jitter = np.eye(3)[None].repeat(n, axis=0)
        if palette.hue > 0:
            turns = (2.0 * hashed_uniform(seed, ids, stream + _HUE) - 1.0) * palette.hue
            jitter = _hue_rotation(turns)
        if palette.saturation > 0:
            scale = 1.0 + (2.0 * hashed_uniform(seed, ids, stream + _SATURATION) - 1.0) * (
                palette.saturation
            )
            jitter = _saturation(scale) @ jitter
        if palette.value > 0:
            value = 1.0 + (2.0 * hashed_uniform(seed, ids, stream + _VALUE) - 1.0) * palette.value
            jitter = jitter * value[:, None, None]
        out[:, material] = jitter * chosen[:, None, :]  # jitter @ diag(chosen)
    return out.astype(np.float32)
