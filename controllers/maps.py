"""Time-varying grid maps of adaptive wander (thesis §3.2.3.5) for a whole swarm: coverage,
obstacle and target maps, one row per robot.

Each robot has, per map, an M × M grid over the region [0, size]² m. The thesis keeps a linked
list of (time, position) entries per cell and counts a cell by the list's length; an entry is
deleted once T_curr − T_entry > TO. Here one :class:`SwarmGridMap` holds a map of all n robots:
``counts`` (n, M, M), the list lengths robot by robot; the entries themselves, robot by robot
in time order, in rows of one (n, capacity) ring; and one expiry structure for all robots, a
time-ordered table of blocks (one per update time: its time in s and how many entries each
robot added). Times only grow, so expiry pops whole blocks from the front, moves every robot's
ring start past its entries of those blocks and takes them off the counts in one
``np.subtract.at``: a tick costs the same however full the map is, and one update serves every
robot. A robot reads its own row through :class:`MapRow` (``counts`` is a view of its row of
the swarm's array; its entries are contiguous in its ring row); one robot is a swarm of
n = 1. Memory is reported per robot as live entries × bytes per entry (a thesis entry: time +
position).

Cells: coverage and target maps 2ρ·PSR, obstacle map 2ρ·ODSR (ρ = 0.8). Timeouts: TO_cov,
TO_obs = 1.5·TO_cov, TO_tar = TO_cov/4 (unless configured).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from controllers.swarm_rows import grow_rings, ring_capacity, ring_runs
from mjswarm.grid import GridSpec
from mjswarm.perceptions import Perceptions
from mjswarm.types import Perception


def coverage_grid(size: float, psr: float, rho: float = 0.8) -> GridSpec:
    """Coverage (and target) map grid: cell 2ρ·PSR (§3.2.3.5, Fig 21)."""
    return GridSpec(size, 2.0 * rho * psr)


def obstacle_grid(size: float, odsr: float, rho: float = 0.8) -> GridSpec:
    """Obstacle map grid: cell 2ρ·ODSR (§3.2.3.5, Fig 24)."""
    return GridSpec(size, 2.0 * rho * odsr)


class LiveEntries(NamedTuple):
    """One robot's live entries, oldest first (within a time, in the order they were added):
    ``times`` (k,) s, ``positions`` (k, 3) m and ``cells`` (k,), the flat cell index i·M + j."""

    times: np.ndarray
    positions: np.ndarray
    cells: np.ndarray


class SwarmGridMap:
    """One map of ``robots`` robots: (time, position) entries that expire after ``timeout`` s
    (§3.2.3.5).

    ``counts`` (robots, M, M) is the number of live entries per robot and cell. Entries are
    added in blocks of one time, in non-decreasing time (see the module docstring); ``counts``
    is kept by :meth:`add` and :meth:`expire` together with the occupied cells per robot
    (:meth:`occupied_cells`): change it only through them. Robot r's live entries are the
    counters [head_r, tail_r) of its ring row (slot: counter mod ``capacity``, which doubles
    when a robot needs more).
    """

    #: bytes per entry: time (float64) + position (3 × float64)
    ENTRY_BYTES = 32

    def __init__(self, grid: GridSpec, timeout: float, robots: int, capacity: int = 16) -> None:
        self.grid = grid
        self.timeout = float(timeout)
        self.robots = n = int(robots)
        m = grid.cells
        self.counts = np.zeros((n, m, m), dtype=np.int64)
        self._flat = self.counts.reshape(-1)  # index: robot·M² + cell
        self._cap = int(capacity)  # entries per robot's ring row
        self._time = np.empty((n, self._cap))  # s
        self._pos = np.empty((n, self._cap, 3))  # m
        self._cell = np.empty((n, self._cap), dtype=np.int64)  # flat cell i·M + j
        self._head = np.zeros(n, dtype=np.int64)  # each robot's first live entry (a counter)
        self._tail = np.zeros(n, dtype=np.int64)  # one past its last
        self._btime = np.empty(16)  # block times (s)
        self._bcount = np.empty((16, n), dtype=np.int64)  # entries per robot and block
        self._bs = 0  # first live block
        self._be = 0  # one past the last
        self._occupied: np.ndarray | None = None  # (robots,) cells with a live entry; None: stale

    def row(self, robot: int) -> MapRow:
        """Robot ``robot``'s view of this map."""
        return MapRow(self, robot)

    def entries(self, robot: int) -> int:
        """Number of robot ``robot``'s live entries."""
        return self._tail.item(robot) - self._head.item(robot)

    def occupied_cells(self) -> np.ndarray:
        """Cells holding a live entry, per robot (robots,), counted for all robots at once after
        each change."""
        if self._occupied is None:
            self._occupied = np.count_nonzero(self.counts.reshape(self.robots, -1), axis=1)
        return self._occupied

    def fractions_occupied(self, rows: np.ndarray) -> np.ndarray:
        """C = c_n / G_{M×M} (§6.2) of the robots ``rows`` (k,): their occupied cells over all
        cells, (k,) in [0, 1] (each as :meth:`MapRow.fraction_occupied` gives it)."""
        return self.occupied_cells()[rows] / self.counts[0].size

    def _grow(self, need: int) -> None:
        """Ring rows of at least ``need`` entries (doubling), the live entries moved along."""
        cap = ring_capacity(self._cap, need)
        if cap != self._cap:
            rings = (self._time, self._pos, self._cell)
            self._time, self._pos, self._cell = grow_rings(rings, self._head, self._tail, cap)
            self._cap = cap

    def _reserve_block(self) -> None:
        """Room for one more block: compact the table to the front, or double it."""
        if self._be < len(self._btime):
            return
        bs, live, cap = self._bs, self._be - self._bs, len(self._btime)
        if live + 1 > cap // 2:
            cap *= 2
        btime, bcount = np.empty(cap), np.empty((cap, self.robots), dtype=np.int64)
        btime[:live], bcount[:live] = self._btime[bs : self._be], self._bcount[bs : self._be]
        self._btime, self._bcount, self._bs, self._be = btime, bcount, 0, live

    def add(self, time: float, robots: np.ndarray, positions: np.ndarray) -> None:
        """Add one entry per row of ``positions`` (k, 3) m at ``time`` s, for robot
        ``robots[i]`` (k,), non-decreasing (a robot's entries keep their order)."""
        pos = np.asarray(positions, dtype=float).reshape(-1, 3)
        who = np.asarray(robots, dtype=np.int64).reshape(-1)
        k = len(pos)
        if k != len(who):
            raise ValueError(f"{len(who)} robots for {k} positions")
        if k == 0:
            return
        time = float(time)
        newest = self._btime.item(self._be - 1) if self._be > self._bs else -np.inf
        if time < newest:
            raise ValueError(f"entries must be added in time order: {time} < {newest}")
        if k > 1 and bool((who[1:] < who[:-1]).any()):
            raise ValueError("entries must be added robot by robot (robots non-decreasing)")
        if who[0] < 0 or who[-1] >= self.robots:
            raise ValueError(f"robot out of range 0..{self.robots - 1}")
        per = np.bincount(who, minlength=self.robots)  # entries per robot
        self._grow(int((self._tail - self._head + per).max()))
        rank = np.arange(k) - (per.cumsum() - per)[who]  # place in its robot's run
        slot = (self._tail[who] + rank) % self._cap
        cells = self.grid.flat(pos[:, :2])
        self._time[who, slot] = time
        self._pos[who, slot] = pos
        self._cell[who, slot] = cells
        self._tail += per
        self._reserve_block()
        b = self._be
        self._btime[b] = time
        self._bcount[b] = per
        self._be = b + 1
        np.add.at(self._flat, who * self.grid.count + cells, 1)
        self._occupied = None

    def add_per_cell(self, time: float, robots: np.ndarray, positions: np.ndarray) -> None:
        """Per robot, one entry per cell touched by its ``positions`` (k, 3) m (robot
        ``robots[i]`` (k,), in any order) at the mean of its points there, at ``time`` s (the
        obstacle map's record of "obstacle seen in this cell at this time").

        A robot's cells are added in increasing flat index; each mean is the left-to-right sum
        of the cell's points (from 0.0) over their number; the entry's cell is the mean's.
        """
        pos = np.asarray(positions, dtype=float).reshape(-1, 3)
        if len(pos) == 0:
            return
        who = np.asarray(robots, dtype=np.int64).reshape(-1)
        cells = self.grid.count
        key, inv = np.unique(who * cells + self.grid.flat(pos[:, :2]), return_inverse=True)
        n = np.bincount(inv)
        means = np.empty((len(key), 3))
        for c in range(3):  # bincount adds each cell's weights in order, from 0.0
            means[:, c] = np.bincount(inv, weights=pos[:, c]) / n
        self.add(time, key // cells, means)

    def expire(self, now: float) -> int:
        """Delete entries with ``now − time > timeout`` (``now`` s); returns how many were
        deleted, over all robots."""
        bs, be = self._bs, self._be
        if bs == be or not now - self._btime.item(bs) > self.timeout:
            return 0  # nothing live, or the oldest block is still fresh (the common case)
        b = bs + 1  # blocks are time-ordered: delete the run of stale ones from the front
        while b < be and now - self._btime.item(b) > self.timeout:
            b += 1
        gone = self._bcount[bs:b].sum(axis=0)  # (robots,) each robot's oldest entries
        who, ctr = ring_runs(self._head, gone)
        np.subtract.at(self._flat, who * self.grid.count + self._cell[who, ctr % self._cap], 1)
        self._head += gone
        self._bs, self._be = (0, 0) if b == be else (b, be)
        self._occupied = None
        return len(who)

    def live(self, robot: int) -> LiveEntries:
        """Copies of robot ``robot``'s live entries (see :class:`LiveEntries`)."""
        head, cap = self._head.item(robot), self._cap
        k = self._tail.item(robot) - head
        s = head % cap
        if s + k <= cap:  # one run of the row
            sl = slice(s, s + k)
            t, p, c = self._time[robot, sl], self._pos[robot, sl], self._cell[robot, sl]
            return LiveEntries(t.copy(), p.copy(), c.copy())
        idx = np.r_[s:cap, 0 : s + k - cap]  # the run wraps round the row
        return LiveEntries(self._time[robot, idx], self._pos[robot, idx], self._cell[robot, idx])


class MapRow:
    """One robot's view of a :class:`SwarmGridMap`: ``counts`` (M, M) is its row (a view),
    ``grid`` and ``timeout`` (s) the map's."""

    ENTRY_BYTES = SwarmGridMap.ENTRY_BYTES

    def __init__(self, swarm_map: SwarmGridMap, robot: int) -> None:
        if not 0 <= robot < swarm_map.robots:
            raise ValueError(f"robot {robot} not in 0..{swarm_map.robots - 1}")
        self.map = swarm_map
        self.robot = robot
        self.grid = swarm_map.grid
        self.timeout = swarm_map.timeout
        self.counts = swarm_map.counts[robot]

    @property
    def entries(self) -> int:
        """Number of the robot's live entries."""
        return self.map.entries(self.robot)

    @property
    def memory_bytes(self) -> int:
        """Memory of the robot's live entries in bytes (``entries`` × ``ENTRY_BYTES``)."""
        return self.entries * self.ENTRY_BYTES

    def live(self) -> LiveEntries:
        """Copies of the robot's live entries: times (k,) s, positions (k, 3) m, cells (k,)."""
        return self.map.live(self.robot)

    def occupied(self) -> np.ndarray:
        """Boolean (M, M): the robot's cells with at least one live entry."""
        return self.counts > 0

    def fraction_occupied(self) -> float:
        """Occupied cells / all cells, C = c_n / G_{M×M} (§6.2) over the robot's live entries."""
        return float(self.map.occupied_cells().item(self.robot)) / self.counts.size


MAP_NAMES = ("coverage", "obstacle", "target", "fitness_coverage")


class SwarmMaps:
    """The coverage, obstacle and target maps of ``robots`` robots, plus the short-window
    coverage map their coverage fitness is computed from (Table 12: entries kept 80 s).

    :meth:`update` records, for each robot due (every ``update_period`` s), its position, its
    detected obstacle particles and target positions, and expires old entries of all robots.
    """

    def __init__(self, size: float, psr: float, odsr: float, maps_cfg, robots: int) -> None:
        rho = maps_cfg.rho
        cov = coverage_grid(size, psr, rho)
        self.robots = int(robots)
        self.coverage = SwarmGridMap(cov, maps_cfg.coverage_timeout, robots)
        self.obstacle = SwarmGridMap(obstacle_grid(size, odsr, rho), maps_cfg.to_obs, robots)
        self.target = SwarmGridMap(cov, maps_cfg.to_tar, robots)
        self.fitness_coverage = SwarmGridMap(cov, maps_cfg.fitness_coverage_timeout, robots)
        self.update_period = maps_cfg.update_period
        self._next = np.full(self.robots, -np.inf)  # s: each robot's next update
        self._maps = (self.coverage, self.obstacle, self.target, self.fitness_coverage)

    def row(self, robot: int) -> RobotMaps:
        """Robot ``robot``'s maps."""
        return RobotMaps(self, robot)

    def update(self, perceptions: Perceptions, at: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Record this tick for the robots ``rows`` (k,) (increasing) from their perceptions,
        robots ``at`` (k,) of ``perceptions``, where an update is due; always expire. Returns
        the mask (k,) of the robots that were due."""
        rows = np.asarray(rows, dtype=np.int64)
        if len(rows) != len(at):
            raise ValueError(f"{len(at)} perceptions for {len(rows)} robots")
        if len(rows) == 0:
            return np.zeros(0, dtype=bool)
        time = perceptions.time
        due = time >= self._next[rows] - 1e-9
        if np.count_nonzero(due):
            seen = at[due]
            who = rows[due]
            self._next[who] = time + self.update_period
            pos = perceptions.position[seen]
            self.coverage.add(time, who, pos)
            self.fitness_coverage.add(time, who, pos)
            counts, points = perceptions.obstacles(seen)
            self.obstacle.add_per_cell(time, who.repeat(counts), points)
            targets = perceptions.targets
            found = [[t.position for t in targets[i]] for i in seen.tolist()]
            self.target.add_per_cell(time, *_points(who, found))
        for m in self._maps:
            m.expire(time)
        return due


class RobotMaps:
    """One robot's view of the swarm's maps (:class:`SwarmMaps`): ``coverage``, ``obstacle``,
    ``target`` and ``fitness_coverage`` are its :class:`MapRow` of each."""

    def __init__(self, swarm: SwarmMaps, robot: int) -> None:
        self.swarm = swarm
        self.robot = robot
        self.coverage = swarm.coverage.row(robot)
        self.obstacle = swarm.obstacle.row(robot)
        self.target = swarm.target.row(robot)
        self.fitness_coverage = swarm.fitness_coverage.row(robot)

    def update(self, perception: Perception) -> bool:
        """:meth:`SwarmMaps.update` of this robot alone (a pass of one); True if it was due."""
        one = np.array([self.robot])
        return bool(self.swarm.update(Perceptions.of([perception]), _ONE, one)[0])

    def all(self) -> dict[str, MapRow]:
        """The maps by name."""
        return {name: getattr(self, name) for name in MAP_NAMES}

    def memory(self) -> dict[str, tuple[int, int]]:
        """Per map: (entries, bytes) of this robot now (Figs 25, 63)."""
        return {k: (m.entries, m.memory_bytes) for k, m in self.all().items()}


def _points(robots: np.ndarray, points: Sequence) -> tuple[np.ndarray, np.ndarray]:
    """Robot ids (k,) and points (k, 3) m of robot ``robots[i]``'s ``points[i]`` (each (kᵢ, 3),
    possibly empty), robot by robot."""
    arrays = [np.asarray(p, dtype=float).reshape(-1, 3) for p in points]
    lengths = [len(a) for a in arrays]
    if not sum(lengths):
        return robots[:0], np.zeros((0, 3))
    return np.repeat(robots, lengths), np.concatenate(arrays)


_ONE = np.zeros(1, dtype=np.intp)  # the robot of a batch of one
