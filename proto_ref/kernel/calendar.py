"""The free-running clocks' due devices kept by tick (a calendar), compiled.

With a scheduler tick every execution and broadcast falls on a multiple of
the tick, and no device is due more than about one period ahead. Under
numba's backend the clocks (``Clocks.next_instant``) used to find the next
instant and the devices due at it by one pass over every device's next
execution and broadcast (``clocks.scan_due``): about ten instants a round,
so ten passes over the swarm a round for the tenth of it that acts. The
calendar keeps, for each tick of a ring of ``B`` ticks ahead (``B`` a power
of two past the longest period), one bit a device for the executions and
one for the broadcasts due then, and how many are set; the rows at the
least instant are read off the bits in ascending order (the set bits of
a word, lowest first), one word per 64 devices, and a firing or a
broadcast moves its device's bit as it writes its time.

A time is a multiple ``k * tick`` (``Clocks.snap``: ``ceil(x / tick -
1e-9) * tick``), so its tick ``k`` is ``rint(time / tick)``, the same for
every equal time and checked to give the time back (``k * tick == time``)
when the calendar is filled; a time it cannot hold (NaN, not positive, or
beyond the ring) makes a loop answer False and the clocks scan again until
the calendar is filled anew. Every function here is plain Python, what
numba compiles (``compile_loop``), so a test runs them without numba.
"""

from __future__ import annotations

import math

import numpy as np

_ONE = np.uint64(1)
_INF = math.inf


def span_py(fire_at, send_at, tick):
    """(least tick, greatest tick, ok) of the finite times of both arrays;
    ok False where some time is NaN or not positive, or is not a whole
    number of ticks (least > greatest: none is finite)."""
    lo = 1 << 62
    hi = -1
    for a in range(2):
        times = fire_at if a == 0 else send_at
        for i in range(times.shape[0]):
            x = times[i]
            if x < _INF:
                if not x > 0.0:
                    return lo, hi, False
                k = int(np.rint(x / tick))
                if float(k) * tick != x:
                    return lo, hi, False
                if k < lo:
                    lo = k
                if k > hi:
                    hi = k
            elif x != x:
                return lo, hi, False
    return lo, hi, True


def fill_py(fire_at, send_at, tick, bits, count):
    """Every finite time of both arrays set in the calendar (``bits`` (2, B,
    words), ``count`` (2, B), zeroed first); the ticks all within one ring
    (``span_py``)."""
    bits[:] = 0
    count[:] = 0
    mask = count.shape[1] - 1
    for a in range(2):
        times = fire_at if a == 0 else send_at
        for i in range(times.shape[0]):
            x = times[i]
            if x < _INF:
                slot = int(np.rint(x / tick)) & mask
                bits[a, slot, i >> 6] |= _ONE << np.uint64(i & 63)
                count[a, slot] += 1


def next_py(bits, count, base, fire_at, send_at):
    """``scan_due``'s least times from the calendar: (least execution, least
    broadcast, how many devices are at each, the tick of each (-1: none)),
    every time due at tick ``base`` or later; the devices themselves are
    read off their slot when asked (``rows_py``)."""
    f, nf, kf = _earliest(bits, count, 0, base, fire_at)
    s, ns, ks = _earliest(bits, count, 1, base, send_at)
    return f, s, nf, ns, kf, ks


def _earliest(bits, count, a, base, times):
    """(time, devices, tick) of kind ``a``'s first slot with a device due, at
    tick ``base`` or later (+inf, 0, -1: none)."""
    ring = count.shape[1]
    mask = ring - 1
    for j in range(ring):
        slot = (base + j) & mask
        if count[a, slot]:
            return times[_first_of(bits[a, slot])], count[a, slot], base + j
    return _INF, 0, -1


def rows_py(bits, a, slot, out) -> int:
    """The devices due at ``slot`` of kind ``a`` into ``out``, ascending; how many."""
    return _rows_of(bits[a, slot], out)


def _first_of(words) -> int:
    """The lowest set bit of ``words`` (some is set)."""
    for w in range(words.shape[0]):
        x = words[w]
        if x:
            return w * 64 + _low_bit(x)
    return -1


def _rows_of(words, out) -> int:
    """The set bits of ``words`` (bit b of word w: row 64 w + b) into
    ``out``, ascending; how many: each word's lowest set bit, then the
    next (``_low_bit``)."""
    n = 0
    for w in range(words.shape[0]):
        x = words[w]
        while x:
            out[n] = w * 64 + _low_bit(x)
            n += 1
            x &= x - _ONE
    return n


def _low_bit(x) -> int:
    """The position of the lowest set bit of ``x`` (a non-zero uint64): its
    lowest bit isolated, then found by halving. Compiled, the processor's
    count of trailing zeros (``compile_loop``)."""
    low = x & (~x + _ONE)
    b = 0
    if low & np.uint64(0xFFFFFFFF00000000):
        b += 32
    if low & np.uint64(0xFFFF0000FFFF0000):
        b += 16
    if low & np.uint64(0xFF00FF00FF00FF00):
        b += 8
    if low & np.uint64(0xF0F0F0F0F0F0F0F0):
        b += 4
    if low & np.uint64(0xCCCCCCCCCCCCCCCC):
        b += 2
    if low & np.uint64(0xAAAAAAAAAAAAAAAA):
        b += 1
    return b


def _trailing_zeros():
    """``_low_bit`` compiled as the processor's instruction (numba's
    intrinsic), or the halving compiled where this numba has none."""
    from numba import njit

    try:
        from numba.cpython.unsafe.numbers import trailing_zeros
    except ImportError:   # (not in this numba: the halving)
        return njit(inline="always")(_low_bit)

    def low_bit(x):
        return trailing_zeros(x)
    return njit(inline="always")(low_bit)


def clear_py(times, rows, tick, base, bits, count, a):
    """Devices ``rows`` due at no instant (``times[r] = inf``), their bits
    of kind ``a`` (0 executions, 1 broadcasts) cleared; False where a time
    was not in the calendar's ring (the calendar must be filled anew)."""
    ring = count.shape[1]
    mask = ring - 1
    ok = True
    for i in range(rows.shape[0]):
        r = rows[i]
        x = times[r]
        if x < _INF:
            k = int(np.rint(x / tick))
            if k < base or k >= base + ring:
                ok = False
            else:
                slot = k & mask
                bits[a, slot, r >> 6] &= ~(_ONE << np.uint64(r & 63))
                count[a, slot] -= 1
        times[r] = _INF
    return ok


def clear_slot_py(times, rows, bits, count, a, slot):
    """``clear_py`` of every device due at ``slot`` of kind ``a`` at once:
    ``rows`` are all of them (what ``next_py`` read off it, nothing moved
    since), so its bits and count are zeroed, not cleared one by one."""
    for i in range(rows.shape[0]):
        times[rows[i]] = _INF
    bits[a, slot, :] = 0
    count[a, slot] = 0


_COMPILED: dict = {}


def compile_loop(fn):
    """``fn`` compiled (on first use, or loaded from numba's cache) against
    the compiled ``_rows_of`` and prefetch hints (``compiled._prefetcher``;
    numba calls only compiled functions; the plain ones stay for Python)."""
    hit = _COMPILED.get(fn.__name__)
    if hit is None:
        import types

        from numba import njit

        from . import compiled

        inner = _COMPILED.get("_rows_of")
        if inner is None:
            low = _trailing_zeros()
            for name, helper in (("_rows_of", _rows_of), ("_first_of", _first_of),
                                 ("_earliest", _earliest)):
                # (each helper sees the compiled ones before it: numba calls no plain function)
                loop = types.FunctionType(helper.__code__,
                                          dict(helper.__globals__, _low_bit=low,
                                               _first_of=_COMPILED.get("_first_of")), name)
                _COMPILED[name] = njit(cache=True, nogil=True)(loop)
            inner = _COMPILED["_rows_of"]
        hints = {}
        for name, write in (("prefetch", False), ("prefetch_write", True)):
            if name not in _COMPILED:
                plain = getattr(compiled, name)
                _COMPILED[name] = compiled._prefetcher(write) or njit(inline="always")(plain)
            hints[name] = _COMPILED[name]
        loop = types.FunctionType(fn.__code__, dict(fn.__globals__, _rows_of=inner,
                                                    _first_of=_COMPILED["_first_of"],
                                                    _earliest=_COMPILED["_earliest"], **hints),
                                  fn.__name__, fn.__defaults__, fn.__closure__)
        hit = _COMPILED[fn.__name__] = njit(cache=True, nogil=True)(loop)
    return hit


def span(*args):
    """``span_py``, compiled."""
    return compile_loop(span_py)(*args)


def fill(*args):
    """``fill_py``, compiled."""
    return compile_loop(fill_py)(*args)


def next_due(*args):
    """``next_py``, compiled."""
    return compile_loop(next_py)(*args)


def rows(*args) -> int:
    """``rows_py``, compiled."""
    return compile_loop(rows_py)(*args)


def clear(*args) -> bool:
    """``clear_py``, compiled."""
    return compile_loop(clear_py)(*args)


def clear_slot(*args) -> None:
    """``clear_slot_py``, compiled."""
    compile_loop(clear_slot_py)(*args)


__all__ = ["span", "span_py", "fill", "fill_py", "next_due", "next_py", "clear", "clear_py",
           "clear_slot", "clear_slot_py", "rows", "rows_py"]
