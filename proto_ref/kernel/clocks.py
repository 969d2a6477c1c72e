"""Per-device clocks, as MIT Proto's FixedIntervalTime had them.

Each device has a true period drawn once in ``period +- period_variance``,
an internal clock rate drawn once in ``1 +- rate_variance`` (the device
measures ``dt`` in its own clock: true interval times rate) and a start
phase drawn in ``[0, period)``; ``synchronous`` gives every device the
nominal period, rate 1 and phase 0, so round k fires at exactly
``k * period``. A device transmits its exports halfway between two
executions (``fire + period / 2``).

Everything is an array over devices; the event loop asks for the next
instant and the devices due then, so the devices that fire together run
as one VM batch. With ``tick > 0`` event times are rounded up to the
scheduler's resolution (as MIT Proto's simulator stepped time), which is
what lets thousands of free-running devices share batches.
"""

from __future__ import annotations

import heapq
import math

import numpy as np


class Clocks:
    """Clocks of ``n`` device slots (slots beyond those started are idle)."""

    # below this many free-running devices a scan of every device costs less
    # than the agenda (about period / tick instants a round)
    AGENDA_MIN = 2048
    AGENDA_MIN_SYNC = 0

    def __init__(self, n: int, clock, rng: np.random.Generator):
        self.spec = clock
        self.rng = rng
        self.period = np.full(n, float(clock.period))
        self.rate = np.ones(n)
        self.phase = np.zeros(n)
        self.count = np.zeros(n, dtype=np.int64)     # executions done
        self.last_fire = np.full(n, np.nan)           # true time of the last execution
        self.send_at = np.full(n, np.inf)             # pending broadcast (true time)
        self.running = np.zeros(n, dtype=bool)
        self.limit = np.full(n, np.iinfo(np.int64).max, dtype=np.int64)
        # the snapped next execution and broadcast of every device, kept up to
        # date row by row (every instant asks for them; only the rows that
        # fired, sent, started or stopped change)
        self._fire_at = np.full(n, np.inf)
        self._send_at = np.full(n, np.inf)
        # with a scheduler tick the devices share a few instants a round: the
        # rows due at each are kept by instant (Agenda) instead of scanning
        # every device at every instant; without one each device has its own
        # (synchronous clocks: one instant a round for the whole swarm, two
        # buckets instead of two scans a round at any size)
        kept = n >= self.AGENDA_MIN_SYNC if clock.synchronous else \
            (clock.tick > 0 and n >= self.AGENDA_MIN)
        self._fires = Agenda(n) if kept else None
        self._sends = Agenda(n) if kept else None
        self._uniform = True      # one period for every device (a scalar in ``fire``)
        self._unit_rate = True    # every internal clock at rate 1
        self._all_running = False

    def _set_fire(self, idx, t, ordered: bool = False) -> None:
        self._fire_at[idx] = t
        if self._fires is not None:
            self._fires.push(idx, t, ordered)

    def _set_send(self, idx, t, ordered: bool = False) -> None:
        self._send_at[idx] = t
        if self._sends is not None:
            self._sends.push(idx, t, ordered)

    def _refresh(self, idx=None) -> None:
        if idx is None:
            idx = np.arange(len(self.count))
            self._set_fire(idx, self.snap(self.scheduled()))
            self._set_send(idx, self.snap(self.send_at))
            return
        idx = _index(idx)
        t = self.phase[idx] + self.count[idx] * self.period[idx]
        t = np.where(self.running[idx] & (self.count[idx] < self.limit[idx]), t, np.inf)
        self._set_fire(idx, self.snap(t))
        self._set_send(idx, self.snap(self.send_at[idx]))

    def _shape(self) -> None:
        """What ``fire`` may take as uniform (recomputed when clocks start or stop)."""
        self._uniform = bool(self.period.size) and float(self.period.min()) == float(self.period.max())
        self._unit_rate = bool((self.rate == 1.0).all())
        self._all_running = bool(self.running.all())

    def set_limit(self, idx, limit) -> None:
        """Devices ``idx`` stop after ``limit`` executions (``idx`` None: all)."""
        if idx is None:
            self.limit[:] = limit
        else:
            self.limit[idx] = limit
        self._refresh(None if idx is None else np.asarray(idx))

    def start(self, idx: np.ndarray, t: float) -> None:
        """Start the clocks of devices ``idx`` at time ``t`` (random phases)."""
        idx = np.asarray(idx, dtype=np.int64)
        c = self.spec
        if c.synchronous:
            # the next instant on the global grid k * period
            k = math.ceil(t / c.period - 1e-12) if t > 0 else 0
            self.phase[idx] = k * c.period
        else:
            m = idx.size
            self.phase[idx] = t + self.rng.uniform(0.0, c.period, m)
            if c.period_variance > 0:
                p = self.rng.uniform(c.period - c.period_variance, c.period + c.period_variance, m)
                self.period[idx] = np.maximum(p, 1e-6)
            if c.rate_variance > 0:
                self.rate[idx] = self.rng.uniform(1 - c.rate_variance, 1 + c.rate_variance, m)
        self.count[idx] = 0
        self.last_fire[idx] = np.nan
        self.send_at[idx] = np.inf
        self.running[idx] = True
        self._shape()
        self._refresh(idx)

    def stop(self, idx: np.ndarray) -> None:
        self.running[idx] = False
        self.send_at[idx] = np.inf
        self._shape()
        self._refresh(idx)

    def scheduled(self) -> np.ndarray:
        """True time of each device's next execution (inf when idle or done)."""
        t = self.phase + self.count * self.period
        return np.where(self.running & (self.count < self.limit), t, np.inf)

    def snap(self, t):
        """Event times at the scheduler's resolution (rounded up to a tick)."""
        tick = self.spec.tick
        if tick <= 0:
            return t
        return np.ceil(np.asarray(t) / tick - 1e-9) * tick

    def next_instant(self) -> float:
        if self._fires is not None:
            return min(self._fires.first(self._fire_at), self._sends.first(self._send_at))
        return float(min(np.min(self._fire_at, initial=np.inf),
                         np.min(self._send_at, initial=np.inf)))

    def due_fire(self, t: float) -> np.ndarray:
        """The devices whose execution is due at ``t``, ascending."""
        if self._fires is not None:
            return self._fires.due(t, self._fire_at)
        return np.flatnonzero(self._fire_at <= t)

    def due_send(self, t: float) -> np.ndarray:
        """The devices whose broadcast is due at ``t``, ascending."""
        if self._sends is not None:
            return self._sends.due(t, self._send_at)
        return np.flatnonzero(self._send_at <= t)

    def fire(self, idx: np.ndarray, t: float):
        """Mark ``idx`` as executing at ``t``; return (dt, first) for the batch.

        ``dt`` is the time since the device's previous execution measured by
        its own clock, 0 at its first. Without a tick the interval is the
        device's period exactly (no rounding from ``k * period`` sums).
        """
        idx = _index(idx)
        count = self.count[idx]
        first = count == 0
        # (a uniform period is read as a scalar and a unit rate not at all:
        # the same floats as the per-device gathers give)
        period = self.period[0] if self._uniform else self.period[idx]
        if self.spec.tick <= 0:
            interval = np.full(count.shape, period) if self._uniform \
                else np.array(self.period[idx], dtype=float)
        else:
            interval = t - self.last_fire[idx]
        if not self._unit_rate:
            interval = interval * self.rate[idx]
        dt = np.where(first, 0.0, interval) if first.any() else interval
        self.last_fire[idx] = t
        count = count + 1
        self.count[idx] = count
        send = t + period / 2
        self.send_at[idx] = send
        # the next execution and broadcast (``_refresh`` on the values at hand)
        nxt = self.phase[idx] + count * period
        due = count < self.limit[idx]
        if not self._all_running:
            due &= self.running[idx]
        if not due.all():
            nxt = np.where(due, nxt, np.inf)
        # (rows the agenda handed out are ascending: not checked again)
        ordered = self._fires is not None and idx is self._fires.last
        self._set_fire(idx, self.snap(nxt), ordered)
        self._set_send(idx, self.snap(send), ordered)
        return dt, first

    def sent(self, idx: np.ndarray) -> None:
        self.send_at[idx] = np.inf
        self._send_at[idx] = np.inf   # (no instant to keep in the agenda)
        if self._sends is not None:
            self._sends.touch()


class Agenda:
    """The devices due at each instant, kept by instant (a heap of instants).

    ``current`` (the clocks' snapped times) stays the truth: every time set
    is pushed here with its rows, and a row is due at an instant only while
    its current time is that instant, so rows whose time changed since (they
    fired, stopped, restarted) are dropped when their old instant is read.
    ``due(t)`` is exactly ``flatnonzero(current <= t)``; what it returns is
    kept until read again, so rows that do not act on it stay due.
    """

    def __init__(self, n: int):
        self.n = n
        self.at: dict = {}       # instant -> list of row arrays (each ascending)
        self.heap: list = []
        # ``current`` changes only through ``push`` and ``touch``: an instant
        # checked since is not checked again
        self.gen = 0
        self.checked: dict = {}  # instant -> gen it was checked at
        self.last = None         # the rows ``due`` returned last (ascending)

    def touch(self) -> None:
        """``current`` was changed without a push (times set to inf)."""
        self.gen += 1

    def push(self, idx, times, ordered: bool = False) -> None:
        """Rows ``idx`` are now due at ``times`` (``ordered``: ``idx`` is known
        ascending and distinct)."""
        self.gen += 1
        if isinstance(idx, slice):
            idx = np.arange(idx.start, idx.stop)
        times = np.asarray(times, dtype=float)
        if times.ndim == 0:
            if math.isfinite(float(times)) and len(idx):
                self._add(float(times), idx, ordered)
            return
        if not times.size:
            return
        lo, hi = float(times.min()), float(times.max())
        if lo == hi:
            if math.isfinite(lo):
                self._add(lo, idx, ordered)
            return
        keep = np.isfinite(times)
        idx, times = idx[keep], times[keep]
        order = np.argsort(times, kind="stable")   # rows stay ascending within an instant
        values, start = np.unique(times[order], return_index=True)
        bounds = list(start) + [len(order)]
        for k, v in enumerate(values):
            self._add(float(v), idx[order[bounds[k]:bounds[k + 1]]], ordered)

    def _add(self, t: float, rows, ordered: bool = False) -> None:
        rows = np.asarray(rows, dtype=np.int64)
        if not ordered and rows.shape[0] > 1 and not bool((rows[1:] > rows[:-1]).all()):
            rows = np.unique(rows)   # (fault devices in any order)
        got = self.at.get(t)
        if got is None:
            self.at[t] = [rows]
            heapq.heappush(self.heap, t)
        else:
            got.append(rows)

    def _valid(self, t: float, current) -> list:
        """The rows still due at instant ``t`` (its entries, stale rows dropped)."""
        if self.checked.get(t) == self.gen:
            return self.at[t]
        kept = []
        for rows in self.at[t]:
            ok = current[rows] == t
            if ok.all():
                kept.append(rows)
            elif ok.any():
                kept.append(rows[ok])
        self.at[t] = kept
        self.checked[t] = self.gen
        return kept

    def first(self, current) -> float:
        """The earliest instant some row is still due at (inf: none)."""
        heap = self.heap
        while heap:
            t = heap[0]
            if self._valid(t, current):
                return t
            heapq.heappop(heap)
            del self.at[t]
            self.checked.pop(t, None)
        return math.inf

    def due(self, t: float, current) -> np.ndarray:
        parts, times = [], []
        heap = self.heap
        while heap and heap[0] <= t:
            u = heapq.heappop(heap)
            got = self._valid(u, current)
            del self.at[u]
            if not got:
                self.checked.pop(u, None)
            if got:
                parts.extend(got)
                times.append((u, got))
        for u, got in times:   # kept until they act on it (a fire or a send moves them)
            self.at[u] = got
            heapq.heappush(heap, u)
        if not parts:
            return np.zeros(0, dtype=np.int64)
        if len(parts) == 1:
            self.last = parts[0]
        else:   # several entries (a refresh re-pushed rows): merged by a mask, not a sort
            due = np.zeros(self.n, dtype=bool)
            for rows in parts:
                due[rows] = True
            self.last = np.flatnonzero(due)
        return self.last


def _index(idx):
    """A slice for a contiguous range of devices (the whole swarm firing): the
    same rows, read and written without a gather."""
    from .store import spans

    if isinstance(idx, np.ndarray) and idx.ndim == 1 and idx.dtype.kind in "iu":
        sl = spans(idx)
        if sl is not None:
            return sl
    return idx
