"""The neighbour tables' expiry compiled by numba (a dependency; numpy where it is missing).

At every firing instant ``NeighbourTable.expire`` looks for the rows
whose bound says an entry may have timed out (a few in a thousand once
the batches' reads keep the bounds exact) and reads their slots' timeouts.
In numpy that is a dozen calls on a handful of rows each time, a cost per
call, not per row; here it is two loops: one over the bounds collecting
the due rows, one over their slots collecting the late ones and setting
each row's bound to its least remaining timeout (``np.minimum``'s answer:
a NaN timeout makes it NaN). ``expiry_due_py`` and ``expiry_read_py`` are
plain Python, what numba compiles, so a test checks them without numba.
Used where delivery's loops are (``compiled.use_compiled``).
"""

from __future__ import annotations


def expiry_due_py(soonest, count, t, due):
    """Rows whose bound ``soonest`` is below ``t``, ascending, into ``due``;
    (how many, their slots in all: each row's count + 1)."""
    k = 0
    total = 0
    for r in range(soonest.shape[0]):
        if soonest[r] < t:
            due[k] = r
            k += 1
            total += count[r] + 1
    return k, total


def expiry_read_py(due, count, record, width, t, soonest, late):
    """The slots of rows ``due`` (each row's count + 1 from ``r * width``)
    whose timeout (``record[slot, 0]``) is below ``t``, in slot order,
    into ``late``; each row's bound set to its least other timeout. Returns
    how many are late."""
    n = 0
    for i in range(due.shape[0]):
        r = due[i]
        base = r * width
        lo = _INF
        for k in range(count[r] + 1):
            x = record[base + k, 0]
            if x < t:
                late[n] = base + k
                n += 1
            elif x < lo or x != x:
                lo = x
        soonest[r] = lo
    return n


_INF = float("inf")

_COMPILED: dict = {}


def _jit(fn):
    hit = _COMPILED.get(fn.__name__)
    if hit is None:
        from numba import njit

        hit = _COMPILED[fn.__name__] = njit(cache=True, nogil=True)(fn)
    return hit


def expiry_due(*args):
    """``expiry_due_py``, compiled (on first use, or loaded from numba's cache)."""
    return _jit(expiry_due_py)(*args)


def expiry_read(*args) -> int:
    """``expiry_read_py``, compiled (on first use, or loaded from numba's cache)."""
    return _jit(expiry_read_py)(*args)


__all__ = ["expiry_due", "expiry_due_py", "expiry_read", "expiry_read_py"]
