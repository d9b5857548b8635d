"""Exact team totals at a known delay: each stamp's wrench summed up a spanning tree, then sent
back down.

The cascaded consensus of stages 7-8 tracks the team's net force and torque with an error that
grows with the messages' delay (at 100 ms, stage 9's residual a hundred times lockstep's). A tree
adds each stamp's contributions exactly instead. Every robot sends its parent, per stamp, the sum
over its subtree, once each of its children has reported that stamp; the root's sums are the
totals, and they flow back down unchanged. They arrive some hops late, and each robot pairs them
by stamp with its own kinematics of the same stamp (agent.py), so that lateness costs only time.

The tree builds itself from what the messages already carry. The root is the leader (the
smallest id that no robot knows gone); every other robot's parent is its live neighbour nearest
the root (min-flooded depth, ties to the smaller id). A robot that dies, joins or restarts
reshapes it within a few messages. Each sum also counts the robots in it, and the totals are used
only while that count is the team's: a sum taken while the tree reshaped is never used.

A message repeats the last few stamps it sent each way (`redundancy`), so that one lost message
loses no stamp, and says up to which stamp it has sent all it ever will (`through`). A stamp a
child has gone past without sending is given up after a patience (its message may yet come out
of order); it is never summed without it. A stamp some robot never had (its input sample lost)
has no totals: the fits hold the last ones over it (agent.py).
"""
from collections import deque

NO_DEPTH = 255           # depth sent by a robot that has no path to the root
# Per stamp in a message: the stamp less the message's own (ns, exact in a float64 for 104
# days), force x, y, torque term, robots counted. One float64 sequence carries both ways.
ENTRY = 5
_TRIM_EVERY = 128        # steps between sweeps of the children's sums for stamps never summed


class SpanningTreeTotals:
    def __init__(self, agent_id: int, redundancy: int, history_ns: int, patience_ns: int):
        """history_ns: how long a stamp's own contribution and totals are kept; patience_ns:
        how long a stamp waits for a child's sum that the child has gone past (a message
        carrying it may still come, out of order) before it is given up."""
        self.agent_id = agent_id
        self.redundancy = max(1, redundancy)
        self.history_ns = history_ns
        self.patience_ns = patience_ns
        self.parent = 0                  # 0: none (the root, or no path to it)
        self.depth = NO_DEPTH
        self.root = 0
        self._own: dict[int, tuple[float, float, float, float]] = {}
        self._own_order: deque[int] = deque()
        self._newest_own = 0
        self._pending: dict[int, int] = {}   # own stamps not yet summed for the parent: 0, or since when given up on
        self._from_children: dict[int, dict[int, tuple[float, float, float, float]]] = {}
        self._child_through: dict[int, int] = {}
        self._child_newest: dict[int, int] = {}
        # What the last `redundancy` messages carry(ied) each way: per message, the stamps
        # summed (up) or totals learnt (down) since the one before; several at once after a
        # late message.
        self._up: deque[list[tuple[int, tuple[float, float, float, float]]]] = deque(maxlen=self.redundancy)
        self._down: deque[list[tuple[int, tuple[float, float, float, float]]]] = deque(maxlen=self.redundancy)
        self._up.append([])
        self._down.append([])
        self.totals: dict[int, tuple[float, float, float, float]] = {}
        self._totals_order: deque[int] = deque()
        self.newest_total = 0             # newest stamp whose totals are known
        self.summed = 0                   # stamps summed for the parent (or, at the root, totalled) ...
        self.given_up = 0                 # ... and given up on: a child never sent them
        self._steps = 0

    # -- what neighbours sent ------------------------------------------------------------------
    def receive(self, sender: int, parent: int, through: int, base: int, up_count: int, entries) -> None:
        """One message of a neighbour, its fields as sent (`base`, its stamp): its subtree sums
        (the first up_count entries) if it calls us its parent, and `through`, every stamp up to
        which it will ever send us, it has; the totals (the rest) if it is ours."""
        if parent == self.agent_id:
            store = self._from_children.get(sender)
            if store is None:
                store = self._from_children[sender] = {}
            newest = self._child_newest.get(sender, 0)
            for i in range(0, ENTRY * up_count, ENTRY):
                stamp = base + int(entries[i])
                store[stamp] = (float(entries[i + 1]), float(entries[i + 2]), float(entries[i + 3]),
                                float(entries[i + 4]))
                if stamp > newest:
                    newest = stamp
            self._child_newest[sender] = newest
            if through > self._child_through.get(sender, 0):
                self._child_through[sender] = through
        if sender == self.parent and sender != 0:
            for i in range(ENTRY * up_count, len(entries) - ENTRY + 1, ENTRY):
                stamp = base + int(entries[i])
                if stamp not in self.totals:
                    self._add_total(stamp, (float(entries[i + 1]), float(entries[i + 2]), float(entries[i + 3]),
                                            float(entries[i + 4])))

    # -- one sample ----------------------------------------------------------------------------
    def step(self, stamp: int, own: tuple[float, float, float, float], root: int,
             neighbours: list[tuple[int, int, int, int]]) -> None:
        """This robot's contribution for `stamp`; the root it takes (the leader); per live
        neighbour (id, its root, its depth, its parent), from its newest message."""
        self._up.append([])
        self._down.append([])
        self._own[stamp] = own
        self._own_order.append(stamp)
        self._newest_own = stamp
        self._pending[stamp] = 0
        oldest = stamp - self.history_ns
        while self._own_order and self._own_order[0] < oldest:
            del self._own[self._own_order.popleft()]
        self._shape(root, neighbours)
        children = [j for j, _, _, parent in neighbours if parent == self.agent_id and j != self.parent]
        for j in list(self._from_children):
            if j not in children:
                del self._from_children[j]
                self._child_through.pop(j, None)
                self._child_newest.pop(j, None)
        self._steps += 1
        if self._steps % _TRIM_EVERY == 0:        # sums of stamps this robot never had
            for store in self._from_children.values():
                for old in [s for s in store if s < oldest]:
                    del store[old]
        self._sum_up(children)

    def _shape(self, root: int, neighbours: list[tuple[int, int, int, int]]) -> None:
        self.root = root
        if root == self.agent_id:
            parent, depth = 0, 0
        else:
            parent, depth = 0, NO_DEPTH
            for j, their_root, their_depth, _ in neighbours:
                if their_root != root or their_depth + 1 >= NO_DEPTH:
                    continue
                if their_depth + 1 < depth or (their_depth + 1 == depth and j < parent):
                    parent, depth = j, their_depth + 1
        if parent != self.parent:
            for sent in self._down:        # the totals of the old parent's root may differ
                sent.clear()
        self.parent, self.depth = parent, depth

    def _sum_up(self, children: list[int]) -> None:
        """Each own stamp that every child has sent its sum for, in whatever order they come;
        one a child has gone past is given up after patience_ns, never summed without it."""
        now = self._newest_own
        done: list[int] = []
        for stamp, doomed_at in self._pending.items():
            mine = self._own.get(stamp)
            if mine is None:             # older than the history
                done.append(stamp)
                self.given_up += 1
                continue
            fx, fy, tau, count = mine
            waiting = False
            doomed = False
            later = False                # this stamp, and so every later one, waits on a child
            for j in children:
                store = self._from_children.get(j)
                got = store.get(stamp) if store is not None else None
                if got is None:
                    through = self._child_through.get(j, 0)
                    if through >= stamp:
                        doomed = True
                    else:
                        waiting = True
                        later = stamp > self._child_newest.get(j, 0) and stamp > through
                    break
                fx += got[0]
                fy += got[1]
                tau += got[2]
                count += got[3]
            if later:
                break
            if waiting:
                continue
            if doomed:
                if doomed_at == 0:
                    self._pending[stamp] = now
                elif now - doomed_at >= self.patience_ns:
                    done.append(stamp)
                    self.given_up += 1
                continue
            done.append(stamp)
            self.summed += 1
            value = (fx, fy, tau, count)
            self._up[-1].append((stamp, value))
            if self.depth == 0:
                self._add_total(stamp, value)
        stores = self._from_children
        for stamp in done:
            del self._pending[stamp]
            for store in stores.values():
                store.pop(stamp, None)

    def _add_total(self, stamp: int, value: tuple[float, float, float, float]) -> None:
        self.totals[stamp] = value
        self._totals_order.append(stamp)
        if stamp > self.newest_total:
            self.newest_total = stamp
        self._down[-1].append((stamp, value))
        oldest = self.newest_total - self.history_ns
        while self._totals_order and self._totals_order[0] < oldest:
            self.totals.pop(self._totals_order.popleft(), None)

    def total(self, stamp: int, team_size: int) -> tuple[float, float, float] | None:
        """The team's net force and torque term at `stamp`, if known and counting the team."""
        value = self.totals.get(stamp)
        if value is None or round(value[3]) != team_size:
            return None
        return (value[0], value[1], value[2])

    # -- what this robot sends ---------------------------------------------------------------
    @property
    def through(self) -> int:
        """Every own stamp up to this one has been summed for the parent or given up on."""
        for stamp in self._pending:
            return stamp - 1
        return self._newest_own

    def fields(self, base: int) -> tuple[int, tuple[float, ...]]:
        """(up_count, entries) for a message of stamp `base`: the sums sent up, then the totals
        sent down."""
        flat: list[float] = []
        if self.depth != 0 and self.parent != 0:
            _extend(flat, self._up, base)
        up_count = len(flat) // ENTRY
        _extend(flat, self._down, base)
        return up_count, tuple(flat)


def _extend(flat: list[float], sent: deque[list[tuple[int, tuple[float, float, float, float]]]], base: int) -> None:
    for entries in sent:
        for stamp, (fx, fy, tau, count) in entries:
            flat.extend((float(stamp - base), fx, fy, tau, count))
