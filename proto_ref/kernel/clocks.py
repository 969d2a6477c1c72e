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

Under numba's backend a batch of free-running clocks fires by one compiled
loop over its rows (``fire_rows``, the same operations as the numpy path),
and with a tick the next instant and the devices due at it are read off a
calendar of the ticks ahead (calendar.py) that loop keeps, not found by a
pass over every device.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from . import calendar
from ..runtime import nonzero_count
from .compiled import prefetch_write
from .store import spans


def _owed_array(name: str):
    """An array attribute of ``Clocks`` the synchronous cycle may owe writes
    to (``Clocks._owed``): paid before it is handed out or replaced."""
    def get(self):
        if self._owed is not None:
            self._pay()
        return self.__dict__[name]

    def put(self, value):
        if self._owed is not None:
            self._pay()
        self.__dict__[name] = value

    return property(get, put)


class Clocks:
    """Clocks of ``n`` device slots (slots beyond those started are idle)."""

    # The synchronous cycle's writes of its last firing and broadcast, not
    # made yet: (first row, end row, count, pending broadcast, last
    # execution, snapped next execution, snapped next broadcast) of the
    # cycle's span (``_fire_cycle``). A round writes the same one value of
    # each to every row (at 10^6 devices a pass over 64 MB of state lines
    # and three 8 MB arrays a round, the lines' two words a cache miss
    # each) while nothing reads them: a synchronous round answers its
    # instants from the cycle and a broadcast stamps its one time
    # (``last_fire_over``). They are written (the latest values: what every
    # round's writes leave; by one pass, ``cycle_span``, where the clocks
    # are compiled, else numpy's five writes, two of them over the state
    # lines: ~20 ms a round of the fused backend at 10^6) as soon as any of
    # these arrays is asked for (``_owed_array``), or the cycle is left.
    _owed = None
    OWE = True   # (False: written every round, as by the pass)
    count = _owed_array("_c_count")
    send_at = _owed_array("_c_send_at")
    last_fire = _owed_array("_c_last_fire")
    _fire_at = _owed_array("_c_fire_at")
    _send_at = _owed_array("_c_send_snap")
    _state = _owed_array("_c_state")
    _istate = _owed_array("_c_istate")

    def _pay(self) -> None:
        """The owed writes made (``_owed``)."""
        owed, self._owed = self._owed, None
        d = self.__dict__
        a, b, count, send, t, tf, ts = owed
        if self._compiled:
            cycle_span(d["_c_state"], d["_c_istate"], d["_c_last_fire"], d["_c_fire_at"],
                       d["_c_send_snap"], a, b, count, send, t, tf, ts)
            return
        # (numpy's writes of the cycle's firing, as ``_fire_cycle`` made them)
        d["_c_last_fire"][a:b] = t
        d["_c_send_at"][a:b] = send
        d["_c_count"][a:b] = count
        d["_c_fire_at"][a:b] = tf
        d["_c_send_snap"][a:b] = ts

    def count_owed(self, rows):
        """The one count the cycle owes every row of ``rows`` (an array of
        rows within its span; a slice ``(a, b)`` as ``(start, stop)``), or
        None (then ``count`` says)."""
        owed = self._owed
        if owed is None:
            return None
        if type(rows) is tuple:
            a, b = rows
        else:
            sl = spans(rows)
            if sl is None:
                return None
            a, b = sl.start, sl.stop
        return owed[2] if owed[0] <= a and b <= owed[1] else None

    def last_fire_over(self, at):
        """``last_fire[at]``; the one time the cycle owes every row of ``at``
        where ``at`` is its span (a float: the same values, not paid)."""
        owed = self._owed
        if (owed is not None and type(at) is slice and at.start == owed[0]
                and at.stop == owed[1] and at.step is None):
            return owed[4]
        return self.last_fire[at]

    # below this many free-running devices a scan of every device costs less
    # than the agenda (about period / tick instants a round)
    AGENDA_MIN = 2048
    AGENDA_MIN_SYNC = 0
    # clocks of unequal periods drift apart: a batch's next instants spread
    # over a few ticks (each push sorted by instant) and an instant's rows
    # come from several batches (merged by a mask over every device), so
    # the agenda costs more than the scan at every size measured (swarmbot
    # clocks alone, 10^4 x 100 rounds: 0.22 s against 0.11 s; 10^5: 0.9 s
    # against 0.5 s; even at 10^6, or 100 instants a round): scanned
    AGENDA_MIN_VARIED = 1 << 62

    def __init__(self, n: int, clock, rng: np.random.Generator):
        self.spec = clock
        self.rng = rng
        # what ``fire`` reads and writes of a device, side by side in one
        # 64-byte line (columns of ``_state``): a batch's rows are spread
        # over the swarm, and between two instants the deliveries push the
        # clocks out of the caches, so each array of its own cost a cache
        # miss a row (fire ~5x slower than with the arrays in the caches)
        state = _aligned((n, STATE_WIDTH))
        self._state = state
        self._istate = state.view(np.int64)   # (the integer columns' view, made once)
        self.count = state.view(np.int64)[:, 0]       # executions done
        self.period = state[:, 1]
        self.period[:] = float(clock.period)
        self.rate = state[:, 2]
        self.rate[:] = 1.0
        self.phase = state[:, 3]
        # the last broadcast scheduled (true time); pending only while its
        # snapped time (``_send_at``) is finite: ``sent`` clears only that one
        # (the state line is not touched again between an execution and its
        # broadcast, so a broadcast costs no miss on it)
        self.send_at = state[:, 4]
        self.send_at[:] = np.inf
        # (contiguous: a blackboard reads every device's, as its values' stamps)
        self.last_fire = np.full(n, np.nan)           # true time of the last execution
        self.running = np.zeros(n, dtype=bool)
        self.limit = state.view(np.int64)[:, 5]
        self.limit[:] = np.iinfo(np.int64).max
        # with a scheduler tick the devices share a few instants a round: the
        # rows due at each are kept by instant (Agenda) instead of scanning
        # every device at every instant; without one each device has its own
        # (synchronous clocks: one instant a round for the whole swarm, two
        # buckets instead of two scans a round at any size)
        least = self.AGENDA_MIN if clock.period_variance <= 0 else self.AGENDA_MIN_VARIED
        kept = n >= self.AGENDA_MIN_SYNC if clock.synchronous else \
            (clock.tick > 0 and n >= least)
        # the snapped next execution and broadcast of every device, kept up to
        # date row by row (every instant asks for them; only the rows that
        # fired, sent, started or stopped change). Where the compiled clocks
        # keep a calendar (no agenda, a tick) and scan no array, the
        # execution's is moved into the state line (``compiled``: fire
        # writes it with the rest; numpy's scans read it contiguous)
        self._fire_at = np.empty(n)
        self._send_at = np.empty(n)
        self._fire_at[:] = np.inf
        self._send_at[:] = np.inf
        self._fires = Agenda(n) if kept else None
        self._sends = Agenda(n) if kept else None
        self._uniform = True      # one period for every device (a scalar in ``fire``)
        self._unit_rate = True    # every internal clock at rate 1
        self._all_running = False

    def _set_fire(self, idx, t, ordered: bool = False, rows=None) -> None:
        if self._cyc is not None:
            self._uncycle()
        self._fire_moves += 1
        if self._cal is not None:
            self._drop_calendar()   # (a time written by numpy: the calendar is filled anew)
        _set(self._fire_at, self._fires, idx, t, ordered, rows)

    def _set_send(self, idx, t, ordered: bool = False, rows=None) -> None:
        if self._cyc is not None:
            self._uncycle()
        self._send_moves += 1
        if self._cal is not None:
            self._drop_calendar()
        _set(self._send_at, self._sends, idx, t, ordered, rows)

    # writes to the snapped next executions / broadcasts so far, and
    # (fire moves, send moves, least execution, least broadcast) as the last
    # scan of ``next_instant`` found them: an instant at which only
    # broadcasts are due (or only executions) then asks the other array
    # nothing, while it did not move (a broadcast going out, ``sent``,
    # never brings an execution forward)
    _fire_moves = 0
    _send_moves = 0
    _least_seen = None

    def _refresh(self, idx=None) -> None:
        if idx is None:
            idx = np.arange(len(self.count))
            self._set_fire(idx, self.snap(self.scheduled()))
            self._set_send(idx, self.snap(self._pending_send(idx)))
            return
        idx = _index(idx)
        t = self.phase[idx] + self.count[idx] * self.period[idx]
        t = np.where(self.running[idx] & (self.count[idx] < self.limit[idx]), t, np.inf)
        self._set_fire(idx, self.snap(t))
        self._set_send(idx, self.snap(self._pending_send(idx)))

    def _pending_send(self, idx) -> np.ndarray:
        """The pending broadcast of devices ``idx`` (true time; inf: none):
        ``send_at`` where its snapped time is still set (not sent since)."""
        return np.where(self._send_at[idx] == np.inf, np.inf, self.send_at[idx])

    def _shape(self) -> None:
        """What ``fire`` may take as uniform (recomputed when clocks start or stop)."""
        least = float(self.period.min()) if self.period.size else math.inf
        self._uniform = bool(self.period.size) and least == float(self.period.max())
        self._least_period = least
        self._unit_rate = bool((self.rate == 1.0).all())
        self._all_running = bool(self.running.all())

    _least_period = math.inf   # (of every device slot: ``_shape`` keeps it)

    def apart(self, t: float):
        """(executions, broadcast): at instant ``t`` no device is due to execute
        less than the first after its last execution, nor to broadcast less
        than the second after it (true times, less a margin for the tick's
        rounding and the floats'). A device's executions are ``phase + k *
        period`` and its broadcast half a period after one, each snapped up
        by less than a tick (``snap``), and a device executes at the instant
        it is due (the least instant: ``next_instant``)."""
        tick = max(float(self.spec.tick), 0.0)
        slack = 1e-6 * tick + 1e-9 * max(1.0, abs(t))
        p = self._least_period
        return p - tick - slack, p / 2 - slack

    def set_limit(self, idx, limit) -> None:
        """Devices ``idx`` stop after ``limit`` executions (``idx`` None: all)."""
        if idx is None:
            self.limit[:] = limit
        else:
            self.limit[idx] = limit
        kept = self._kept
        self.serial += 1
        self._cyc_missed = None
        self._least_limit = int(self.limit.min()) if self.limit.size else 0
        self._all_below = bool((self.count < self.limit).all())
        if kept is not None and kept[1] == self.serial - 1:
            # (a new limit moves no count and no phase: the recurring batch
            # keeps its one count, with its rows' least limit read anew, so a
            # run's first round fires as the others do, not by the gathers)
            rows = kept[0]
            least = int(self.limit[_index(rows)].min()) if len(rows) else kept[2][2]
            self._kept = (rows, self.serial, kept[2][:2] + (least,))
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
        self.serial += 1
        self._cyc_missed = None
        self._shape()
        self._refresh(idx)

    def stop(self, idx: np.ndarray) -> None:
        self.running[idx] = False
        self.send_at[idx] = np.inf
        self.serial += 1
        self._cyc_missed = None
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
        if isinstance(t, float) and math.isfinite(t):
            # (one time: the same float operations without numpy's 0-d arrays)
            return math.ceil(t / tick - 1e-9) * tick
        return np.ceil(np.asarray(t) / tick - 1e-9) * tick

    def next_instant(self) -> float:
        cyc = self._cyc
        if cyc is not None:   # (the cycle's two instants: what the agendas would answer)
            return min(cyc[2], cyc[3])
        if self._cal is not None and self.compiled:   # (the calendar filled: read off it)
            return self._calendar_instant()
        if self._fires is not None:
            return min(self._fires.first(self._fire_at), self._sends.first(self._send_at))
        if not self._fire_at.size:
            return math.inf
        if self.compiled:
            t = self._scan_compiled()
            if t is not None:
                return t
        f, s = _least(self._fire_at), _least(self._send_at)
        self._least_seen = (self._fire_moves, self._send_moves, f, s)
        return float(min(f, s))

    def _scan_compiled(self):
        """``next_instant`` without an agenda by one compiled pass over both
        arrays (``scan_due``), which also finds the rows at each least, so
        the instant's ``due_fire`` and ``due_send`` scan nothing again; None
        where some time is NaN (numpy's answer then)."""
        n = self._fire_at.shape[0]
        if self._due_rows is None or self._due_rows.shape[1] != n:
            self._due_rows = np.empty((2, n), dtype=np.int64)
        if self.spec.tick > 0:
            if self._cal_wait > 0:
                self._cal_wait -= 1
            elif self._fill_calendar():
                return self._calendar_instant()
        f, s, nf, ns, nan = scan_due(self._fire_at, self._send_at, self._due_rows)
        if nan or f == 0.0 or s == 0.0:
            # (NaN: numpy's reduction says which; a zero least: its sign as
            # numpy's minimum picks it among 0.0 and -0.0)
            self._found = None
            return None
        self._least_seen = (self._fire_moves, self._send_moves, f, s)
        self._found = (self._fire_moves, self._send_moves, nf, ns, None)
        return min(f, s)

    # (fire moves, send moves, rows at the least execution, at the least
    # broadcast, where they are) of the last compiled scan (their ids:
    # ``_due_rows``; or the calendar's (bits, execution slot, broadcast slot))
    _found = None
    _due_rows = None

    # The calendar (calendar.py) of the compiled clocks with a tick: (bits,
    # counts) of the executions and broadcasts due at each tick of a ring
    # from tick ``_cal_base`` on, kept by ``fire``'s loop and ``sent``; None
    # while not filled (a time written by numpy drops it). ``_cal_used``:
    # instants it answered since filled; ``_cal_wait``: instants to scan
    # before filling it again (after it could not hold the times, or was
    # dropped as soon as filled: the numpy path writes every instant).
    _cal = None
    _cal_base = -1
    _cal_used = 0
    _cal_wait = 0
    CAL_RING_MAX = 64
    CAL_WAIT = 64

    def _calendar_instant(self) -> float:
        """``next_instant`` read off the calendar: the least execution and
        broadcast, and how many devices are at each (what ``scan_due``
        answers; their ids read off their slots by ``due_fire`` and
        ``due_send``)."""
        bits, count = self._cal
        f, s, nf, ns, kf, ks = calendar.next_due(bits, count, self._cal_base, self._fire_at,
                                                 self._send_at)
        if kf >= 0 or ks >= 0:   # (nothing is due before the least tick)
            self._cal_base = min(kf, ks) if kf >= 0 and ks >= 0 else max(kf, ks)
        self._cal_used += 1
        moves = (self._fire_moves, self._send_moves)
        self._least_seen = moves + (f, s)
        mask = count.shape[1] - 1
        self._cal_send = ks & mask if ks >= 0 else -1
        # (the rows are read off their slots when asked: due_fire, due_send)
        self._found = moves + (nf, ns, (bits, kf & mask, self._cal_send))
        return min(f, s)

    # the calendar's slot of the broadcasts ``_found`` holds (-1: none), and
    # (the array ``due_send`` handed out of it, send moves then)
    _cal_send = -1
    _handed = None

    def _fill_calendar(self) -> bool:
        """The calendar filled from the times as they are; False where they
        do not fit one ring (NaN, not positive, too far apart)."""
        tick = float(self.spec.tick)
        lo, hi, ok = calendar.span(self._fire_at, self._send_at, tick)
        if not ok:
            self._cal_wait = self.CAL_WAIT
            return False
        if lo > hi:
            lo = hi = 1   # (nothing due: an empty ring)
        longest = float(self.period.max()) if self.period.size else 0.0
        # (a device is next due at most a period and a tick ahead: twice that)
        need = max(hi - lo + 1, 2 * math.ceil(longest / tick) + 4)
        ring = 1 << (need - 1).bit_length()
        if ring > self.CAL_RING_MAX:
            self._cal_wait = self.CAL_WAIT
            return False
        words = (self._fire_at.shape[0] + 63) >> 6
        bits = np.empty((2, ring, words), dtype=np.uint64)
        count = np.empty((2, ring), dtype=np.int64)
        calendar.fill(self._fire_at, self._send_at, tick, bits, count)
        self._cal = (bits, count)
        self._cal_base = lo
        self._cal_used = 0
        return True

    def _drop_calendar(self) -> None:
        if self._cal_used < 2:
            self._cal_wait = self.CAL_WAIT   # (dropped as soon as filled: the next would be too)
        self._cal = None

    def _found_rows(self, found, a: int) -> np.ndarray:
        """The rows the last compiled scan found at the least execution (``a``
        0) or broadcast (1): copied from the scan's, or read off the
        calendar's slot."""
        at = found[4]
        if at is None:
            return self._due_rows[a, :found[2 + a]].copy()   # (the scan's rows at the least)
        rows = np.empty(found[2 + a], dtype=np.int64)
        calendar.rows(at[0], a, at[1 + a], rows)
        return rows

    def due_fire(self, t: float) -> np.ndarray:
        """The devices whose execution is due at ``t``, ascending."""
        cyc = self._cyc
        if cyc is not None:
            return cyc[0] if cyc[2] <= t else _NONE
        if self._fires is not None:
            return self._fires.due(t, self._fire_at)
        seen = self._least_seen
        if seen is not None and seen[0] == self._fire_moves:
            if seen[2] > t:
                return _NONE   # (none is due before the least, unmoved since)
            found = self._found
            if found is not None and found[0] == self._fire_moves and seen[2] == t:
                return self._found_rows(found, 0)
        return (self._fire_at <= t).nonzero()[0]   # (flatnonzero's answer, one call)

    def due_send(self, t: float) -> np.ndarray:
        """The devices whose broadcast is due at ``t``, ascending."""
        cyc = self._cyc
        if cyc is not None:
            return cyc[0] if cyc[3] <= t else _NONE
        if self._sends is not None:
            return self._sends.due(t, self._send_at)
        seen = self._least_seen
        if seen is not None and seen[1] == self._send_moves:
            if seen[3] > t:
                return _NONE
            found = self._found
            if found is not None and found[1] == self._send_moves and seen[3] == t:
                rows = self._found_rows(found, 1)
                self._handed = (rows, self._send_moves)
                return rows
        return (self._send_at <= t).nonzero()[0]

    def fire(self, idx: np.ndarray, t: float):
        """Mark ``idx`` as executing at ``t``; return (dt, first) for the batch.

        ``dt`` is the time since the device's previous execution measured by
        its own clock, 0 at its first. Without a tick the interval is the
        device's period exactly (no rounding from ``k * period`` sums).
        """
        rows = idx
        cyc = self._cyc
        if cyc is not None and rows is cyc[0]:
            got = self._fire_cycle(rows, t, cyc)
            if got is not None:
                return got
        idx = _index(idx)
        m = len(rows)
        same = self._same_count(rows)
        if same is None and self.fires_compiled():
            return self._fire_compiled(rows, t)
        if same is None:
            count = self.count[idx]
            first = count == 0
            any_first = nonzero_count(first) != 0   # (first.any(), a fifth of its time)
        else:   # (every row at one count: the same arrays as the gathers give)
            any_first = same[0] == 0
            first = np.ones(m, dtype=bool) if any_first else self._none_first(m)
        if self.watch >= 0:
            self._tallied(rows, int(np.count_nonzero(count == self.watch)) if same is None
                          else (m if same[0] == self.watch else 0))
        # (a uniform period is read as a scalar and a unit rate not at all:
        # the same floats as the per-device gathers give)
        period = self.period[0] if self._uniform else self.period[idx]
        if self.spec.tick <= 0:
            interval = self._uniform_interval(m, period) if self._uniform \
                else np.array(self.period[idx], dtype=float)
        else:
            interval = t - self.last_fire[idx]
        if not self._unit_rate:
            interval = interval * self.rate[idx]
        dt = np.where(first, 0.0, interval) if any_first else interval
        self.last_fire[idx] = t
        send = t + period / 2
        self.serial += 1
        if same is None:
            self.send_at[idx] = send
            count = count + 1
            self.count[idx] = count
        else:
            count = same[0] + 1
            self._stamp(idx, count, send)
        # the next execution and broadcast (``_refresh`` on the values at hand)
        if same is not None and same[1] is not None:
            nxt = same[1] + count * period   # one phase: one instant
        else:
            nxt = self.phase[idx] + count * period
        if same is not None and count < same[2]:
            below, due = True, None   # (under the least limit of the rows: all due)
        elif same is None and m and int(count.max()) < self._least_limit:
            below, due = True, None   # (under every device's limit: all due)
        else:
            due = count < self.limit[idx]
            below = bool(due.all())
            if below:
                due = None
        if not self._all_running:
            due = self.running[idx] if due is None else due & self.running[idx]
            if due.all():
                due = None
        if due is not None:
            nxt = np.where(due, nxt, np.inf)
        self._below = (rows, self.serial, below)
        self._all_below = self._all_below and bool(below)
        if self.spec.synchronous and self._uniform:
            self._keep_count(rows, idx, count, same)
        # (rows the agenda handed out are ascending: not checked again; and
        # pushed as they are, so the same array comes back next round)
        ordered = self._fires is not None and rows is self._fires.last
        self._set_fire(idx, self.snap(nxt), ordered, rows)
        self._set_send(idx, self.snap(send), ordered, rows)
        if (ordered and due is None and same is not None and same[1] is not None
                and self.CYCLE and self.spec.synchronous and self._uniform
                and rows is not self._cyc_missed):
            self._enter_cycle(rows, idx, self.snap(nxt), self.snap(send))
        return dt, first

    # The synchronous cycle. While every scheduled device is in one rows
    # array the agenda handed out, at one count and one phase, firing
    # together (a synchronous swarm's recurring batch), the agendas are not
    # told of each firing and broadcast: ``_cyc`` = [rows, their index, the
    # instant they execute at, the one they broadcast at (inf: sent)] is
    # all they would hold (every other device at no instant), and the
    # instants' questions are answered from it. ``_uncycle`` writes it into
    # fresh agendas before anything else moves a time (``_set``: a start,
    # a stop, a limit, another batch). The snapped times are written as the
    # agendas' pushes write them; a round's ``fire``, ``sent`` and four
    # look-ups then cost a few assignments (``CYCLE`` False: never entered).
    CYCLE = True
    _cyc = None
    _cyc_missed = None   # (rows found not to be every scheduled device)

    def _enter_cycle(self, rows, idx, tf, ts) -> None:
        """Enter the cycle after ``rows`` fired (the agendas just told): when
        no other device is at any instant."""
        m = len(rows)
        if (nonzero_count(self._fire_at != math.inf) != m
                or nonzero_count(self._send_at != math.inf) != m):
            self._cyc_missed = rows
            return
        span = idx.indices(self.count.shape[0]) if type(idx) is slice else None
        span = span[:2] if span is not None and span[2] == 1 else None
        self._cyc = [rows, idx, float(tf), float(ts), span]

    def _uncycle(self) -> None:
        """The agendas as the cycle holds them (each instant's one entry,
        exact), and the cycle left."""
        rows, _idx, tf, ts, _span = self._cyc
        self._cyc = None
        if self._owed is not None:
            self._pay()
        n = self._fire_at.shape[0]
        fires, sends = Agenda(n), Agenda(n)
        for agenda, u in ((fires, tf), (sends, ts)):
            if math.isfinite(u) and len(rows):
                agenda._add(u, rows, ordered=True)
                agenda.checked[u] = agenda.gen
            agenda.known = (rows, agenda.moves, u, False)
        fires.last = rows   # (ascending: handed out by an agenda)
        self._fires, self._sends = fires, sends

    def _fire_cycle(self, rows, t: float, cyc):
        """``fire`` of the cycle's rows (the same values, the agendas' writes
        to the snapped times made here), or None where this firing leaves
        it: not every row at the kept count and phase, some row reaching
        its limit, periods unequal. (Every row of the cycle is running: a
        stop moves its times, which leaves the cycle first; idle slots
        elsewhere change nothing.)"""
        kept = self._kept
        if kept is None or kept[0] is not rows or kept[1] != self.serial:
            return None
        same = kept[2]
        if same[1] is None or not self._uniform or same[0] + 1 >= same[2] or same[0] == 0:
            return None   # (no execution of the cycle's is a first one: the rows fired)
        idx = cyc[1]
        m = len(rows)
        first = self._none_first(m)
        if self.watch >= 0:
            self._tallied(rows, m if same[0] == self.watch else 0)
        period = self.period[0]
        tick = self.spec.tick
        if tick <= 0:
            dt = self._uniform_interval(m, period)
        else:
            dt = t - self.last_fire[idx]
        if not self._unit_rate:
            dt = dt * self.rate[idx]
        send = t + period / 2
        self.serial += 1
        count = same[0] + 1
        tf = same[1] + count * period
        tf, ts = (tf, send) if tick <= 0 else (self.snap(tf), self.snap(send))
        span = cyc[4]
        if span is not None and self.OWE:
            # (the five writes owed, made in one pass over the rows when
            # asked for: the state lines' count and broadcast, the last
            # execution, the snapped times; a previous round's owed ones
            # are overwritten, as its pass would be)
            self._owed = (span[0], span[1], int(count), float(send), float(t), float(tf),
                          float(ts))
        elif span is not None and self.compiled:
            cycle_span(self._state, self._istate, self.last_fire, self._fire_at, self._send_at,
                       span[0], span[1], int(count), float(send), float(t), float(tf),
                       float(ts))
        else:
            self.last_fire[idx] = t
            self._stamp(idx, count, send)
            self._fire_at[idx] = tf
            self._send_at[idx] = ts
        self._below = (rows, self.serial, True)
        self._kept = (rows, self.serial, (count,) + same[1:])
        self._fire_moves += 1
        self._send_moves += 1
        cyc[2], cyc[3] = float(tf), float(ts)
        return dt, first

    # a recurring batch's dt (its clocks' one period) and first (none), kept
    # while its size and the period are: read-only, so a write raises and
    # never reaches a later round (an 8 MB np.full a round fewer at 10^6)
    _interval = None
    _first = None

    def _uniform_interval(self, m: int, period) -> np.ndarray:
        kept = self._interval
        if kept is None or kept[0] != m or kept[1] != period:
            interval = np.full(m, period)
            interval.flags.writeable = False
            kept = self._interval = (m, period, interval)
        return kept[2]

    def _none_first(self, m: int) -> np.ndarray:
        kept = self._first
        if kept is None or kept.shape[0] != m:
            kept = self._first = np.zeros(m, dtype=bool)
            kept.flags.writeable = False
        return kept

    def _stamp(self, idx, count: int, send) -> None:
        """``send_at[idx] = send`` and ``count[idx] = count`` (one count, one
        broadcast time); of a span by the compiled clocks in one pass over
        the state lines (two numpy writes each touch every row's line)."""
        if self.compiled and type(idx) is slice and idx.step is None \
                and isinstance(send, (float, np.floating)):
            a, b, _ = idx.indices(self.count.shape[0])
            stamp_span(self._state, self._state.view(np.int64), a, b, int(count), float(send))
            return
        self.send_at[idx] = send
        self.count[idx] = count

    def fires_compiled(self) -> bool:
        """Whether a batch that is not a recurring one (``_same_count``) fires
        by the compiled loop (``_fire_compiled``)."""
        return (self.compiled and self._fires is None and not self._uniform
                and self._all_running and self.spec.tick > 0)

    def _fire_compiled(self, rows, t: float):
        """``fire`` of free-running clocks of unequal periods, every one
        running, with a scheduler tick and no agenda, by one compiled loop
        over the rows (``fire_rows``): the same values."""
        idx = np.asarray(rows, dtype=np.int64)
        m = len(idx)
        dt = np.empty(m)
        first = np.empty(m, dtype=bool)
        cal = self._cal
        bits, count, base = (cal[0], cal[1], self._cal_base) if cal is not None else _NO_CAL
        below, kept, hits = fire_rows(idx, float(t), self.count, self.period, self.rate,
                                      self.phase, self.last_fire, self.send_at, self._fire_at,
                                      self._send_at, self.limit, float(self.spec.tick),
                                      self._unit_rate, dt, first, bits, count, base, self.watch)
        if cal is not None and not kept:
            self._drop_calendar()
        if self.watch >= 0:
            self._tallied(rows, hits)
        self.serial += 1
        self._fire_moves += 1
        self._send_moves += 1
        self._below = (rows, self.serial, bool(below))
        self._all_below = self._all_below and bool(below)
        return dt, first

    # whether ``fire`` may use the compiled loop (the kernel sets it: under
    # numba's backend, ``compiled.use_compiled``)
    _compiled = False

    @property
    def compiled(self) -> bool:
        return self._compiled

    @compiled.setter
    def compiled(self, on) -> None:
        self._compiled = on = bool(on)
        packed = on and self._fires is None and self.spec.tick > 0
        column = self._state[:, 6]
        if packed != (self._fire_at.base is not None and np.shares_memory(self._fire_at, column)):
            moved = column if packed else np.empty(len(column))
            moved[:] = self._fire_at   # (the same times, in the state line or apart)
            self._fire_at = moved

    # What is known of a recurring batch (synchronous clocks: the whole swarm
    # fires as one array every round) while no clock changed since it fired:
    # (rows, serial, (count, phase or None, least limit)).
    _kept = None
    _below = None
    # every device's count below its limit: true until an execution reaches
    # one (``fire``; ``start`` only lowers counts), made exact by ``set_limit``
    _all_below = True
    _least_limit = np.iinfo(np.int64).max   # (of every device: set_limit keeps it)
    serial = 0   # bumped whenever a count, phase, limit or running flag changes

    def _same_count(self, rows):
        """(count, phase or None, least limit) of ``rows`` when every row is
        known at one count (None: not known)."""
        k = self._kept
        if k is not None and k[0] is rows and k[1] == self.serial:
            return k[2]
        return None

    def _keep_count(self, rows, idx, count, same) -> None:
        """Remember the batch's one count (and phase, and least limit) for its
        next execution, when it has one."""
        if same is not None:
            self._kept = (rows, self.serial, (count,) + same[1:])
            return
        self._kept = None
        if not len(rows):
            return
        c = int(count.min())
        if c != int(count.max()):
            return
        phase = self.phase[idx]
        p0 = phase[0] if float(phase.min()) == float(phase.max()) else None
        self._kept = (rows, self.serial, (c, p0, int(self.limit[idx].min())))

    # The count whose rows a firing tallies (-1: none), and (rows, how many
    # were at it) of the last firing that did: the kernel's slowest round
    # (``Kernel._fired``) read where ``fire`` reads the counts anyway.
    watch = -1
    tally = None

    def _tallied(self, rows, hits: int) -> None:
        self.tally = (rows, hits)
        self.watch = -1

    def below_limit(self, rows) -> bool:
        """Whether every row of ``rows`` is known below its limit of executions
        (its clock counted the last execution and will fire again): the
        answer of the last ``fire`` of the same array, while no clock changed;
        or of every device while none has reached its limit (the members of
        a group, fired before the last one, are known so too)."""
        if self._all_below:
            return True
        b = self._below
        return b is not None and b[0] is rows and b[1] == self.serial and b[2]

    def sent(self, idx: np.ndarray) -> None:
        """Devices ``idx`` broadcast: none pending (``send_at`` is left as it
        is, ``_pending_send``)."""
        cal, handed = self._cal, self._handed
        self._handed = None
        cyc = self._cyc
        if cyc is not None:
            if idx is cyc[0]:   # (the cycle's rows: the agenda's push of no instant)
                self._send_moves += 1
                owed = self._owed
                if owed is not None:   # (owed with the cycle's other writes)
                    self._owed = owed[:6] + (math.inf,)
                else:
                    self._send_at[cyc[1]] = math.inf
                cyc[3] = math.inf
                return
            self._uncycle()
        if cal is not None and self.compiled:
            if (handed is not None and handed[0] is idx and handed[1] == self._send_moves
                    and self._cal_send >= 0):
                # (every device the calendar had at that instant: its slot emptied)
                calendar.clear_slot(self._send_at, idx, cal[0], cal[1], 1, self._cal_send)
                self._send_moves += 1
                return
            if isinstance(idx, np.ndarray) and idx.dtype == np.int64:
                # (the calendar's bits cleared by the loop that writes the times)
                if not calendar.clear(self._send_at, idx, float(self.spec.tick),
                                      self._cal_base, cal[0], cal[1], 1):
                    self._drop_calendar()
                self._send_moves += 1
                return
        self._send_moves += 1
        rows, idx = idx, _index(idx)
        if cal is not None:
            self._drop_calendar()
        _set(self._send_at, self._sends, idx, math.inf, rows=rows)   # (due at no instant)


class Agenda:
    """The devices due at each instant, kept by instant (a heap of instants).

    ``current`` (the clocks' snapped times) stays the truth: every time set
    is pushed here with its rows, and a row is due at an instant only while
    its current time is that instant, so rows whose time changed since (they
    fired, stopped, restarted) are dropped when their old instant is read.
    ``due(t)`` is exactly ``flatnonzero(current <= t)``; what it returns is
    kept until read again, so rows that do not act on it stay due.

    An instant's entries, once checked against ``current``, are not checked
    again while no row due there moves: a push says where its rows came from
    (``source``), so only that instant loses its check. The rows ``due``
    handed out are known to come from their instant, and where they went
    next, so a synchronous round (every device firing, then sending, as one
    array) moves them with no look at ``current`` at all.
    """

    def __init__(self, n: int):
        self.n = n
        self.at: dict = {}       # instant -> list of row arrays (each ascending)
        self.heap: list = []
        # ``current`` changes only through ``push``: a check made at ``gen``
        # holds while ``gen`` is unchanged; a push from an unknown instant
        # moves ``gen`` on, one from a known instant drops that one's check
        self.gen = 0
        self.checked: dict = {}  # instant -> gen its entries were exact at
        self.moves = 0           # pushes so far (what ``known`` is dated by)
        self.last = None         # the rows ``due`` returned last (ascending)
        # (rows, moves, u, whole): after ``moves`` pushes every row of the array
        # ``rows`` (held, so found by identity) was due at instant u (inf:
        # none), and (whole) they were every row due there
        self.known = None

    def touch(self) -> None:
        """``current`` was changed without a push, rows from anywhere."""
        self.gen += 1
        self.moves += 1

    def source(self, rows) -> float | None:
        """The one instant ``rows`` are known to be due at (inf: none), without
        a look at ``current``; None when not known."""
        k = self.known
        if k is not None and k[0] is rows and k[1] == self.moves:
            return k[2]
        return None

    def _whole(self, rows, source: float) -> bool:
        """Whether ``rows`` are known to be every row due at ``source`` (what
        ``due`` handed out from that one instant, nothing pushed since)."""
        k = self.known
        return k is not None and k[0] is rows and k[1] == self.moves and k[3] and k[2] == source

    def push(self, idx, times, ordered: bool = False, source: float | None = None) -> None:
        """Rows ``idx`` are now due at ``times`` (inf: at none; ``ordered``:
        ``idx`` is known ascending and distinct). ``source``: the one instant
        all of them were due at before (inf: none), or None when unknown."""
        whole = source is not None and self._whole(idx, source)
        self.moves += 1
        rows = np.arange(idx.start, idx.stop) if isinstance(idx, slice) else idx
        parts, to = _split(rows, times)
        if source is None or any(u == source for u, _r in parts):
            self.gen += 1   # rows from anywhere: every check is stale
            for u, part in parts:
                self._add(u, part, ordered)
            self.known = None
            return
        # only ``source`` loses rows: every other exact instant stays exact
        checked, gen = self.checked, self.gen
        if math.isfinite(source):
            entries = self.at.get(source)
            if entries is not None and (whole or len(entries) == 1 and entries[0] is idx):
                self.at[source] = []          # all its rows left: exactly empty
                checked[source] = gen
            else:
                checked.pop(source, None)
        for u, part in parts:
            exact = u not in self.at or checked.get(u) == gen
            self._add(u, part, ordered)
            if exact:
                checked[u] = gen
        self.known = None if to is None else (idx, self.moves, to, False)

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
            if t in self.at and self._valid(t, current):
                return t
            heapq.heappop(heap)
            self.at.pop(t, None)
            self.checked.pop(t, None)
        return math.inf

    def due(self, t: float, current) -> np.ndarray:
        parts, times = [], []
        heap = self.heap
        while heap and heap[0] <= t:
            u = heapq.heappop(heap)
            if u not in self.at:
                continue   # (an instant pushed twice onto the heap, emptied)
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
            return _NONE
        if len(parts) == 1:
            self.last = parts[0]
        else:   # several entries (a refresh re-pushed rows): merged by a mask, not a sort
            due = np.zeros(self.n, dtype=bool)
            for rows in parts:
                due[rows] = True
            self.last = np.flatnonzero(due)
        # (from one instant: the rows are all of it, and all due there)
        self.known = (self.last, self.moves, times[0][0], True) if len(times) == 1 else None
        return self.last


# columns of a clocks' state row (count, period, rate, phase, send_at,
# limit, the snapped next execution when not kept apart, spare): one
# 64-byte line
STATE_WIDTH = 8


def _aligned(shape) -> np.ndarray:
    """A zeroed float64 array whose rows start on 64-byte boundaries."""
    size = int(np.prod(shape))
    buf = np.zeros(size + 8)
    skip = (-buf.ctypes.data % 64) // 8
    return buf[skip:skip + size].reshape(shape)


_least = np.minimum.reduce   # (np.min without its wrapper: a scan per instant)

_NONE = np.zeros(0, dtype=np.int64)
_NONE.flags.writeable = False   # (shared by every instant nothing is due at)


def _split(rows: np.ndarray, times):
    """``[(instant, rows due there)]`` of rows now due at ``times`` (infinite
    times at none), and the one instant all went to (inf: none), or None."""
    if isinstance(times, float) or np.ndim(times) == 0:
        u = float(times)
        if not math.isfinite(u):
            return [], math.inf
        return ([(u, rows)] if len(rows) else []), u
    times = np.asarray(times, dtype=float)
    if not times.size:
        return [], math.inf
    lo, hi = float(times.min()), float(times.max())
    if lo == hi:
        return ([(lo, rows)] if math.isfinite(lo) else []), lo
    if not math.isfinite(hi):
        keep = np.isfinite(times)
        rows, times = rows[keep], times[keep]
    order = np.argsort(times, kind="stable")   # rows stay ascending within an instant
    ordered = times[order]
    # (each instant's run in the sorted times: np.unique's groups, no second sort)
    bounds = [0, *(np.flatnonzero(ordered[1:] != ordered[:-1]) + 1).tolist(), len(order)]
    return [(float(ordered[a]), rows[order[a:b]]) for a, b in zip(bounds[:-1], bounds[1:])
            if b > a], None


def _single(times) -> float | None:
    """The one value of ``times`` (inf when empty), None when they differ."""
    if not times.size:
        return math.inf
    lo, hi = float(times.min()), float(times.max())
    return lo if lo == hi else None


def _set(current, agenda, idx, t, ordered: bool = False, rows=None) -> None:
    """``current[idx] = t``, and the agenda told (``rows``: the array ``idx``
    stands for, as the agenda handed it out), with the instant the rows come
    from when one is known or one look finds it."""
    if agenda is None:
        current[idx] = t
        return
    if rows is None:
        rows = idx
    source = agenda.source(rows)
    if source is None:
        source = _single(current[idx])
    current[idx] = t
    agenda.push(rows, t, ordered, source)


def fire_rows_py(rows, t, count, period, rate, phase, last_fire, send_at, fire_at,
                 send_snap, limit, tick, unit_rate, dt, first, bits, due, base, watch):
    """``Clocks.fire`` of devices ``rows`` at ``t`` (free-running clocks of
    unequal periods, all running, scheduler tick ``tick``, no agenda), row
    by row: each device's ``first`` and ``dt`` (its clock's interval since
    its last execution, 0 at its first), its last execution, count,
    pending broadcast, and its next execution and broadcast snapped to the
    tick (an execution beyond its limit at none); whether every row is
    below its limit. The expressions of ``Clocks.fire`` and ``snap``,
    operation for operation (numba compiles no fused multiply-add unless
    asked), so the same floats. With a calendar (calendar.py: ``bits``,
    ``due``, its ring from tick ``base``; ``base`` -1: none) each row's bits
    move from its old instants to its new ones. Returns (whether every row
    is below its limit, whether the calendar could hold every new time,
    how many rows were at count ``watch`` before: ``Clocks.watch``).

    The rows are spread over the swarm and their lines out of the caches:
    the lines of the row ``FIRE_AHEAD`` on are asked for while this one is
    done (one miss at a time otherwise: each row's stores wait on its
    loads). Plain Python, compiled by ``fire_rows``."""
    below = True
    kept = True
    hits = 0
    ring = due.shape[1]
    mask = ring - 1
    m = rows.shape[0]
    for i in range(m):
        if i + FIRE_AHEAD < m:
            ahead = rows[i + FIRE_AHEAD]
            prefetch_write(count, ahead)
            prefetch_write(last_fire, ahead)
            prefetch_write(send_snap, ahead)
        r = rows[i]
        c = count[r]
        if c == watch:
            hits += 1
        if c == 0:
            first[i] = True
            dt[i] = 0.0
        else:
            first[i] = False
            x = t - last_fire[r]
            if not unit_rate:
                x = x * rate[r]
            dt[i] = x
        last_fire[r] = t
        p = period[r]
        s = t + p / 2
        send_at[r] = s
        c += 1
        count[r] = c
        nxt = phase[r] + c * p
        if c >= limit[r]:
            below = False
            nxt = np.inf
        kf = np.ceil(nxt / tick - 1e-9)
        ks = np.ceil(s / tick - 1e-9)
        if base >= 0:
            for a in range(2):
                x = fire_at[r] if a == 0 else send_snap[r]
                if x < np.inf:   # (its old instant's bit cleared)
                    k = int(np.rint(x / tick))
                    if k < base or k >= base + ring:
                        kept = False
                    else:
                        bits[a, k & mask, r >> 6] &= ~(_BIT << np.uint64(r & 63))
                        due[a, k & mask] -= 1
                u = kf if a == 0 else ks
                if u < np.inf:   # (its new instant's set)
                    k = int(u)
                    if k < base or k >= base + ring:
                        kept = False
                    else:
                        bits[a, k & mask, r >> 6] |= _BIT << np.uint64(r & 63)
                        due[a, k & mask] += 1
        fire_at[r] = kf * tick
        send_snap[r] = ks * tick
    return below, kept, hits


# rows ahead whose lines ``fire_rows`` asks for (a 10^4 SwarmBot run: the
# loop with the slowest round's tally 90 us an instant, against 150 us
# without the hints and 110 us with the kernel gathering the counts first)
FIRE_AHEAD = 16
_BIT = np.uint64(1)
# (no calendar: ``fire_rows``' bits, counts and base)
_NO_CAL = (np.zeros((2, 1, 1), dtype=np.uint64), np.zeros((2, 1), dtype=np.int64), -1)


def slowest_py(count, base, live, based):
    """(least count, devices at it, live devices) over the live devices'
    counts (plus their round bases where ``based``): ``Kernel._rounds_done``'s
    recount in one pass, no temporaries. Plain Python, compiled by
    ``slowest``."""
    least = 1 << 62
    at = 0
    n = 0
    for r in range(count.shape[0]):
        if live[r]:
            c = count[r] + base[r] if based else count[r]
            n += 1
            if c < least:
                least = c
                at = 1
            elif c == least:
                at += 1
    return least, at, n


def slowest(*args):
    """``slowest_py``, compiled."""
    return calendar.compile_loop(slowest_py)(*args)


def scan_due_py(fire_at, send_at, rows):
    """One pass over the snapped next executions and broadcasts: (least
    execution, least broadcast, how many devices are at each (their ids in
    ``rows[0]``, ``rows[1]``, ascending), whether some time is NaN). At
    the least no device is earlier, so the devices at it are those due at
    it (an infinite least: none). Plain Python, compiled by ``scan_due``."""
    fm = np.inf
    sm = np.inf
    nf = 0
    ns = 0
    nan = False
    for i in range(fire_at.shape[0]):
        x = fire_at[i]
        if x <= fm:
            if x < fm:
                fm = x
                nf = 0
            if x < np.inf:
                rows[0, nf] = i
                nf += 1
        elif x != x:
            nan = True
        y = send_at[i]
        if y <= sm:
            if y < sm:
                sm = y
                ns = 0
            if y < np.inf:
                rows[1, ns] = i
                ns += 1
        elif y != y:
            nan = True
    return fm, sm, nf, ns, nan


_COMPILED: dict = {}


def stamp_span_py(state, istate, a, b, count, send):
    """Rows ``a`` to ``b`` of the clocks' state lines: count ``count`` (column
    0) and pending broadcast ``send`` (column 4), each line touched once.
    Plain Python, compiled by ``stamp_span``."""
    for i in range(a, b):
        istate[i, 0] = count
        state[i, 4] = send


def stamp_span(*args):
    """``stamp_span_py``, compiled."""
    return calendar.compile_loop(stamp_span_py)(*args)


def cycle_span_py(state, istate, last_fire, fire_at, send_snap, a, b, count, send, t, tf, ts):
    """Rows ``a`` to ``b`` fired at ``t`` in the synchronous cycle
    (``Clocks._fire_cycle``): ``stamp_span_py``'s count and pending
    broadcast, the last execution ``t``, the snapped next execution ``tf``
    and broadcast ``ts``; each array written in one pass. Plain Python,
    compiled by ``cycle_span``."""
    for i in range(a, b):
        istate[i, 0] = count
        state[i, 4] = send
        last_fire[i] = t
        fire_at[i] = tf
        send_snap[i] = ts


def cycle_span(*args):
    """``cycle_span_py``, compiled."""
    return calendar.compile_loop(cycle_span_py)(*args)


def fire_rows(*args):
    """``fire_rows_py``, compiled (on first use, or loaded from numba's cache),
    with prefetch instructions for its hints."""
    return calendar.compile_loop(fire_rows_py)(*args)


def scan_due(fire_at, send_at, rows):
    """``scan_due_py``, compiled."""
    fn = _COMPILED.get("scan_due")
    if fn is None:
        from numba import njit

        fn = _COMPILED["scan_due"] = njit(cache=True, nogil=True)(scan_due_py)
    return fn(fire_at, send_at, rows)


def _index(idx):
    """A slice for a contiguous range of devices (the whole swarm firing): the
    same rows, read and written without a gather."""
    if isinstance(idx, np.ndarray) and idx.ndim == 1 and idx.dtype.kind in "iu":
        sl = spans(idx)
        if sl is not None:
            return sl
    return idx
