"""Least-squares fits and plain-text tables shared by the studies."""

from __future__ import annotations

import math

import numpy as np


def least_squares_line(x, y) -> dict:
    """Fit ``y ≈ slope·x + intercept``; standard errors from the residuals.

    Returns:
        ``slope``, ``intercept``, their standard errors (``nan`` with fewer
        than three points: no residual degree of freedom), ``residuals``
        (y − fit, in the order given), ``r2`` and ``n``.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    n = x.size
    if n < 2 or np.ptp(x) == 0:
        raise ValueError(f"a line needs at least two distinct x values, got {n} points")
    design = np.column_stack([x, np.ones(n)])
    (slope, intercept), *_ = np.linalg.lstsq(design, y, rcond=None)
    residuals = y - (slope * x + intercept)
    ssr = float(residuals @ residuals)
    sxx = float(((x - x.mean()) ** 2).sum())
    sst = float(((y - y.mean()) ** 2).sum())
    if n > 2:
        sigma2 = ssr / (n - 2)
        se_slope = math.sqrt(sigma2 / sxx)
        se_intercept = math.sqrt(sigma2 * (1.0 / n + x.mean() ** 2 / sxx))
    else:
        se_slope = se_intercept = math.nan
    return {"slope": float(slope), "intercept": float(intercept),
            "slope_stderr": se_slope, "intercept_stderr": se_intercept,
            "residuals": residuals.tolist(), "r2": 1.0 - ssr / sst if sst > 0 else 1.0, "n": n}


def _cell(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return ",".join(_cell(u) for u in v)
    return str(v)


def format_table(rows: list[dict], columns=None) -> str:
    """Rows as an aligned plain-text table (what the ``__main__`` prints)."""
    if not rows:
        return "(no rows)"
    columns = list(columns or rows[0])
    cells = [[_cell(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    line = lambda vals: "  ".join(v.rjust(w) for v, w in zip(vals, widths))  # noqa: E731
    return "\n".join([line(columns), line(["-" * w for w in widths]), *map(line, cells)])


def fit_rows(named_fits: dict, keys=None) -> list[dict]:
    """Several fits as table rows (``fit`` = the name), without the residuals.

    ``keys`` picks the figures (default: every scalar figure of the first fit).
    """
    rows = []
    for name, fit in named_fits.items():
        keys = keys or [k for k, v in fit.items() if not isinstance(v, (list, tuple))]
        rows.append({"fit": name, **{k: fit.get(k) for k in keys}})
    return rows


def small_size() -> bool:
    """Whether a notebook should run at its small size: the environment
    variable PROTO_REF_NOTEBOOK_SMALL=1 (the test suite sets it)."""
    import os

    return os.environ.get("PROTO_REF_NOTEBOOK_SMALL", "0") == "1"
