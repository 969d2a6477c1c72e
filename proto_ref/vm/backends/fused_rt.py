"""Run-time helpers of the fused backend (``fused.py``): what its generated
code calls. Each does what the interpreter's handler does (``vm.machine``),
for the statically known kinds of its arguments, with the fast paths the
module docstring of ``fused`` describes; a value a fast path does not take
(a tuple, an integer array) goes to the table's implementation."""

from __future__ import annotations

import weakref
from functools import cached_property

import numpy as np

from ...runtime import (Actuation, constant, mux_validity, probe_channel,  # noqa: F401
                        select, take)
from ...runtime import nonzero_count
from ..values import assign, assign_in_place

_F64 = np.dtype(np.float64)
_BOOL = np.dtype(np.bool_)
_MAX, _MIN = np.maximum.reduce, np.minimum.reduce   # (ndarray.max/min's own ufuncs)


class HoodInfo:
    """What the fused code needs of a neighbourhood, computed once per hood
    structure (drivers that keep a topology between rounds hand the same
    ``indptr``/``is_self`` arrays back). What every round needs is computed
    here; what only some programs read (the masks of a summary over absent
    neighbours, ``ones``) when first asked for: a table platform's batches
    rarely recur, and each pays for what it uses only."""

    def __init__(self, hood):
        self.indptr, self.is_self = hood.indptr, hood.is_self
        self.n = int(hood.n)
        is_self = np.asarray(hood.is_self, dtype=bool)
        indptr = np.asarray(hood.indptr, dtype=np.int64)
        self._is_self, self._indptr = is_self, indptr
        self.n_edges = is_self.shape[0]
        given = getattr(hood, "self_idx", None)
        n = self.n
        if _self_edges_are(given, is_self):
            self.self_idx = given
            if _one_per_row(given, indptr, n):
                # (the rows told by indptr: the edges' observers not read)
                self.self_src = np.arange(n)
            else:
                self.self_src = np.asarray(hood.src)[given]
        else:
            self.self_idx = np.flatnonzero(is_self)
            self.self_src = np.asarray(hood.src)[self.self_idx]
        # one self edge per row, in row order (every kernel hood): the self
        # edges of a field read a local as it is, no gather
        ss = self.self_src
        self.self_in_order = bool(ss.shape[0] == n and (
            n == 0 or (ss[0] == 0 and ss[-1] == n - 1 and (n < 3 or (ss[1:] > ss[:-1]).all()))))
        self.starts = indptr[:-1]
        if self.self_in_order:
            self.all_nonempty = True     # (every row holds its self edge)
        else:
            self.all_nonempty = bool((indptr[1:] > indptr[:-1]).all())

    @cached_property
    def deg(self):
        return np.diff(self._indptr)

    # the fused round (``FusedMachine.fused_rounds``) that first lifted over
    # this hood (``_recurs``); whether its observers are its rows, once
    # known (``rows_are_src``)
    first_lift = None
    src_rows = None

    def rows_are_src(self, hood, recurs: bool):
        """Whether ``hood.src`` is each edge's row of ``indptr`` (the
        Neighbourhood's CSR order), so that a local lifted to the edges is
        ``np.repeat`` of it by the rows' degrees: the same bits as the gather
        by ``src``, from one read of the degrees instead of the edges'
        observers (``lift``). A kernel hood whose observers would be derived
        from ``indptr`` is so by construction (they are then never made);
        any other is compared once it ``recurs`` (a table platform's batch,
        seen once, is not looked at: None, not known). As ``self_src``, what
        is found of the first hood is taken for every hood of this structure."""
        if getattr(hood, "_src", 0) is None and getattr(hood, "_src_of", 0) is None:
            self.src_rows = True
        elif recurs:
            src = hood.src
            self.src_rows = bool(
                type(src) is np.ndarray and src.shape == (self.n_edges,)
                and np.array_equal(src, np.repeat(np.arange(self.n), self.deg)))
        return self.src_rows

    @cached_property
    def nonempty(self):
        return self.deg > 0

    @cached_property
    def any_nonempty(self):
        return bool(self.nonempty.any())

    @cached_property
    def starts_ne(self):
        return self.starts[self.nonempty]

    @cached_property
    def notself(self):
        return ~self._is_self

    @cached_property
    def has_other(self):
        if self.self_in_order:    # (one self edge a row)
            return self.deg > 1
        selfs = np.bincount(self.self_src, minlength=self.n) if self.self_idx.size else 0
        return (self.deg - selfs) > 0

    @cached_property
    def no_other(self):
        """Rows with no edge but their own (None: there are none)."""
        idx = np.flatnonzero(~self.has_other)
        return idx if idx.size else None

    @cached_property
    def not_nonempty(self):
        """Rows with no edge at all (None: there are none)."""
        if self.all_nonempty:
            return None
        idx = np.flatnonzero(~self.nonempty)
        return idx if idx.size else None

    @cached_property
    def ones(self):
        # (read only by convention: a read-only array would be another type
        # to numba, compiled again)
        return np.ones(self.n_edges, dtype=bool)


def _self_edges_are(idx, is_self) -> bool:
    """Whether ``idx`` (a driver's, ``hood.self_idx``) is ``flatnonzero(is_self)``:
    ascending, as many as the self edges, each one; a count and a look at
    the rows instead of a search of every edge."""
    if (type(idx) is not np.ndarray or idx.dtype != np.int64 or idx.ndim != 1
            or idx.shape[0] != np.count_nonzero(is_self)):
        return False
    k = idx.shape[0]
    if k == 0:
        return True
    return bool(idx[0] >= 0 and idx[-1] < is_self.shape[0] and (k < 2 or (idx[1:] > idx[:-1]).all())
                and is_self[idx].all())


def _one_per_row(idx, indptr, n: int) -> bool:
    """Whether self edges ``idx`` (ascending, as ``_self_edges_are`` vouches)
    are one in each of the ``n`` rows' runs of ``indptr``, row by row."""
    if idx.shape[0] != n or indptr.shape[0] != n + 1:
        return False
    return bool(n == 0 or ((indptr[:-1] <= idx).all() and (idx < indptr[1:]).all()))


# what the fused machine's memos may hold: about 2^25 edges' (or rows')
# worth of arrays each (twice a batch of 10^6 devices)
_MEMO_EDGES = 1 << 25


# ... and at most this many hood structures (the blocks of a batch of 10^6
# devices, twice; what a table platform's batches, rarely recurring, leave)
_MEMO_HOODS = 128


def hood_info(m, hood) -> HoodInfo:
    memo = m.__dict__.setdefault("_hood_memo", {})
    key = (id(hood.indptr), id(hood.is_self))
    hit = memo.get(key)
    if hit is not None and hit.indptr is hood.indptr and hit.is_self is hood.is_self:
        return hit
    # bounded by the edges held, not the count: a batch of 10^6 devices runs
    # in about 60 blocks, each its own structure; an asynchronous platform's
    # batches rarely recur
    held = m.__dict__.get("_hood_edges", 0)
    if held > _MEMO_EDGES or len(memo) >= _MEMO_HOODS:
        memo.clear()
        held = 0
    info = memo[key] = HoodInfo(hood)
    m._hood_edges = held + info.n_edges
    return info


def _plain(*vs) -> bool:
    """All plain float64 columns of one length (what a fast path takes)."""
    shape = None
    for v in vs:
        if type(v) is not np.ndarray or v.dtype != _F64 or v.ndim != 1:
            return False
        if shape is None:
            shape = v.shape
        elif v.shape != shape:
            return False
    return True


def lift(m, v, bi=None):
    """A local over the edges (``take`` by ``hood.src``, as ``Machine.edges_of``),
    a float64 column into edge buffer ``bi`` (a value never written after it
    is made, so the buffer holds it for the round). Over a hood whose
    observers are its rows (``HoodInfo.rows_are_src``), ``np.repeat`` by
    the degrees: the same bits without reading the edges' observers (at
    10^6 devices a block's 2 MB of them, out of cache every round: ~25 %
    of the lift)."""
    if bi is not None and type(v) is np.ndarray and v.dtype == _F64 and v.shape == (m.n,):
        info = m.hood_info
        rows = info.src_rows
        if rows is None:
            rows = info.rows_are_src(m.hood, _recurs(m, info))
        if rows:
            return np.repeat(v, info.deg)
        # (every index is in range: 'wrap' only spares numpy's checked copy)
        # (the array's own take: np.take's wrapper costs ~0.6 us a call)
        return v.take(m.hood.src, out=m.buf(bi), mode="wrap")
    return take(v, m.hood.src)


def _recurs(m, info) -> bool:
    """Whether ``info``'s hood was lifted over in an earlier fused round."""
    first = info.first_lift
    if first is None:
        info.first_lift = m.fused_rounds
        return False
    return first != m.fused_rounds


def _freeze(v):
    if isinstance(v, tuple):
        for x in v:
            _freeze(x)
    elif isinstance(v, np.ndarray):
        v.flags.writeable = False
    return v


def _prefix(v, n):
    if isinstance(v, tuple):
        return tuple(_prefix(x, n) for x in v)
    return v[:n]


def literal(m, k, c, n):
    """Constant ``k`` over ``n`` rows, kept read-only (nothing writes a local
    in place: a write would raise, never reach a later round): built once per
    machine over the most rows asked yet, each size a view of its first rows
    (a table platform's batches come in ever new sizes)."""
    memo = m._literals
    v = memo.get((k, n))
    if v is None:
        base = m._literal_base.get(k)
        if base is None or base[0] < n:
            base = m._literal_base[k] = (n, _freeze(constant(c, n)))
        if len(memo) > 4096:     # (bounded by count: views hold no rows of their own)
            memo.clear()
        v = memo[(k, n)] = base[1] if base[0] == n else _prefix(base[1], n)
    return v


def lift_uniform(m, v, bi=None):
    """A local for an arithmetic or comparison over edges: one float64 when
    every device holds the same bits (``dt`` on a synchronous platform), which
    broadcasts to exactly what the gather gives; else the gather. The float
    is the same object as at the last round that had the same bits, so an
    operation memoised on its operands (``arith_edges``) knows it by identity."""
    n = m.n
    if type(v) is np.ndarray and v.dtype == _F64 and v.shape == (n,) and n:
        bits = v.view(np.int64)
        b0 = bits[0]
        # (numpy's count without its Python wrapper, ``nonzero_count``)
        if b0 == bits[-1] and b0 == bits[n >> 1] and nonzero_count(bits == b0) == n:
            last = m._uniform.get(bi)
            if last is not None and last[0] == b0:
                return last[1]
            u = v[0]
            m._uniform[bi] = (b0, u)
            return u
    return lift(m, v, bi)


def edges(m, u, v, bi=None):
    """``v`` over the edges, given its ``lift_uniform`` ``u``."""
    if type(u) is np.float64:
        return lift(m, v, bi)
    return u


def _expand(m, args):
    """Arguments for the table's implementation: uniform floats as edge arrays."""
    e = m.n_edges
    return [np.full(e, a) if type(a) is np.float64 else a for a in args]


def elt(m, impl, k, t, i):
    """``(elt t k)`` with a literal index ``k`` (already checked)."""
    if type(t) is tuple and k < len(t):
        return t[k]
    return impl(t, i)


def _flat_cols(a, b, shape) -> bool:
    """Two tuples of as many float64 rows of ``shape`` (a value like
    distance-to's ``(d, v)``): ``_same_tree`` without the walk."""
    if type(a) is not tuple or type(b) is not tuple or len(a) != len(b) or not a:
        return False
    for x, y in zip(a, b):
        if (type(x) is not np.ndarray or type(y) is not np.ndarray or x.dtype != _F64
                or y.dtype != _F64 or x.shape != shape or y.shape != shape):
            return False
    return True


def _same_tree(a, b, shape) -> bool:
    """Two values of the same tuple structure whose leaves are float64 rows."""
    if type(a) is tuple:
        return (type(b) is tuple and len(a) == len(b) and len(a) > 0
                and all(_same_tree(x, y, shape) for x, y in zip(a, b)))
    return (type(a) is np.ndarray and type(b) is np.ndarray and a.dtype == _F64
            and b.dtype == _F64 and a.shape == shape and b.shape == shape)


def _where(mask, a, b):
    if type(a) is tuple:
        return tuple([_where(mask, x, y) for x, y in zip(a, b)])
    return np.where(mask, a, b)


def mux(m, impl, test, a, b):
    """``(mux test a b)`` of locals: the table's ``np.where`` leaf by leaf,
    without its checks and padding where the two values have one shape."""
    if type(test) is np.ndarray and test.dtype == _F64 and test.ndim == 1:
        shape = test.shape
        if (type(a) is np.ndarray and type(b) is np.ndarray and a.dtype == _F64
                and b.dtype == _F64 and a.shape == shape and b.shape == shape):
            return np.where(test != 0.0, a, b)
        if type(a) is tuple and type(b) is tuple and len(a) == len(b) == 2:
            # (a pair of columns, distance-to's (d, v): _flat_cols' tests here)
            a0, a1 = a
            b0, b1 = b
            if (type(a0) is np.ndarray and type(a1) is np.ndarray and type(b0) is np.ndarray
                    and type(b1) is np.ndarray and a0.dtype == _F64 and a1.dtype == _F64
                    and b0.dtype == _F64 and b1.dtype == _F64 and a0.shape == shape
                    and a1.shape == shape and b0.shape == shape and b1.shape == shape):
                t = test != 0.0
                return (np.where(t, a0, b0), np.where(t, a1, b1))
        if _flat_cols(a, b, shape):
            t = test != 0.0
            return tuple([np.where(t, x, y) for x, y in zip(a, b)])
        if _same_tree(a, b, shape):
            return _where(test != 0.0, a, b)
    return impl(test, a, b)


def both(*ks):
    """Validity of a pointwise operation on fields: the AND of its
    arguments' (None: every neighbour present)."""
    out = None
    for k in ks:
        if k is None:
            continue
        out = k if out is None else out & k
    return out


def mux_valid(test, kt, ka, kb):
    if kt is None and ka is None and kb is None:
        return None
    out = mux_validity(test, (kt, ka, kb))
    return None if all_true(out) else out


def restrict(m, test):
    """The active mask inside a restriction by ``test`` (a local value)."""
    if isinstance(test, tuple):
        raise ValueError("a tuple is not a boolean")
    return m.mask & (np.asarray(test) != 0)


def all_true(a) -> bool:
    """``a.all()`` of an array (a validity, a mask) by numpy's count of its
    nonzero items: the same answer, about a fifth of the time on a small
    batch (0.5 against 2.5 us at 10^3 rows), no slower on a large one."""
    return nonzero_count(a) == a.size


def _every(inp, slot) -> bool:
    """Whether the driver vouches that ``slot`` arrived on every edge but the
    self edges (``received.every``): the validity is then all true once the
    self edges are, and need not be read."""
    every = getattr(inp.received, "every", None)
    return every is not None and every(slot)


def presence(m, inp, slot):
    """Export an empty value in ``slot``; validity of the edges whose
    neighbour's export arrived (the self edge always), None if all (seen on
    the driver's board, ``received.rows``, or vouched by ``received.every``,
    without an edge array)."""
    m.exports[slot] = ((), m.mask)
    every = getattr(inp.received, "every", None)   # (``_every``, in this frame: 3 a round)
    if every is not None and every(slot):
        return None
    rows = getattr(inp.received, "rows", None)
    if rows is not None:
        got = rows(slot)
        if got is not None and got[0] is None and _over_edges(m, got) and all_true(got[1]):
            return None
    got = inp.received(slot)
    e = m.n_edges
    g = None if got is None else got[1]
    if (g is not None and getattr(inp.received, "fresh", False)
            and type(g) is np.ndarray and g.dtype == np.bool_ and g.shape == (e,)):
        valid = g
    else:
        valid = np.zeros(e, dtype=bool)
        if g is not None:
            valid |= np.asarray(g, dtype=bool)
    valid[m.self_idx] = True
    return None if all_true(valid) else valid


def _board_nbr(m, inp, slot, value, bi):
    """``nbr`` gathered from the driver's board (``received.rows``) into edge
    buffer ``bi`` (no fresh array, no checked copy); None where the driver
    lends none or the value is not one float column."""
    rows = getattr(inp.received, "rows", None)
    if rows is None or type(value) is not np.ndarray or value.dtype != _F64 \
            or value.shape != (m.n,):
        return None
    got = rows(slot)
    if got is None:
        return None
    column, valid, index = got
    if (column is None or not _over_edges(m, got) or column.dtype != _F64
            or column.ndim != 1):
        return None
    m.exports[slot] = (value, m.mask)
    info = m.hood_info
    if index is None:     # (a column over the edges: copied, not gathered)
        vals = m.buf(bi)
        np.copyto(vals, column)
    else:
        vals = column.take(index, out=m.buf(bi), mode="wrap")   # (indices in range)
    vals[info.self_idx] = value if info.self_in_order else value[info.self_src]
    if _every(inp, slot) or all_true(valid):
        return vals, None
    ok = valid.copy() if index is None else np.take(valid, index)
    ok[info.self_idx] = True
    return vals, (None if all_true(ok) else ok)


def _over_edges(m, got) -> bool:
    """Whether a lent ``(column, valid, index)`` (``received.rows``) reads
    every edge: an index over them, or (index None) the column and validity
    themselves over them."""
    column, valid, index = got
    e = m.n_edges
    if index is None:
        return valid.shape == (e,) and (column is None or column.shape == (e,))
    return index.shape == (e,)


def nbr(m, inp, slot, value, bi=None):
    """``(values, validity)`` of ``(nbr value)``, as ``machine._nbr``."""
    if bi is not None:
        got = _board_nbr(m, inp, slot, value, bi)
        if got is not None:
            return got
    m.exports[slot] = (value, m.mask)
    info = m.hood_info
    idx = info.self_idx
    own = (value if info.self_in_order and type(value) is np.ndarray and value.shape == (m.n,)
           else take(value, info.self_src))
    got = inp.received(slot)
    fresh = getattr(inp.received, "fresh", False)
    if got is None or got[0] is None:
        vals = take(value, m.hood.src)
        valid = np.zeros(m.n_edges, dtype=bool)
        fresh = False
    else:
        vals, valid = got
        if _every(inp, slot):
            valid = None
        elif not fresh:
            valid = np.array(valid, dtype=bool, copy=True)
    vals = assign_in_place(vals, idx, own) if fresh else assign(vals, idx, own)
    if valid is None:
        return vals, None
    valid[idx] = True
    return vals, (None if all_true(valid) else valid)


def nbr_again(m, inp, slot, value, first_slot, vals, valid, bi=None):
    """``(nbr value)`` in ``slot`` where ``first_slot`` already holds an nbr
    of the same value under the same mask: that field again when the
    driver vouches the two slots arrived identical (``received.same``), one
    gather fewer; otherwise gathered as any nbr. (Fields are never written
    after they are made, so the two uses may share the arrays.) A first
    field left on the board for compiled kernels (numba) is not one to share."""
    same = getattr(inp.received, "same", None)
    if (same is None or not isinstance(vals, (np.ndarray, tuple))
            or not same(slot, first_slot)):
        return nbr(m, inp, slot, value, bi)
    m.exports[slot] = (value, m.mask)
    return vals, valid


def feedback(m, slot, init, top=False):
    """The state of ``slot`` where kept, else ``init``. ``top``: outside every
    restriction, where the mask holds every row; and where no row runs its
    first round, the state's own domain is what is kept (the same rows as
    ``valid & mask & ~first``, one array instead of three)."""
    prev = m.state.slots.get(slot)
    if prev is None:
        return init
    value, valid = prev
    # (dtypes by identity here: another dtype object takes the general path
    # below, whose where gives the same values)
    if (top and not m.any_first and type(valid) is np.ndarray and valid.dtype is _BOOL
            and valid.shape == (m.n,)):
        keep = valid
        # (``all_true`` in this frame, and ``_flat_cols`` of a pair, distance-to's
        # (d, v): helper calls fewer a round; anything else asks them)
        if nonzero_count(valid) == valid.size:
            # every row keeps its state (a steady round): the where's values
            # are the state's own, read fresh for this round and never
            # written (a local never is), so handed on as they are
            if type(value) is tuple and type(init) is tuple and len(value) == 2 == len(init):
                a0, a1 = value
                b0, b1 = init
                shape = valid.shape
                if (type(a0) is np.ndarray and type(a1) is np.ndarray
                        and a0.dtype is _F64 and a1.dtype is _F64 and a0.shape == shape
                        and a1.shape == shape and _plain_pair(m, init, b0, b1, shape)):
                    return value
            elif _flat_cols(value, init, (m.n,)) or _plain_rows(value, init, m.n):
                return value
    else:
        keep = valid & m.mask & ~m.first
    if isinstance(value, tuple) or isinstance(init, tuple):
        if _flat_cols(value, init, (m.n,)):
            return tuple([np.where(keep, x, y) for x, y in zip(value, init)])
        if _same_tree(value, init, (m.n,)):       # (no padding to do: leaf by leaf)
            return _where(keep, value, init)
        return select(keep, value, init, pad=True)
    return np.where(keep, value, init)


def _plain_pair(m, init, b0, b1, shape) -> bool:
    """Whether ``init`` (``(b0, b1)``) is a pair of float64 rows of ``shape``,
    kept for the last pair asked (a feedback's initial value is a literal's,
    the same read-only tuple every round: its leaves' arrays are fixed)."""
    kept = m.__dict__.get("_plain_init")
    if kept is not None and kept[0] is init and kept[1] == shape:
        return True
    ok = (type(b0) is np.ndarray and type(b1) is np.ndarray and b0.dtype is _F64
          and b1.dtype is _F64 and b0.shape == shape and b1.shape == shape)
    if ok:
        m._plain_init = (init, shape)    # (the tuple held: its id stays its own)
    return ok


def _plain_rows(a, b, n: int) -> bool:
    """Two float64 arrays of ``n`` rows (a where of them is float64 too)."""
    return (type(a) is np.ndarray and type(b) is np.ndarray and a.dtype == _F64
            and b.dtype == _F64 and a.shape == (n,) and b.shape == (n,))


def act(m, p, depth, args):
    value = args[0] if len(args) == 1 else tuple(args)
    name = p.name
    if name == "probe" and len(args) == 2:
        channel = probe_channel(args[1])
        if channel is not None:
            name, value = f"probe:{channel}", args[0]
    m.actuations.append(Actuation(name, depth, len(m.actuations), value, m.mask, p.null))


def _edge_args(args, e) -> bool:
    """Operands of an edge fast path: float64 columns over the ``e`` edges,
    or uniform floats (``lift_uniform``); at least one column."""
    col = False
    for v in args:
        t = type(v)
        if t is np.ndarray:
            if v.dtype != _F64 or v.shape != (e,):
                return False
            col = True
        elif t is not np.float64:
            return False
    return col


def _operand_key(v):
    """What identifies an operand that cannot change between rounds, or None:
    a float by its bits; an array nobody may write (read-only down to the
    array owning the data: the kernel's shared lags, or a block's view of
    them) by that owner (its id: the memo holds the operand, so the owner
    lives and its id is not reused), the address and the layout."""
    if type(v) is np.float64:
        return ("f", int(v.view(np.int64)))
    if type(v) is not np.ndarray or v.flags.writeable:
        return None
    if v.base is None:      # owning its data: the array itself
        return (id(v), 0, v.shape, v.strides)
    root = v
    while root.base is not None:
        root = root.base
        if type(root) is not np.ndarray or root.flags.writeable:
            return None
    return (id(root), v.__array_interface__["data"][0], v.shape, v.strides)


def _same_operands(held, args) -> bool:
    """Whether ``args`` are the very operands ``held`` (kept by ``arith_edges``
    only when each is a float or an array owning its data), each array still
    read-only: the key ``_operand_key`` would give is then the same."""
    if len(held) != len(args):
        return False
    for a, b in zip(held, args):
        if a is not b or (type(b) is np.ndarray and b.flags.writeable):
            return False
    return True


def arith_edges(m, slot, ufunc, impl, out, *args, partial=None, defer=False):
    """``arith`` over edges.

    Operands that cannot change between rounds (the ideal platform's
    ``(+ (nbr-lag) (dt))``) give the result computed for them before: kept
    per call site with its operands, read-only. An n-ary fold leaves its
    first step in ``partial`` for a later binary operation of the same two
    operands this round (distance-to's ``(+ (nbr d) (nbr-range))`` inside
    ``(+ (nbr d) (nbr-range) ...)``), which takes it instead of computing it."""
    e = m.n_edges
    last = m._inv_last.get(slot)
    if last is not None and last[2] == e and _same_operands(last[0], args):
        return last[1]
    if not _edge_args(args, e):
        return impl(*_expand(m, args))
    keys = None
    for v in args:     # (most operands are written each round: asked no further)
        if type(v) is np.ndarray and v.flags.writeable:
            break
    else:
        keys = tuple(_operand_key(v) for v in args)
    if keys is not None and None not in keys:
        # (one entry per call site and operands: a batch run in blocks has one per block)
        key = (slot, keys)
        hit = m._invariants.get(key)
        if hit is not None:
            value = hit[1]
        else:
            held = m.__dict__.get("_invariant_edges", 0)
            if held > _MEMO_EDGES:
                m._invariants.clear()
                m._inv_last.clear()
                held = 0
            m._invariant_edges = held + e
            value = _fold(ufunc, np.empty(e), args)
            value.flags.writeable = False
            m._invariants[key] = (args, value)     # the operands held: their ids stay theirs
        if all(type(v) is not np.ndarray or v.base is None for v in args):
            m._inv_last[slot] = (args, value, e)
        return value
    if len(args) == 2:
        hit = m._pairs.pop((ufunc, id(args[0]), id(args[1])), None)
        if hit is not None and hit[0] is args[0] and hit[1] is args[1]:
            return hit[2]       # (nobody else reads it: the fold has moved on)
        return _fold(ufunc, out, args)
    if partial is None:
        return _fold(ufunc, out, args)
    ufunc(args[0], args[1], out=partial)
    m._pairs[(ufunc, id(args[0]), id(args[1]))] = (args[0], args[1], partial)
    if len(args) == 3 and ufunc is np.add:    # (for _below_by_fold)
        # defer: the one reader, a + row summary, makes the last step if it
        # needs it (rt.made), after which only the self edges may have moved
        _this_step(m, m._folds)[id(out)] = [m.fused_rounds, out, partial, args[2], defer]
        if defer:
            return out
    ufunc(partial, args[2], out=out)
    for c in args[3:]:
        ufunc(out, c, out=out)
    return out


def _this_step(m, memo: dict) -> dict:
    """``memo`` (``_folds``, ``_least``: read only in the step that wrote
    them) emptied of earlier steps' entries, which would otherwise gather
    a batch's every block's, round after round."""
    step = m.fused_rounds
    if memo.get("step") != step:
        memo.clear()
        memo["step"] = step
    return memo


def made(m, x):
    """``x`` as its fold made it, where ``arith_edges`` left the last step to
    its reader (``defer``): made now from the first step's buffer, whose
    values but the self edges' are as they were (a + summary has since
    written its identity there at most: a + row summary never reads them)."""
    rec = m._folds.get(id(x))
    if rec is not None and rec[4] and rec[1] is x and rec[0] == m.fused_rounds:
        np.add(rec[2], rec[3], out=x)
        rec[4] = False
    return x


def arith(ufunc, impl, out, *args):
    """An n-ary ``+ - * / max min``: left to right as ``functools.reduce`` of
    the table's binary operation, into ``out`` (an edge buffer) if given."""
    if len(args) == 2:   # (the common binary case: _plain's tests in this frame)
        a, b = args
        if (type(a) is not np.ndarray or type(b) is not np.ndarray or a.dtype != _F64
                or b.dtype != _F64 or a.ndim != 1 or a.shape != b.shape
                or (out is not None and out.shape != a.shape)):
            return impl(*args)
        return ufunc(a, b) if out is None else ufunc(a, b, out=out)
    if not _plain(*args) or (out is not None and out.shape != args[0].shape):
        return impl(*args)
    if out is None:
        out = ufunc(args[0], args[1])
    else:
        ufunc(args[0], args[1], out=out)
    for c in args[2:]:
        ufunc(out, c, out=out)
    return out


def _fold(ufunc, out, args):
    """``arith``'s fold into ``out`` over operands ``_edge_args`` accepts (a
    uniform float broadcasts to the values its gather would give)."""
    ufunc(args[0], args[1], out=out)
    for c in args[2:]:
        ufunc(out, c, out=out)
    return out


def compare_bool(m, bi, ufunc, impl, a, b):
    """A comparison over edges kept boolean for the summary that consumes it:
    ``(bool values, None)``, or ``(None, float values)`` off the fast path."""
    if _edge_args((a, b), m.n_edges):
        out = m.bool_buf(bi)
        ufunc(a, b, out=out)
        return out, None
    return None, impl(*_expand(m, (a, b)))


def compare(m, bi, out, ufunc, impl, a, b):
    if _edge_args((a, b), m.n_edges):
        bb = m.bool_buf(bi)
        ufunc(a, b, out=bb)
        np.copyto(out, bb)
        return out
    return impl(*_expand(m, (a, b)))


def _or_segments(m, x):
    """Per point, whether any of its edges holds true."""
    info = m.hood_info
    if info.all_nonempty:
        return np.logical_or.reduceat(x, info.starts)
    out = np.zeros(m.n, dtype=bool)
    if info.any_nonempty:
        out[info.nonempty] = np.logical_or.reduceat(x, info.starts_ne)
    return out


def _reduce_segments(m, ufunc, x, ident, site=None):
    """``hood._segment_reduce`` with the hood's segments found once; a
    minimum by its bits where that gives the float minimum (``_min_by_bits``)."""
    if ufunc is np.minimum and x.shape[0]:
        got = _min_by_bits(m, x, ident, site)
        if got is not None:
            return got
    info = m.hood_info
    if info.all_nonempty:
        return ufunc.reduceat(x, info.starts)
    out = np.full(m.n, ident, dtype=np.float64)
    if info.any_nonempty:
        out[info.nonempty] = ufunc.reduceat(x, info.starts_ne)
    return out


_INF_BITS = int(np.float64(np.inf).view(np.int64))

# calls a summary site that met a value the bits cannot order skips the
# bits' minimum for (a program whose minima are negative pays once in so many)
_BITS_SKIP = 64


def _min_by_bits(m, x, ident, site):
    """Each row's minimum of float64 ``x`` as the minimum of its bits read as
    int64 (numpy's integer ``minimum.reduceat`` costs about half the float
    one's per row, most of a 10^6 block's summary), or None where that may
    not be the float minimum's bits. The bits of a float from +0.0 to +inf
    order as the floats do, and such a row (no -0.0, no nan) holds one
    minimal value, whatever the fold: the float reduction's. Any value with
    its sign bit set (a negative, -0.0, a nan so signed) makes its row's
    bits' minimum negative, which is seen in the answers; a nan without
    it is seen as bits above +inf's, looked for over the whole block."""
    skip = m.__dict__.get("_bits_skip") if site is not None else None
    if skip is not None and skip.get(site):
        skip[site] -= 1
        return None
    bits = x.view(np.int64)
    info = m.hood_info
    out = None
    # (the reductions without ndarray.max/min's Python wrappers: the same ufuncs)
    if _MAX(bits) <= _INF_BITS:
        if info.all_nonempty:
            out = np.minimum.reduceat(bits, info.starts)
        else:
            out = np.full(m.n, np.float64(ident).view(np.int64), dtype=np.int64)
            if info.any_nonempty:
                out[info.nonempty] = np.minimum.reduceat(bits, info.starts_ne)
        if _MIN(out) >= 0:
            return out.view(np.float64)
    if skip is not None:
        skip[site] = _BITS_SKIP
    return None


def summary_generic(m, impl, vals, k, *rest):
    return impl(vals, m.hood, m.hood_info.ones if k is None else k, *rest)


def summary(m, ufunc, ident, plus, own, impl, vals, k, site=None):
    """min/max/sum-hood(+) of a scalar field: the table's ``where`` and
    ``reduceat`` on the same values, the mask skipped where all are present
    (``site``: the call's, for ``_min_by_bits``)."""
    if not _plain(vals) or vals.shape[0] != m.n_edges:
        return summary_generic(m, impl, vals, k)
    info = m.hood_info
    if k is None:
        if plus:
            x = vals if own and vals.flags.writeable else vals.copy()
            x[info.self_idx] = ident
        else:
            x = vals
    else:
        ok = k & info.notself if plus else k
        x = np.where(ok, vals, ident)
    out = _reduce_segments(m, ufunc, x, ident, site)
    if plus and k is None and ufunc is np.minimum and x is vals and out.base is not None:
        # (minima by the bits, _min_by_bits', of a field's edges but the self
        # edges: what _below_by_fold reads)
        _this_step(m, m._least)[id(vals)] = (m.fused_rounds, vals, out.base)
    return out


def summary_row(m, how, plus, own, bi, lift_bi, ufunc, cmp_impl, local_left, field, local, k,
                impl):
    """max/any-hood(+) of a comparison of ``field`` below ``local`` (``ufunc``:
    less or less_equal with the field left, greater or greater_equal with
    the local left) as ``summary_bool`` gives it: whether some edge's value
    is below its row's local (``_below``), which is whether the row's least
    value is, without lifting the local to the edges or a pass of
    comparisons; else the comparison (the local lifted, ``compare_bool``)
    and ``summary_bool``, as the fused code computes them apart."""
    if k is None and plus:
        got = _below_by_fold(m, how, ufunc, field, local)
        if got is not None:
            return got
    field = made(m, field)
    if k is None:
        got = _below(m, how, plus, own, ufunc, field, local)
        if got is not None:
            return got
    u = lift_uniform(m, local, lift_bi)
    b, fvals = compare_bool(m, bi, ufunc, cmp_impl, *((u, field) if local_left else (field, u)))
    return summary_bool(m, how, plus, b, k, impl, fvals)


_STRICT = {np.less: True, np.less_equal: False, np.greater: True, np.greater_equal: False}


def _below_by_fold(m, how, ufunc, x, d):
    """``_below`` of a + summary where ``x`` is ``p + u`` this step (the
    fold's first step ``p``, ``arith_edges``: distance-to's ``(+ (nbr d)
    (nbr-range) (* v (+ (nbr-lag) (dt))))``), ``u`` one value ``c`` on every
    edge but the self edges, and a + min summary of ``p`` was found by the
    bits this step (``summary``: ``p``'s values from +0.0 to +inf, no nan):
    each row's least ``x`` off the self edges is then its least ``p`` plus
    ``c`` (a rounded addition never swaps two values' order), without a
    pass over the edges. None where any of this does not hold."""
    step = m.fused_rounds
    rec = m._folds.get(id(x))
    if rec is None or rec[0] != step or rec[1] is not x:
        return None
    p = rec[2]
    least = m._least.get(id(p))
    if least is None or least[0] != step or least[1] is not p:
        return None
    c = _off_self_value(m, rec[3])
    n = m.n
    if (c is None or not np.isfinite(c) or type(d) is not np.ndarray or d.dtype != _F64
            or d.shape != (n,) or least[2].shape != (n,)):
        return None
    low = np.add(least[2].view(np.float64), c)
    hit = np.less(low, d) if _STRICT[ufunc] else np.less_equal(low, d)
    lacks = m.hood_info.no_other
    if lacks is not None:
        hit[lacks] = False
    out = hit.astype(np.float64)
    if how == "max" and lacks is not None:
        out[lacks] = -np.inf
    return out


def _off_self_value(m, u):
    """The one value of operand ``u`` on every edge but the self edges: a
    uniform float's own; a kept read-only column's (the ideal platform's
    ``(* v (+ (nbr-lag) (dt)))``), looked for once while it is kept; else None."""
    if type(u) is np.float64:
        return u
    if (type(u) is not np.ndarray or u.dtype != _F64 or u.flags.writeable
            or u.shape != (m.n_edges,)):
        return None
    memo = m._off_self
    hit = memo.get(id(u))
    if hit is not None and hit[0]() is u:
        return hit[1]
    if len(memo) > 4 * _MEMO_HOODS:
        memo.clear()
    off = u[m.hood_info.notself]
    bits = off.view(np.int64)
    c = off[0] if off.size and bits.min() == bits.max() else None
    memo[id(u)] = (weakref.ref(u), c)     # (not holding the operand: the kept results do)
    return c


# a nan's bits (+, all ones): above every other float's read as int64
_TOP = np.int64(0x7FFFFFFFFFFFFFFF).view(np.float64)


def _below(m, how, plus, own, ufunc, x, d):
    """Per row, as a max- or any-hood(+)'s 0.0/1.0 (-inf where a max has no
    edge to fold), whether some edge (a + summary's: but the self edge) has
    its value of ``x`` below (``ufunc``: strictly or not) the row's ``d``;
    None where this does not answer. Some value is below ``d`` when the
    least of those not nan is (a nan is below nothing); that least is the
    minimum of the bits read as int64 (``_min_by_bits``) where the values
    are from +0.0 to +inf or nans without their sign bit, whose bits are
    above all others' (the least is a nan only where every value is); a
    value with its sign bit set is seen in its row's least, and declines.
    Every neighbour is present (no validity). A + summary's self edges are
    first made such a nan (``x`` its own buffer, which no other reads)."""
    info = m.hood_info
    n = m.n
    if (not info.all_nonempty or type(x) is not np.ndarray or x.dtype != _F64
            or x.shape != (m.n_edges,) or type(d) is not np.ndarray or d.dtype != _F64
            or d.shape != (n,) or (plus and not (own and x.flags.writeable))):
        return None
    if plus:
        x[info.self_idx] = _TOP
    least = np.minimum.reduceat(x.view(np.int64), info.starts)
    if _MIN(least) < 0:
        return None
    least = least.view(np.float64)
    hit = np.less(least, d) if _STRICT[ufunc] else np.less_equal(least, d)
    out = hit.astype(np.float64)
    lacks = info.no_other if plus else None
    if how == "max" and lacks is not None:
        out[lacks] = -np.inf
    return out


def summary_bool(m, how, plus, b, k, impl, fvals):
    """min/max/any/all-hood(+) of a comparison kept boolean (``b``, this
    summary's own buffer): the same 0.0/1.0 (or identity) per point as the
    table's float reduction, by ``logical_or.reduceat``."""
    if b is None:
        return summary_generic(m, impl, fvals, k)
    info = m.hood_info
    lacks = None    # rows with no present neighbour: the identity (index array, or mask)
    if how in ("max", "min"):
        if k is None:
            lacks = info.no_other if plus else info.not_nonempty
        else:
            lacks = ~_or_segments(m, k & info.notself if plus else k)
    if how in ("min", "all"):
        np.logical_not(b, out=b)         # a present edge that fails the test
    if k is not None:
        np.logical_and(b, k, out=b)
    if plus:
        b[info.self_idx] = False
    hit = _or_segments(m, b)
    if how in ("min", "all"):
        hit = ~hit
    out = hit.astype(np.float64)
    if lacks is not None:
        out[lacks] = -np.inf if how == "max" else np.inf
    return out
