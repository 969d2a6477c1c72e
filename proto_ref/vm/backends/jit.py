"""The numba backend: the fused translation with each summary's edge work
compiled into one loop (numba is a dependency; an install without it runs ``fused``).

In the fused numpy code a summary such as ``(min-hood+ (+ (nbr d)
(nbr-range)))`` is still a numpy pass per operation over the edges (the
addition, the mask, the ``reduceat``), each reading and writing an
edge-sized array. Here the *region* of a summary — its field argument and,
recursively, every pointwise field operation that feeds only it — becomes
one numba-compiled function that visits each device's edges once, computes
the expression per edge in registers (a local operand is read at the
device's row: no lift to the edges) and reduces as it goes.

Same results, bit for bit: the per-edge expression does the table's float
operations in the table's order (n-ary operators fold left to right;
``max``/``min`` are numpy's elementwise ``maximum``/``minimum``: the first
operand if it is a nan or wins strictly, else the second — so of two equal
zeros the second, as x86's ``maxsd`` gives; comparisons give 1.0/0.0;
``error_model="numpy"`` so a division by zero is inf/nan, never an
exception), and the reduction gives the table's ``where`` + ``reduceat``.
A min/max of a comparison (0.0 or 1.0) is folded in order and leaves a
device's edges once it holds 0.0 (min) or 1.0 (max), which no later edge
changes. A min/max of floats runs two accumulators over alternate edges
(half the dependency chain): where the extremum is a number other than
zero it is one bit pattern whatever the order. Where it is a zero or a nan
its bits are those of numpy's reduction order, not of any sequential fold
(``reduceat`` runs SIMD lanes, and a lane reduction that meets a nan
returns the positive quiet nan whatever the nan it met; the scalar tail
keeps the nan it meets, and of equal zeros the later), so the kernel copies
those devices' values (the identity where absent) into a buffer and the
wrapper hands them to numpy's own ``reduceat``: the same bits by
construction, on whatever SIMD target numpy dispatched. Only min/max,
any/all summaries are compiled: ``sum-hood`` and ``int-hood`` keep numpy's
pairwise summation on the fused path. Where numpy's elementwise
``maximum``/``minimum`` turn out not to follow the rule above (another
CPU), no region is compiled (``numpy_rules``): the backend is then fused.

Consecutive summaries of one restriction's scope, none of whose values is
read before the last of them, run as one *group* kernel (``_group_source``):
chunk by chunk of ``GROUP_ROWS`` rows, each region's own row loop in turn,
so what the first read of the chunk's edges is still in the core's cache
for the next (distance-to's two summaries read a block's edges once, not
twice); each device's reduction is its region's own.

An ``nbr`` read only by kernels is not gathered where the driver lends its
blackboard (``received.rows``): the kernel reads the neighbour's value in
the board's column (``column[index[e]]``, the self edge the device's own),
so a summary that leaves a device early reads few of them. Regions whose
operands turn out not to be plain float columns (tuples) run the fused
numpy code for that round (a field left on the board gathered first). Kernels are compiled once per distinct
source and cached on disk (``PROTO_REF_NUMBA_CACHE``, default
``~/.cache/proto-ref/numba``), so a later process loads them.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import weakref
from pathlib import Path

import numpy as np

from ...runtime import UniformLag, nonzero_count
from . import AUTO_MIN_EDGES
from . import fused as F
from . import fused_rt as rt
from . import jit_tail as _tail

try:                       # a dependency, but a platform may lack its wheel
    import numba  # noqa: F401
    HAVE_NUMBA = True
except ImportError:        # pragma: no cover - depends on the install
    HAVE_NUMBA = False

# pointwise operations a region computes per edge: name -> (min args, max args)
_OPS = {"+": (2, None), "-": (1, None), "*": (2, None), "/": (1, None), "max": (2, None),
        "min": (2, None), "<": (2, 2), "<=": (2, 2), ">": (2, 2), ">=": (2, 2), "=": (2, 2),
        "abs": (1, 1), "not": (1, 1)}
# summaries compiled: name -> (reduction, plus)
_SUMMARIES = {"min-hood": ("min", False), "min-hood+": ("min", True),
              "max-hood": ("max", False), "max-hood+": ("max", True),
              "any-hood": ("any", False), "any-hood+": ("any", True),
              "all-hood": ("all", False), "all-hood+": ("all", True)}
_IDENT = {"min": "np.inf", "max": "-np.inf"}
# A kernel's self edges: a mask over the edges (``is_self[e]``), or where every
# row holds one self edge in row order (``HoodInfo.self_in_order``: every
# kernel hood) each row's (``sidx[i]``, compared with the edge: no edge-sized
# array read, no load in a summary's dependency chain; 16 % of distance-to's
# group kernel at 10^6 devices)
_SELFS = {False: "is_self", True: "sidx"}
_SELF_TYPES = {False: "_B", True: "_I"}


def _row_head(by_row: bool) -> list:
    """The first statements of row ``i``'s loop body: its edges (and self edge)."""
    return ["        a, b = indptr[i], indptr[i + 1]"] + (["        si = sidx[i]"] if by_row else [])


_PRELUDE = '''import numpy as np
from numba import njit, types

# every input typed read-only and C-contiguous: a writable array converts to
# it, so one compiled signature serves whatever flags the driver's arrays
# carry (a read-only shared lag array, a fresh received column)
_I = types.Array(types.int64, 1, "C", readonly=True)
_I32 = types.Array(types.int32, 1, "C", readonly=True)
_B = types.Array(types.boolean, 1, "C", readonly=True)
_F = types.Array(types.float64, 1, "C", readonly=True)
_OUT = types.Array(types.float64, 1, "C")
_WI = types.Array(types.int64, 1, "C")


# numpy's elementwise maximum/minimum (x86): the first if it is nan or wins
# strictly, else the second (of two equal zeros, the second)
@njit(inline="always")
def _max(a, b):
    return a if (a > b or a != a) else b


@njit(inline="always")
def _min(a, b):
    return a if (a < b or a != a) else b

'''


# A lean kernel's board reads (a batch of ``LEAN_EDGES`` edges or more: the
# board's column, 8 bytes a device, out of the core's caches at 10^6 devices,
# read at neighbours spread over the swarm) may hint the line of the edge
# ``GROUP_AHEAD`` on into the caches (``hints.read_hint``); a hint changes no
# value. Off (0): on the 2-core host of docs/performance.md the hinted group
# kernel of a steady 10^6 round was 10-15 % slower at every distance from 16
# to 128 (bench/group_kernel.py): the loop's scattered loads are independent,
# so the core already has them in flight, and the hints are extra work. A
# distance above 0 compiles the hints into the lean kernels only; the other
# kernels' sources are the same either way.
GROUP_AHEAD = 0
_HINT_PRELUDE = """
from proto_ref.vm.backends.hints import read_hint

_hint = read_hint()

"""


def _hinted(present) -> list:
    """The fields of pattern ``present`` whose board reads are hinted (none
    while ``GROUP_AHEAD`` is 0): the lean ones (an int32 index,
    ``_Lazy.operands``'s 8)."""
    if GROUP_AHEAD <= 0:
        return []
    return [j for j, p in enumerate(present) if p & 8 and p & 2 and not p & 4]


def _prelude(presents) -> str:
    """The kernel module's prelude (with the hint where a field is hinted)."""
    return _PRELUDE + (_HINT_PRELUDE if any(_hinted(p) for p in presents) else "")


def _hint_heads(present) -> list:
    """A kernel's first statements for its hints: each hinted index's last edge."""
    return [f"    hx{j} = x{j}.shape[0] - 1" for j in _hinted(present)]


def _hints(present, e: str) -> list:
    """The hints of edge ``e``'s loop body (12 spaces in): the board line of
    the edge ``GROUP_AHEAD`` on (the index's last edge near its end: in bounds)."""
    return [f"            _hint(c{j}, np.int64(x{j}[min({e} + {GROUP_AHEAD}, hx{j})]))"
            for j in _hinted(present)]


class _Region:
    def __init__(self, root, how, plus):
        self.root, self.how, self.plus = root, how, plus
        self.interior: list = []      # nodes in program order
        self.fields: list = []        # field leaves (values over edges)
        self.locals: list = []        # local leaves (read at the device's row)

    def kernel_source(self, present, by_row: bool = False) -> str:
        """The numba source of the region's kernel (``_kernel``) for fields whose
        validity arrays are ``present`` (a tuple of bools: a field whose every
        neighbour is present passes none, and its test is not compiled in);
        ``by_row``: the self edges given by row (``_selfs``), not by edge."""
        params, types_ = self.params(present)
        params, types_ = ["indptr", _SELFS[by_row]] + params, ["_I", _SELF_TYPES[by_row]] + types_
        two = self.folds_two()
        if two:     # the out row and the buffer numpy refolds (see _fold_two)
            params += ["out", "buf", "rows", "starts"]
            types_ += ["_OUT", "_OUT", "_WI", "_WI"]
        sig = ", ".join(types_)
        lines = [f"@njit({'types.int64' if two else '_OUT'}({sig}), error_model='numpy', "
                 "cache=True, nogil=True)",
                 f"def _kernel({', '.join(params)}):",
                 "    n = indptr.shape[0] - 1", *_hint_heads(present)]
        if two:
            lines += ["    cnt = 0", "    pos = 0"]
        else:
            lines.append("    out = np.empty(n)")
        lines += ["    for i in range(n):", *_row_head(by_row)]
        lines += self.row_lines(present, by_row)
        if two:
            lines += ["    starts[cnt] = pos", "    return cnt"]
        else:
            lines.append("    return out")
        return _prelude([present]) + "\n".join(lines) + "\n"

    def params(self, present) -> tuple:
        """(names, numba types) of the kernel's operands after ``indptr, is_self``:
        each field's arrays, the validities passed, the locals."""
        params, types_ = [], []
        for j, p in enumerate(present):
            if p & 4:   # an nbr read from a column over the edges, own values
                params += [f"c{j}", f"o{j}"]
                types_ += ["_F", "_F"]
            elif p & 2:   # an nbr read from the board: column, index, own values
                params += [f"c{j}", f"x{j}", f"o{j}"]
                types_ += ["_F", "_I32" if p & 8 else "_I", "_F"]
            elif p & 16:   # a field of one value on every edge but the self edges
                params.append(f"f{j}")
                types_.append("types.float64")
            else:
                params.append(f"f{j}")
                types_.append("_F")
        for j, p in enumerate(present):
            if p & 1:
                params.append(f"k{j}")
                types_.append("_B")
        params += [f"l{j}" for j in range(len(self.locals))]
        types_ += ["_F"] * len(self.locals)
        return params, types_

    def row_lines(self, present, by_row: bool = False) -> list:
        """The statements of one device's row ``i`` (edges ``a`` to ``b``; with
        ``by_row``, its self edge ``si``), at the indentation of a loop body
        inside the kernel."""
        if self.how in ("min", "max") and self._zero_one():
            return self._fold_until(present, "1.0" if self.how == "max" else "0.0", by_row)
        if self.folds_two():
            return self._fold_two(present, by_row)
        return self._any_all(present, by_row)

    def rows_source(self, present, name: str, by_row: bool = False) -> list:
        """A function ``name`` running the region's rows ``[i0, i1)`` into
        ``out`` (and, for ``_fold_two``, its refold buffers with the counts
        carried in ``st``): one region's part of a group kernel (``_group_source``)."""
        params, _types = self.params(present)
        two = self.folds_two()
        tail = ["out", "buf", "rows", "starts", "st"] if two else ["out"]
        lines = ["@njit(error_model='numpy', cache=True, nogil=True)",
                 f"def {name}(i0, i1, indptr, {_SELFS[by_row]}, {', '.join(params + tail)}):",
                 *_hint_heads(present)]
        if two:
            lines += ["    cnt = st[0]", "    pos = st[1]"]
        lines += ["    for i in range(i0, i1):", *_row_head(by_row)]
        lines += self.row_lines(present, by_row)
        if two:
            lines += ["    st[0] = cnt", "    st[1] = pos"]
        return lines

    def _body(self, present, e: str, tag: str, by_row: bool = False) -> tuple:
        """(statements, value, test) of the per-edge expression at edge ``e``."""
        is_self = f"({e} == si)" if by_row else f"is_self[{e}]"
        names = {}
        for j, v in enumerate(self.fields):
            at = f"{e}" if present[j] & 4 else f"x{j}[{e}]"
            if present[j] & 2 and self.plus:
                # (the self edge is left out of a (+) summary: its value is not
                # used, so the column is read there too, without the branch;
                # ``nbr_board`` made sure the index is in bounds there)
                names[id(v)] = f"c{j}[{at}]"
            elif present[j] & 16:
                # (0.0 at the self edge: a uniform lag's, ``_uniform_lag``)
                names[id(v)] = f"f{j}" if self.plus else f"(0.0 if {is_self} else f{j})"
            else:
                names[id(v)] = (f"(o{j}[i] if {is_self} else c{j}[{at}])" if present[j] & 2
                                else f"f{j}[{e}]")
        for j, v in enumerate(self.locals):
            names[id(v)] = f"l{j}[i]"
        body = []
        for k, node in enumerate(self.interior):
            args = [names[id(a)] for a in node.args]
            body.append(f"t{tag}{k} = {_tail.op_source(node.info['p'].name, args)}")
            names[id(node.out)] = f"t{tag}{k}"
        # (a lent validity may say no at the self edge, which is always present)
        tests = [(f"k{j}[{e}]" if not present[j] & 2 else f"({is_self} or k{j}[{e}])"
                  if present[j] & 4 else f"({is_self} or k{j}[x{j}[{e}]])")
                 for j in range(len(self.fields)) if present[j] & 1]
        if self.plus:
            tests.insert(0, f"not {is_self}")
        return body, names[id(self.root.args[0])], " and ".join(tests) or "True"

    def folds_two(self) -> bool:
        """Whether the kernel is ``_fold_two``'s (a min/max of floats)."""
        return self.how in ("min", "max") and not self._zero_one()

    def _zero_one(self) -> bool:
        """Whether the summarised value is a comparison (only 0.0 or 1.0)."""
        arg = self.root.args[0]
        return any(n.out is arg and n.info["p"].name in ("<", "<=", ">", ">=", "=", "not")
                   for n in self.interior)

    def _fold_until(self, present, absorbing: str, by_row: bool = False) -> list:
        """min/max of a 0/1 value: the table's fold (the identity where a
        neighbour is absent, op(ident, x) = x), left as soon as it holds the
        value no later edge can change (1.0 for max, 0.0 for min)."""
        body, value, ok = self._body(present, "e", "", by_row)
        ind = " " * 16
        return [f"        r = {_IDENT[self.how]}",
                "        for e in range(a, b):",
                *_hints(present, "e"),
                f"            if {ok}:",
                *[ind + x for x in body],
                f"{ind}r = _{self.how}(r, {value})",
                f"{ind}if r == {absorbing}:",
                f"{ind}    break",
                "        out[i] = r"]

    def _fold_two(self, present, by_row: bool = False) -> list:
        """min/max of floats: two accumulators over alternate edges (half the
        dependency chain of one). The extremum of numbers that are not zero
        or nan is one bit pattern whatever the order. A segment whose result
        is a zero (of which sign?) or a nan (which one?) has the bits of
        numpy's reduction order: its values, the identity where a neighbour
        is absent (the table's ``where``), are copied to ``buf`` from
        ``starts[k]`` for row ``rows[k]``, and the wrapper reduces them with
        numpy's ``reduceat`` (``_Lazy.call``); the kernel returns how many."""
        ident, how = _IDENT[self.how], self.how
        b0, v0, ok0 = self._body(present, "e", "a", by_row)
        b1, v1, ok1 = self._body(present, "e + 1", "b", by_row)
        bs, vs, oks = self._body(present, "e", "", by_row)
        ind, ind3 = " " * 12, " " * 16
        return ["        r0 = r1 = " + ident,
                "        e = a",
                "        while e + 1 < b:",
                *_hints(present, "e"), *_hints(present, "e + 1"),
                *[ind + x for x in b0 + b1],
                f"{ind}r0 = _{how}(r0, {v0} if {ok0} else {ident})",
                f"{ind}r1 = _{how}(r1, {v1} if {ok1} else {ident})",
                f"{ind}e += 2",
                "        if e < b:",
                *[ind + x for x in b0],
                f"{ind}r0 = _{how}(r0, {v0} if {ok0} else {ident})",
                f"        r = _{how}(r0, r1)",
                "        if r == 0.0 or r != r:",
                "            rows[cnt] = i",
                "            starts[cnt] = pos",
                "            cnt += 1",
                "            for e in range(a, b):",
                f"                v = {ident}",
                f"                if {oks}:",
                *[ind3 + "    " + x for x in bs],
                f"{ind3}    v = {vs}",
                "                buf[pos] = v",
                "                pos += 1",
                "        out[i] = r"]

    def _any_all(self, present, by_row: bool = False) -> list:
        """any/all: over the present edges, of value != 0, left at the first hit."""
        body, value, ok = self._body(present, "e", "", by_row)
        hit, miss = ("1.0", "0.0") if self.how == "any" else ("0.0", "1.0")
        test = "!=" if self.how == "any" else "=="
        ind = " " * 16
        return [f"        r = {miss}",
                "        for e in range(a, b):",
                *_hints(present, "e"),
                f"            if {ok}:",
                *[ind + x for x in body],
                f"{ind}if {value} {test} 0.0:",
                f"{ind}    r = {hit}",
                f"{ind}    break",
                "        out[i] = r"]


_RULES: list = []


def numpy_rules() -> bool:
    """Whether this numpy's elementwise ``maximum``/``minimum`` are the
    kernels' ``_max``/``_min`` (the first operand if it is a nan or wins
    strictly, else the second), bit for bit on zeros and nans of both signs,
    on the SIMD path (long contiguous rows) and the scalar one (checked once)."""
    if not _RULES:
        nan = np.float64(np.nan)
        vals = np.array([0.0, -0.0, 1.0, nan, -nan, -1.0])
        a, b = np.repeat(vals, vals.size), np.tile(vals, vals.size)
        a, b = np.tile(a, 3), np.tile(b, 3)      # long enough for any lane width
        ok = True
        for ufunc, wins in ((np.maximum, np.greater), (np.minimum, np.less)):
            want = np.where(wins(a, b) | np.isnan(a), a, b).view(np.uint64)
            ok &= bool(np.array_equal(ufunc(a, b).view(np.uint64), want))
            ok &= all(ufunc(x, y).view(np.uint64) == w
                      for x, y, w in zip(a[:vals.size ** 2], b, want))
        _RULES.append(ok)
    return _RULES[0]


_KERNELS: dict = {}

# the scripts (by their bytes' digest) a numba machine of this process has
# run kernels of: loading them again costs nothing, so ``auto`` takes the
# kernels on every batch of them (AutoMachine, engine._small_auto)
_WARM: set = set()


def script_key(script) -> str:
    from .. import isa

    return hashlib.sha1(isa.to_bytes(script)).hexdigest()


def warm_script(script) -> bool:
    """Whether this process has run ``script``'s numba kernels."""
    return bool(_WARM) and script_key(script) in _WARM


def _cache_dir() -> Path:
    d = os.environ.get("PROTO_REF_NUMBA_CACHE")
    return Path(d) if d else Path.home() / ".cache" / "proto-ref" / "numba"


def load_kernel(source: str):
    """The compiled kernel of ``source`` (a module file in the cache
    directory, so numba's own cache keeps the machine code between runs)."""
    hit = _KERNELS.get(source)
    if hit is not None:
        return hit
    digest = hashlib.sha1(source.encode("utf-8")).hexdigest()[:20]
    d = _cache_dir()
    try:
        d.mkdir(parents=True, exist_ok=True)
        path = d / f"k{digest}.py"
        if not path.exists() or path.read_text(encoding="utf-8") != source:
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(source, encoding="utf-8")
            os.replace(tmp, path)
        name = f"proto_ref_kernel_{digest}"
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod        # numba's cache finds the module by name
        spec.loader.exec_module(mod)
        fn = mod._kernel
    except OSError:                     # no writable cache: compile in memory
        ns: dict = {}
        exec(compile(source.replace("cache=True", "cache=False"), "<numba kernel>",  # noqa: S102
                     "exec"), ns)
        fn = ns["_kernel"]
    _KERNELS[source] = fn
    return fn


def warm(fn, present: tuple, n_locals: int, two: bool = False, by_row: bool = False) -> None:
    """Call ``fn`` once on tiny arrays: its one signature is compiled (or
    loaded from the cache) when its module loads; this proves it runs
    (``two``: a ``_fold_two`` kernel, with its output and refold buffers)."""
    indptr = np.zeros(2, dtype=np.int64)
    indptr[1] = 1
    fields = []
    for p in present:
        fields += _tiny_field(p)
    fn(indptr, _tiny_selfs(by_row), *fields,
       *[np.ones(1, dtype=bool) for p in present if p & 1], *[np.zeros(1)] * n_locals,
       *((np.empty(1), np.empty(1), np.empty(1, dtype=np.int64), np.empty(2, dtype=np.int64))
         if two else ()))


class _JitEmitter(F._Emitter):
    """The fused emitter, with each compilable summary region as one kernel call."""

    # (its regions and tails emit nodes of their own: every line where it stands)
    defer_rows = False

    def prepare(self) -> None:
        producer = {id(n.out): n for n in self.nodes if n.out is not None}
        self.regions: dict = {}           # id(summary node) -> _Region
        self.absorbed: set = set()        # ids of nodes computed inside a region
        self.kernels: list = []
        for node in self.nodes if numpy_rules() else ():
            if node.op != "summary" or len(node.args) != 1:
                continue
            how = _SUMMARIES.get(node.info["p"].name)
            if how is None or node.args[0].kind != F._FIELD:
                continue
            region = _Region(node, *how)
            self._grow(region, node.args[0], producer)
            region.interior.sort(key=self.nodes.index)
            self.regions[id(node)] = region
            self.absorbed.update(id(n) for n in region.interior)
        self.groups = self._group(self.regions)
        # an nbr read only by kernels is not gathered: they read the board
        inside = self.absorbed | set(self.regions)
        self.board_nbrs = {id(n) for n in self.nodes if n.op == "nbr" and (users := [
            u for u in self.nodes if any(a is n.out for a in u.args)]) and all(
                id(u) in inside for u in users)}
        # so is an nbr-lag's: a uniform one is then never made (``hood_lag``)
        self.kernel_lags = {id(n) for n in self.nodes if n.op == "measure"
                            and n.info["p"].name == "nbr-lag" and (users := [
                                u for u in self.nodes if any(a is n.out for a in u.args)])
                            and all(id(u) in inside for u in users)}
        self._plan_tails()

    def _plan_tails(self) -> None:
        """The pointwise tails (``jit_tail``): id(node each runs before) ->
        its tails; the ids of the nodes they run (and of the literals only
        their numpy code makes), not emitted where they stand."""
        self.tails: dict = {}
        self.tail_skip: set = set()
        for t in _tail.Planner(self.nodes, self._script.constants, self._literal_index,
                               numpy_rules()).plan():
            self.tails.setdefault(id(t.at), []).append(t)
            self.tail_skip.update(id(n) for n in t.members + t.lits)

    def _grow(self, region, v, producer):
        node = producer.get(id(v))
        if (v.kind == F._FIELD and node is not None and node.op == "prim"
                and node.info["p"].name in _OPS and v.uses == 1
                and _OPS[node.info["p"].name][0] <= len(node.args)
                and (_OPS[node.info["p"].name][1] is None
                     or len(node.args) <= _OPS[node.info["p"].name][1])
                and id(node) not in self.absorbed):
            if node not in region.interior:
                region.interior.append(node)
            for a in node.args:
                self._grow(region, a, producer)
            return
        leaves = region.fields if v.kind == F._FIELD else region.locals
        if not any(x is v for x in leaves):
            leaves.append(v)

    def _group(self, regions: dict) -> dict:
        """id(summary node) -> its group (a list of regions), for the regions
        that run as one kernel (``_group_source``): consecutive summaries of
        one restriction's scope, none of whose value is read before the
        last of them (the group runs there: each one's operands are made by
        then and none depends on another's value)."""
        at = {id(n): k for k, n in enumerate(self.nodes)}
        ordered = sorted(regions.values(), key=lambda r: at[id(r.root)])
        groups, cur = [], []
        for region in ordered:
            if cur and self._joins(cur, region, at):
                cur.append(region)
                continue
            if len(cur) > 1:
                groups.append(cur)
            cur = [region]
        if len(cur) > 1:
            groups.append(cur)
        return {id(r.root): g for g in groups for r in g}

    def _joins(self, group: list, region, at: dict) -> bool:
        last = at[id(region.root)]
        between = self.nodes[at[id(group[0].root)] + 1:last + 1]
        if any(n.op in ("restrict", "unrestrict") for n in between):
            return False
        for r in group:
            value = r.root.out
            for n in self.nodes[at[id(r.root)] + 1:last + 1]:
                if any(a is value for a in n.args):
                    return False
        return True

    def node(self, node) -> None:
        for t in self.tails.get(id(node), ()):
            self._tail_call(t)     # (before the node that reads its values, wherever it runs)
        if id(node) in self.tail_skip:
            return
        if id(node) in self.absorbed:
            return
        if id(node) in self.board_nbrs:
            return self._board_nbr(node)
        group = self.groups.get(id(node))
        if group is not None:
            if node is group[-1].root:
                self._group_call(group)
            return
        region = self.regions.get(id(node))
        if region is None:
            return super().node(node)
        k = self.const(_Lazy(region), "k")
        board = {id(v) for v in region.fields if id(v.node) in self.board_nbrs}
        if self.compile_now:
            k_obj = self.globals[k]
            on_board = tuple(2 if id(v) in board else 0 for v in region.fields)
            # (and a table group's columns over the edges, every neighbour present)
            on_edges = tuple(6 if id(v) in board else 0 for v in region.fields)
            for present in {(False,) * len(region.fields), (True,) * len(region.fields),
                            on_board, on_edges}:
                k_obj.variant(present)
        fields = ", ".join(v.name for v in region.fields)
        locs = ", ".join(v.name for v in region.locals)
        self.line(f"if rt_jit_ready(M, ({fields}{',' if fields else ''}), "
                  f"({locs}{',' if locs else ''})):")
        valids = ", ".join(f"{v.name}_k" for v in region.fields)
        self.line(f"    {node.out.name} = {k}.call(M, ({fields}{',' if fields else ''}), "
                  f"({valids}{',' if valids else ''}), ({locs}{',' if locs else ''}))")
        self.line("else:")
        # the fused numpy code of the region, for a round whose operands are not plain
        saved = {id(v): (v.lifted, v.ulifted) for v in region.locals}
        saved_indent = self.indent
        self.indent += "    "
        for v in region.fields:
            if id(v) in board:
                o, nb = v.name, v.node
                self.line(f"{o}, {o}_k = rt_gathered(M, inp, {nb.info['slot']}, "
                          f"{nb.args[0].name}, {o}, {o}_k)")
            elif id(v.node) in self.kernel_lags:
                self.line(f"{v.name} = rt_lag_made({v.name})")
        for n in region.interior:
            super().node(n)
        super().node(node)
        self.indent = saved_indent
        for v in region.locals:
            v.lifted, v.ulifted = saved[id(v)]


    def _patterns(self, region) -> list:
        """The patterns a numba machine compiles at load for ``region``: a first
        round's, a round where every neighbour is present, the board's."""
        board = {id(v) for v in region.fields if id(v.node) in self.board_nbrs}
        return [(False,) * len(region.fields), (True,) * len(region.fields),
                tuple(2 if id(v) in board else 0 for v in region.fields),
                # (and a table group's columns over the edges, every neighbour present)
                tuple(6 if id(v) in board else 0 for v in region.fields)]

    def _group_call(self, group) -> None:
        """The group's kernel where its operands are plain, else each region's
        fused numpy code in turn (``node``'s, region by region)."""
        k = self.const(_LazyGroup(group), "g")
        if self.compile_now:
            for presents in set(zip(*[self._patterns(r) for r in group])):
                self.globals[k].variant(presents)
        fields = [v for r in group for v in r.fields]
        locs = [v for r in group for v in r.locals]

        def names(vs, suffix=""):
            return "".join(f"{v.name}{suffix}, " for v in vs)
        outs = "".join(f"{r.root.out.name}, " for r in group)
        # (a recurring batch's round: its kept plan's one frame, ``_compile_fast``)
        flat = "".join(names(r.fields) + names(r.fields, "_k") + names(r.locals) for r in group)
        self.line(f"_r{k} = {k}.fast(M, {flat})")
        self.line(f"if _r{k} is not None:")
        self.line(f"    {outs}= _r{k}")
        self.line(f"elif rt_jit_ready(M, ({names(fields)}), ({names(locs)})):")
        ops = ", ".join(f"(({names(r.fields)}), ({names(r.fields, '_k')}), ({names(r.locals)}))"
                        for r in group)
        self.line(f"    {outs}= {k}.call(M, {ops})")
        self.line("else:")
        saved = {id(v): (v.lifted, v.ulifted) for v in locs}
        saved_indent = self.indent
        self.indent += "    "
        for region in group:
            for v in region.fields:
                if id(v.node) in self.board_nbrs:
                    o, nb = v.name, v.node
                    self.line(f"{o}, {o}_k = rt_gathered(M, inp, {nb.info['slot']}, "
                              f"{nb.args[0].name}, {o}, {o}_k)")
                elif id(v.node) in self.kernel_lags:
                    self.line(f"{v.name} = rt_lag_made({v.name})")
            for n in region.interior:
                F._Emitter.node(self, n)
            F._Emitter.node(self, region.root)
        self.indent = saved_indent
        for v in locs:
            v.lifted, v.ulifted = saved[id(v)]

    def _tail_call(self, tail) -> None:
        """A tail's kernel where its operands are what it takes and it writes
        no nan, else its nodes' fused numpy code, unchanged."""
        lazy = _tail.LazyTail(_tail.kernel_source(tail, _PRELUDE), len(tail.kernel_leaves),
                              len(tail.outs), tail.spec)
        k = self.const(lazy, "t")
        if self.compile_now:
            lazy.kernel()
        entry = self.const(lazy.entry, "tc")
        o = f"_o{k}"
        vals = "".join(f", {v.name}" for v in tail.inputs)
        self.line(f"{o} = {entry}(M{vals})")
        self.line(f"if {o} is None:")
        self.indent += "    "
        for n in tail.lits + tail.members:
            F._Emitter.node(self, n)
        self.indent = self.indent[:-4]
        self.line("else:")
        for v, expr in tail.results:
            self.line(f"    {v.name} = {expr.replace('{o}', o)}")

    def n_measure(self, node) -> None:
        o = node.out.name
        if id(node) in self.kernel_lags:
            impl = self.const(node.info["p"].impl, "f")
            self.line(f"{o} = rt_lag(M, hood, {impl})")
            self.line(f"{o}_k = rt.presence(M, inp, {node.info['slot']})")
            return None
        if node.info["p"].name != "nbr-range":
            return super().n_measure(node)
        self.line(f"{o} = rt_range(M, hood)")
        self.line(f"{o}_k = rt.presence(M, inp, {node.info['slot']})")

    def _board_nbr(self, node) -> None:
        o, slot, v = node.out.name, node.info["slot"], node.args[0].name
        first = node.info.get("again")
        tail = (f", {first.info['slot']}, {first.out.name}, {first.out.name}_k"
                if first is not None else "")
        self.line("if M.use_jit:")
        self.line(f"    {o}, {o}_k = rt_nbr_board(M, inp, {slot}, {v}{tail})")
        self.line("else:")
        self.indent += "    "
        super().node(node)
        self.indent = self.indent[:-4]


class _Lazy:
    """A region's kernels, one per pattern of absent validity arrays, each
    compiled on first use (``auto``) or at load (``numba``, the patterns of
    a first round and of a round where every neighbour is present)."""

    def __init__(self, region):
        self.region = region
        self.n_fields, self.n_locals = len(region.fields), len(region.locals)
        self.two = region.folds_two()
        self.ufunc = np.maximum if region.how == "max" else np.minimum
        self._scratch = (np.empty(0), np.empty(0, dtype=np.int64), np.empty(1, dtype=np.int64))
        self.counts = np.zeros(2, dtype=np.int64)   # a group kernel's refold count and end
        self.kernels: dict = {}

    def variant(self, present: tuple, by_row: bool = True):
        key = (present, by_row)
        fn = self.kernels.get(key)
        if fn is None:
            fn = self.kernels[key] = load_kernel(self.region.kernel_source(present, by_row))
            warm(fn, present, self.n_locals, self.two, by_row)
        return fn

    def call(self, m, fields, valids, locals_):
        """The kernel for these operands: per field, its validity passed or
        not (1), and whether it is an nbr read from the board (2, ``_Board``)
        or from a column over the edges (2 | 4, a ``_Board`` without index)."""
        info = m.hood_info
        by_row, selfs = _selfs(info)
        indptr, n, e = info.indptr_i64, m.n, m.n_edges
        alone = _self_only(m, [fields])
        if alone is not None:     # (a first round's: the self edges' hood)
            indptr, selfs, (fields,) = alone
            valids, e = _valids_at_self(valids, info.self_idx), n
            present, args, ks = self.operands(fields, valids)
        else:
            present, args, ks = (self.operands(fields, valids, m) if _lean(m, (fields,))
                                 else self.operands(fields, valids))
        fn = self.variant(present, by_row)
        if not self.two:
            return fn(indptr, selfs, *args, *ks, *locals_)
        buf, rows, starts = self.scratch(n, e)
        out = np.empty(n)
        cnt = fn(indptr, selfs, *args, *ks, *locals_, out, buf, rows, starts)
        if alone is not None:
            self.refold_alone(out, cnt, buf, rows, starts, info)
        else:
            self.refold(out, cnt, buf, rows, starts)
        return out

    def scratch(self, n: int, e: int) -> tuple:
        """The refold buffers ``(buf, rows, starts)`` for ``n`` rows, ``e`` edges
        (kept between calls: read back within the call; a large batch's fresh
        edge-sized buffer would be a mapping made and unmade a round)."""
        buf, rows, starts = self._scratch
        if buf.shape[0] < e or rows.shape[0] < n:
            buf, rows = np.empty(max(e, buf.shape[0])), np.empty(max(n, rows.shape[0]),
                                                                 dtype=np.int64)
            starts = np.empty(rows.shape[0] + 1, dtype=np.int64)
            self._scratch = (buf, rows, starts)
        return buf, rows, starts

    def refold(self, out, cnt: int, buf, rows, starts) -> None:
        if cnt:
            # the rows whose extremum is a zero or a nan: numpy's own reduction
            # of the table's values (every copied segment is non-empty)
            out[rows[:cnt]] = self.ufunc.reduceat(buf[:starts[cnt]], starts[:cnt])

    def refold_alone(self, out, cnt: int, buf, rows, starts, info) -> None:
        """``refold`` after a kernel over the self edges alone (``_self_only``):
        each row's values as the batch's kernel copies them, the identity at
        every edge but the self edge, whose value is its one copied value
        (numpy's reduction of a row of them has bits of its own: a nan's
        sign)."""
        if not cnt:
            return
        r = rows[:cnt]
        ip = np.asarray(info.indptr, dtype=np.int64)
        lo = ip[r]
        lens = ip[r + 1] - lo
        at = np.zeros(cnt, dtype=np.int64)
        np.cumsum(lens[:-1], out=at[1:])
        vals = np.full(int(lens.sum()), -np.inf if self.region.how == "max" else np.inf)
        vals[at + (info.self_idx[r] - lo)] = buf[starts[:cnt]]
        out[r] = self.ufunc.reduceat(vals, at)

    def operands(self, fields, valids, m=None) -> tuple:
        """(present pattern, field arrays, validity arrays) of the kernel's call;
        with the machine ``m`` (a call ``_lean`` says may), every board index
        as its int32 copy (8) and a uniform lag as its one value (16): the
        same values, less of the batch's edges read from memory."""
        present, args, ks = [], [], []
        lean = m is not None
        for f, k in zip(fields, valids):
            if type(f) is _Board:
                if f.index is None:
                    present.append(6 | (f.valid is not None))
                    args += [f.column, f.own]
                else:
                    index = _index32(m, f.index, f.column.shape[0]) if lean else None
                    present.append(2 | (f.valid is not None) | (8 if index is not None else 0))
                    args += [f.column, f.index if index is None else index, f.own]
                if f.valid is not None:
                    ks.append(f.valid)
            else:
                # (a lag not made, ``hood_lag``: its one value, whatever the size)
                u = f.age if type(f) is UniformLag else _uniform_lag(m, f) if lean else None
                if u is not None:
                    present.append(16 | (k is not None))
                    args.append(u)
                else:
                    present.append(int(k is not None))
                    args.append(f)
                if k is not None:
                    ks.append(np.ascontiguousarray(k, dtype=bool))
        return tuple(present), args, ks


class _Board:
    """``(nbr value)`` not gathered: the neighbours' values stay in the board's
    column (edge e reads ``column[index[e]]``, or ``column[e]`` where the
    column is over the edges, index None; the self edge the device's own
    ``own``), for a kernel to read where it needs them."""

    __slots__ = ("column", "valid", "index", "own", "absent")

    def __init__(self, column, valid, index, own, absent=False):
        self.column, self.valid, self.index, self.own = column, valid, index, own
        self.absent = absent    # (a slot nobody posted: no row valid, ``nbr_board``)


def _self_only(m, field_lists):
    """``(indptr, sidx, fields of each region)`` of a kernel call all of whose
    regions read a board nobody posted (``_Board.absent``, a first round's):
    every edge but the self edge then fails that field's test, so each
    region's summary is its fold of the self edge alone, which a hood of
    the self edges only (one edge a row, the operands taken there) gives
    without a pass over the batch's edges. None otherwise, or where the
    self edges are not one a row in row order."""
    if not _every_list_absent(field_lists):
        return None
    by_row, sidx = _selfs(m.hood_info)
    n = m.n
    if not by_row or sidx.shape[0] != n or n == 0 or any(
            type(f) is _Board and f.index is not None and not f.column.shape[0]
            for fields in field_lists for f in fields):
        return None
    kept = m.__dict__.get("_self_hood")
    if kept is None or kept[0].shape[0] != n + 1:
        ids = np.arange(n + 1, dtype=np.int64)
        kept = m._self_hood = (ids, ids[:n], np.zeros(n, dtype=np.int64))
    indptr, selfs, zeros = kept
    return indptr, selfs, [[_at_self(f, sidx, zeros) for f in fields] for fields in field_lists]


def _every_list_absent(field_lists) -> bool:
    """Whether every list of fields holds a board nobody posted (loops: a
    steady round's first field list answers at its first board)."""
    if not field_lists:
        return False
    for fields in field_lists:
        for f in fields:
            if type(f) is _Board and f.absent:
                break
        else:
            return False
    return True


def _at_self(f, sidx, zeros):
    """A field as the self-edge hood reads it (``_self_only``): a board at
    the row's own value (an index in bounds, read only where the value is
    not used), a lag of one value as it is, a column over the edges taken
    at the self edges."""
    if type(f) is _Board:
        if f.index is None:
            return _Board(f.column[sidx], None if f.valid is None else f.valid[sidx], None,
                          f.own)
        return _Board(f.column, f.valid, zeros, f.own)
    if type(f) is UniformLag:
        return f
    return f[sidx]


def _valids_at_self(valids, sidx):
    return [None if k is None else np.asarray(k, dtype=bool)[sidx] for k in valids]


# Batches (or blocks) of this many edges or more read a recurring board
# index as int32 and a uniform lag as one value (``_Lazy.operands``): at
# 10^5-10^6 devices (blocks of about 2^18 edges) a round's edges are read
# from memory, not the caches, so every byte an edge carries counts.
# Smaller batches (10^4 devices, 1.6e5 edges: in the caches) keep the
# patterns a machine loads first; the lean ones are loaded when first used
# (about 14 ms from numba's disk cache), not compiled at load, so a test
# or a small run never compiles them.
LEAN_EDGES = 3 << 16


def _index32(m, index, size: int):
    """An int32 copy of a board index seen in an earlier round (a kept
    topology's: the same array every round), made when seen again and kept
    while the index is; None for one not seen before this round (a group's
    index, new every step: a copy would be one more pass) or whose ids do
    not fit."""
    memo = m.__dict__.setdefault("_index32", {})
    now = m.fused_rounds
    hit = memo.get(id(index))
    if hit is not None:
        ref, copy, seen = hit
        if ref() is index:
            if copy is None and seen < now and size < (1 << 31):
                copy = index.astype(np.int32)
                memo[id(index)] = (ref, copy, seen)
            return copy
    if len(memo) >= 256:
        memo.clear()
    try:
        memo[id(index)] = (weakref.ref(index), None, now)
    except TypeError:    # (an array type without weak references: not kept)
        pass
    return None


def _lean(m, operands) -> bool:
    """Whether a kernel call on ``m``'s batch takes lean operands
    (``_Lazy.operands``): a batch of ``LEAN_EDGES`` edges or more reading the
    board, whose every board index has its int32 copy (all or none: the
    patterns loaded at load are the board's and the lean one)."""
    if m.n_edges < LEAN_EDGES:
        return False
    ok = boards = False
    for fields in operands:
        for f in fields:
            if type(f) is _Board and f.index is not None:
                got = _index32(m, f.index, f.column.shape[0]) is not None
                ok, boards = (got if not boards else ok and got), True
    return ok


def _uniform_lag(m, f):
    """The one lag of every edge but the self edges (whose lag is 0.0) where
    ``f`` is the batch's lag (its ``UniformLag`` or the array it made) and
    the driver says it is uniform (``hood.lag_uniform``: the ``UniformLag``
    and its value); None otherwise (or where a policy replaced the lags)."""
    hood = m.hood
    u = getattr(hood, "lag_uniform", None)
    if u is None or u[0] is None:
        return None
    lazy = u[0]
    raw = hood._lag
    if (f is not lazy and f is not lazy.made) or (raw is not lazy and raw is not lazy.made):
        return None
    return u[1]


def hood_lag(m, hood, impl):
    """``(nbr-lag)`` for kernels only (``_JitEmitter.kernel_lags``): a uniform
    lag not made yet, ``UniformLag``, where the kernels will run on a batch
    of ``LEAN_EDGES`` edges or more (its one value is what they read: the
    array is never made); otherwise ``impl(hood)``, the array."""
    if m.n_edges < LEAN_EDGES:     # (a small batch: the array, as numpy code reads it)
        if impl is _table_lag():
            # (the table's ``np.asarray(hood.lag, dtype=float64)`` is the lags
            # themselves where they are a float64 array: handed on here)
            lag = hood.lag
            if type(lag) is np.ndarray and lag.dtype is rt._F64:
                return lag
        return impl(hood)
    lazy = getattr(hood, "lag_lazy", None)
    if lazy is not None and m.use_jit and _uniform_lag(m, lazy) is not None:
        return lazy
    return impl(hood)


def lag_made(f):
    """A ``hood_lag`` field as numpy code reads it: the array (made now)."""
    return f() if type(f) is UniformLag else f


# Rows a group kernel runs each of its regions over in turn: the edges of
# this many devices (about 8,000 at 15 neighbours, their indices, measures
# and the board's lines they read) stay in the core's cache from one
# region's loop to the next (a block of 2^18 edges does not).
GROUP_ROWS = 512


def _group_source(regions, presents, by_row: bool = False) -> str:
    """One kernel for several summaries over one hood (``_JitEmitter``'s
    groups): chunk by chunk of ``GROUP_ROWS`` rows, each region's row loop
    (its own kernel's, the same statements) in program order, so the edges
    one reads are in the cache for the next; the same values per device as
    the regions' own kernels (each device's reduction is its region's,
    whatever else runs between). Operands region after region, each
    region's as its kernel's followed by its output (and refold buffers
    with the counts, ``st``); the counts are written back, not returned."""
    sx = _SELFS[by_row]
    lines, params, types_, calls = [], ["indptr", sx], ["_I", _SELF_TYPES[by_row]], []
    for r, (region, present) in enumerate(zip(regions, presents)):
        lines += region.rows_source(present, f"_rows{r}", by_row)
        lines.append("")
        own, own_types = region.params(present)
        tail = ["out", "buf", "rows", "starts", "st"] if region.folds_two() else ["out"]
        names = [f"g{r}_{x}" for x in own + tail]
        params += names
        types_ += own_types + (["_OUT", "_OUT", "_WI", "_WI", "_WI"] if region.folds_two()
                               else ["_OUT"])
        calls.append(f"        _rows{r}(i0, i1, indptr, {sx}, {', '.join(names)})")
    lines += [f"@njit(types.int64({', '.join(types_)}), error_model='numpy', cache=True, "
              "nogil=True)",
              f"def _kernel({', '.join(params)}):",
              "    n = indptr.shape[0] - 1",
              "    i0 = 0",
              "    while i0 < n:",
              f"        i1 = min(i0 + {GROUP_ROWS}, n)",
              *calls,
              "        i0 = i1",
              "    return 0"]
    return _prelude(presents) + "\n".join(lines) + "\n"


def _tiny_selfs(by_row: bool):
    """The self edges of one row of one edge (``_SELFS``)."""
    return np.zeros(1, dtype=np.int64) if by_row else np.ones(1, dtype=bool)


def _selfs(info) -> tuple:
    """``(by_row, array)``: the self edges a kernel of the hood ``info`` takes
    (``_SELFS``): each row's where it holds one in row order, else the mask."""
    hit = info.__dict__.get("_jit_selfs")
    if hit is None:
        si = getattr(info, "self_idx", None)
        by_row = bool(getattr(info, "self_in_order", False) and _plain_col(si, info.n, np.int64))
        hit = info._jit_selfs = (by_row, si if by_row else info.is_self_b)
    return hit


def _tiny_field(p) -> list:
    """A field's operands (pattern ``p``) over one edge."""
    if p & 4:
        return [np.zeros(1), np.zeros(1)]
    if p & 2:
        return [np.zeros(1), np.zeros(1, dtype=np.int32 if p & 8 else np.int64), np.zeros(1)]
    if p & 16:
        return [0.0]
    return [np.zeros(1)]


def _tiny(present, n_locals: int, two: bool) -> list:
    """One region's operands of a group kernel over one row of one edge."""
    args = []
    for p in present:
        args += _tiny_field(p)
    args += [np.ones(1, dtype=bool) for p in present if p & 1]
    args += [np.zeros(1)] * n_locals + [np.empty(1)]
    if two:
        args += [np.empty(1), np.empty(1, dtype=np.int64), np.empty(2, dtype=np.int64),
                 np.zeros(2, dtype=np.int64)]
    return args


class _LazyGroup:
    """A group's kernels (``_group_source``), one per combination of its
    regions' patterns (``_Lazy.call``'s), compiled as a region's are."""

    def __init__(self, regions):
        self.regions = regions
        self.parts = [_Lazy(r) for r in regions]   # (their operands and refold buffers)
        self.kernels: dict = {}
        # the round's first try (``_fast_source``): None until a plan recurs
        self.fast = _no_fast
        self._replays = 0

    def variant(self, presents: tuple, by_row: bool = True):
        key = (presents, by_row)
        fn = self.kernels.get(key)
        if fn is None:
            fn = load_kernel(_group_source(self.regions, presents, by_row))
            indptr = np.array([0, 1], dtype=np.int64)
            fn(indptr, _tiny_selfs(by_row),
               *[a for lz, p in zip(self.parts, presents) for a in _tiny(p, lz.n_locals, lz.two)])
            self.kernels[key] = fn
        return fn

    # (hood info, rows, edges, [per region (field keys, locals, output's
    # place, its counts and refold buffers)], kernel, operand template,
    # [(place of a board's own values, its field's index)]) of the last call
    # whose operands a later one may take again (``_planned``): a recurring
    # batch's (the same lent boards, ranges and lags every round)
    _plan = None
    PLAN = True

    # replays of one plan after which its fast path is compiled (``_fast_source``:
    # an exec of ~40 lines, ~100 us, worth ~10 us a round only to a batch that recurs)
    FAST_AFTER = 4

    def call(self, m, *operands):
        """Every region's value, given each one's ``(fields, valids, locals)``."""
        self.fast = _no_fast     # (whatever happens here, the kept fast path is not the plan's)
        got = self._replay(m, operands) if self._plan is not None else None
        if got is not None:
            self._replays += 1
            if self._replays >= self.FAST_AFTER:
                self.fast = self._fast_of(self._plan)
            return got
        self._replays = 0
        n, e = m.n, m.n_edges
        presents, args, outs, counts = [], [], [], []
        info = m.hood_info
        by_row, selfs = _selfs(info)
        indptr = info.indptr_i64
        field_lists = [o[0] for o in operands]
        alone = _self_only(m, field_lists)
        if alone is not None:     # (a first round's: the self edges' hood)
            indptr, selfs, fields_at = alone
            e, sidx = n, info.self_idx
            operands = [(f, _valids_at_self(k, sidx), loc)
                        for f, (_f, k, loc) in zip(fields_at, operands)]
            lean = None
        else:
            lean = m if _lean(m, field_lists) else None
        for lz, (fields, valids, locals_) in zip(self.parts, operands):
            present, fargs, ks = lz.operands(fields, valids, lean)
            presents.append(present)
            out = np.empty(n)
            args += fargs
            if ks:
                args += ks
            args += locals_
            args.append(out)
            st = None
            if lz.two:
                # (the counts' pair, read back within this call: one per region, kept)
                st = lz.counts
                st.fill(0)
                args += lz.scratch(n, e)
                args.append(st)
            outs.append(out)
            counts.append(st)
        fn = self.variant(tuple(presents), by_row)
        fn(indptr, selfs, *args)
        for lz, out, st in zip(self.parts, outs, counts):
            if st is not None:
                buf, rows, starts = lz._scratch
                cnt = int(st[0])
                starts[cnt] = st[1]
                if alone is not None:
                    lz.refold_alone(out, cnt, buf, rows, starts, info)
                else:
                    lz.refold(out, cnt, buf, rows, starts)
        # (a batch of LEAN_EDGES edges or more is not planned: its operands
        # turn lean once its board's index has been seen, ``_lean``)
        self._plan = (self._planned(m, operands, fn, indptr, selfs, args)
                      if alone is None and lean is None and self.PLAN and e < LEAN_EDGES
                      else None)
        self._fast_kept = None    # (the last plan's fast path let go, with the arrays it holds)
        return tuple(outs)

    def _planned(self, m, operands, fn, indptr, selfs, args):
        """The plan a later call with the same lent boards (column, index,
        validity), the same edge fields (by identity: a kept range, a kept
        lag) and none of their validities may replay (``_replay``): this
        call's operands (``_Lazy.operands``' unlean ones, in its order), the
        places of what is new every round (a board's own values, the
        locals, the outputs) to be filled in; None where a field is another
        kind or an edge field's validity is passed (made every round)."""
        regions, places, pos = [], [], 0
        for lz, (fields, valids, locals_) in zip(self.parts, operands):
            keys = []
            for j, (f, k) in enumerate(zip(fields, valids)):
                if type(f) is _Board:
                    if f.absent:
                        return None
                    keys.append((_Board, f.column, f.index, f.valid))
                    pos += 2 if f.index is None else 3
                    places.append(pos - 1)   # (own: a board's last operand)
                elif k is None and (type(f) is UniformLag or type(f) is np.ndarray):
                    keys.append(f)
                    pos += 1
                else:
                    return None
            pos += sum(1 for f in fields if type(f) is _Board and f.valid is not None)
            at_locals = pos
            pos += len(locals_)
            out_at = pos
            pos += 1
            scratch = lz._scratch if lz.two else None
            if lz.two:
                pos += 4
            regions.append((tuple(keys), len(locals_), at_locals, out_at, scratch))
        if pos != len(args):
            return None   # (not the layout read here: never replayed)
        return (m.hood_info, m.n, m.n_edges, regions, fn, indptr, selfs, list(args), places)

    def _fast_of(self, plan):
        """The plan's fast path (``_fast_source``), compiled once per plan."""
        kept = self.__dict__.get("_fast_kept")
        if kept is not None and kept[0] is plan:
            return kept[1]
        fast = _compile_fast(self, plan)
        self._fast_kept = (plan, fast)
        return fast

    def _replay(self, m, operands):
        """``call``'s values by its plan (``_planned``), or None where this
        call's operands are not the plan's: another hood or size, another
        board, field or validity, another count of locals."""
        plan = self._plan
        info, n, e, regions, fn, indptr, selfs, template, places = plan
        if info is not m.hood_info or n != m.n or e != m.n_edges or len(operands) != len(regions):
            return None
        args = template.copy()
        owns = []
        for (fields, valids, locals_), (keys, n_loc, at_locals, out_at, scratch), lz in zip(
                operands, regions, self.parts):
            if len(fields) != len(keys) or len(locals_) != n_loc:
                return None
            for f, k, key in zip(fields, valids, keys):
                if type(key) is tuple:
                    if (type(f) is not _Board or f.column is not key[1] or f.index is not key[2]
                            or f.valid is not key[3] or f.absent):
                        return None
                    owns.append(f.own)
                elif f is not key or k is not None:
                    return None
            if scratch is not None and lz._scratch is not scratch:
                return None
            args[at_locals:at_locals + n_loc] = locals_
        for at, own in zip(places, owns):
            args[at] = own
        outs = []
        for (_k, _n, _a, out_at, scratch), lz in zip(regions, self.parts):
            out = args[out_at] = np.empty(n)
            outs.append(out)
            if scratch is not None:
                lz.counts.fill(0)
        fn(indptr, selfs, *args)
        for (_k, _n, _a, _o, scratch), lz, out in zip(regions, self.parts, outs):
            if scratch is not None:
                st = lz.counts
                buf, rows, starts = scratch
                cnt = int(st[0])
                starts[cnt] = st[1]
                lz.refold(out, cnt, buf, rows, starts)
        return tuple(outs)


def _no_fast(*_operands):
    """A group's fast path before its plan recurs: the round's general path."""
    return None


def _compile_fast(group, plan):
    """``fast(M, *flat operands)``: ``_replay`` of ``plan`` as one generated
    frame, or None where the round's operands are not the plan's (then the
    emitted ``rt_jit_ready`` and ``call``, the general path, run). The
    operands arrive flat (each region's fields, validities, locals: no
    tuples built a round); each lent board is checked by identity of its
    column, index and validity, each kept edge field (a range, a lag) by
    its own identity with no validity passed, each local as
    ``_jit_ready`` checks it; the kernel is called with the plan's
    operands written into the call itself (no template copied, no list
    filled), and a refold runs only where the kernel copied a row. A
    round that passes these checks is one ``_replay`` takes, so the values
    are its values."""
    info, n, e, regions, fn, indptr, selfs, template, places = plan
    # (each operand checked below is of the kernel's types, as the planned
    # call's were when the dispatcher took them: its entry point is called;
    # a board's own values are a float64 C column of the batch's rows, as
    # ``nbr_board``, which makes every board, checked them)
    ns = {"B": _Board, "nd": np.ndarray, "F64": rt._F64, "S": (n,), "INFO": info, "N": n,
          "E": e, "FN": _tail.entry_point(fn), "INDPTR": indptr, "SELFS": selfs,
          "empty": np.empty}
    params, tests, at = [], [], {}
    owns = iter(places)
    for r, ((keys, n_loc, at_locals, out_at, scratch), region) in enumerate(
            zip(regions, group.regions)):
        if len(keys) != len(region.fields) or n_loc != len(region.locals):
            return _no_fast     # (not the emitted layout: never taken)
        fs = [f"f{r}_{j}" for j in range(len(keys))]
        ks = [f"k{r}_{j}" for j in range(len(keys))]
        ls = [f"l{r}_{j}" for j in range(n_loc)]
        params += fs + ks + ls
        for j, (f, k, key) in enumerate(zip(fs, ks, keys)):
            if type(key) is tuple:
                c, x, v = f"C{r}_{j}", f"X{r}_{j}", f"V{r}_{j}"
                ns[c], ns[x], ns[v] = key[1], key[2], key[3]
                tests.append(f"type({f}) is not B or {f}.column is not {c} or {f}.index is not "
                             f"{x} or {f}.valid is not {v} or {f}.absent")
                at[next(owns)] = f"{f}.own"
            else:
                ns[f"K{r}_{j}"] = key
                tests.append(f"{f} is not K{r}_{j} or {k} is not None")
        for j, name in enumerate(ls):
            tests.append(f"type({name}) is not nd or {name}.dtype is not F64 or {name}.shape "
                         f"!= S or not {name}.flags.c_contiguous")
            at[at_locals + j] = name
        at[out_at] = f"o{r}"
    if next(owns, None) is not None:
        return _no_fast
    args = []
    for p, a in enumerate(template):
        if p not in at:
            ns[f"A{p}"] = a
        args.append(at.get(p, f"A{p}"))
    lines = [f"def fast(M, {', '.join(params)}):",
             "    if M.hood_info is not INFO or M.n_edges != E or M.n != N or not M.use_jit:",
             "        return None"]
    lines += [f"    if {t}:\n        return None" for t in tests]
    lines += [f"    o{r} = empty(N)" for r in range(len(regions))]
    for r, (_k, _n, _a, _o, scratch) in enumerate(regions):
        if scratch is not None:
            ns[f"ST{r}"] = group.parts[r].counts
            lines.append(f"    ST{r}.fill(0)")
    lines.append(f"    FN(INDPTR, SELFS, {', '.join(args)})")
    for r, (_k, _n, _a, _o, scratch) in enumerate(regions):
        if scratch is not None:
            # (``call``'s refold, only where the kernel copied a row to refold)
            ns[f"R{r}"] = group.parts[r].refold
            ns[f"BUF{r}"], ns[f"ROWS{r}"], ns[f"STARTS{r}"] = scratch
            lines += [f"    c = int(ST{r}[0])",
                      "    if c:",
                      f"        STARTS{r}[c] = ST{r}[1]",
                      f"        R{r}(o{r}, c, BUF{r}, ROWS{r}, STARTS{r})"]
    lines.append(f"    return ({''.join(f'o{r}, ' for r in range(len(regions)))})")
    exec(compile("\n".join(lines) + "\n", "<group fast>", "exec"), ns)  # noqa: S102
    fast = ns["fast"]
    fast.source = "\n".join(lines)
    return fast


# Each edge's range from its (x, y) vector in one pass (numpy's ``norms``
# makes four over the edges). The same roundings in the same order, so the
# same bits for every number (no fused multiply-add without ``fastmath``);
# which nan payload an addition of two nans keeps is the compiler's choice,
# so a vector array with a nan range is left to numpy (the count returned).
_RANGE_SOURCE = _PRELUDE + '''
_V2 = types.Array(types.float64, 2, "C", readonly=True)


@njit(types.int64(_V2, _OUT), error_model="numpy", cache=True, nogil=True)
def _kernel(vec, out):
    nans = 0
    for i in range(vec.shape[0]):
        x = vec[i, 0]
        y = vec[i, 1]
        r = np.sqrt(x * x + y * y)
        out[i] = r
        if r != r:
            nans += 1
    return nans
'''


# Each edge's range from the positions themselves (``LazyVectors``: vectors
# not made): ``pos[dst[e]] - pos[rows[i]]`` per coordinate, the subtraction
# the vectors are made with, then ``_RANGE_SOURCE``'s sum and root: the same
# bits as the vectors' ranges, without an (E, 2) array of fresh pages. The
# neighbours' positions are read where their ids fall, over the swarm: the
# line of the edge ``RANGE_AHEAD`` on is hinted into the caches
# (``hints.read_hint``; about a third off the pass at 10^6 devices, 64 as
# good as 32 or 128 there).
RANGE_AHEAD = 64
_RANGE_POS_SOURCE = _PRELUDE + f'''
from proto_ref.vm.backends.hints import read_hint

_hint = read_hint()
_P2 = types.Array(types.float64, 2, "C", readonly=True)


@njit(types.int64(_P2, _I, _I, _I, _OUT), error_model="numpy", cache=True, nogil=True)
def _kernel(pos, rows, indptr, dst, out):
    nans = 0
    last = dst.shape[0] - {RANGE_AHEAD}
    for i in range(rows.shape[0]):
        o = rows[i]
        ox = pos[o, 0]
        oy = pos[o, 1]
        for e in range(indptr[i], indptr[i + 1]):
            if e < last:
                _hint(pos, dst[e + {RANGE_AHEAD}])
            j = dst[e]
            x = pos[j, 0] - ox
            y = pos[j, 1] - oy
            r = np.sqrt(x * x + y * y)
            out[e] = r
            if r != r:
                nans += 1
    return nans
'''

_NBR_RANGE: list = []


def _nbr_range(hood):
    """The table's ``nbr-range`` (imported once, not at every call)."""
    if not _NBR_RANGE:
        from ...language.prim_impl.hood import nbr_range

        _NBR_RANGE.append(nbr_range)
    return _NBR_RANGE[0](hood)


_TABLE_LAG: list = []


def _table_lag():
    """The table's ``nbr-lag`` (imported once, not at every call)."""
    if not _TABLE_LAG:
        from ...language.prim_impl.hood import nbr_lag

        _TABLE_LAG.append(nbr_lag)
    return _TABLE_LAG[0]


def _lazy_range(lazy):
    """The ranges of ``LazyVectors`` not made yet, from the positions (None
    where they are not plain arrays the kernel takes, or a range is nan:
    then from the vectors, as numpy makes them)."""
    pos, rows, indptr, dst = lazy.positions, lazy.rows, lazy.indptr, lazy.dst
    if not (type(pos) is np.ndarray and pos.dtype == rt._F64 and pos.ndim == 2
            and pos.shape[1] == 2 and pos.flags.c_contiguous
            and _plain_col(rows, None, np.int64) and _plain_col(dst, None, np.int64)
            and _plain_col(indptr, rows.shape[0] + 1, np.int64)
            and indptr[0] == 0 and indptr[-1] == dst.shape[0]):
        return None
    if rows.shape[0] and (rows.min() < 0 or rows.max() >= pos.shape[0]):
        return None
    out = np.empty(dst.shape[0])
    if load_kernel(_RANGE_POS_SOURCE)(pos, rows, indptr, dst, out):
        return None
    return out


def hood_range(m, hood):
    """``(nbr-range)``: the hood's ranges, compiled where its vectors are a
    C-contiguous (E, 2) float64 array (or not made yet: from the positions,
    ``LazyVectors``) and the kernels run; kept with the hood's vectors where
    it keeps them (``KernelHood``: a later nbr-range of the round, or of a
    later round on the same vectors, reads them)."""
    key = getattr(hood, "vec_key", None)
    if key is None:
        key = hood.vec
    memo = getattr(hood, "_memo", None)
    if memo is not None and memo[0] is key:
        return memo[1]
    lazy = getattr(hood, "vec_lazy", None) if m.use_jit else None
    out = _lazy_range(lazy) if lazy is not None else None
    if out is None:
        vec = hood.vec
        if not (m.use_jit and type(vec) is np.ndarray and vec.dtype == rt._F64
                and vec.ndim == 2 and vec.shape[1] == 2 and vec.flags.c_contiguous):
            return _nbr_range(hood)
        out = np.empty(vec.shape[0])
        if load_kernel(_RANGE_SOURCE)(vec, out):
            return _nbr_range(hood)
    if memo is not None:
        memo[:] = [key, out]
    return out


def _plain_col(v, n=None, dtype=rt._F64) -> bool:
    return (type(v) is np.ndarray and v.dtype == dtype and v.ndim == 1
            and v.flags.c_contiguous and (n is None or v.shape[0] == n))


# Boards of fewer devices than this lend a second nbr of the same value its own
# column, not asked whether it is the first's (``received.same``): on a small
# swarm both columns stay in the caches, and the comparison of two columns and
# their validity cost more (about 10 us a round at 10^3 devices) than the
# kernel's reads of a second one. The kernel reads the same bits either way.
SAME_ROWS = 1 << 16


def nbr_board(m, inp, slot, value, first_slot=None, first=None, first_k=None):
    """``(nbr value)`` for kernels only: a ``_Board`` (and no validity array:
    it travels inside) where the driver lends its board (``received.rows``)
    and the kernels will run; otherwise the field gathered, as ``rt.nbr`` (or
    ``rt.nbr_again`` after an nbr of the same value, ``first``)."""
    if type(first) is _Board and first.column.shape[0] >= SAME_ROWS:
        # (an nbr of the same value under the same mask, the two slots arrived
        # identical: the first's board read again, one column in the caches)
        same = getattr(inp.received, "same", None)
        if same is not None and same(slot, first_slot):
            m.exports[slot] = (value, m.mask)
            return first, None
    received = inp.received
    lend = getattr(received, "lend", None)
    if lend is not None and m.use_jit:
        # (the board's column and whether every device's value is valid, in
        # one call: a blackboard's reader, ``_BoardReader.lend``)
        got, every = lend(slot)
        if got is not None and got[0] is not None:
            column, valid, index = got
            # (``_plain_col(value, m.n)`` in this frame: two lent boards a round)
            if (_lendable_kept(m, slot, column, valid, index) and type(value) is np.ndarray
                    and value.dtype is rt._F64 and value.ndim == 1 and value.flags.c_contiguous
                    and value.shape[0] == m.n):
                m.exports[slot] = (value, m.mask)
                # (``rt.all_true`` in this frame)
                return _Board(column, None if every or nonzero_count(valid) == valid.size
                              else valid, index, value), None
    rows = getattr(received, "rows", None)
    got = rows(slot) if rows is not None and m.use_jit else None
    if got is None and rows is not None and m.use_jit:
        # a slot nobody posted (a first round): a board none of whose rows
        # is valid, read by the kernels' validity tests only (``absent``)
        absent = getattr(inp.received, "absent", None)
        got = absent(slot) if absent is not None else None
        if (got is not None and _lendable(m, *got) and _plain_col(value, m.n)
                and got[1].shape[0] > 0):
            m.exports[slot] = (value, m.mask)
            if (type(first) is _Board and first.column is got[0] and first.valid is got[1]
                    and first.index is got[2] and got[0].shape[0] >= SAME_ROWS):
                return first, None     # (the first nbr's, nobody posted it either)
            return _Board(got[0], got[1], got[2], value, True), None
        got = None
    if got is not None:
        column, valid, index = got
        if _lendable_kept(m, slot, column, valid, index) and _plain_col(value, m.n):
            m.exports[slot] = (value, m.mask)
            every = rt._every(inp, slot) or rt.all_true(valid)
            return _Board(column, None if every else valid, index, value), None
    if first is not None and type(first) is not _Board:
        return rt.nbr_again(m, inp, slot, value, first_slot, first, first_k)
    return rt.nbr(m, inp, slot, value)


def _lendable_kept(m, slot, column, valid, index) -> bool:
    """``_lendable``'s answer, kept per slot while the board lends the same
    arrays over as many edges (a recurring batch's: the store's kept column
    view, its validity and the topology's index, every round): what it
    checks are the arrays' types and flags and the index's bounds, which
    an array keeps (``_self_index_in`` keeps the bounds by identity too)."""
    memo = m.__dict__.get("_lent")
    if memo is None:
        memo = m._lent = {}
    hit = memo.get(slot)
    e = m.n_edges
    if (hit is not None and hit[0] is column and hit[1] is valid and hit[2] is index
            and hit[3] == e):
        return hit[4]
    ok = _lendable(m, column, valid, index)
    memo[slot] = (column, valid, index, e, ok)   # (the arrays held: no id reused)
    return ok


def _lendable(m, column, valid, index) -> bool:
    """Whether a lent board (``received.rows``) is what a kernel reads: a plain
    float64 column, its bool validity, and an int64 index over the edges in
    its bounds (or, index None, the column itself over the edges); the
    ``_plain_col`` tests in one frame (two lent boards a round)."""
    if (type(column) is not np.ndarray or column.dtype != rt._F64 or column.ndim != 1
            or not column.flags.c_contiguous):
        return False
    size, e = column.shape[0], m.n_edges
    if (type(valid) is not np.ndarray or valid.dtype != np.bool_ or valid.ndim != 1
            or not valid.flags.c_contiguous or valid.shape[0] != size):
        return False
    if index is None:
        return size == e
    return (type(index) is np.ndarray and index.dtype == np.int64 and index.ndim == 1
            and index.flags.c_contiguous and index.shape[0] == e
            and _self_index_in(m, index, size))


def _self_index_in(m, index, size: int) -> bool:
    """Whether a lent index (``received.rows``) is in the column's bounds at
    the self edges too (a device's own id, as every driver gives it): a
    kernel whose summary leaves the self edge out reads ``column[index[e]]``
    at every edge and drops the self edge's after (``_Region._body``), with
    no bounds check. Looked at once per index array (a kept topology's)."""
    memo = m.__dict__.setdefault("_self_index_ok", {})
    hit = memo.get(id(index))
    if hit is not None and hit[0] is index and hit[1] == size:
        return hit[2]
    own = index[m.hood_info.self_idx]
    ok = bool(own.size == 0 or (own.min() >= 0 and own.max() < size))
    if len(memo) >= 256:
        memo.clear()
    memo[id(index)] = (index, size, ok)     # (the array held: its id stays its own)
    return ok


def gathered(m, inp, slot, value, vals, valid):
    """A field for the fused numpy code: a ``_Board`` gathered (as ``rt.nbr``)."""
    if type(vals) is _Board:
        return rt.nbr(m, inp, slot, value)
    return vals, valid


def _jit_ready(m, fields, locals_) -> bool:
    """Whether a region's operands are what its kernel takes (plain columns)."""
    if not m.use_jit:
        return False
    e, n, f64, board = (m.n_edges,), (m.n,), rt._F64, _Board
    for v in fields:
        if type(v) is board or type(v) is UniformLag:
            continue    # (checked when made)
        if (type(v) is not np.ndarray or v.dtype != f64 or v.shape != e
                or not v.flags.c_contiguous):
            return False
    for v in locals_:
        if (type(v) is not np.ndarray or v.dtype != f64 or v.shape != n
                or not v.flags.c_contiguous):
            return False
    return m.hood_info.indptr_i64 is not None


class JitMachine(F.FusedMachine):
    """The fused machine with compiled summary regions (``backend="numba"``).

    ``min_edges``: batches with fewer edges run the fused numpy code (a
    kernel's call costs more than numpy's passes there); 0 always compiles.
    """

    backend = "numba"
    min_edges = 0
    compile_at_load = True
    _jit_info = None      # (the last batch's hood info, ``_prepare``)

    def _emitter(self):
        compile_now = self.compile_at_load

        class Emitter(_JitEmitter):
            pass
        Emitter.compile_now = compile_now
        return Emitter

    def __init__(self, script, rng=None, *, trace=None, trace_out=None):
        if not HAVE_NUMBA:
            from ...language.errors import ScenarioError

            raise ScenarioError("the numba backend needs numba, a dependency of "
                                "proto-ref that this install lacks: pip install numba "
                                "(or --backend fused)", key="backend")
        super().__init__(script, rng, trace=trace, trace_out=trace_out)
        self._key = script_key(script)
        if self._fn is not None:
            self._fn.__globals__.update(rt_jit_ready=_jit_ready, rt_nbr_board=nbr_board,
                                        rt_gathered=gathered, rt_range=hood_range,
                                        rt_lag=hood_lag, rt_lag_made=lag_made)

    def _prepare(self, inp) -> None:
        F.FusedMachine._prepare(self, inp)   # (no super object made a round)
        info = self.hood_info
        if info is not self._jit_info and not hasattr(info, "is_self_b"):
            info.is_self_b = np.ascontiguousarray(info.is_self, dtype=bool)
            ip = np.asarray(info.indptr)
            info.indptr_i64 = (np.ascontiguousarray(ip) if ip.dtype == np.int64 and ip.ndim == 1
                               else None)
        self._jit_info = info    # (a recurring batch's: its arrays made above, once)
        self.use_jit = self.n_edges >= self.min_edges or self._key in _WARM
        if self.use_jit:
            _WARM.add(self._key)


class AutoMachine(JitMachine):
    """``auto`` with numba installed: kernels compiled lazily, used only on
    batches of at least ``min_edges`` edges (below, the fused numpy code),
    or on every batch of a script whose kernels this process has already
    run (``warm_script``: the load the bound saves is paid)."""

    backend = "auto"
    # In one process, once loaded, the kernels beat the fused numpy code on
    # every batch size measured (ideal distance-to, 10^3 devices: 3.10 vs
    # 2.46 M device-rounds per CPU s). But a process pays to load them from
    # numba's disk cache (or compile them: about 1.4 CPU s for distance-to's
    # four): Fig. 12's whole compare (1,000 devices, about 20 k edges a
    # batch) took 7.6-7.7 s with them and 6.1-6.6 s without. So auto waits
    # for batches of 2^15 edges (about 2,200 devices at 15 neighbours): an
    # asynchronous platform's groups at 10^4 devices (sim, swarmbot: about
    # 5,000 devices, 75 k edges a VM step) take the kernels, Fig. 12 does not.
    min_edges = AUTO_MIN_EDGES
    compile_at_load = False


__all__ = ["HAVE_NUMBA", "JitMachine", "AutoMachine", "load_kernel"]
