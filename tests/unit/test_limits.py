"""Every limit, from the numbers that decide it (core/limits.py, render/limits.py, docs/limits.md):
each refusal quotes both numbers, and the agent limit is the per-instance records' cap."""

import numpy as np
import pytest

from crowd_cache_addon.core import limits
from crowd_cache_addon.core.animation import Action, ActionTable
from crowd_cache_addon.core.character import AnimationLibrary
from crowd_cache_addon.core.errors import LimitError, SpecError
from crowd_cache_addon.render import interface
from crowd_cache_addon.render import limits as gpu_limits


def test_the_agent_limit_is_the_records_cap_on_every_gpu():
    # Per-instance records travel in uniform blocks, one draw per block: no texture holds them,
    # so no GPU's texture size changes the limit.
    for size in (1024, 16384, 32768, None):
        assert interface.agent_limit(size) == interface.MAX_AGENTS


def test_one_agent_over_the_limit_is_refused_with_both_numbers():
    most = interface.agent_limit(16384)
    assert gpu_limits.check_agents(most, 16384) == most
    with pytest.raises(LimitError) as error:
        gpu_limits.check_agents(most + 1, 16384, "--agents")
    message = str(error.value)
    assert message.startswith("--agents: ") and str(most + 1) in message and str(most) in message
    assert "192 MiB" in message  # what the records of that many agents would take


@pytest.mark.parametrize(
    "call, numbers",
    [
        (lambda: gpu_limits.check_picture(16385, 10, 16384), ["16385x10", "16384"]),
        (lambda: gpu_limits.check_texture(1024, 16385, 0, 16384), ["1024x16385", "16384"]),
        (lambda: gpu_limits.check_texture(4, 4, 3000, 16384, 2048), ["3000 layers", "2048"]),
        (lambda: gpu_limits.check_texture(0, 4, 0, 16384), ["0x4", "1 to 16384"]),
        (lambda: gpu_limits.check_cache(1, 2**16 + 1, 16384), [str(2**16 + 1), str(2**16)]),
        (lambda: gpu_limits.check_cache(2364, 200000, 16384), ["200000 slots", "16384"]),
    ],
)
def test_gpu_limits_quote_both_numbers(call, numbers):
    with pytest.raises(LimitError) as error:
        call()
    assert all(n in str(error.value) for n in numbers), str(error.value)


def test_a_library_is_checked_against_width_and_layers():
    table = ActionTable([Action("a", 300, 8.0)])
    library = AnimationLibrary(table, ["b0"], [np.zeros((300, 1, 3, 4), np.float32)])
    assert gpu_limits.check_library(library, 16384, 2048).width == 300
    with pytest.raises(LimitError, match="300 keyframes.*256"):
        gpu_limits.check_library(library, 256, 2048)


@pytest.mark.parametrize(
    "call, words",
    [
        (lambda: limits.check_frames("--frames", 1, 2_000_000), ["2000000", "1048574"]),
        (lambda: limits.check_frames("--frames", -2_000_000, 1), ["-2000000", "-1048574"]),
        (lambda: limits.check_frames("--frames", 5, 2), ["start 5 is after end 2"]),
        (lambda: limits.check_number("--fps", 1e-320, *limits.FPS_RANGE), ["--fps", "0.001"]),
        (lambda: limits.check_number("--fps", float("nan"), 0, 1), ["finite"]),
        (lambda: limits.check_number("x", 10**400, 0, 1), ["finite", "digits"]),
        (
            lambda: limits.check_whole("--seed", -1, 0, limits.MAX_SEED),
            ["-1", str(limits.MAX_SEED)],
        ),
        (lambda: limits.check_whole("n", 2.5, 0, 9), ["whole number"]),
        (lambda: limits.check_whole("n", True, 0, 9), ["whole number"]),
        (lambda: limits.check_whole("n", "3", 0, 9), ["whole number"]),
        (
            lambda: limits.check_agent_frames("--frames", 10**5, 1000),
            ["100000000", str(limits.MAX_AGENT_FRAMES)],
        ),
    ],
)
def test_limits_no_gpu_decides_name_the_field_and_both_numbers(call, words):
    with pytest.raises(SpecError) as error:
        call()
    message = str(error.value)
    assert "\n" not in message and len(message) < 200 and all(w in message for w in words), message


def test_what_no_gpu_decides_comes_from_what_does():
    from crowd_cache_addon.core.texture import DEFAULT_MAX_LAYERS, DEFAULT_MAX_SIZE

    assert limits.MAX_KEYFRAMES == DEFAULT_MAX_SIZE and limits.MAX_ACTIONS == DEFAULT_MAX_LAYERS
    assert limits.MAX_KEYS == DEFAULT_MAX_SIZE * DEFAULT_MAX_LAYERS
    assert limits.MAX_RATE == DEFAULT_MAX_SIZE
    # Blender's own frame range, and an fps that keeps frame / fps finite over it.
    low, high = limits.FRAME_RANGE
    assert (low, high) == (-1048574, 1048574) and high / limits.FPS_RANGE[0] < 1e10


def test_images_over_the_texture_size_are_drawn_smaller_with_both_sizes_quoted():
    from crowd_cache_addon.core.character import Image

    big = Image("skin", np.zeros((1024, 1000, 4), np.uint8))  # 1,024 x 1,024 as a power of two
    small = Image("eyes", np.zeros((64, 64, 4), np.uint8))
    layout, warning = gpu_limits.check_images([big, small], max_size=4096)
    assert (layout.width, layout.height) == (1024, 1024) and warning is None
    layout, warning = gpu_limits.check_images([big, small], max_size=1024)
    assert max(layout.size) <= 1024 and (layout.width, layout.height) == (512, 512)
    assert "'skin'" in warning and "1024x1024" in warning and "1024" in warning
    assert "512x512" in warning
    assert gpu_limits.check_images([], max_size=1024) == (None, None)
    with pytest.raises(LimitError, match=r"3 images .* 2\b"):
        gpu_limits.check_images([big, small, small], max_size=4096, max_layers=2)
