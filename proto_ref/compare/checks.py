"""Typed checks of scenario values, each naming its key path on failure.

``Checker(scenario)`` raises ``scenario.error(message, key)`` — a
``ScenarioError`` with the file, line and key — for a value of the wrong
type or range, an unknown key, or a malformed region.
"""

from __future__ import annotations

import difflib
import math

from . import regions as R

# The largest coordinate, length or speed a scenario may give (metres, m/s):
# a million kilometres is far beyond any swarm, and squares of it stay exact
# enough in float64 (1e300 overflows distances and transport costs).
COORD_MAX = 1e9


class PathPoint:
    """A point of a moving source's path; its round is known once the round
    period is (a path may be given in seconds)."""

    round = None


class Checker:
    """Checks against one scenario (whose ``error`` locates a key path)."""

    def __init__(self, sc):
        self.sc = sc

    def fail(self, message, key, hint=None):
        raise self.sc.error(message, key, hint)

    def table(self, v, key, allowed) -> dict:
        if not isinstance(v, dict):
            self.fail(f"expected a table, got {tname(v)}", key)
        for k in v:
            if k not in allowed:
                self.fail(f"unknown key '{k}'", (*key, k), hint=suggest(k, allowed))
        return v

    def number(self, v, key, *, positive=False, nonneg=False, at_most=COORD_MAX,
               at_least=None, finite=True) -> float:
        """A number; finite and within ±``at_most`` unless ``finite=False``."""
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(f"expected a number, got {tname(v)}", key)
        try:
            v = float(v)
        except OverflowError:
            self.fail(f"expected a number of at most {num(at_most)}, got {v}", key)
        if math.isnan(v):
            self.fail("expected a number, got nan", key)
        if finite and math.isinf(v):
            self.fail(f"expected a finite number, got {num(v)}", key)
        if positive and not v > 0:
            self.fail(f"expected a positive number, got {num(v)}", key)
        if nonneg and v < 0:
            self.fail(f"expected a non-negative number, got {num(v)}", key)
        if finite and at_most is not None and abs(v) > at_most:
            self.fail(f"expected a number of magnitude at most {num(at_most)}, got {num(v)}",
                      key)
        if at_least is not None and v < at_least:
            self.fail(f"expected a number of at least {num(at_least)}, got {num(v)}", key)
        return v

    def integer(self, v, key, *, positive=False, nonneg=False, at_most=None,
                limit=None) -> int:
        """An integer; at most ``at_most``, or the resource limit named ``limit``
        (``proto_ref.limits``: the refusal names the knob that raises it)."""
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(f"expected an integer, got {tname(v)}", key)
        if limit is not None:
            from .. import limits
            bad = limits.exceeded(limit, v)
            if bad:
                self.fail(bad, key, hint=limits.hint(limit))
        if at_most is not None and v > at_most:
            self.fail(f"expected an integer of at most {at_most}, got {v}", key)
        if positive and v <= 0:
            self.fail(f"expected a positive integer, got {v}", key)
        if nonneg and v < 0:
            self.fail(f"expected a non-negative integer, got {v}", key)
        return int(v)

    def boolean(self, v, key) -> bool:
        if not isinstance(v, bool):
            self.fail(f"expected true or false, got {tname(v)}", key)
        return v

    def string(self, v, key, choices=None) -> str:
        if not isinstance(v, str):
            self.fail(f"expected a string, got {tname(v)}", key)
        if choices is not None and v not in choices:
            self.fail(f"'{v}' is not one of: {', '.join(choices)}", key)
        return v

    def vector(self, v, key, dim=None) -> tuple:
        if not isinstance(v, list) or not v:
            self.fail(f"expected a list of numbers, got {tname(v)}", key)
        out = tuple(self.number(x, (*key, i)) for i, x in enumerate(v))
        if not 1 <= len(out) <= 3:
            self.fail(f"expected 1 to 3 coordinates, got {len(out)}", key)
        if dim is not None and len(out) != dim:
            self.fail(f"expected {dim} coordinates, got {len(out)}", key)
        return out

    def region(self, v, key) -> R.Region:
        v = self.table(v, key, ("shape", "center", "radius", "min", "max", "points"))
        shape = self.string(v.get("shape", "disk"), (*key, "shape"), R.SHAPES)
        need = {"disk": ("center", "radius"), "ball": ("center", "radius"),
                "box": ("min", "max"), "interval": ("min", "max"),
                "polygon": ("points",), "everywhere": ()}[shape]
        for k in v:
            if k != "shape" and k not in need:
                self.fail(f"key '{k}' does not apply to a {shape} region", (*key, k),
                          hint="a " + shape + " region takes: " + (", ".join(need) or "nothing"))
        for k in need:
            if k not in v:
                self.fail(f"a {shape} region needs '{k}'", key)
        if shape in ("disk", "ball"):
            c = self.vector(v["center"], (*key, "center"))
            return R.disk(c, self.number(v["radius"], (*key, "radius"), positive=True))
        if shape in ("box", "interval"):
            lo = self.vector(v["min"], (*key, "min"))
            hi = self.vector(v["max"], (*key, "max"), dim=len(lo))
            if any(a >= b for a, b in zip(lo, hi)):
                self.fail("expected min < max in every coordinate", (*key, "max"))
            return R.box(lo, hi)
        if shape == "polygon":
            pts = v["points"]
            if not isinstance(pts, list) or len(pts) < 3:
                self.fail("a polygon needs a list of at least 3 points", (*key, "points"))
            return R.polygon([self.vector(p, (*key, "points", i), dim=2)
                              for i, p in enumerate(pts)])
        return R.EVERYWHERE

    def when(self, v, key, target, attr) -> None:
        """A ``round`` or ``time`` key of table ``v``: stored on ``target.attr``."""
        has_r, has_t = "round" in v, "time" in v
        if has_r == has_t:
            self.fail("give exactly one of 'round' or 'time'", key)
        if has_r:
            setattr(target, attr, self.integer(v["round"], (*key, "round"), nonneg=True))
        else:
            secs = self.number(v["time"], (*key, "time"), nonneg=True)
            setattr(target, attr, None)
            self.sc._times.append((target, attr, secs, (*key, "time")))


def tname(v) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a table"}.get(type(v), type(v).__name__)


def num(v: float) -> str:
    v = float(v)
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if v.is_integer() and abs(v) < 1e15:
        return str(int(v))
    return f"{v:g}"


def suggest(k: str, allowed) -> str:
    """``did you mean 'obstacles'?`` for a near miss, then the keys allowed."""
    close = difflib.get_close_matches(str(k), [str(a) for a in allowed], n=1, cutoff=0.6)
    also = "expected one of: " + ", ".join(allowed) if allowed else "no keys are allowed here"
    return f"did you mean '{close[0]}'? ({also})" if close else also
