"""Separation between followers: the closest approach of every pair and the episodes below the
contact distance 2 r (``safety.robot_radius``), from a whole run or one sample at a time.

One module for the offline simulator's summary, the bag analyser and the live checker: the same
numbers whichever produced the poses.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import NDArray


#: Most followers whose pairwise separation the offline tools work out (19 900 pairs; 2 000
#: followers were 2e6 pairs, 85 s and 4 GB for half a second of simulation, 3 000 robots in a
#: bag hours); beyond it the separation is left out and said.
MAX_PAIRWISE_FOLLOWERS = 200


def pairwise_left_out(followers: int) -> Optional[str]:
    """Why the separation of ``followers`` is not worked out (None: it is)."""
    if followers <= MAX_PAIRWISE_FOLLOWERS:
        return None
    return (f'{followers} followers: the separation of every pair is left out (at most '
            f'{MAX_PAIRWISE_FOLLOWERS} followers)')


@dataclass(frozen=True)
class ContactEpisode:
    """One stretch of consecutive samples with two robots closer than the contact distance.

    ``start``, ``end`` [s] are the first and last sample below it; ``minimum`` [m] the
    closest centre-to-centre distance within it, at ``time`` [s].
    """

    start: float
    end: float
    minimum: float
    time: float

    def to_dict(self) -> Dict[str, float]:
        """JSON-ready."""
        return {'start': self.start, 'end': self.end, 'minimum': self.minimum,
                'time': self.time}


@dataclass(frozen=True)
class PairSeparation:
    """Closest approach of robots ``a`` and ``b``: ``minimum`` [m] at ``time`` [s], and every
    episode below the contact distance."""

    a: str
    b: str
    minimum: float
    time: float
    episodes: Tuple[ContactEpisode, ...] = ()

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready."""
        return {'pair': [self.a, self.b], 'minimum': self.minimum, 'time': self.time,
                'episodes': [e.to_dict() for e in self.episodes]}


@dataclass(frozen=True)
class SeparationReport:
    """Every pair's closest approach over a run, against ``contact`` = 2 r [m]."""

    contact: float
    pairs: Tuple[PairSeparation, ...]

    @property
    def closest(self) -> Optional[PairSeparation]:
        """The pair that came closest (None with fewer than two robots)."""
        return min(self.pairs, key=lambda p: p.minimum) if self.pairs else None

    @property
    def episodes(self) -> int:
        """Episodes below the contact distance, over all pairs."""
        return sum(len(p.episodes) for p in self.pairs)

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready: the contact distance, the closest pair, the episode count, every pair."""
        closest = self.closest
        return {'contact_distance': self.contact,
                'minimum': None if closest is None else closest.minimum,
                'closest_pair': None if closest is None else [closest.a, closest.b],
                'time_of_minimum': None if closest is None else closest.time,
                'contact_episodes': self.episodes,
                'pairs': [p.to_dict() for p in self.pairs]}

    def line(self) -> str:
        """One line for a log or a report."""
        closest = self.closest
        if closest is None:
            return 'separation: fewer than two followers'
        verdict = (f'{self.episodes} contact episode(s) below 2 r = {self.contact:g} m'
                   if self.episodes else f'never below 2 r = {self.contact:g} m')
        return (f'separation: closest {closest.a}-{closest.b} {closest.minimum:.3f} m at '
                f't = {closest.time:.2f} s; {verdict}')


def _episodes(t: NDArray[np.float64], d: NDArray[np.float64],
              contact: float) -> Tuple[ContactEpisode, ...]:
    below = d < contact
    if not below.any():
        return ()
    edges = np.flatnonzero(np.diff(np.concatenate(([0], below.astype(np.int8), [0]))))
    out = []
    for first, stop in zip(edges[::2], edges[1::2]):
        k = first + int(np.argmin(d[first:stop]))
        out.append(ContactEpisode(float(t[first]), float(t[stop - 1]), float(d[k]),
                                  float(t[k])))
    return tuple(out)


def separation_report(t: NDArray[np.float64], x: NDArray[np.float64], y: NDArray[np.float64],
                      names: Sequence[str], contact: float) -> SeparationReport:
    """Closest approach of every pair of robots.

    ``t`` [s] has shape (rows,), ``x``, ``y`` [m] shape (rows, robots) in the order of
    ``names``; rows with a NaN position (a robot not heard yet) are left out of a pair.
    """
    pairs = []
    for i, j in combinations(range(len(names)), 2):
        d = np.hypot(x[:, i] - x[:, j], y[:, i] - y[:, j])
        ok = np.isfinite(d)
        if not ok.any():
            continue
        tt, dd = t[ok], d[ok]
        k = int(np.argmin(dd))
        pairs.append(PairSeparation(names[i], names[j], float(dd[k]), float(tt[k]),
                                    _episodes(tt, dd, contact)))
    return SeparationReport(contact, tuple(pairs))


@dataclass
class _Open:
    start: float
    last: float
    minimum: float
    time: float


#: Realtime: the states kept per robot to compare others' against (0.64 s at 100 Hz).
HISTORY = 64


class _Recent:
    """Realtime: each robot's last HISTORY states, time [s] and position [m], in a ring per
    row (rows in the order the robots first reported), and per pair the closest distance [m]
    so far with its time [s], as each robot's own reports found it: ``closest[i, j]`` from
    robot i's reports, ``closest[j, i]`` from j's (inf: none yet); a pair's closest approach
    is the smaller of the two."""

    def __init__(self) -> None:
        self.names: List[str] = []
        self.index: Dict[str, int] = {}
        self.count = np.zeros(0, np.int64)          # states so far, per robot
        self.t = np.zeros((0, HISTORY))             # -inf: no state in that slot
        self.x, self.y = np.zeros((0, HISTORY)), np.zeros((0, HISTORY))
        self.closest = np.zeros((0, 0))
        self.when = np.zeros((0, 0))
        #: each robot's newest state: time [s], x, y [m] (its ring's last slot, kept apart:
        #: read from the rings by fancy indexing, an update of 50 robots took 18.5 us, not 11.7)
        self.newest: Tuple[NDArray[np.float64], ...] = (np.zeros(0), np.zeros(0), np.zeros(0))

    def place(self, name: str, t: float, x: float, y: float) -> int:
        """Robot ``name`` was at (``x``, ``y``) at ``t``: its row."""
        i = self.index.get(name)
        if i is None:
            i = self.index[name] = len(self.names)
            self.names.append(name)
            if i >= len(self.count):                 # room for twice as many robots
                size = 2 * i + 2
                self.count = np.resize(self.count, size)
                self.count[i:] = 0
                self.t = _rows(self.t, size, -math.inf)
                self.x, self.y = _rows(self.x, size, 0.0), _rows(self.y, size, 0.0)
                self.closest = _grown(self.closest, size, math.inf)
                self.when = _grown(self.when, size, 0.0)
                self.newest = tuple(np.resize(a, size) for a in self.newest)
        slot = self.count[i] % HISTORY
        self.t[i, slot], self.x[i, slot], self.y[i, slot] = t, x, y
        self.count[i] += 1
        for row, value in zip(self.newest, (t, x, y)):
            row[i] = value
        return i

    def closer(self, i: int, t: float, x: float, y: float, apart: float
               ) -> NDArray[np.float64]:
        """Robot ``i``'s distance [m] at ``t`` [s] from (``x``, ``y``) to each robot's last
        state at or before ``t`` (inf to itself and to a robot with none within ``apart``
        [s]), each pair's closest so far updated with it."""
        count = len(self.names)
        held, hx, hy = (a[:count].copy() for a in self.newest)
        ahead = np.flatnonzero(held > t)      # newer states than t: their last one before it
        if ahead.size:
            older = np.where(self.t[ahead] <= t, self.t[ahead], -math.inf)
            last = older.argmax(axis=1)
            held[ahead] = older[np.arange(ahead.size), last]
            hx[ahead], hy[ahead] = self.x[ahead, last], self.y[ahead, last]
        d: NDArray[np.float64] = np.hypot(hx - x, hy - y)
        d[(held == -math.inf) | (t - held > apart)] = math.inf     # none within apart
        d[i] = math.inf
        closest, when = self.closest[i, :count], self.when[i, :count]
        np.copyto(when, t, where=d < closest)
        np.minimum(closest, d, out=closest)
        return d

    def fold_into(self, minimum: Dict[Tuple[str, str], Tuple[float, float]],
                  key: Callable[[str, str], Tuple[str, str]]) -> None:
        """Every pair's closest approach so far into ``minimum`` (key -> (distance, time)):
        the smaller of its two halves, the earlier on a tie."""
        for i, j in zip(*np.triu_indices(len(self.names), 1)):
            best = min((float(self.closest[i, j]), float(self.when[i, j])),
                       (float(self.closest[j, i]), float(self.when[j, i])))
            pair = key(self.names[i], self.names[j])
            if math.isfinite(best[0]) and (pair not in minimum or best[0] < minimum[pair][0]):
                minimum[pair] = best


def _rows(rows: NDArray[np.float64], size: int, fill: float) -> NDArray[np.float64]:
    """``rows`` followed by rows of ``fill``, ``size`` rows in all."""
    out = np.full((size, rows.shape[1]), fill)
    out[:len(rows)] = rows
    return out


def _grown(square: NDArray[np.float64], size: int, fill: float) -> NDArray[np.float64]:
    """``square`` in the top-left corner of a ``size`` x ``size`` array of ``fill``."""
    out = np.full((size, size), fill)
    out[:len(square), :len(square)] = square
    return out


@dataclass
class SeparationMonitor:
    """The same numbers one sample at a time (the live checker): :meth:`update` with each
    robot's state as it comes (realtime), :meth:`sample` with every robot's at one stamp
    (lockstep); each returns the pairs that just went below the contact distance [m] and
    those that just came back above it."""

    contact: float
    #: the robots in config order: a pair is named in this order, as in separation_report
    names: Tuple[str, ...] = ()
    minimum: Dict[Tuple[str, str], Tuple[float, float]] = field(default_factory=dict)
    episodes: Dict[Tuple[str, str], List[ContactEpisode]] = field(default_factory=dict)
    _open: Dict[Tuple[str, str], _Open] = field(default_factory=dict)
    _rank: Dict[str, int] = field(default_factory=dict)
    #: realtime: the most [s] by which the states of two robots compared may be apart (the
    #: checker's: a few sample times; inf: every other robot's last state)
    apart: float = math.inf
    #: realtime: every robot's recent states and each pair's closest approach so far
    _recent: _Recent = field(default_factory=lambda: _Recent(), repr=False, compare=False)
    #: (the robots of the last sample, every pair of them with its key)
    _pairs_of_all: Tuple[Tuple[str, ...], List[Tuple[str, str, Tuple[str, str]]]] = field(
        default_factory=lambda: ((), []), repr=False, compare=False)

    def __post_init__(self) -> None:
        self._rank = {name: i for i, name in enumerate(self.names)}

    def update(self, t: float, name: str, x: float, y: float
               ) -> Tuple[List[Tuple[str, str, float]], List[Tuple[str, str, ContactEpisode]]]:
        """Robot ``name`` was at (``x``, ``y``) [m] at ``t`` [s] (realtime): against every
        other robot's last state at or before ``t``, if it is at most ``apart`` older (a
        robot whose states reach the checker late is compared when they come, against the
        others' states of then, not against where they are now). Returns (pairs that started
        an episode, with their distance [m]; pairs whose episode ended, with it)."""
        started: List[Tuple[str, str, float]] = []
        ended: List[Tuple[str, str, ContactEpisode]] = []
        recent = self._recent
        i = recent.place(name, t, x, y)
        # every pair of this robot in a few array operations (realtime with 50 robots: 2 500
        # updates of 49 pairs a second); an episode is looked at only when near or open
        d = recent.closer(i, t, x, y, self.apart)
        near = np.flatnonzero(d < self.contact).tolist()
        if self._open:        # an open episode goes on or ends with a sample, not without
            near = sorted(set(near).union(
                j for j in (recent.index[b if a == name else a]
                            for a, b in self._open if name in (a, b)) if d[j] < math.inf))
        for j in near:
            self._episode(t, self._key(name, recent.names[j]), float(d[j]), started, ended)
        return started, ended

    def sample(self, t: float, positions: Mapping[str, Tuple[float, float]]
               ) -> Tuple[List[Tuple[str, str, float]], List[Tuple[str, str, ContactEpisode]]]:
        """Every robot's position [m] at the same instant ``t`` [s] (lockstep): every pair
        once; returns what :meth:`update` does."""
        started: List[Tuple[str, str, float]] = []
        ended: List[Tuple[str, str, ContactEpisode]] = []
        # inlined as in update: lockstep runs it for every pair at every step
        minimum, opened, contact = self.minimum, self._open, self.contact
        for name, other, key in self._every_pair(tuple(positions)):
            here, there = positions[name], positions[other]
            d = math.hypot(here[0] - there[0], here[1] - there[1])
            best = minimum.get(key)
            if best is None or d < best[0]:
                minimum[key] = (d, t)
            if d < contact or key in opened:
                self._episode(t, key, d, started, ended)
        return started, ended

    def _every_pair(self, names: Tuple[str, ...]) -> List[Tuple[str, str, Tuple[str, str]]]:
        """Every pair of ``names`` once, in their order, with the pair's key (kept for the
        next call with the same robots)."""
        if self._pairs_of_all[0] != names:
            self._pairs_of_all = (names, [(a, b, self._key(a, b))
                                          for i, a in enumerate(names) for b in names[i + 1:]])
        return self._pairs_of_all[1]

    def _episode(self, t: float, key: Tuple[str, str], d: float,
                 started: List[Tuple[str, str, float]],
                 ended: List[Tuple[str, str, ContactEpisode]]) -> None:
        """The pair ``key`` at distance ``d`` [m] at ``t`` [s]: an episode below the contact
        distance starts, goes on or ends."""
        episode = self._open.get(key)
        if d < self.contact:
            if episode is None:
                self._open[key] = _Open(t, t, d, t)
                started.append((key[0], key[1], d))
            else:
                episode.last = t
                if d < episode.minimum:
                    episode.minimum, episode.time = d, t
        elif episode is not None:
            done = ContactEpisode(episode.start, episode.last, episode.minimum,
                                  episode.time)
            self.episodes.setdefault(key, []).append(done)
            del self._open[key]
            ended.append((key[0], key[1], done))

    def _key(self, a: str, b: str) -> Tuple[str, str]:
        rank = self._rank
        ka, kb = (rank.get(a, len(rank)), a), (rank.get(b, len(rank)), b)
        return (a, b) if ka < kb else (b, a)

    def report(self) -> SeparationReport:
        """Everything so far (open episodes end at their last sample)."""
        pairs = []
        rank = self._rank
        self._recent.fold_into(self.minimum, self._key)
        for key in sorted(self.minimum, key=lambda k: (rank.get(k[0], len(rank)), k[0],
                                                       rank.get(k[1], len(rank)), k[1])):
            episodes = list(self.episodes.get(key, []))
            open_episode = self._open.get(key)
            if open_episode is not None:
                episodes.append(ContactEpisode(open_episode.start, open_episode.last,
                                               open_episode.minimum, open_episode.time))
            d, t = self.minimum[key]
            pairs.append(PairSeparation(key[0], key[1], d, t, tuple(episodes)))
        return SeparationReport(self.contact, tuple(pairs))


def slot_spacing(offsets: Sequence[Tuple[float, float]], names: Sequence[str],
                 within: float = math.inf) -> List[Tuple[str, str, float]]:
    """The closest pair of slots (offsets in the leader frame) and every pair closer than
    ``within`` [m], closest first, with their distances [m] (every pair when ``within`` is
    inf). A sweep along x: each slot is compared only with those less than the distance
    sought to its right, so 10 000 slots are not 5e7 pairs."""
    count = len(names)
    if count < 2:
        return []
    if not math.isfinite(within):
        out = [(names[i], names[j], math.hypot(offsets[i][0] - offsets[j][0],
                                               offsets[i][1] - offsets[j][1]))
               for i, j in combinations(range(count), 2)]
        return sorted(out, key=lambda item: item[2])
    order = sorted(range(count), key=lambda i: offsets[i][0])
    best: Tuple[float, int, int] = (math.inf, -1, -1)
    close: List[Tuple[str, str, float]] = []
    for a, i in enumerate(order):
        xi, yi = offsets[i]
        for j in order[a + 1:]:
            dx = offsets[j][0] - xi
            if dx >= max(within, best[0]):
                break
            d = math.hypot(dx, offsets[j][1] - yi)
            first, second = (i, j) if i < j else (j, i)
            if d < within:
                close.append((names[first], names[second], d))
            if d < best[0]:
                best = (d, first, second)
    out = sorted(close, key=lambda item: item[2])
    if best[1] >= 0 and not any(d == best[0] for _, _, d in out):
        out.insert(0, (names[best[1]], names[best[2]], best[0]))
    return out
