"""The narrow interface between an evaluator and whatever runs it.

An *evaluator* (the reference interpreter in ``semantics/interpret.py`` or
the stack VM in ``vm/machine.py``) computes one round for a batch of points.
A *driver* (the synchronous reference driver, or the discrete kernel)
decides which points fire, what they measure and what they have received
from their neighbours. This module holds the records they exchange; it
depends on numpy only, so every layer may import it.

Value representation (shared by the table's implementations, the
interpreter and the VM): a value over ``n`` rows is

* a scalar, boolean or symbol: a float64 array of shape ``(n,)``
  (true = 1.0, false = 0.0; a symbol is its code, ``symbol_code(name)``);
* a tuple (a vector is a tuple of scalars): a Python ``tuple`` of values.

Rows are points for a local value and edges for a neighbourhood field: the
implementations of pointwise primitives never need to know which.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

_SYMBOL_BASE = 2.0 ** 40
_SYMBOL_NAMES: dict[float, str] = {}


def symbol_code(name: str) -> float:
    """A stable float code for a symbol (same in every process and run).

    Codes sit far above any count a program computes, so a symbol never
    equals an ordinary number by accident.
    """
    code = _SYMBOL_BASE + float(zlib.crc32(name.encode("utf-8")))
    _SYMBOL_NAMES[code] = name
    return code


def symbol_name(code: float) -> str | None:
    return _SYMBOL_NAMES.get(float(code))


@dataclass
class Neighbourhood:
    """Who each point of a batch hears, as edge arrays in CSR order.

    Edges ``indptr[i]:indptr[i+1]`` belong to observer row ``i``; the
    observer's own edge (``src == dst``) is always present. ``dst`` indexes
    the same rows as ``src`` when the batch is the whole medium, or global
    device indices when ``dst_global`` is used by a kernel.
    """

    n: int
    indptr: np.ndarray          # (n+1,) int64
    src: np.ndarray             # (E,) observer row
    dst: np.ndarray             # (E,) neighbour index
    vec: np.ndarray             # (E, d) measured vector observer → neighbour
    lag: np.ndarray             # (E,) age of the neighbour's value (s)
    weight: np.ndarray          # (E,) measure weight of the neighbour
    is_self: np.ndarray = None  # (E,) bool

    def __post_init__(self):
        if self.is_self is None:
            self.is_self = self.src == self.dst

    @property
    def n_edges(self) -> int:
        return int(self.src.shape[0])

    @property
    def range(self) -> np.ndarray:
        return np.sqrt(np.einsum("ij,ij->i", self.vec, self.vec))


class UniformLag:
    """A hood's ``lag`` that is ``age`` on every edge but the self edges
    (0.0), made when first read (``make()``, once): a synchronous blackboard
    round's lags. A compiled kernel reads the one value (``age``) and never
    needs the array (128 MB at 10^6 devices, whose fresh pages cost more
    than a steady round's summaries); numpy code reads the array, the same
    bits as if it had been made eagerly. One object while the lags are."""

    __slots__ = ("make", "age", "made")

    def __init__(self, make: Callable[[], np.ndarray], age: float):
        self.make, self.age, self.made = make, age, None

    def __call__(self) -> np.ndarray:
        if self.made is None:
            self.made = self.make()
            self.make = None
        return self.made


@dataclass
class RoundInput:
    """What a driver gives an evaluator for one round of a batch of points.

    ``received(key)`` returns the neighbour values of export ``key`` as
    ``(values over edges, valid mask over edges)``: for edge (i, j) the value
    i last received from j, valid only if j exported it (was in the domain
    of that ``nbr`` at its evaluation). The self edge is never taken from
    here: an evaluator uses its own current value there.
    """

    t: float
    dt: np.ndarray                      # (n,) time since previous evaluation; 0 at first
    hood: Neighbourhood
    sensors: Callable[[str, tuple], Any]  # (name, args) -> value over n
    received: Callable[[Any], tuple]      # key -> (values over E, valid (E,))
    first: np.ndarray = None              # (n,) bool: first evaluation of the point


@dataclass
class RoundOutput:
    """What an evaluator gives back: the program's value, exports, actuators.

    ``exports[key] = (values over n, mask over n)``; ``actuators[name] =
    (value over n, mask over n)`` after the conflict rule (the
    lowest-and-rightmost actuation wins).
    """

    value: Any
    exports: dict = field(default_factory=dict)
    actuators: dict = field(default_factory=dict)


@dataclass
class RoundRecord:
    """One round of a run, as every engine reports it.

    ``value`` is the program's output over all points (runtime value
    representation; rows of points that did not fire this round hold their
    last value); ``fired`` marks the points that evaluated this round.
    """

    t: float
    value: Any
    positions: np.ndarray            # (n, d) true positions after the round
    actuators: dict = field(default_factory=dict)   # name -> (value, mask)
    fired: np.ndarray = None         # (n,) bool
    alive: np.ndarray = None         # (n,) bool (kernel: killed devices False)


@dataclass
class Trace:
    """A whole run: the rounds in order, plus what produced them."""

    engine: str
    rounds: list = field(default_factory=list)   # of RoundRecord
    info: dict = field(default_factory=dict)     # messages sent, seeds, platform ...

    @property
    def final(self) -> RoundRecord:
        return self.rounds[-1]


def to_python(value, row: int):
    """One row of a runtime value as plain Python: float, or nested lists."""
    if isinstance(value, tuple):
        return [to_python(v, row) for v in value]
    return float(np.asarray(value)[row])


# ---------------------------------------------------------------------------
# Helpers every synchronous driver needs (the reference driver and the
# perfect-kernel shim must deliver exactly the same things, so they share
# these rather than keeping copies that could drift apart).

@dataclass(frozen=True)
class MediumInfo:
    """What a sensor environment may know about the medium it is read on."""

    radius: float
    weights: np.ndarray
    dim: int
    n: int


def previous_round_receiver(previous: dict, hood: Neighbourhood):
    """``received(key)`` for round k from the exports of round k−1.

    ``previous[key] = (values over points, domain mask over points)``; each
    edge (i, j) gets j's value, valid where j was in the ``nbr``'s domain.
    The arrays are new on every call, which ``fresh`` tells the evaluator.
    """
    def received(key):
        got = previous.get(key)
        if got is None:
            return None
        values, mask = got
        mask = np.asarray(mask)
        # every point in the domain (the common case): no gather needed
        valid = np.ones(hood.dst.shape[0], dtype=bool) if mask.all() else mask[hood.dst]
        return take(values, hood.dst), valid
    received.fresh = True
    return received


def sensor_reader(environment, medium, t: float, b0: int = 0, b1: int | None = None):
    """``sensors(name, args)`` reading ``environment`` at points [b0, b1) of a medium."""
    positions = np.asarray(medium.positions)[b0:b1]
    weights = np.asarray(medium.weights)[b0:b1]
    index = np.arange(b0, b0 + positions.shape[0])
    info = MediumInfo(radius=float(medium.radius), weights=weights, dim=int(medium.dim),
                      n=int(weights.shape[0]))

    def sensors(name, args):
        return environment.values(name, args, positions, t, index, info)
    return sensors


# ---------------------------------------------------------------------------
# Operations on runtime values, shared by the interpreter and the VM: the
# two paths must agree to the last bit, so they use one implementation.

def constant(c, n: int):
    """The runtime value of a literal constant over ``n`` rows."""
    from .language.core import Symbol

    if isinstance(c, tuple):
        return tuple(constant(x, n) for x in c)
    if isinstance(c, Symbol):
        return np.full(n, symbol_code(c.name))
    if isinstance(c, (bool, np.bool_)):
        return np.full(n, 1.0 if c else 0.0)
    return np.full(n, float(c))


def rows(v) -> int | None:
    """Row count of a runtime value (None for the empty tuple)."""
    if isinstance(v, tuple):
        for x in v:
            r = rows(x)
            if r is not None:
                return r
        return None
    return int(np.shape(v)[0])


try:   # numpy's count of nonzero items itself, without the Python wrapper and
    # dispatch of np.count_nonzero (~0.2 us a call, a dozen calls a round):
    # the same count of an array (the wrapper's own call without an axis)
    from numpy._core.multiarray import count_nonzero as nonzero_count
except ImportError:   # (numpy 1.x, or a numpy that moved it: the public one)
    try:
        from numpy.core.multiarray import count_nonzero as nonzero_count
    except ImportError:
        from numpy import count_nonzero as nonzero_count


# numpy's float warnings off for a stretch of code, as ``np.errstate(all=
# "ignore")`` sets them (its context variable, set and reset), without the
# context manager's object and its extobj made anew at every entry (~1.8 us
# a round's step and a primitive's call): the ignoring extobj is made once
# per context it is made under (the same bufsize and call as errstate's),
# and where it is already the context's (a primitive inside a VM step)
# nothing is set at all.
try:
    from numpy._core._ufunc_config import _extobj_contextvar as _EXTOBJ
    from numpy._core._ufunc_config import _make_extobj

    _make_extobj(all="ignore")   # (private: a numpy that changed its call falls back too)
    _EXTOBJ.get()
except Exception:   # (a numpy without them: errstate itself, ``quiet_on``'s None)
    _EXTOBJ = _make_extobj = None

_QUIET = (None, None)   # (the extobj the ignoring one was made under, the ignoring one)


def quiet_on():
    """numpy's float warnings off; a token for ``quiet_off`` (or, where numpy
    lacks the context variable, the ``np.errstate`` entered)."""
    if _EXTOBJ is None:
        state = np.errstate(all="ignore")
        state.__enter__()
        return state
    global _QUIET
    cur = _EXTOBJ.get()
    q = _QUIET
    if cur is q[1]:
        return None   # (already ignoring: nothing to set, nothing to reset)
    if cur is not q[0]:
        q = _QUIET = (cur, _make_extobj(all="ignore"))   # (one pair, swapped whole)
    return _EXTOBJ.set(q[1])


def quiet_off(token) -> None:
    """numpy's float warnings as ``quiet_on`` found them."""
    if token is None:
        return
    if _EXTOBJ is None:
        token.__exit__(None, None, None)
        return
    _EXTOBJ.reset(token)


def take(v, idx):
    """Rows ``idx`` of a value (a gather; works through tuples)."""
    if isinstance(v, tuple):
        return tuple(take(x, idx) for x in v)
    return np.asarray(v)[idx]


def scatter(v, idx, n: int):
    """A value over ``n`` rows holding ``v`` at rows ``idx`` (0 elsewhere)."""
    if isinstance(v, tuple):
        return tuple(scatter(x, idx, n) for x in v)
    out = np.zeros(n)
    out[idx] = v
    return out


def zeros_like(v):
    if isinstance(v, tuple):
        return tuple(zeros_like(x) for x in v)
    return np.zeros_like(np.asarray(v, dtype=float))


def pad_tuples(a: tuple, b: tuple):
    """Pad the shorter tuple with zeros (MIT Proto's missing elements)."""
    if len(a) < len(b):
        a = a + tuple(zeros_like(x) for x in b[len(a):])
    elif len(b) < len(a):
        b = b + tuple(zeros_like(x) for x in a[len(b):])
    return a, b


def select(mask, a, b, *, pad: bool = False):
    """Row-wise ``a`` where ``mask`` else ``b`` (tuples element by element).

    With ``pad`` tuples of different lengths are padded with zeros (used to
    combine actuations of ``mov``); otherwise they must have the same shape.
    """
    if isinstance(a, tuple) or isinstance(b, tuple):
        if not (isinstance(a, tuple) and isinstance(b, tuple)):
            raise ValueError("a tuple and a scalar cannot be combined")
        if len(a) != len(b):
            if not pad:
                raise ValueError(f"tuples of lengths {len(a)} and {len(b)} cannot be combined")
            a, b = pad_tuples(a, b)
        return tuple(select(mask, x, y, pad=pad) for x, y in zip(a, b))
    return np.where(mask, a, b)


def truth(v) -> np.ndarray:
    """A boolean value as a mask (true is non-zero)."""
    if isinstance(v, tuple):
        raise ValueError("a tuple is not a boolean")
    return np.asarray(v) != 0


class Actuation:
    """One actuation in a round: which actuator, how deep in the expression
    tree, its order of evaluation, the value, the rows it drives."""

    __slots__ = ("name", "depth", "seq", "value", "mask", "null")

    def __init__(self, name, depth, seq, value, mask, null):
        self.name, self.depth, self.seq = name, depth, seq
        self.value, self.mask, self.null = value, mask, null


def mux_validity(test_edges, valids):
    """Which neighbours are present in ``(mux test a b)`` over a field.

    ``test_edges`` is the test over edges; ``valids`` the validity of
    (test, a, b), None for a local argument (present everywhere). A
    neighbour is present where the test is, and then where the branch the
    test picks is: the branch not picked cannot drop it (so an ``if`` whose
    two branches are both ``nbr`` fields keeps the neighbours of the branch
    taken, as in ``(min-hood (if c (nbr x) (nbr y)))``).
    """
    vt, va, vb = valids
    t = truth(test_edges)
    ones = np.ones(t.shape[0], dtype=bool)
    out = np.where(t, ones if va is None else va, ones if vb is None else vb)
    return out if vt is None else out & vt


def null_value(null, like, n: int):
    """An actuator's null value over ``n`` rows, shaped like its actuations."""
    if null is None:
        return zeros_like(like)
    c = constant(null, n)
    if isinstance(c, tuple) == isinstance(like, tuple):
        return c
    return zeros_like(like)


def resolve_actuations(actuations, n: int) -> dict:
    """The conflict rule (the same on every platform): per row, the deepest
    actuation wins, and among equally deep ones the rightmost (the later in
    left-to-right evaluation order). Rows not driven read the null value.

    Returns ``{name: (value over n, driven mask)}``.
    """
    from .language.errors import ProtoTypeError

    by_name: dict = {}
    for a in actuations:
        by_name.setdefault(a.name, []).append(a)
    out = {}
    for name, acts in by_name.items():
        acts.sort(key=lambda a: (a.depth, a.seq))
        value = null_value(acts[0].null, acts[-1].value, n)
        driven = np.zeros(n, dtype=bool)
        for a in acts:
            try:
                value = select(a.mask, a.value, value, pad=True)
            except ValueError:
                raise ProtoTypeError(f"actuations of {name} disagree in shape") from None
            driven |= a.mask
        out[name] = (value, driven)
    return out


# ---------------------------------------------------------------------------
# Channels: (sense i) reads user sensor i in 1..3; (probe v i) exposes v on
# debug channel i, a whole number. Both engines check them here, so a bad
# channel is the same error on both (each engine adds the span).

SENSE_CHANNELS = (1, 2, 3)


class ChannelError(ValueError):
    """A sensor or probe channel that names no channel (message for the user)."""


def _shown(x: float) -> str:
    if np.isnan(x):
        return "nan"
    if np.isinf(x):
        return "inf" if x > 0 else "-inf"
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def check_sense_channels(which) -> None:
    """ChannelError unless every row of ``which`` is 1, 2 or 3."""
    w = np.asarray(which, dtype=float)
    bad = ~np.isin(w, SENSE_CHANNELS)
    if np.any(bad):
        x = w[bad].flat[0]
        raise ChannelError(f"sense reads user sensor 1, 2 or 3, not {_shown(x)}")


def probe_channel(ch) -> int | None:
    """The single debug channel of a probe (None when rows name several);
    ChannelError for a channel that is not a finite whole number."""
    c = np.asarray(ch, dtype=float)
    bad = ~(np.isfinite(c) & (c == np.round(c)) & (np.abs(c) < 2.0 ** 53))
    if np.any(bad):
        raise ChannelError(f"probe channel must be a whole number, not {_shown(c[bad].flat[0])}")
    if c.size and np.all(c == c.flat[0]):
        return int(c.flat[0])
    return None


# ---------------------------------------------------------------------------
# Blocking a large batch (the reference and the kernel share the rule, so
# random primitives draw in the same order on both)

# Points are evaluated in blocks of about this many edges: every edge-sized
# temporary then stays small enough for the allocator to reuse (large ones
# are fresh mmaps, page-faulted on every use) and for the caches. The
# meaning does not depend on the blocking — each point's round depends only
# on its own edges and on the previous round's exports — except for the
# order in which random primitives draw, so media up to twice this size are
# evaluated in one block (bit-identical to an unblocked run).
BLOCK_EDGES = 1 << 18


def blocks_of(indptr: np.ndarray, block_edges: int | None = None) -> list:
    """Contiguous point ranges [b0, b1) of about ``block_edges`` edges each
    (default ``BLOCK_EDGES``)."""
    block_edges = BLOCK_EDGES if block_edges is None else int(block_edges)
    n = indptr.shape[0] - 1
    total = int(indptr[-1])
    if total <= 2 * block_edges or n <= 1:
        return [(0, n)]
    cuts = np.searchsorted(indptr, np.arange(block_edges, total, block_edges))
    bounds = np.unique(np.concatenate([[0], np.clip(cuts, 1, n - 1), [n]]))
    return [(int(b0), int(b1)) for b0, b1 in zip(bounds[:-1], bounds[1:])]
