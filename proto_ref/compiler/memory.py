"""Static memory sections of a compiled script, and the platform fit check.

The sections follow the seed paper's Fig. 8: the script and its constants,
the stack, the environment (let bindings), the feedback state, the exports,
and the neighbourhood — ``capacity`` entries of (id, timeout, position,
timestamp, exported values) — which usually dominates. A value occupies a
tag byte plus its payload: a scalar ``scalar_bytes``, a tuple a header and
its elements. Every size is known at compile time, so the compiler can say
whether a program fits a platform before it is sent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..language.errors import ProtoFitError
from ..platforms.resources import resources

SECTIONS = ("script", "constants", "stack", "environment", "state", "exports",
            "neighbourhood")


@dataclass(frozen=True)
class Section:
    name: str
    bytes: float
    detail: str


@dataclass(frozen=True)
class MemoryTable:
    platform: str
    sections: tuple
    budget: float           # RAM available to the VM
    flash: float

    @property
    def total(self) -> float:
        return sum(s.bytes for s in self.sections)

    def text(self) -> str:
        lines = [f"memory on {self.platform} (VM RAM {_fmt(self.budget)} bytes):",
                 f"  {'section':<14}{'bytes':>10}  detail"]
        for s in self.sections:
            lines.append(f"  {s.name:<14}{_fmt(s.bytes):>10}  {s.detail}")
        lines.append(f"  {'total':<14}{_fmt(self.total):>10}")
        return "\n".join(lines)

    def to_json(self) -> dict:
        return {"platform": self.platform, "budget": _num(self.budget), "flash": _num(self.flash),
                "total": _num(self.total),
                "sections": [{"name": s.name, "bytes": _num(s.bytes), "detail": s.detail}
                             for s in self.sections]}


def _num(x):
    return None if x == math.inf else x


def _fmt(x) -> str:
    return "unbounded" if x == math.inf else str(int(x))


def value_bytes(scalars: int, tuples: int, r: dict) -> int:
    return scalars * (r["tag_bytes"] + r["scalar_bytes"]) + tuples * (
        r["tag_bytes"] + r["tuple_header_bytes"])


def constant_bytes(c, r: dict) -> int:
    if isinstance(c, tuple):
        return r["tag_bytes"] + r["tuple_header_bytes"] + sum(constant_bytes(x, r) for x in c)
    return r["tag_bytes"] + r["scalar_bytes"]


def table(script, platform: str) -> MemoryTable:
    """The memory sections of ``script`` on ``platform``."""
    r = resources(platform)
    h = script.header
    vb = lambda k: value_bytes(h.get(f"{k}_scalars", 0), h.get(f"{k}_tuples", 0), r)  # noqa: E731
    export = vb("export")
    entry = (r["id_bytes"] + r["timeout_bytes"] + r["position_dims"] * r["coordinate_bytes"]
             + r["timestamp_bytes"] + export)
    cap = r["capacity"]
    hood = math.inf if cap == math.inf else cap * entry
    secs = (
        Section("script", len(script.code), f"{len(script.code)} instruction bytes"),
        Section("constants", sum(constant_bytes(c, r) for c in script.constants),
                f"{len(script.constants)} constants"),
        Section("stack", vb("stack"), f"depth {h.get('stack', 0)}"),
        Section("environment", vb("env"), f"depth {h.get('env', 0)}"),
        Section("state", vb("state"), f"{h.get('state', 0)} feedback slot(s)"),
        Section("exports", export, f"{h.get('exports', 0)} export slot(s)"),
        Section("neighbourhood", hood,
                f"{_fmt(cap)} x (id {r['id_bytes']} + timeout {r['timeout_bytes']} + position "
                f"{r['position_dims'] * r['coordinate_bytes']} + timestamp "
                f"{r['timestamp_bytes']} + exports {export})"),
    )
    return MemoryTable(platform, secs, r["ram_bytes"] - r["kernel_bytes"], r["flash_bytes"])


def fit(script, platform: str, span=None) -> MemoryTable:
    """The memory table, or ``ProtoFitError`` naming the overflowing section."""
    t = table(script, platform)
    code = t.sections[0].bytes + t.sections[1].bytes
    if code > t.flash:
        raise ProtoFitError(f"the script and constants ({int(code)} bytes) overflow "
                            f"{platform}'s flash of {int(t.flash)} bytes by "
                            f"{int(code - t.flash)} bytes", span)
    used = 0.0
    for s in t.sections:
        used += s.bytes
        if used > t.budget:
            over = used - t.budget
            raise ProtoFitError(
                f"the program does not fit {platform}: the {s.name} section "
                f"({_fmt(s.bytes)} bytes: {s.detail}) overflows the VM's "
                f"{int(t.budget)} bytes of RAM by {_fmt(over)} bytes", span,
                hint=f"total needed {_fmt(t.total)} bytes; reduce exported values "
                     "(each is stored once per neighbour) or choose a larger platform")
    return t
