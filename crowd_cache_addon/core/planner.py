"""Planners: from the crowd's agent states to a FramePlan, one call per rendered frame.

Two methods choose the keys a frame requires:
- `paper` (Lister et al. 2009): bins sorted by agent count (descending; ties by action, then bin
  index, i.e. by global bin id); each bin's two keys join the required set when they fit (a bin
  whose new keys do not fit is skipped, later bins are still tried) until the cache is full. Only
  required keys that are missing are baked, as in the paper.
- `coherent`: a greedy over cache slots instead of bins. A bin's worth is the skinning operations
  its missing keys save this frame (its agents, plus a neighbouring bin's agents when that bin's
  other key is already chosen, minus one bake per key not yet resident) per slot they take. So
  resident keys are free, runs of adjacent bins (n bins on n + 1 keys) win over scattered ones,
  and a bin that does not pay for its bakes this frame waits. Slots still free after that are
  filled by the paper's walk over the remaining bins.

Two options, off by default (docs/cache-policies.md measures both):
- `prefetch`: slots still empty after the required keys are filled, never evicting, with the
  other keys of the actions in use (ascending key id), so a cache that can hold every key in use
  stops baking after the first frame;
- `bake_budget`: at most this many keys are baked in one frame, prefetched ones included; a bin
  whose missing keys would exceed it is skipped, and its agents are skinned.

Agents whose two keys are resident after the updates blend; the others are skinned.
"""

from __future__ import annotations

import heapq

import numpy as np

from .animation import ActionTable, AgentStates
from .cache import KeyframeCache
from .errors import SpecError
from .plan import FramePlan, FrameStats
from .policies import NEVER

PLANNERS = ("paper", "coherent")  # the methods, by the name users choose them with


class Planner:
    """Plans frames in order for one cache: `plan(states)` per rendered frame, `reset()` to forget.

    `method` is one of PLANNERS. `bytes_per_key` (one baked mesh) only feeds
    `FrameStats.bytes_resident`. Policy 'opt' needs the next frames' states:
    `plan(states, future=[...])`, or `plan_timeline` for a known timeline.
    """

    def __init__(
        self,
        table: ActionTable,
        capacity: int,
        policy: str = "lru",
        method: str = "paper",
        bytes_per_key: int = 0,
        bake_budget: int | None = None,
        prefetch: bool = False,
    ):
        if int(capacity) != capacity or capacity < 0:
            raise SpecError(f"cache_size: must be a whole number >= 0, got {capacity}")
        if method not in PLANNERS:
            raise SpecError(
                f"planner: unknown planner '{method}', expected one of {', '.join(PLANNERS)}"
            )
        if bake_budget is not None and (int(bake_budget) != bake_budget or bake_budget < 0):
            raise SpecError(f"bake_budget: must be a whole number >= 0, got {bake_budget}")
        if not isinstance(prefetch, (bool, np.bool_)):
            raise SpecError(f"prefetch: must be true or false, got {prefetch!r}")
        self.table = table
        self.capacity = int(capacity)
        self.method = method
        self.bytes_per_key = int(bytes_per_key)
        self.bake_budget = None if bake_budget is None else int(bake_budget)
        self.prefetch = bool(prefetch)
        # Slots beyond the number of keys could never be used: do not allocate them.
        self.cache = KeyframeCache(min(self.capacity, table.key_count), table.key_count, policy)
        # Keys of each bin, for the greedy walk.
        bins = np.arange(table.bin_count)
        bin_action = np.repeat(np.arange(len(table)), table.keyframe_counts - 1)
        first = bins - table.bin_offset[bin_action]  # each bin's first keyframe in its action
        self.bin_key0 = table.key_id(bin_action, first).astype(np.int64)
        self.bin_action = bin_action.tolist()
        # bin_at_key0[k]: the bin whose first key is k, -1 for an action's last key.
        bin_at_key0 = np.full(table.key_count, -1, dtype=np.int64)
        bin_at_key0[self.bin_key0] = bins
        self.bin_at_key0 = bin_at_key0.tolist()

    @property
    def needs_future(self) -> bool:
        return self.cache.policy.needs_future

    def reset(self):
        self.cache.reset()

    def plan(
        self,
        states: AgentStates,
        future: list[AgentStates] | None = None,
        visible: np.ndarray | None = None,
    ) -> FramePlan:
        """Plan one frame. `future`: the next frames' states, required by policy 'opt'.
        `visible`: (N,) bool, the agents a camera sees (core/visibility.py): only they fill the
        bins, and the statistics count only them; every agent still gets its state and, where
        both its keys are resident, blends (another view may draw it). Policy 'opt' takes the
        same agents as seen in the `future` frames."""
        next_use = None
        if future is None and self.needs_future:
            raise SpecError(
                "policy 'opt': Planner.plan needs future=[next frames' states] "
                "(or use plan_timeline)"
            )
        if future is not None and self.needs_future:
            demand = np.stack([self.demand(s, visible) for s in future]) if future else None
            next_use = next_use_from(demand, self.table.key_count)
        return self._plan(states, next_use, visible)

    def demand(self, states: AgentStates, visible: np.ndarray | None = None) -> np.ndarray:
        """Bool mask of the keys the paper planner would require for `states` (the OPT forecast:
        what is resident and the bake budget do not change it)."""
        mask = np.zeros(self.table.key_count, dtype=bool)
        mask[self._walk(_by_count(self._counts(states, visible)))] = True
        return mask

    def _counts(self, states, visible=None):
        bins = states.bin if visible is None else states.bin[visible]
        return np.bincount(bins, minlength=self.table.bin_count)

    def _plan(self, states: AgentStates, next_use, visible=None) -> FramePlan:
        counts = self._counts(states, visible)
        resident = (self.cache.slot_of >= 0).tolist()
        if self.method == "paper":
            required = self._walk(_by_count(counts), resident=resident, budget=self.bake_budget)
        else:
            required = self._coherent(counts, resident)
        update = self.cache.update(required, next_use, self._prefetch(states, required, visible))

        slot_of = self.cache.slot_of
        slot0, slot1 = slot_of[states.key0], slot_of[states.key1]
        blended = (slot0 >= 0) & (slot1 >= 0)
        resident = self.cache.resident_keys
        shown = len(states) if visible is None else int(np.count_nonzero(visible))
        n_blended = int(np.count_nonzero(blended if visible is None else blended & visible))
        stats = FrameStats(
            cache_updates=len(update.baked_keys),
            skinned=shown - n_blended,
            blended=n_blended,
            hits=update.hits,
            misses=update.misses,
            resident=len(resident),
            visible=shown,
            culled=len(states) - shown,
            bytes_resident=len(resident) * self.bytes_per_key,
        )
        return FramePlan(
            action=states.action,
            keyframe=states.keyframe,
            weight=states.weight,
            blended=blended,
            slot0=np.where(blended, slot0, -1).astype(np.int32),
            slot1=np.where(blended, slot1, -1).astype(np.int32),
            bake_keys=update.baked_keys,
            bake_slots=update.baked_slots,
            evicted_keys=update.evicted_keys,
            resident_keys=resident,
            stats=stats,
        )

    def _prefetch(self, states, required, visible=None) -> np.ndarray | None:
        """Keys to bake into slots still empty (option `prefetch`): the actions in use, ascending,
        within what the bake budget leaves."""
        if not self.prefetch:
            return None
        slot_of = self.cache.slot_of
        required = np.asarray(required, dtype=np.int64)
        missing = int(np.count_nonzero(slot_of[required] < 0))
        room = self.cache.capacity - self.cache.resident_count - missing
        if self.bake_budget is not None:
            room = min(room, self.bake_budget - missing)
        if room <= 0:
            return None
        in_use = np.zeros(len(self.table), dtype=bool)
        in_use[states.action if visible is None else states.action[visible]] = True
        candidate = in_use[self.table.key_action] & (slot_of < 0)
        candidate[required] = False
        return np.flatnonzero(candidate)[:room]

    def _coherent(self, counts, resident) -> list[int]:
        """Greedy by saved skinning operations per slot, bins re-ranked as their neighbours join.

        Adding a bin's missing keys blends its agents and those of any neighbouring bin whose other
        key is already chosen, and costs one bake per key not resident; a bin is taken while that
        saves something, fits the free slots and the bake budget. The number of bins is bounded
        by the number of keys, so this short heap walk is not a loop over agents.
        """
        capacity = self.capacity
        budget = capacity if self.bake_budget is None else self.bake_budget
        populated = np.flatnonzero(counts)
        count = counts.tolist()
        bin_key0, bin_at_key0 = self.bin_key0.tolist(), self.bin_at_key0
        chosen = [False] * self.table.key_count

        def move(b):
            """(saved operations, new keys, bakes) of adding bin b's keys."""
            k0 = bin_key0[b]
            new = [k for k in (k0, k0 + 1) if not chosen[k]]
            saved = count[b] if new else 0
            if new and new[0] == k0 and k0 > 0 and chosen[k0 - 1] and bin_at_key0[k0 - 1] >= 0:
                saved += count[bin_at_key0[k0 - 1]]
            if (
                new
                and new[-1] == k0 + 1
                and k0 + 2 < len(chosen)
                and chosen[k0 + 2]
                and bin_at_key0[k0 + 1] >= 0
            ):
                saved += count[bin_at_key0[k0 + 1]]
            bakes = sum(1 for k in new if not resident[k])
            return saved - bakes, new, bakes

        def entry(b):
            gain, new, _ = move(b)
            return (-gain / len(new) if new else 0.0, -count[b], b)

        heap = [entry(b) for b in populated.tolist()]
        heapq.heapify(heap)
        used = 0
        while heap and used < capacity:
            priority, _, b = heapq.heappop(heap)
            if (priority, -count[b], b) != entry(b):  # stale: a neighbour joined since
                heapq.heappush(heap, entry(b))
                continue
            gain, new, bakes = move(b)
            if gain <= 0 or not new or used + len(new) > capacity or bakes > budget:
                continue
            for k in new:
                chosen[k] = True
            used += len(new)
            budget -= bakes
            # Neighbours whose cost or coverage changed get a fresh entry.
            for n in (b - 2, b - 1, b + 1, b + 2):
                if 0 <= n < len(count) and count[n] and self.bin_action[n] == self.bin_action[b]:
                    heapq.heappush(heap, entry(n))
        # Slots left over: the paper's walk over the remaining bins, so spare slots still fill
        # with keys that later frames reuse (a one-agent bin pays for its bakes within a few
        # frames).
        return self._walk(_by_count(counts), chosen, resident, budget)

    def _walk(self, bins, chosen=None, resident=None, budget=None) -> list[int]:
        """The paper's walk over `bins` in priority order (at most one bin per key): a bin's keys
        join `chosen` when they fit the cache and, with a `budget`, when the bakes of its keys
        that are not `resident` fit what is left of it. Returns the chosen keys, ascending."""
        capacity = self.capacity
        chosen = [False] * self.table.key_count if chosen is None else chosen
        used = sum(chosen)
        for k0 in self.bin_key0[bins].tolist():
            if used >= capacity:
                break
            new = [k for k in (k0, k0 + 1) if not chosen[k]]
            if not new or used + len(new) > capacity:
                continue
            if budget is not None:
                bakes = sum(1 for k in new if not resident[k])
                if bakes > budget:
                    continue
                budget -= bakes
            for k in new:
                chosen[k] = True
            used += len(new)
        return [k for k in range(len(chosen)) if chosen[k]]


def _by_count(counts: np.ndarray) -> np.ndarray:
    """The populated bins, most agents first; ties by global bin id (the paper's order)."""
    populated = np.flatnonzero(counts)
    return populated[np.argsort(-counts[populated], kind="stable")]


def next_use_from(demand: np.ndarray | None, key_count: int) -> np.ndarray:
    """Frames until each key is next required, from the (h, keys) demand of the next h frames."""
    if demand is None or not len(demand):
        return np.full(key_count, NEVER, dtype=np.int64)
    first = demand.argmax(axis=0).astype(np.int64) + 1
    return np.where(demand.any(axis=0), first, NEVER)


def plan_timeline(
    table: ActionTable,
    states_per_frame: list[AgentStates],
    capacity: int,
    policy: str = "lru",
    method: str = "paper",
    bytes_per_key: int = 0,
    bake_budget: int | None = None,
    lookahead: int | None = None,
    prefetch: bool = False,
    visible_per_frame: list[np.ndarray] | None = None,
) -> list[FramePlan]:
    """Plan a whole known timeline; 'opt' sees every later frame (or only `lookahead` of them).
    `visible_per_frame`: each frame's agents a camera sees (Planner.plan's `visible`)."""
    visible = visible_per_frame or [None] * len(states_per_frame)
    runner = Planner(table, capacity, policy, method, bytes_per_key, bake_budget, prefetch)
    if lookahead is not None:
        if not runner.needs_future:
            raise SpecError(f"lookahead: only policy 'opt' looks ahead, not '{policy}'")
        if int(lookahead) != lookahead or lookahead < 0:
            raise SpecError(f"lookahead: must be a whole number >= 0, got {lookahead}")
    if not runner.needs_future:
        return [runner._plan(s, None, v) for s, v in zip(states_per_frame, visible)]
    demand = [np.flatnonzero(runner.demand(s, v)) for s, v in zip(states_per_frame, visible)]
    # Frames at which each key is required, and per key the next of them not yet passed.
    uses: list[list[int]] = [[] for _ in range(table.key_count)]
    for f, keys in enumerate(demand):
        for k in keys.tolist():
            uses[k].append(f)
    upcoming = np.array([u[0] if u else NEVER for u in uses], dtype=np.int64)
    position = [0] * table.key_count
    plans = []
    for f, states in enumerate(states_per_frame):
        for k in demand[f].tolist():  # these keys' next use is now: move on to the one after
            position[k] += 1
            upcoming[k] = uses[k][position[k]] if position[k] < len(uses[k]) else NEVER
        next_use = np.where(upcoming == NEVER, NEVER, upcoming - f)
        if lookahead is not None:
            next_use = np.where(next_use <= lookahead, next_use, NEVER)
        plans.append(runner._plan(states, next_use, visible[f]))
    return plans
