"""A metric against an axis, with its spread over seeds.

``plot_metric(rows, "mean_relative_error", "devices.neighbours")`` draws
one line per combination of the other axes (and output), its mean over
the seeds with a band of ± one standard deviation and every run as a
dot. A numeric axis is drawn to scale (log if it spans a decade and is
positive); any other axis as evenly spaced labels.
"""

from __future__ import annotations

import math

import numpy as np

SPREAD = ("seed", "replicate")     # axes averaged over, never lines of their own


def _number(v):
    if isinstance(v, bool) or v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def series(rows, metric: str, axis: str, axes=()) -> dict:
    """{line label: [(x, [y over seeds]), ...]} from ok rows."""
    others = [a for a in axes if a not in (axis, *SPREAD)]
    outputs = {r.get("output") for r in rows}
    lines: dict = {}
    for r in rows:
        if r.get("status", "ok") != "ok" or axis not in r:
            continue
        y = _number(r.get(metric))
        if y is None:
            continue
        parts = [f"{a}={r.get(a)}" for a in others]
        if len(outputs) > 1:
            parts.append(str(r.get("output")))
        label = ", ".join(parts) or metric
        lines.setdefault(label, {}).setdefault(_key(r[axis]), (r[axis], []))[1].append(y)
    return {label: list(points.values()) for label, points in lines.items()}


def _key(v):
    return repr(v)


def plot_metric(rows, metric: str, axis: str, axes=(), ax=None):
    """Draw ``metric`` against ``axis``; returns the axes."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 4.2))
    data = series(rows, metric, axis, axes)
    xs_all = [x for pts in data.values() for x, _ in pts]
    numeric = bool(xs_all) and all(_number(x) is not None for x in xs_all)
    if not numeric:
        ticks = []
        for x in xs_all:
            if _key(x) not in [_key(t) for t in ticks]:
                ticks.append(x)
        where = {_key(t): i for i, t in enumerate(ticks)}
    for label, pts in data.items():
        pts = sorted(pts, key=lambda p: float(p[0]) if numeric else where[_key(p[0])])
        x = np.array([float(p[0]) if numeric else where[_key(p[0])] for p in pts])
        mean = np.array([np.mean(ys) for _, ys in pts])
        std = np.array([np.std(ys) for _, ys in pts])
        line, = ax.plot(x, mean, "o-", label=label)
        if any(len(ys) > 1 for _, ys in pts):
            ax.fill_between(x, mean - std, mean + std, color=line.get_color(), alpha=0.2)
            for xi, (_, ys) in zip(x, pts):
                ax.scatter([xi] * len(ys), ys, s=8, color=line.get_color(), alpha=0.5)
    if numeric and xs_all:
        vals = [float(x) for x in xs_all]
        if min(vals) > 0 and max(vals) / min(vals) >= 10:
            ax.set_xscale("log")
    elif xs_all:
        ax.set_xticks(range(len(ticks)), [str(t) for t in ticks])
    ax.set_xlabel(axis)
    ax.set_ylabel(metric.replace("_", " "))
    spread = [a for a in axes if a in SPREAD]
    ax.set_title(f"{metric} vs {axis}" + (f" (mean ± s.d. over {', '.join(spread)})"
                                          if spread else ""), fontsize="medium")
    if len(data) > 1:
        ax.legend(fontsize="small")
    return ax


def parse_plot(text: str) -> tuple[str, str]:
    """``"metric:axis"`` -> (metric, axis)."""
    metric, sep, axis = text.partition(":")
    if not sep or not metric or not axis:
        raise ValueError(f"expected METRIC:AXIS (e.g. mean_relative_error:devices.neighbours), "
                         f"got '{text}'")
    return metric, axis


def write_plot(out, rows, metric: str, axis: str, axes=()):
    """DIR/plot-<metric>-vs-<axis>.png; returns its path."""
    import matplotlib.pyplot as plt

    from ..compare.report import _png_bytes
    from .store import write_file

    ax = plot_metric(rows, metric, axis, axes)
    fig = ax.figure
    fig.tight_layout()
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in f"{metric}-vs-{axis}")
    path = write_file(out / f"plot-{safe}.png", _png_bytes(fig))
    plt.close(fig)
    return path
