"""The limits that no GPU decides: frame numbers, rates and speeds, and the sizes of a run and of
a simulate spec. Each comes from the number that decides it; what a GPU can hold (agents, cache
slots, keyframes and actions against the texture sizes it reports, the picture) is in
render/limits.py. docs/limits.md lists both. Every refusal is a SpecError quoting both numbers.
"""

from __future__ import annotations

import math

from .errors import SpecError
from .texture import DEFAULT_MAX_LAYERS, DEFAULT_MAX_SIZE

# Blender's own frame range (MINAFRAME..MAXFRAME): a frame no Blender scene can show is a typo.
FRAME_RANGE = (-1_048_574, 1_048_574)
# Frames per second: time = frame / fps stays finite and exact to a microsecond over FRAME_RANGE.
FPS_RANGE = (1e-3, 1e6)
# The levels of detail's error bound in pixels (--lod-error, the crowd's LOD Error): below a
# tenth of a pixel every agent draws its full mesh anyway, above 16 whole limbs may go.
LOD_ERROR_RANGE = (0.1, 16.0)
# Keyframes per second: above one texture row per second not even a one-second action fits.
MAX_RATE = float(DEFAULT_MAX_SIZE)
MAX_SPEED = 1000.0  # playback speed multipliers
# A whole number in a spec or option: at most a 64-bit integer's 19 digits (Python refuses to
# read more than 4,300, and a crowd has no use for more than these).
MAX_DIGITS = 19
MAX_SEED = 2**64 - 1
# An animation library fits one texture: keyframes per action along its width, actions in layers.
MAX_KEYFRAMES = DEFAULT_MAX_SIZE
MAX_ACTIONS = DEFAULT_MAX_LAYERS
MAX_KEYS = MAX_KEYFRAMES * MAX_ACTIONS  # cache slots beyond every key a library can hold are idle
# A timeline planned up front (OPT, simulate) holds every frame's states and plan at once: at most
# MAX_PLANNED_FRAMES frames (about 3 KB each: 335 MB and 18 s for a simulate of one agent on a
# shared 2-core machine; 69 minutes of a shot at 24 fps) and MAX_AGENT_FRAMES agent states
# (24 bytes each: 400 MiB).
MAX_PLANNED_FRAMES = 100_000
MAX_AGENT_FRAMES = 2**24
# (frame, cached key) entries one simulate run reports (its "resident" lists): about 50 MB of JSON.
MAX_KEY_FRAMES = 2**22
MAX_SPEC_BYTES = 16 * 2**20  # a simulate spec's text


def check_whole(field: str, value, low: int, high: int) -> int:
    """A whole number in low..high, else SpecError naming `field` and the bounds."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{field}: must be a whole number, got {value!r}")
    if isinstance(value, float) and not (math.isfinite(value) and value == int(value)):
        raise SpecError(f"{field}: must be a whole number, got {value}")
    if not low <= value <= high:
        raise SpecError(f"{field}: {show(value)} is outside {low}..{high}")
    return int(value)


def check_number(field: str, value, low: float, high: float) -> float:
    """A finite number in low..high (inclusive), else SpecError naming `field` and the bounds."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{field}: must be a number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:  # an integer beyond any float
        number = math.inf
    if not math.isfinite(number):
        raise SpecError(f"{field}: must be a finite number, got {show(value)}")
    if not low <= number <= high:
        raise SpecError(f"{field}: {show(value)} is outside {show(low)}..{show(high)}")
    return number


def check_frames(option: str, start: int, end: int) -> int:
    """An inclusive frame range inside FRAME_RANGE; returns the number of frames."""
    low, high = FRAME_RANGE
    for value in (start, end):
        check_whole(option, value, low, high)
    if start > end:
        raise SpecError(f"{option}: start {start} is after end {end}")
    return end - start + 1


def check_agent_frames(field: str, agents: int, frames: int):
    """A whole timeline planned up front: at most MAX_PLANNED_FRAMES frames and MAX_AGENT_FRAMES
    agent states."""
    if frames > MAX_PLANNED_FRAMES:
        raise SpecError(
            f"{field}: {frames} frames planned at once, over the limit of {MAX_PLANNED_FRAMES}; "
            "plan fewer frames"
        )
    if agents * frames > MAX_AGENT_FRAMES:
        raise SpecError(
            f"{field}: {agents} agents x {frames} frames = {agents * frames} agent states "
            f"planned at once, over the limit of {MAX_AGENT_FRAMES}; plan fewer frames"
        )


def show(value) -> str:
    """A number for a message: whole numbers in full, short even when huge."""
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e16:
        value = int(value)
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return text if len(text) <= 24 else f"{text[:10]}...({len(text)} digits)"
