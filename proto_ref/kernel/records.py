"""Round records: what a run reports, one ``RoundRecord`` per round index.

Record k holds every device's value after its own k-th execution (k from
0) — with free-running clocks the devices reach round k at different times,
so a record is complete once every live device has gone past it. Its
positions are those just before each device's next execution (after the
motion that followed round k), as the reference records positions after
each round's motion; a device that did not execute a round (dead, not yet
added, no program) shows its last value. Devices running another program
version, whose value has another shape, show NaN.
"""

from __future__ import annotations

import numpy as np

from ..runtime import RoundRecord
from .neighbourhood import void
from .store import flatten, shape_of, spans, unflatten, width


def _by_round(k_of: np.ndarray):
    """(round index, selector of the rows at it) for each index present; one
    index (the common case: a whole batch in the same round) without a sort."""
    if k_of.shape[0] == 0:
        return []
    lo, hi = int(k_of.min()), int(k_of.max())
    if lo == hi:
        return [(lo, slice(None))]
    return [(int(k), k_of == k) for k in np.unique(k_of)]


def _copy_rows(dst: np.ndarray, src: np.ndarray, sel) -> None:
    """``dst[sel] = src[sel]`` of two (n, d) float blocks; scattered rows of
    C-contiguous blocks each moved as one item (a row's bytes: the same
    bits), one 1-D gather and scatter instead of numpy's 2-D ones (a third
    of their time on a batch's rows)."""
    if (type(sel) is np.ndarray and dst.ndim == 2 and dst.shape[1] and dst.shape == src.shape
            and dst.dtype == src.dtype == np.float64
            and dst.flags.c_contiguous and src.flags.c_contiguous):
        item = void(8 * dst.shape[1])
        dst.view(item)[:, 0][sel] = src.view(item)[:, 0][sel]
    else:
        dst[sel] = src[sel]


class Recorder:
    """Collects per-device values by round index and emits finished rounds."""

    def __init__(self, kernel):
        self.kernel = kernel
        self.pending: dict = {}

    def record(self, rows: np.ndarray, t: float, out, emit: bool = True, behind=None,
               below: bool = False) -> None:
        """Devices ``rows`` executed at ``t`` with output ``out`` (None: no program).

        ``emit=False``: more of the same batch follows (its blocks); the
        finished rounds are emitted after the last. ``behind``: (n,) executions
        the clocks have counted that are not recorded yet (a group's later
        members), so rounds finish when they would have; or a function giving
        them, called only when some round is pending. ``below``: every row is
        known under its clock's limit (``Clocks.below_limit`` of their batch)."""
        kn = self.kernel
        value = out.value if out is not None else None   # None: a device with no program
        if value is not None:
            kn.value.write_all(rows, (("value", (value, None)),))   # (write's own call)
        if kn.record_mode == "final" and not self.pending and (below or kn.clocks.below_limit(rows)):
            # (each clock's limit is what is left of the run's rounds: under
            # it, none of these executions is the last round)
            return
        one = kn.clocks.count_owed(rows) if len(rows) and not kn.based else None
        if one is not None:
            # (every row at the synchronous cycle's one count, owed by the
            # clocks: the one round index ``_by_round`` finds, not gathered)
            k = one - 1
            if kn.record_mode == "final" and not self.pending and k < kn.rounds - 1:
                return
            by_prev, by_k = [(k - 1, slice(None))], [(k, slice(None))]
        else:
            k_of = kn.clocks.count[rows] - 1
            if kn.based:
                k_of = k_of + kn.round_base[rows]
            if (kn.record_mode == "final" and not self.pending and k_of.shape[0]
                    and int(k_of.max()) < kn.rounds - 1):
                return   # no round kept yet, none of these is the last (nothing to emit either)
            # (the previous round's selectors are the same rows': k_of - 1 == k - 1
            # where k_of == k, so one pass finds both)
            by_k = _by_round(k_of)
            by_prev = [(k - 1, sel) for k, sel in by_k]
        # (every row at one round and the rows a span, a block of a large
        # batch: the records' rows written as a slice, not by a scatter)
        span = spans(rows) if len(by_k) == 1 and type(by_k[0][1]) is slice else None
        # positions of the previous round: where the device stands before this one
        for k, sel_k in by_prev:
            rec = self.pending.get(k) if k >= 0 else None
            if rec is not None:
                sel = span if span is not None and type(sel_k) is slice else rows[sel_k]
                _copy_rows(rec["pos"], kn.positions, sel)
        flat = None
        for k, sel_k in by_k:
            if kn.record_mode == "final" and k < kn.rounds - 1:
                continue   # never emitted (_emit): not kept either
            sel = span if span is not None and type(sel_k) is slice else rows[sel_k]
            rec = self.pending.get(k)
            if rec is None:
                if value is None:
                    continue
                rec = self._new_record(k, value)
            if value is None:
                pass
            elif (type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 1
                  and rec["shape"] is None):
                # (a scalar value: its column written by a 1-D index, the
                # values ``flatten``'s one-column block holds)
                rec["block"][:, 0][sel] = value if type(sel_k) is slice else value[sel_k]
            elif shape_of(value) == rec["shape"]:
                # (another program version's value of another shape stays NaN)
                if flat is None:
                    flat = flatten(value, len(rows))
                rec["block"][sel] = flat[sel_k]
            rec["fired"][sel] = True
            rec["t"] = max(rec["t"], t)
        if emit:
            self.emit_complete(behind=behind)

    def _new_record(self, k: int, value) -> dict:
        kn = self.kernel
        shape = shape_of(value)
        rec = {"block": np.full((kn.n, width(shape)), np.nan), "shape": shape,
               "fired": np.zeros(kn.n, dtype=bool), "t": -np.inf,
               "pos": np.full((kn.n, kn.dim), np.nan)}
        self.pending[k] = rec
        return rec

    def emit_complete(self, final: bool = False, behind=None) -> None:
        """Emit the records every live device is done with (all of them if final)."""
        if not self.pending:
            return   # nothing to emit (record = "final" until the last round)
        kn = self.kernel
        live = kn.alive[: kn.n_started]
        recorded = getattr(behind, "recorded", None)
        if recorded is not None:
            # (the counts less the executions not recorded yet, kept up to date
            # member by member: ``Kernel.flush``'s ``_Behind``)
            count = recorded()
        else:
            if callable(behind):
                behind = behind()
            one = (kn.clocks.count_owed((0, kn.n_started))
                   if behind is None and not kn.based and kn.n_started else None)
            if one is not None:   # (every device at the cycle's one count, owed: its least)
                ready = one - 1
                for k in sorted(self.pending):
                    if k < ready or final:
                        self._emit(k, self.pending.pop(k))
                return
            count = kn.clocks.count if behind is None else kn.clocks.count - behind
        # (no round base: none added; every device live: no mask, the same
        # counts, so the same least, without two 8 MB temporaries at 10^6)
        done = count[: kn.n_started]
        if kn.based:
            done = done + kn.round_base[: kn.n_started]
        if np.count_nonzero(live) != live.shape[0]:
            done = done[live]
        ready = int(done.min()) - 1 if done.size else 0
        for k in sorted(self.pending):
            if k < ready or final:
                self._emit(k, self.pending.pop(k))

    def _emit(self, k: int, rec: dict) -> None:
        kn = self.kernel
        if kn.record_mode == "final" and k < kn.rounds - 1:
            return
        block = rec["block"]
        missing = ~rec["fired"]
        if missing.any() and "value" in kn.value.blocks and kn.value.shapes["value"] == rec["shape"]:
            block[missing] = kn.value.blocks["value"][missing]
        pos = rec["pos"]
        nopos = np.isnan(pos[:, 0])
        # (the positions copied where a row has none: the same values as a
        # masked assignment, without its gather and scatter of every row)
        np.copyto(pos, kn.positions, where=nopos[:, None])
        acts = {}
        for name in kn.actuators.keys():
            v, ok = kn.actuators.read(name, np.arange(kn.n))
            acts[name] = (v, ok)
        fired, alive = rec["fired"], kn.alive.copy()
        rows = kn.user_rows
        if rows is not None:   # (the kernel's own numbering: rows back in the user's order)
            block, pos, fired, alive = block[rows], pos[rows], fired[rows], alive[rows]
            acts = {name: (_user_order(v, rows), ok[rows]) for name, (v, ok) in acts.items()}
        kn.trace.rounds.append(RoundRecord(
            t=rec["t"], value=unflatten(block, rec["shape"]), positions=pos, actuators=acts,
            fired=fired, alive=alive))


def _user_order(value, rows):
    """A runtime value's rows taken in the user's order (``rows``)."""
    if isinstance(value, tuple):
        return tuple(_user_order(v, rows) for v in value)
    return np.asarray(value)[rows]

