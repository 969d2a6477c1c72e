"""Runtime values as flat columns, so tables can hold them as arrays.

A runtime value (``proto_ref.runtime``) is a float64 array over rows or a
(nested) tuple of them. The kernel stores exports, received data and VM
state as a 2-D column block ``(rows, width)`` plus the value's *shape*
(its tuple nesting), and rebuilds the value for any subset of rows.
"""

from __future__ import annotations

import numpy as np

from ..runtime import nonzero_count


def shape_of(value):
    """The nesting of a runtime value: ``None`` for an array, a tuple of shapes otherwise."""
    if isinstance(value, tuple):
        return tuple(shape_of(v) for v in value)
    return None


def width(shape) -> int:
    if shape is None:
        return 1
    return sum(width(s) for s in shape)


def _leaves(value) -> list:
    """A runtime value's scalar-field leaves as float64 arrays, depth first
    (the column order of ``flatten``)."""
    if isinstance(value, tuple):
        return [leaf for v in value for leaf in _leaves(v)]
    return [np.asarray(value, dtype=np.float64)]


def flatten(value, n: int) -> np.ndarray:
    """A runtime value over ``n`` rows as an ``(n, width)`` float64 block."""
    cols = [np.broadcast_to(a, (n,)) if a.ndim == 0 else a for a in _leaves(value)]
    if not cols:
        return np.zeros((n, 0))
    return np.stack(cols, axis=1)


def _columns(value, n: int):
    """A runtime value's columns as ``flatten`` orders them (1-D of ``n`` rows or
    0-d), or None when one is neither (``flatten`` then says what is wrong)."""
    cols = _leaves(value)
    for c in cols:
        if c.ndim > 1 or (c.ndim == 1 and c.shape[0] != n):
            return None
    return cols


def _gather_value(block: np.ndarray, idx, shape):
    """``unflatten(block[idx], shape)`` by one 1-D gather per column (fresh,
    contiguous columns; a slice is copied)."""
    pos = 0
    copy = isinstance(idx, slice)

    def build(s):
        nonlocal pos
        if s is None:
            col = block[:, pos][idx]
            pos += 1
            return col.copy() if copy else col
        return tuple(build(x) for x in s)

    return build(shape)


def unflatten(block: np.ndarray, shape):
    """Inverse of ``flatten``: columns back into a (nested) runtime value."""
    pos = 0

    def build(s):
        nonlocal pos
        if s is None:
            col = block[:, pos]
            pos += 1
            return np.ascontiguousarray(col)
        return tuple(build(x) for x in s)

    return build(shape)


# bytes up to which ``same_bits`` and ``SlotStore.same`` compare copies of
# the arrays' bytes (above it the copies cost more than numpy's comparison)
BYTES_COMPARED = 1 << 16


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two float blocks hold the same bits (so ``-0.0`` and ``0.0``,
    or two NaN payloads, differ, and a NaN equals itself)."""
    if a is b:
        return True
    if a.shape != b.shape or a.dtype != b.dtype or a.dtype != np.float64:
        return False
    if a.nbytes <= BYTES_COMPARED:
        # (a small block's bytes compared as bytes: the same answer, a copy
        # and a memcmp instead of two views, a bool temporary and its count)
        return a.tobytes() == b.tobytes()
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    # (array_equal's answer on equal shapes: its checks and wrappers cost as
    # much as the comparison on a small swarm's column)
    return np.count_nonzero(a.view(np.int64) != b.view(np.int64)) == 0


def _same_flags(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two bool arrays of one shape hold the same flags: the same
    bytes say so at once (a small pair's, copied); bytes that differ are
    compared as flags (a flag's byte need not be 0 or 1)."""
    if a.nbytes <= BYTES_COMPARED and a.tobytes() == b.tobytes():
        return True
    return np.count_nonzero(a != b) == 0


def span_of(rows: np.ndarray):
    """``slice(a, b)`` when ``rows`` is exactly ``a, a+1, ..., b-1`` (the whole
    swarm firing, a block of it), else None: a slice copies where a fancy
    index gathers."""
    m = rows.shape[0]
    if m == 0:
        return None
    a, b = int(rows[0]), int(rows[-1])
    if b - a != m - 1:
        return None
    if m > 2 and not bool((rows[1:] > rows[:-1]).all()):
        return None
    return slice(a, b + 1)


class _Spans:
    """``span_of`` remembered by row array (a round passes the same rows array
    to every store, and a large batch's blocks each theirs: 61 at 10^6
    devices). The arrays are held, so an id is not reused while remembered;
    forgotten all at once past ``KEPT`` arrays or ``HELD`` rows."""

    KEPT = 256
    HELD = 1 << 23

    def __init__(self):
        self.memo: dict = {}
        self.held = 0

    def __call__(self, rows):
        got = self.memo.get(id(rows))
        if got is not None and got[0] is rows:
            return got[1]
        s = span_of(rows)
        if len(self.memo) >= self.KEPT or self.held > self.HELD:
            self.memo, self.held = {}, 0
        self.memo[id(rows)] = (rows, s)
        self.held += rows.shape[0]
        return s


spans = _Spans()


def _copy_into(dst: np.ndarray, src: np.ndarray, idx) -> None:
    """``dst[idx] = src[idx]`` of two (n, w) blocks; one column by its 1-D view
    (a 2-D row index of a one-column block costs twice as much)."""
    if dst.shape[1] == 1:
        dst[:, 0][idx] = src[:, 0][idx]
    else:
        dst[idx] = src[idx]


def _flat_shape(shape) -> bool:
    """Whether ``shape`` is a tuple's of scalars only, ``(None, ..., None)``."""
    if type(shape) is not tuple or not shape:
        return False
    for s in shape:
        if s is not None:
            return False
    return True


_F64 = np.dtype(np.float64)
_BOOL = np.dtype(np.bool_)


def _flat_pair(value, m: int) -> bool:
    """Whether ``value`` is a tuple of float64 columns of ``m`` rows (its
    shape ``(None, ..., None)``, its columns ``_columns``' as they are)."""
    if type(value) is not tuple:
        return False
    for c in value:
        if (type(c) is not np.ndarray or c.shape != (m,)
                or c.dtype is not _F64 and c.dtype != _F64):   # (numpy's one float64 first)
            return False
    return True


_FLAT_SHAPES: dict = {}

_UNASKED = object()   # (no mask asked yet: ``SlotStore.write_all``)
_copy = np.ndarray.copy   # (mapped over a tuple's columns: no Python frame a column)


def _flat_shape_of(w: int) -> tuple:
    """``(None,) * w``: ``shape_of`` of a ``_flat_pair`` value of ``w`` columns."""
    got = _FLAT_SHAPES.get(w)
    if got is None:
        got = _FLAT_SHAPES[w] = (None,) * w
    return got


class SlotStore:
    """Values by key over a fixed set of rows, each with a validity mask.

    Used for per-device VM state (rows = devices) and for the latest export
    of each device (its outbox). Keys are whatever the VM names its slots.
    Rows that are a contiguous range (the whole swarm) are read and written
    by slices.
    """

    def __init__(self, n: int, order: str = "C"):
        self.n = n
        # a block's memory order: "F" keeps each column contiguous (a state
        # of several scalars, read and written column by column every round,
        # as distance-to's (d, v): a copy of a contiguous column, not of a
        # strided one); "C" a row's columns together (a table's rows)
        self.order = order
        self.blocks: dict = {}
        self.valid: dict = {}
        self.shapes: dict = {}
        self._columns: dict = {}   # key -> (block, its column's view): ``column``

    order = "C"

    # Blocks made so far (``_fresh``: nothing else replaces a block or a
    # validity), and (rows, blocks made, {key: (views of its columns over
    # the rows' span, view of its validity)}) of the last span written or
    # copied: a recurring batch (the whole swarm, every round) writes
    # through the same views, not new ones a column and a round.
    _made = 0
    _views = None

    def _span_memo(self, rows) -> dict:
        """{key: its span views} kept for ``rows`` (a new one when the rows or
        the blocks changed)."""
        memo = self._views
        if memo is None or memo[0] is not rows or memo[1] != self._made:
            memo = self._views = (rows, self._made, {}, None)
        return memo[2]

    def _steady(self, rows, sl) -> dict:
        """``{key: (w, column views, validity view)}`` over the span ``sl`` of
        ``rows`` of every key of a scalar (``w`` None), empty (0) or flat
        tuple (``w`` columns) shape, in the blocks' order: what ``write_all``
        and ``read_valid`` of a recurring span (the whole swarm, every round)
        go through without looking at the span, the shapes or the blocks
        again. Kept with the span views (``_views[3]``), so made anew when
        the rows or the blocks change (``_made``: a block and its validity
        are replaced only by ``_fresh`` and ``exchange_keys``)."""
        views = self._span_memo(rows)
        plan = {}
        shapes = self.shapes
        for key in self.blocks:
            shape = shapes[key]
            if shape is None or shape == () or _flat_shape(shape):
                cols, ok = self._span_views(rows, sl, key)
                plan[key] = (None if shape is None else len(shape), cols, ok)
        self._views = (rows, self._made, views, plan)
        return plan

    def _span_views(self, rows, sl, key):
        """``key``'s column views and validity view over the span ``sl`` of ``rows``."""
        views = self._span_memo(rows)
        got = views.get(key)
        if got is None:
            block = self.blocks[key]
            got = views[key] = (tuple([block[:, c][sl] for c in range(block.shape[1])]),
                               self.valid[key][sl])
        return got

    def same(self, key, other) -> bool:
        """Whether slots ``key`` and ``other`` hold the same shape, bits and validity."""
        if key not in self.blocks or other not in self.blocks:
            return False
        va, vb = self.valid[key], self.valid[other]
        return (self.shapes[key] == self.shapes[other]
                and same_bits(self.blocks[key], self.blocks[other])
                and va.shape == vb.shape and _same_flags(va, vb))

    def column(self, key, index):
        """A scalar slot as it is held, not gathered: ``(column over rows, valid
        over rows, index)``; an empty value (a presence place) has no column,
        ``(None, valid, index)``; None for a tuple or a slot never written."""
        if key not in self.blocks:
            return None
        shape = self.shapes[key]
        if shape == ():
            return None, self.valid[key], index
        if shape is not None:
            return None
        block = self.blocks[key]
        kept = self._columns.get(key)
        if kept is None or kept[0] is not block:
            # (one view of a block's column while the block is: a reader that
            # keeps what it learnt of the lent arrays knows it by identity)
            kept = self._columns[key] = (block, block[:, 0])
        return kept[1], self.valid[key], index

    def read(self, key, rows: np.ndarray):
        """(value over rows, valid mask over rows); (None, all False) if never written.
        Always fresh arrays (the reader may keep them)."""
        if key not in self.blocks:
            return None, np.zeros(len(rows), dtype=bool)
        sl = spans(rows)
        idx = rows if sl is None else sl
        block = self.blocks[key]
        shape = self.shapes[key]
        if sl is not None and (shape is None or _flat_shape(shape)):
            # (a span of a scalar or of a tuple of scalars, as distance-to's
            # state: each column copied out of the kept views)
            cols, ok = self._span_views(rows, sl, key)
            if shape is None:
                return cols[0].copy(), ok.copy()
            return tuple([c.copy() for c in cols]), ok.copy()
        if shape is None:   # a scalar: one column, copied straight out
            col = block[:, 0][idx]
            return (col.copy() if sl is not None else col), self.valid[key][idx].copy()
        if sl is not None and _flat_shape(shape):
            # (a tuple of scalars, as distance-to's state, of a span: each
            # column copied out, _gather_value's arrays without its walk)
            return (tuple([block[:, c][sl].copy() for c in range(len(shape))]),
                    self.valid[key][sl].copy())
        return _gather_value(block, idx, shape), self.valid[key][idx].copy()

    def read_valid(self, rows: np.ndarray) -> dict:
        """``{key: read(key, rows)}`` of every key some row of ``rows`` holds
        valid, in the keys' order (the slots a VM's batch starts from)."""
        memo = self._views
        if memo is not None and memo[0] is rows and memo[1] == self._made and memo[3] is not None:
            plan = memo[3]
        else:
            sl = spans(rows) if len(rows) else None
            plan = self._steady(rows, sl) if sl is not None else None
        slots = {}
        if plan is not None and len(plan) == len(self.blocks):
            # (a recurring span, every key of a plain shape: each copied out of
            # the kept views, as ``read`` copies them; a key valid nowhere
            # not copied)
            for key, (w, cols, ok) in plan.items():
                valid = ok.copy()
                if nonzero_count(valid):
                    slots[key] = (cols[0].copy() if w is None else tuple(map(_copy, cols)),
                                  valid)
            return slots
        for key in list(self.blocks):
            value, valid = self.read(key, rows)
            if nonzero_count(valid):
                slots[key] = (value, valid)
        return slots

    def write(self, key, rows: np.ndarray, value, mask=None):
        """Store ``value`` (over ``rows``) where ``mask``; rows outside mask become invalid."""
        self.write_all(rows, ((key, (value, mask)),))

    def write_all(self, rows: np.ndarray, items) -> None:
        """``write(key, rows, value, mask)`` of every ``(key, (value, mask))`` of
        ``items`` (an execution's exports): the rows' span is found once, and a
        mask shared by several values is asked once whether it is all true."""
        memo = self._views
        if memo is not None and memo[0] is rows and memo[1] == self._made and memo[3] is not None:
            plan = memo[3]
        else:
            sl = spans(rows) if len(rows) else None
            if sl is None:   # (no span: the general path, the span not looked up again)
                self._write_general(rows, items, None)
                return
            plan = self._steady(rows, sl)
        # (a span, as a synchronous round's: while each value is of its key's
        # shape, under a mask of every row, it is written as
        # ``_write_general`` writes it there, the columns and the flag,
        # through the kept views; the first other one and the rest by it)
        m = len(rows)
        asked, every = _UNASKED, False
        it = iter(items)
        for item in it:
            key, (value, mask) = item
            got = plan.get(key)
            if got is None:
                break
            if mask is not asked:   # (a mask shared by several values asked once)
                if mask is None:
                    every = True
                elif (type(mask) is np.ndarray and mask.shape == (m,)
                      and (mask.dtype is _BOOL or mask.dtype == _BOOL)):   # (numpy's one bool first)
                    every = nonzero_count(mask) == m   # (mask.all(), a fifth of its time)
                else:
                    break
                asked = mask
            if not every:
                break
            w, cols, ok = got
            if w is None:   # (a scalar)
                if type(value) is not np.ndarray:
                    break
                cols[0][...] = value
            elif not w:   # (an empty value: the flag only)
                if type(value) is not tuple or value:
                    break
            elif type(value) is tuple and len(value) == w:
                for v in value:   # (``_flat_pair``'s test, in this frame)
                    if (type(v) is not np.ndarray or v.shape != (m,)
                            or v.dtype is not _F64 and v.dtype != _F64):
                        break
                else:
                    for col, v in zip(cols, value):
                        col[...] = v
                    ok.fill(True)
                    continue
                break
            else:
                break
            ok.fill(True)
        else:
            return
        rest = [item]   # (nothing of it written yet)
        rest.extend(it)
        self._write_general(rows, rest, spans(rows))

    def _write_general(self, rows: np.ndarray, items, sl) -> None:
        """``write_all``'s writes of any rows, values and masks (``sl``: the
        rows' span, None if they are none or no rows)."""
        m = len(rows)
        seen = None   # (mask, every) of the last mask asked
        blocks, shapes, valid = self.blocks, self.shapes, self.valid
        idx = rows if sl is None else sl
        views = None
        if sl is not None:   # (``_span_views``' memo, looked up once for every key)
            views = self._span_memo(rows)
        for key, (value, mask) in items:
            if views is not None and seen is not None and seen[0] is mask and seen[2]:
                # (a later value under a mask already found all true, its span
                # views kept, of the block's shape: a column, or an empty
                # value's flag only; as the loop below writes them)
                got = views.get(key)
                if got is not None:
                    tv = type(value)
                    if tv is np.ndarray:
                        if shapes[key] is None:
                            got[0][0][...] = value
                            got[1].fill(True)
                            continue
                    elif tv is tuple and not value and shapes[key] == ():
                        got[1].fill(True)
                        continue
            flat = False
            if type(value) is np.ndarray:
                shape = None
            elif type(value) is tuple and not value:
                shape = ()   # (an empty value, a presence place: shape_of's answer)
            elif _flat_pair(value, m):
                # (plain columns, as distance-to's state: shape_of's answer, no walk)
                shape, flat = _flat_shape_of(len(value)), True
            else:
                shape = shape_of(value)
            block = blocks.get(key)
            if block is None or shapes[key] != shape:
                block = self._fresh(key, shape)
                if views is not None:
                    views.pop(key, None)   # (the views of the block replaced)
            if m == 0:
                continue
            if mask is None:
                every = True
            elif seen is not None and seen[0] is mask:
                mask, every = seen[1], seen[2]
            else:
                asked = mask
                if not (type(mask) is np.ndarray and mask.dtype == np.bool_ and mask.shape == (m,)):
                    mask = np.broadcast_to(np.asarray(mask, dtype=bool), (m,))
                every = nonzero_count(mask) == m   # (mask.all(), a fifth of its time)
                seen = (asked, mask, every)
            if every and sl is not None and (shape is None or flat or shape == ()):
                # (a span, every row valid: through the kept views)
                got = views.get(key)
                cols, ok = got if got is not None else self._span_views(rows, sl, key)
                if shape is None:
                    cols[0][...] = value
                else:
                    for c, col in enumerate(value):   # (none for an empty value)
                        cols[c][...] = col
                ok.fill(True)
                continue
            if every and shape is None:   # (a scalar everywhere: one column, one flag)
                block[:, 0][idx] = value   # (a column's 1-D index: twice a 2-D one's speed)
                valid[key][idx] = True
                continue
            if every and (shape == () or flat):
                # (an empty value everywhere: the flag only; a tuple of plain
                # columns, as distance-to's state: each column, the flag)
                if shape:
                    for c, col in enumerate(value):
                        block[:, c][idx] = col
                valid[key][idx] = True
                continue
            self._store(key, rows, sl, shape, value, mask, every)

    def _store(self, key, rows, sl, shape, value, mask, every: bool) -> None:
        m = len(rows)
        block = self.blocks[key]
        if every:
            idx = rows if sl is None else sl
            if shape is None:
                block[:, 0][idx] = value   # (a column's 1-D index: twice a 2-D one's speed)
            elif block.shape[1]:
                cols = _columns(value, m)
                if cols is None:
                    block[idx] = flatten(value, m)
                else:
                    for c, col in enumerate(cols):
                        block[:, c][idx] = col
            self.valid[key][idx] = True
            return
        sel = rows[mask]
        if block.shape[1]:
            cols = _columns(value, m)
            if cols is None:
                block[sel] = flatten(value, m)[mask]
            else:
                for c, col in enumerate(cols):
                    block[:, c][sel] = col[mask] if col.ndim else col
        self.valid[key][rows if sl is None else sl] = mask

    def _fresh(self, key, shape):
        """A new all-invalid block for ``key`` of ``shape`` (returned)."""
        self.shapes[key] = shape
        self._made += 1
        block = self.blocks[key] = np.zeros((self.n, width(shape)), order=self.order)
        self.valid[key] = np.zeros(self.n, dtype=bool)
        return block

    def copy_rows(self, other: "SlotStore", key, rows: np.ndarray) -> None:
        """``rows`` of ``other``'s ``key`` into this store (value and validity),
        as ``write(key, rows, *other.read(key, rows))`` would store them."""
        self._copy_key(other, key, rows, spans(rows) if len(rows) else None)

    # whether ``copy_keys`` of scattered rows copies each key by one compiled
    # loop (``copy_valid_rows``; the kernel sets it under numba's backend)
    compiled = False

    def copy_keys(self, other: "SlotStore", rows: np.ndarray) -> None:
        """``copy_rows`` of every key of ``other`` (the rows' span found once)."""
        plan = self._copy_plan
        if (plan is None or plan[0] is not rows or plan[1] is not other
                or plan[2] != self._made or plan[3] != other._made):
            sl = spans(rows) if len(rows) else None
            if sl is None:
                self._copy_spread(other, rows)
                return
            plan = self._span_plan(other, rows, sl)
        # (a span: every key through the plan's views; the rows, source and
        # blocks of the last span copied, a recurring broadcast's, by the
        # plan as it is, no span looked up)
        m, sl = len(rows), plan[5]
        for key, w, dst, src, dst_ok, src_ok in plan[4]:
            if w:
                if nonzero_count(src_ok) != m:   # (ok.all(), a fifth of its time)
                    self._copy_key(other, key, rows, sl)   # (the valid rows' values only)
                    continue
                if w == 1:   # (a scalar: its one column, no zip)
                    dst[...] = src
                else:
                    for d, c in zip(dst, src):
                        d[...] = c
            dst_ok[...] = src_ok

    def _copy_spread(self, other: "SlotStore", rows: np.ndarray) -> None:
        """``copy_keys`` of rows that are no span (or none)."""
        if self.compiled and len(rows) and rows.dtype == np.int64:
            # (a broadcast's senders, spread over the swarm: per key one loop
            # instead of a gather, a test, a gather and two scatters)
            keys = list(other.blocks)
            for key in keys:
                shape = other.shapes[key]
                if key not in self.blocks or self.shapes[key] != shape:
                    self._fresh(key, shape)
            arrays = [tuple(d[key] for key in keys)
                      for d in (self.blocks, self.valid, other.blocks, other.valid)]
            if keys and self._all_plain(arrays):
                # (every key by one call: one array type each, indexed by key)
                copy_valid_keys(rows, *arrays)
                return
            for key in keys:
                copy_valid_rows(rows, self.blocks[key], self.valid[key],
                                other.blocks[key], other.valid[key])
            return
        if len(rows):
            self._copy_scattered(other, rows)
            return
        for key in list(other.blocks):
            self._copy_key(other, key, rows, None)

    # (source store, blocks made here, there, [(key, width, column here, there,
    # validity here, there)]) of the last scattered rows copied: a blackboard's
    # broadcasts (a few hundred senders at an instant, other rows every
    # instant) copy through the same columns, the keys and shapes not looked
    # at again
    _scatter_plan = None

    def _take_keys(self, other: "SlotStore") -> None:
        """Every key of ``other`` here too, with its shape (fresh if new or
        reshaped), before a copy plan is made of them."""
        for key in list(other.blocks):
            shape = other.shapes[key]
            if key not in self.blocks or self.shapes[key] != shape:
                self._fresh(key, shape)

    def _copy_scattered(self, other: "SlotStore", rows) -> None:
        """``_copy_key`` of every key of ``other`` at ``rows`` (not a span,
        not empty): each one-column key's valid rows by its columns' 1-D
        gather and scatter, as ``_copy_into`` copies them."""
        plan = self._scatter_plan
        if (plan is None or plan[0] is not other or plan[1] != self._made
                or plan[2] != other._made):
            self._take_keys(other)
            parts = []
            for key in list(other.blocks):
                mine, theirs = self.blocks[key], other.blocks[key]
                w = mine.shape[1]
                parts.append((key, w, mine[:, 0] if w == 1 else None,
                              theirs[:, 0] if w == 1 else None, self.valid[key], other.valid[key]))
            plan = self._scatter_plan = (other, self._made, other._made, parts)
        m = len(rows)
        for key, w, dst, src, dst_ok, src_ok in plan[3]:
            ok = src_ok[rows]
            if w:
                if dst is None or nonzero_count(ok) != m:   # (ok.all(), a fifth of its time)
                    self._copy_key(other, key, rows, None)   # (the valid rows' values only)
                    continue
                dst[rows] = src[rows]
            dst_ok[rows] = ok

    # (rows, source store, blocks made here, there, [(key, width, column views
    # here, there (a scalar's one view each), validity views here, there)],
    # the rows' span) of the last span copied: a recurring broadcast (the
    # whole swarm, every round) copies through the same views, the keys and
    # shapes not looked at again
    _copy_plan = None

    def _span_plan(self, other: "SlotStore", rows, sl) -> tuple:
        """The copy plan of every key of ``other`` over the span ``sl`` of
        ``rows`` (its keys taken here first), kept as ``_copy_plan``."""
        self._take_keys(other)
        parts = []
        for key in list(other.blocks):
            dst, dst_ok = self._span_views(rows, sl, key)
            src, src_ok = other._span_views(rows, sl, key)
            w = len(dst)
            if w == 1:
                dst, src = dst[0], src[0]
            parts.append((key, w, dst, src, dst_ok, src_ok))
        plan = self._copy_plan = (rows, other, self._made, other._made, parts, sl)
        return plan

    # rows from which ``exchange_keys`` exchanges (below it the copy costs
    # less than the readers' checks of new arrays a round)
    EXCHANGE_MIN = 1 << 16

    def exchange_keys(self, other: "SlotStore", rows: np.ndarray) -> bool:
        """``copy_keys(other, rows)`` of every row of a large store, each key of
        ``other`` valid on every row and held here in its shape, by
        exchanging the two stores' blocks and validities (no copy: 16 MB a
        scalar export at 10^6 devices); False (nothing done) otherwise.
        ``other`` then holds what this store held: only for a caller that
        writes every row of ``other`` before reading it again (the kernel's
        pending exports: a device sends once per execution)."""
        n = self.n
        if n < self.EXCHANGE_MIN or other.n != n or len(rows) != n:
            return False
        sl = spans(rows)
        if sl is None or sl.start != 0 or sl.stop != n:
            return False
        keys = list(other.blocks)
        mine, theirs = self.blocks, other.blocks
        for key in keys:
            if (key not in mine or self.shapes[key] != other.shapes[key]
                    or mine[key].strides != theirs[key].strides   # (each store's layout kept)
                    or nonzero_count(other.valid[key]) != n):
                return False
        for key in keys:
            mine[key], theirs[key] = theirs[key], mine[key]
            self.valid[key], other.valid[key] = other.valid[key], self.valid[key]
        # (each store's blocks are others now: its kept views made anew)
        self._made += 1
        other._made += 1
        return True

    def _all_plain(self, arrays: list) -> bool:
        """Whether the blocks (``arrays[0]``, ``arrays[2]``) and validities
        (``[1]``, ``[3]``) are each of one compiled array type; asked again
        only when one of them is another array than last time (they are
        replaced only when a key is new or changes shape)."""
        memo = self.__dict__.get("_plain_memo")
        if memo is not None and len(memo[0]) == len(arrays) and all(
                len(a) == len(b) and all(x is y for x, y in zip(a, b))
                for a, b in zip(memo[0], arrays)):
            return memo[1]
        ok = (all(_plain(a, float, 2) for a in arrays[0] + arrays[2])
              and all(_plain(a, bool, 1) for a in arrays[1] + arrays[3]))
        self._plain_memo = (arrays, ok)
        return ok

    def _copy_key(self, other, key, rows, sl) -> None:
        shape = other.shapes[key]
        if key not in self.blocks or self.shapes[key] != shape:
            self._fresh(key, shape)
        if len(rows) == 0:
            return
        idx = rows if sl is None else sl
        ok = other.valid[key][idx]
        block = self.blocks[key]
        if block.shape[1]:
            if nonzero_count(ok) == ok.size:   # (ok.all(), a fifth of its time)
                _copy_into(block, other.blocks[key], idx)
            else:   # only the valid rows' values are stored (write's rule)
                sel = rows[ok] if sl is None else np.flatnonzero(ok) + sl.start
                block[sel] = other.blocks[key][sel]
        self.valid[key][idx] = ok

    def clear(self, rows: np.ndarray) -> None:
        """Forget every value of ``rows`` (a new device joins with empty state)."""
        for key in self.valid:
            self.valid[key][rows] = False
            self.blocks[key][rows] = 0.0

    def keys(self):
        return self.blocks.keys()


def copy_valid_rows_py(rows, dst, dst_valid, src, src_valid) -> None:
    """``_copy_key`` of the rows ``rows`` (distinct row ids) of one key, row
    by row: the validity copied, the values only of the valid rows (write's
    rule). Plain Python, compiled by ``copy_valid_rows``."""
    w = dst.shape[1]
    for i in range(rows.shape[0]):
        r = rows[i]
        ok = src_valid[r]
        dst_valid[r] = ok
        if ok:
            for c in range(w):
                dst[r, c] = src[r, c]


def copy_valid_keys_py(rows, dsts, dst_valids, srcs, src_valids) -> None:
    """``copy_valid_rows_py`` of every key ``k``: ``dsts[k]``,
    ``dst_valids[k]``, ``srcs[k]``, ``src_valids[k]`` (tuples of one array
    type each), key by key. Plain Python, compiled by ``copy_valid_keys``."""
    for k in range(len(dsts)):
        dst, dst_valid, src, src_valid = dsts[k], dst_valids[k], srcs[k], src_valids[k]
        w = dst.shape[1]
        for i in range(rows.shape[0]):
            r = rows[i]
            ok = src_valid[r]
            dst_valid[r] = ok
            # (the old value kept by a choice, not a branch: a row's
            # validity is a coin to the predictor)
            for c in range(w):
                dst[r, c] = src[r, c] if ok else dst[r, c]


def _plain(a, dtype, ndim: int) -> bool:
    """Whether ``a`` is a C-contiguous array of ``dtype`` and ``ndim`` (one
    compiled type)."""
    return (type(a) is np.ndarray and a.dtype == dtype and a.ndim == ndim
            and a.flags.c_contiguous)


_COMPILED: dict = {}


def copy_valid_rows(rows, dst, dst_valid, src, src_valid) -> None:
    """``copy_valid_rows_py``, compiled (on first use, or from numba's cache)."""
    fn = _COMPILED.get("copy")
    if fn is None:
        from numba import njit

        fn = _COMPILED["copy"] = njit(cache=True, nogil=True)(copy_valid_rows_py)
    fn(rows, dst, dst_valid, src, src_valid)


def copy_valid_keys(rows, dsts, dst_valids, srcs, src_valids) -> None:
    """``copy_valid_keys_py``, compiled (on first use, or from numba's cache)."""
    fn = _COMPILED.get("copy_keys")
    if fn is None:
        from numba import njit

        fn = _COMPILED["copy_keys"] = njit(cache=True, nogil=True)(copy_valid_keys_py)
    fn(rows, dsts, dst_valids, srcs, src_valids)
