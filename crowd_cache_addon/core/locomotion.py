"""Locomotion: where each agent is, where it faces, what it plays and how fast, at a scene frame.

The result is always a core.crowd.Crowd for that frame (placements, actions, and an offset and a
playback speed such that offset + speed * seconds is the agent's time in its action at that
frame); the planner and the renderer see nothing else. Two kinds (docs/points.md, "Walking"):

- **Walkers** (scattered agents): each walks along its heading at its action's travel speed times
  its playback speed. Everything is in closed form of the time: position = start + velocity * t,
  then kept inside the area by wrapping round or by turning back (a reflection), and the phase is
  offset + speed * t as for agents that stand.
- **Followers** (agents on points): each point's motion gives its agent's heading (its velocity,
  smoothed over a few frames; a point standing still keeps its last heading), its action (speed
  ranges, or an attribute that forces it) and its playback rate (speed / the action's stride
  speed). A rate that changes every frame makes the phase an integral, computed here by one fixed
  sequence of per-frame steps from the scene's start frame: the state at frame F depends only on
  the points at frames start..F + SMOOTHING + 1, so a farm chunk starting at frame 500 gets the same
  phases, bit for bit, as a pass from the start (it evaluates the points at every earlier frame
  once; checkpoints make later frames, and frames a little earlier, cheap).

Numpy only, vectorised over agents; the one Python loop is over frames of the integral.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .crowd import Crowd, placement
from .errors import SpecError

BOUNDARIES = ("WRAP", "TURN", "FREE")
SMOOTHING = 3  # frames either side over which a follower's velocity is averaged for its heading
STILL = 0.05  # m/s: slower than this, a follower keeps its heading
CHECKPOINT_EVERY = 8  # frames between the follower states kept for going back
POSITIONS_KEPT = 64  # frames of evaluated points kept (the integral's window and rewinds)


# --- walkers: scattered agents, closed form ----------------------------------------------------


def walking(base: Crowd, speeds, directions, seconds: float, bounds=None, boundary="WRAP"):
    """The scattered crowd `base` (its placements at time 0) at `seconds`: agents playing an
    action that travels (speeds[action] > 0, m/s at playback speed 1, along directions[action] in
    character space) walk along their heading; bounds ((x0, y0), (x1, y1)) keep them inside by
    WRAP (out one side, in at the other) or TURN (back at the edge); FREE lets them go."""
    if boundary not in BOUNDARIES:
        raise SpecError(f"boundary: unknown '{boundary}', choose one of {', '.join(BOUNDARIES)}")
    speeds = np.asarray(speeds, dtype=np.float64)
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 2)
    if not (speeds[base.action] > 0).any():
        return base
    t = np.asarray(base.transforms, dtype=np.float64)
    local = np.zeros((len(base), 3))
    local[:, :2] = directions[base.action] * (speeds[base.action] * base.speed)[:, None]
    velocity = np.einsum("nij,nj->ni", t[:, :, :3], local)[:, :2]  # heading and scale included
    xy = t[:, :2, 3] + velocity * float(seconds)
    if bounds is not None and boundary != "FREE":
        lo, hi = (np.asarray(b, dtype=np.float64) for b in bounds)
        size = np.maximum(hi - lo, 1e-9)
        if boundary == "WRAP":
            xy = lo + np.mod(xy - lo, size)
        else:
            u = np.mod(xy - lo, 2.0 * size)
            back = u > size
            xy = lo + np.where(back, 2.0 * size - u, u)
            turned = np.where(back, -velocity, velocity)
            turn = np.arctan2(turned[:, 1], turned[:, 0]) - np.arctan2(
                velocity[:, 1], velocity[:, 0]
            )
            c, s = np.cos(turn), np.sin(turn)
            rz = np.zeros((len(base), 3, 3))
            rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
            t[:, :, :3] = np.einsum("nij,njk->nik", rz, t[:, :, :3])
    t[:, :2, 3] = xy
    return Crowd(base.action, base.offset, base.speed, t.astype(np.float32))


def area_bounds(count: int, spacing: float) -> tuple:
    """The square a scatter grid of `count` agents at `spacing` covers (one cell per agent)."""
    side = max(1, int(np.ceil(np.sqrt(max(count, 1)))))
    half = side * spacing / 2.0
    return (-half, -half), (half, half)


# --- followers: agents on points ---------------------------------------------------------------


@dataclass
class Points:
    """A point object evaluated at one frame; every field has one row per point (None: absent)."""

    ids: np.ndarray  # (N,) int64 identity (the `id` attribute, else the index)
    positions: np.ndarray  # (N, 3) world
    velocity: np.ndarray | None = None  # (N, 3) world metres per second (`velocity`)
    action: np.ndarray | None = None  # (N,) forced action index
    offset: np.ndarray | None = None  # (N,) seconds into its action at the start
    speed: np.ndarray | None = None  # (N,) playback speed where the speed is not matched
    scale: np.ndarray | None = None  # (N,) uniform scale
    yaw: np.ndarray | None = None  # (N,) heading before the point first moves (radians about Z)
    colours: np.ndarray | None = None  # (N, 3) linear agent colour (`crowd_colour`)

    def __post_init__(self):
        self.ids = np.asarray(self.ids, dtype=np.int64)
        self.positions = np.asarray(self.positions, dtype=np.float64).reshape(-1, 3)
        if len(np.unique(self.ids)) != len(self.ids):
            raise SpecError(f"points: {len(self.ids) - len(np.unique(self.ids))} repeated ids")
        self.order = np.argsort(self.ids, kind="stable")
        self.sorted_ids = self.ids[self.order]

    def __len__(self) -> int:
        return len(self.ids)

    def rows(self, ids) -> tuple[np.ndarray, np.ndarray]:
        """(row of each id in these points, whether it is there)."""
        ids = np.asarray(ids, dtype=np.int64)
        at = np.minimum(np.searchsorted(self.sorted_ids, ids), max(len(self.ids) - 1, 0))
        found = (self.sorted_ids[at] == ids) if len(self.ids) else np.zeros(len(ids), bool)
        return self.order[at] if len(self.ids) else at, found

    def take(self, field: str, ids, fallback) -> tuple[np.ndarray, np.ndarray]:
        """(rows of `field` for `ids`, `fallback` rows where an id is not there; whether it is)."""
        rows, found = self.rows(ids)
        values = getattr(self, field)
        if not len(self.ids):
            return np.asarray(fallback), found
        return np.where(found[:, None], values[rows], fallback), found


@dataclass(frozen=True)
class FollowSettings:
    fps: float = 24.0
    start_frame: int = 1  # the integral starts here; before it agents hold their first phase
    seed: int = 0
    weights: tuple | None = None  # per action: the share of agents given it at random
    offset_randomness: float = 1.0
    speed_range: tuple = (1.0, 1.0)  # random playback speeds where a point has no crowd_speed
    speed_ranges: tuple = ()  # per action: (min, max) m/s that selects it, or None
    match_speed: bool = True  # travelling actions play at speed / stride speed


@dataclass
class _State:
    """Followers at one integer frame, rows in increasing id order."""

    ids: np.ndarray
    cycles: np.ndarray  # float64 cycles played since the start (phase = fraction)
    yaw: np.ndarray  # float64 heading
    action: np.ndarray  # int32
    rate: np.ndarray  # float64 cycles per second over the step that led here


def hashed_uniform(seed: int, ids, stream: int) -> np.ndarray:
    """Uniform [0, 1) numbers from (seed, id, stream) alone (splitmix64): an agent keeps its
    random values whatever other points come and go."""
    with np.errstate(over="ignore"):
        z = (
            np.asarray(ids, dtype=np.int64).astype(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
            + np.uint64(seed * 0x632BE59BD9B4E019 % 2**64)
            + np.uint64(stream * 0xD1B54A32D192ED03 % 2**64)
        )
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(11)).astype(np.float64) / float(2**53)


def seeded(table, ids, settings: FollowSettings):
    """(action, offset, playback speed, yaw) of point identities `ids`, drawn from the seed: the
    values of a point that has no attribute for them."""
    ids = np.asarray(ids, dtype=np.int64)
    weights = np.ones(len(table)) if settings.weights is None else settings.weights
    weights = np.asarray(weights, dtype=np.float64)
    if len(weights) != len(table) or np.any(weights < 0) or not weights.sum() > 0:
        raise SpecError("action weights: need one non-negative weight per action, not all zero")
    seed = int(settings.seed)
    cumulative = np.cumsum(weights / weights.sum())
    action = np.searchsorted(cumulative, hashed_uniform(seed, ids, 0), side="right")
    action = np.minimum(action, len(table) - 1).astype(np.int32)
    durations = np.array([a.duration for a in table.actions], dtype=np.float64)
    offset = hashed_uniform(seed, ids, 1) * durations[action] * settings.offset_randomness
    lo, hi = settings.speed_range
    speed = lo + (hi - lo) * hashed_uniform(seed, ids, 2)
    yaw = (2.0 * hashed_uniform(seed, ids, 3) - 1.0) * np.pi
    return action, offset, speed, yaw


class Followers:
    """Agents on the points that track(frame) returns (a Points for an integer frame)."""

    def __init__(self, table, speeds, directions, track, settings: FollowSettings):
        self.table, self.track, self.settings = table, track, settings
        self.speeds = np.asarray(speeds, dtype=np.float64)
        self.directions = np.asarray(directions, dtype=np.float64).reshape(-1, 2)
        self.durations = np.array([a.duration for a in table.actions], dtype=np.float64)
        travelling = self.speeds > 0
        forward = self.directions[travelling].mean(axis=0) if travelling.any() else (0.0, -1.0)
        forward = np.asarray(forward) / max(np.hypot(*forward), 1e-12)
        # Heading reference per action: its own travel, else the character's forward.
        self.facing = np.where(travelling[:, None], self.directions, forward)
        self.stride = self.speeds * self.durations  # metres per cycle
        ranges = list(settings.speed_ranges) + [None] * (len(table) - len(settings.speed_ranges))
        self.ranged = [(a, r[0], r[1]) for a, r in enumerate(ranges[: len(table)]) if r is not None]
        seeded(table, [], settings)  # refuses bad weights before any frame is read
        self._points = OrderedDict()
        self._velocity = OrderedDict()
        self._states: dict[int, _State] = {}
        self._last: tuple = (None, None)
        self.evaluations = 0  # how many frames track() was asked for (the integral's cost)

    # -- inputs, cached --------------------------------------------------------------------------

    def points(self, frame: int) -> Points:
        frame = int(frame)
        if frame in self._points:
            self._points.move_to_end(frame)
            return self._points[frame]
        points = self.track(frame)
        self.evaluations += 1
        self._points[frame] = points
        while len(self._points) > POSITIONS_KEPT:
            self._points.popitem(last=False)
        return points

    def velocity(self, frame: int) -> np.ndarray:
        """(N, 2) horizontal world velocity of the points at `frame` (m/s)."""
        if frame in self._velocity:
            return self._velocity[frame]
        here = self.points(frame)
        if here.velocity is not None:
            v = np.asarray(here.velocity, dtype=np.float64)[:, :2]
        else:  # central difference by identity; one-sided where a neighbour frame lacks the point
            dt = 1.0 / self.settings.fps
            prev, next_ = self.points(frame - 1), self.points(frame + 1)
            before, fp = prev.take("positions", here.ids, here.positions)
            after, fn = next_.take("positions", here.ids, here.positions)
            before, after = before[:, :2], after[:, :2]
            span = (fp.astype(np.float64) + fn) * dt
            v = (after - before) / np.where(span > 0, span, 1.0)[:, None]
        self._velocity[frame] = v
        while len(self._velocity) > POSITIONS_KEPT:
            self._velocity.popitem(last=False)
        return v

    def smoothed(self, frame: int, ids) -> np.ndarray:
        """(N, 2) velocity of the points `ids` averaged over frame +- SMOOTHING (triangle)."""
        total = np.zeros((len(ids), 2))
        weight = np.zeros(len(ids))
        for j in range(-SMOOTHING, SMOOTHING + 1):
            w = SMOOTHING + 1 - abs(j)
            there = self.points(frame + j)
            rows, found = there.rows(ids)
            v = self.velocity(frame + j)
            total += np.where(found[:, None], v[rows] if len(v) else 0.0, 0.0) * w
            weight += found * w
        return total / np.maximum(weight, 1e-12)[:, None]

    # -- what each agent plays --------------------------------------------------------------------

    def defaults(self, ids):
        return seeded(self.table, ids, self.settings)

    def _attribute(self, points: Points, name: str, rows, default):
        values = getattr(points, name)
        return default if values is None else np.asarray(values)[rows]

    def _choose(self, frame: int, ids, previous_yaw=None):
        """(action, yaw) of agents `ids` at `frame`; previous_yaw (NaN where unknown) is the
        heading kept by an agent that stands still."""
        points = self.points(frame)
        rows, _ = points.rows(ids)
        action, _, _, yaw = self.defaults(ids)
        start_yaw = self._attribute(points, "yaw", rows, yaw).astype(np.float64)
        velocity = self.smoothed(frame, ids)
        speed = np.hypot(velocity[:, 0], velocity[:, 1])
        chosen = action.astype(np.int64)
        unset = np.ones(len(ids), bool)
        for a, lo, hi in self.ranged:  # the first range that holds the speed wins
            hit = unset & (speed >= lo) & (speed < hi)
            chosen[hit], unset = a, unset & ~hit
        if points.action is not None:
            chosen = np.mod(np.asarray(points.action)[rows].astype(np.int64), len(self.table))
        held = start_yaw
        if previous_yaw is not None:
            held = np.where(np.isfinite(previous_yaw), previous_yaw, start_yaw)
        facing = self.facing[chosen]
        towards = np.arctan2(velocity[:, 1], velocity[:, 0]) - np.arctan2(
            facing[:, 1], facing[:, 0]
        )
        return chosen.astype(np.int32), np.where(speed > STILL, towards, held)

    def _own(self, frame: int, ids) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(offset, playback speed, scale) of agents `ids` at `frame`: attributes, else seeded."""
        points = self.points(frame)
        rows, _ = points.rows(ids)
        _, offset, speed, _ = self.defaults(ids)
        offset = self._attribute(points, "offset", rows, offset).astype(np.float64)
        speed = self._attribute(points, "speed", rows, speed).astype(np.float64)
        scale = self._attribute(points, "scale", rows, np.ones(len(ids))).astype(np.float64)
        return offset, speed, scale

    def _initial(self, frame: int, ids, previous_yaw=None) -> _State:
        action, yaw = self._choose(frame, ids, previous_yaw)
        offset, speed, _ = self._own(frame, ids)
        duration = self.durations[action]
        return _State(ids, offset / duration, yaw, action, speed / duration)

    def _step(self, state: _State, frame: int) -> _State:
        """The state at frame + 1 from the state at `frame` (whose ids are the points there)."""
        fps = self.settings.fps
        here, there = self.points(frame), self.points(frame + 1)
        _, own_speed, scale = self._own(frame, state.ids)
        a = state.action
        rate = own_speed / self.durations[a]  # cycles per second at the agent's own speed
        if self.settings.match_speed:  # cycles per metre actually walked over this frame
            now, _ = here.take("positions", state.ids, np.zeros((len(state.ids), 3)))
            after, _ = there.take("positions", state.ids, now)
            step = after[:, :2] - now[:, :2]
            matched = self.stride[a] > 0
            per_metre = 1.0 / np.where(matched, self.stride[a] * scale, 1.0)
            rate = np.where(matched, np.hypot(step[:, 0], step[:, 1]) * fps * per_metre, rate)
        cycles = state.cycles + rate / fps
        ids = there.sorted_ids
        if len(state.ids):
            slot = np.minimum(np.searchsorted(state.ids, ids), len(state.ids) - 1)
            known = state.ids[slot] == ids
        else:
            slot, known = np.zeros(len(ids), np.int64), np.zeros(len(ids), bool)
        previous_yaw = np.where(known, state.yaw[slot] if len(state.ids) else 0.0, np.nan)
        new = self._initial(frame + 1, ids, previous_yaw)  # action and heading at frame + 1
        if len(state.ids):  # agents already walking keep their phase; new points start afresh
            new.cycles = np.where(known, cycles[slot], new.cycles)
            new.rate = np.where(known, rate[slot], new.rate)
            self._hold_switch(new, state.action[slot], state.cycles[slot], known, there)
        return new

    def _hold_switch(self, new: _State, current, before, known, points: Points):
        """Between two travelling actions (walk to run) the same phase is not the same pose, so a
        switch waits for the next half cycle, where a foot lands (cycles start on a landing, the
        demo's both on the left foot): there the two poses agree. Switches to or from an action
        in place, and actions forced by an attribute, happen at once."""
        wanted = new.action
        travel = self.stride > 0
        crossed = np.floor(2.0 * new.cycles) > np.floor(2.0 * before)
        wait = known & travel[current] & travel[wanted] & (wanted != current) & ~crossed
        if points.action is not None or not wait.any():
            return
        angle = np.arctan2(self.facing[:, 1], self.facing[:, 0])
        new.yaw = np.where(wait, new.yaw + angle[wanted] - angle[current], new.yaw)
        new.action = np.where(wait, current, wanted).astype(np.int32)

    def state(self, frame: int) -> _State:
        """The followers at integer `frame` (the same whichever frames were asked for before)."""
        frame, start = int(frame), int(self.settings.start_frame)
        if frame <= start:
            return self._initial(frame, self.points(frame).sorted_ids)
        if frame in self._states:
            return self._states[frame]
        at, state = start, None
        for f in self._states:
            if at < f <= frame:
                at, state = f, self._states[f]
        last_frame, last_state = self._last
        if last_state is not None and at <= last_frame <= frame:
            at, state = last_frame, last_state
        if state is None:
            state = self._initial(start, self.points(start).sorted_ids)
        for f in range(at, frame):
            state = self._step(state, f)
            if (f + 1 - start) % CHECKPOINT_EVERY == 0:
                self._states[f + 1] = state
        self._last = (frame, state)
        return state

    def at(self, frame: float, seconds: float | None = None) -> Crowd:
        """The crowd at scene `frame`; `seconds` is the scene time the caller plans with
        (default frame / fps). Subframes move the phase and the position on between frames."""
        whole = int(np.floor(frame))
        fraction = float(frame) - whole
        state = self.state(whole)
        points = self.points(whole)
        rows, _ = points.rows(state.ids)
        positions = points.positions[rows]
        cycles = state.cycles
        if fraction > 0:
            ahead = self.state(whole + 1)
            slot = np.minimum(np.searchsorted(ahead.ids, state.ids), max(len(ahead.ids) - 1, 0))
            found = (ahead.ids[slot] == state.ids) if len(ahead.ids) else np.zeros(len(rows), bool)
            ahead_positions, _ = self.points(whole + 1).take("positions", state.ids, positions)
            positions = np.where(
                found[:, None], positions + fraction * (ahead_positions - positions), positions
            )
            later = ahead.cycles[slot] if len(ahead.ids) else cycles
            cycles = np.where(found, cycles + fraction * (later - cycles), cycles)
        _, _, scale = self._own(whole, state.ids)
        seconds = float(frame) / self.settings.fps if seconds is None else float(seconds)
        duration = self.durations[state.action]
        speed = state.rate * duration  # seconds of action per second (look-ahead extrapolates)
        offset = cycles * duration - speed * seconds
        colours = None if points.colours is None else points.colours[rows]
        return Crowd(
            state.action, offset, speed, placement(positions, state.yaw, scale), state.ids, colours
        )


# --- made-up point tracks: the demo's street and the bench ----------------------------------------


def street(agents: int, low: float, high: float, radius=12.0, lanes=4, fps=24.0, seed=0):
    """track(frame) of `agents` points walking round a circular street in `lanes` lanes, each at
    a speed drifting between `low` and `high` m/s (closed form: the distance walked is the
    integral of the speed), anticlockwise seen from above."""
    rng = np.random.default_rng(seed)
    ids = np.arange(agents)
    lane = radius + 1.2 * (ids % lanes)
    start = rng.uniform(0.0, 2.0 * np.pi, agents)
    phase, rate = rng.uniform(0.0, 2.0 * np.pi, agents), rng.uniform(0.3, 0.8, agents)
    mid, swing = (high + low) / 2.0, (high - low) / 2.0

    def track(frame: int) -> Points:
        t = frame / fps
        distance = mid * t - swing / rate * (np.cos(rate * t + phase) - np.cos(phase))
        angle = start + distance / lane
        xyz = np.stack([lane * np.cos(angle), lane * np.sin(angle), np.zeros(agents)], axis=1)
        return Points(ids, xyz)

    return track


def speed_ranges_for(speeds, still=None) -> tuple:
    """Speed ranges per action that pick, by speed, each travelling action (the boundary between
    two is the geometric mean of their speeds; the slowest starts at a third of its own speed)
    and the action `still` below that; None for the others."""
    speeds = np.asarray(speeds, dtype=np.float64)
    moving = [int(a) for a in np.argsort(speeds) if speeds[a] > 0]
    ranges = [None] * len(speeds)
    if not moving:
        return tuple(ranges)
    edges = [speeds[moving[0]] / 3.0]
    edges += [float(np.sqrt(speeds[a] * speeds[b])) for a, b in zip(moving, moving[1:])]
    edges += [np.inf]
    for a, lo, hi in zip(moving, edges, edges[1:]):
        ranges[a] = (float(lo), float(hi))
    if still is not None:
        ranges[still] = (0.0, float(edges[0]))
    return tuple(ranges)
