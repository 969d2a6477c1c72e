"""``proto-ref platforms``: the bundled platforms (or your own) and their figures."""

from __future__ import annotations

import json
import math
from dataclasses import asdict

HELP = "list the platforms (error models) with their figures"


def add_arguments(parser) -> None:
    parser.add_argument("names", nargs="*", metavar="NAME|FILE.toml",
                        help="platforms to show (default: every bundled one)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--keys", action="store_true",
                        help="print the platform file format: every key, its type and meaning")


def _size(b: float) -> str:
    if math.isinf(b):
        return "unlimited"
    for unit, f in (("MB", 2 ** 20), ("KB", 2 ** 10)):
        if b >= f:
            v = b / f
            return f"{v:g} {unit}" if v == int(v) else f"{v:.1f} {unit}"
    return f"{b:g} B"


def _num(x: float, unit: str = "") -> str:
    if math.isinf(x):
        return "∞"
    return f"{x:g}{unit}"


def _rate(bps: float) -> str:
    if math.isinf(bps):
        return "∞"
    return f"{bps / 1000:g} kbps" if bps >= 1000 else f"{bps:g} bps"


def rows(platform) -> dict:
    """The figures of one platform as display strings (what the table shows)."""
    p = platform
    c, l, k, n, b = p.comm, p.localisation, p.clock, p.neighbours, p.body
    if l.coordinates == "global":
        geometry = f"global coords, GPS ±{_num(l.gps_error, ' m')}"
    elif l.coordinates == "connectivity":
        geometry = "connectivity only"
    elif l.range_error == 0 and l.bearing_error_deg == 0:
        geometry = "exact"
    else:
        geometry = (f"range ±{l.range_error * 1000:g} mm, bearing ±{l.bearing_error_deg:g}° "
                    f"at {l.error_at_range * 1000:g} mm")
    comm = c.model + (f" ({c.links} links)" if c.model == "wired" else "")
    loss = "none" if c.tx_loss == 0 and c.rx_loss == 0 else f"tx {c.tx_loss:g}, rx {c.rx_loss:g}"
    clock = ("synchronous" if k.synchronous else "random phase") + f", {_num(k.period, ' s')}"
    if k.period_variance or k.rate_variance:
        clock += f" ±{k.period_variance:g} s, rate ±{k.rate_variance:g}"
    return {
        "platform": p.name,
        "processor": p.resources.processor,
        "RAM / flash": f"{_size(p.resources.ram_bytes)} / {_size(p.resources.flash_bytes)}",
        "comm": f"{comm}, {_num(c.range, ' m')}",
        "packets": f"{_num(c.packet_bytes, ' B')} @ {_rate(c.bit_rate)}",
        "loss": loss + (", backoff" if c.backoff else ""),
        "geometry": geometry,
        "clock": clock,
        "neighbours": f"{n.discovery}, {_num(n.capacity)} slots, timeout {_num(n.timeout, ' s')}",
        "body": (f"r {_num(b.radius, ' m')}, ≤ {_num(b.max_speed, ' m/s')}"
                 + (", bump skirt" if b.bump else "")),
        "timing": (f"{p.timing.exports} exports" + (", dt = period at start"
                   if p.timing.first_dt == "period" else "")
                   + (", nbr-lag = dt" if p.timing.nbr_lag == "period" else "")),
        "sensors": ", ".join(p.devices.sensors),
        "actuators": ", ".join(p.devices.actuators),
    }


def run(args) -> int:
    from ..platforms import BUNDLED, load_platform
    from ..platforms.platform import describe_keys

    if args.keys:
        for sec, key, kind, default, doc in describe_keys():
            print(f"[{sec}] {key} ({kind}, default {default!r}): {doc}")
        return 0
    platforms = [load_platform(n) for n in (args.names or BUNDLED)]
    if args.json:
        print(json.dumps([{**asdict(p), "summary": rows(p)} for p in platforms], indent=2,
                         default=str))
        return 0
    from rich.console import Console

    console = Console()
    summaries = [rows(p) for p in platforms]
    for group in column_groups(summaries, console.width):
        console.print(_table(group))
    return 0


def _longest_word(text: str) -> int:
    return max((len(w) for w in text.split()), default=0)


def _column_width(summary: dict) -> int:
    # a column no narrower than its longest word, so rich wraps between words
    return max(_longest_word(v) for v in summary.values())


def column_groups(summaries: list, width: int) -> list[list]:
    """Platforms split into tables that fit ``width`` columns without
    breaking a word (one platform per table at worst)."""
    figure = max(len(f) for f in summaries[0]) + 3
    groups, current, used = [], [], figure + 1
    for s in summaries:
        w = _column_width(s) + 4      # padding, the border and rich's rounding
        if current and used + w > width:
            groups.append(current)
            current, used = [], figure + 1
        current.append(s)
        used += w
    if current:
        groups.append(current)
    return groups


def _table(summaries: list):
    from rich.table import Table

    # one column per platform, one row per figure: reads like the paper's list
    table = Table(title="proto-ref platforms (seed paper Sect. 3.3.2)", show_lines=False)
    table.add_column("figure", style="bold", no_wrap=True)
    for r in summaries:
        table.add_column(r["platform"], overflow="fold", min_width=_column_width(r))
    for fig in list(summaries[0])[1:]:
        table.add_row(fig, *(r[fig] for r in summaries))
    return table
