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

import math

import numpy as np


class Clocks:
    """Clocks of ``n`` device slots (slots beyond those started are idle)."""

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

    def _refresh(self, idx=None) -> None:
        if idx is None:
            self._fire_at = self.snap(self.scheduled())
            self._send_at = self.snap(self.send_at)
            return
        idx = _index(idx)
        t = self.phase[idx] + self.count[idx] * self.period[idx]
        t = np.where(self.running[idx] & (self.count[idx] < self.limit[idx]), t, np.inf)
        self._fire_at[idx] = self.snap(t)
        self._send_at[idx] = self.snap(self.send_at[idx])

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
        self._refresh(idx)

    def stop(self, idx: np.ndarray) -> None:
        self.running[idx] = False
        self.send_at[idx] = np.inf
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
        return float(min(np.min(self._fire_at, initial=np.inf),
                         np.min(self._send_at, initial=np.inf)))

    def due_fire(self, t: float) -> np.ndarray:
        return np.flatnonzero(self._fire_at <= t)

    def due_send(self, t: float) -> np.ndarray:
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
        period = self.period[idx]
        if self.spec.tick <= 0:
            interval = period
        else:
            interval = t - self.last_fire[idx]
        dt = np.where(first, 0.0, interval * self.rate[idx])
        self.last_fire[idx] = t
        count = count + 1
        self.count[idx] = count
        send = t + period / 2
        self.send_at[idx] = send
        # the next execution and broadcast (``_refresh`` on the values at hand)
        nxt = self.phase[idx] + count * period
        nxt = np.where(self.running[idx] & (count < self.limit[idx]), nxt, np.inf)
        self._fire_at[idx] = self.snap(nxt)
        self._send_at[idx] = self.snap(send)
        return dt, first

    def sent(self, idx: np.ndarray) -> None:
        self.send_at[idx] = np.inf
        self._send_at[idx] = np.inf


def _index(idx):
    """A slice for a contiguous range of devices (the whole swarm firing): the
    same rows, read and written without a gather."""
    from .store import spans

    if isinstance(idx, np.ndarray) and idx.ndim == 1 and idx.dtype.kind in "iu":
        sl = spans(idx)
        if sl is not None:
            return sl
    return idx
