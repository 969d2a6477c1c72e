"""The comparison report's pictures (matplotlib, Agg-safe).

Each function takes plain arrays / dicts (no proto-ref objects) and
returns a ``matplotlib.figure.Figure``; the report saves them as PNG.

* ``error_over_time``   — per-round error with perturbations marked
* ``error_vs_distance`` — estimate against true distance (paper Fig. 22)
* ``agreement_bands``   — Boolean agreement per distance band (Fig. 23c)
* ``side_by_side``      — the reference field and the swarm on the manifold
"""

from __future__ import annotations

import io
import weakref

import numpy as np
from matplotlib import rcParams
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

_METRIC_LABEL = {
    "mean_relative_error": "mean |e| / range",
    "p95_relative_error": "95th pct |e| / range",
    "agreement": "fraction agreeing",
    "mean_angle_error": "mean angle error (rad)",
    "wasserstein": "sliced Wasserstein (m)",
}


def _figure(figsize, **kw) -> Figure:
    """A Figure with its Agg canvas from the start: the layout pass and the
    PNG then share one renderer (and its text-metrics cache) instead of each
    making its own."""
    fig = Figure(figsize=figsize, dpi=100, **kw)
    FigureCanvasAgg(fig)
    _MADE_HERE.add(fig)
    return fig


_MADE_HERE: weakref.WeakSet = weakref.WeakSet()


# savefig's own settings at matplotlib's defaults: savefig then writes what
# the Agg canvas prints (same bytes), after a layout draw of its own first
_SAVEFIG_DEFAULTS = (("savefig.dpi", "figure"), ("savefig.facecolor", "auto"),
                     ("savefig.edgecolor", "auto"), ("savefig.bbox", None),
                     ("savefig.transparent", False))


def png_bytes(fig) -> bytes:
    """The figure as PNG bytes, as ``fig.savefig(buf, format="png")`` writes
    them. A figure of this module (its Agg canvas made with it) is printed
    straight from its canvas: one draw, where savefig first draws it once
    more, text and all, only to run a layout engine (constrained layout runs
    in the one draw; a tight layout ran when the figure was built)."""
    buf = io.BytesIO()
    if fig in _MADE_HERE and isinstance(fig.canvas, FigureCanvasAgg) and all(
            rcParams[k] == v for k, v in _SAVEFIG_DEFAULTS):
        fig.canvas.print_png(buf)
    else:
        fig.savefig(buf, format="png")
    return buf.getvalue()


def error_over_time(rounds, curves: dict, perturbations=(), title: str = "") -> Figure:
    """``curves``: label → per-round values (None/nan gaps allowed)."""
    fig = _figure((7, 3.6))
    ax = fig.add_subplot()
    for label, ys in curves.items():
        y = np.array([np.nan if v is None else v for v in ys], float)
        style = "--" if "reference" in label else "-"
        ax.plot(rounds, y, style, label=label, lw=1.4)
    for i, p in enumerate(perturbations):
        ax.axvline(p, color="tab:red", lw=1, alpha=0.7,
                   label="perturbation" if i == 0 else None)
    ax.set_xlabel("round")
    ax.set_ylabel("error")
    ax.set_title(title or "error over time")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def error_vs_distance(distance, estimate, reference=None, title: str = "",
                      xlabel: str = "true distance to source",
                      reference_label: str = "reference", diagonal: bool = True,
                      ylabel: str = "value") -> Figure:
    """Scatter of the swarm's estimate against a covariate (true distance,
    as Fig. 22), with the reference read at the same devices; the line
    y = x only where it means agreement (``diagonal``: a distance-like
    output, or the reference value on the x axis)."""
    fig = _figure((5.2, 4.4))
    ax = fig.add_subplot()
    d = np.asarray(distance, float)
    e = np.asarray(estimate, float)
    ok = np.isfinite(d) & np.isfinite(e)
    ax.scatter(d[ok], e[ok], s=9, color="tab:red", alpha=0.7, label="swarm estimate")
    if reference is not None:
        r = np.asarray(reference, float)
        okr = np.isfinite(d) & np.isfinite(r)
        ax.scatter(d[okr], r[okr], s=4, color="tab:blue", alpha=0.5, label=reference_label)
    if ok.any() and diagonal:
        lo, hi = float(min(0.0, np.nanmin(d[ok]))), float(np.nanmax(d[ok]))
        ax.plot([lo, hi], [lo, hi], color="0.3", lw=1, label="y = x (exact agreement)")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title or "estimate vs true distance")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def agreement_bands(bins: list, title: str = "", xlabel: str = "true distance band") -> Figure:
    """Bar per covariate band: the fraction of devices agreeing (Fig. 23c)."""
    fig = _figure((6, 3.6))
    ax = fig.add_subplot()
    lo = np.array([b["lo"] for b in bins], float)
    hi = np.array([b["hi"] for b in bins], float)
    ag = np.array([np.nan if b.get("agreement") is None else b["agreement"] for b in bins])
    ax.bar(lo, np.nan_to_num(ag, nan=0.0), width=(hi - lo) * 0.9, align="edge",
           color="tab:green", alpha=0.8)
    for x, a, b in zip(lo, ag, bins):
        if b.get("count"):
            ax.text(x, min(np.nan_to_num(a) + 0.02, 1.02), str(b["count"]), fontsize=6)
    ax.set_ylim(0, 1.08)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("P(correct decision)")
    ax.set_title(title or "Boolean agreement per band")
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return fig


def _plane(p: np.ndarray) -> np.ndarray:
    p = np.atleast_2d(np.asarray(p, float))
    if p.shape[1] == 1:
        return np.column_stack([p[:, 0], np.zeros(len(p))])
    return p[:, :2]


def _finite_limits(*arrays):
    vals = np.concatenate([np.asarray(a, float).ravel() for a in arrays])
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return 0.0, 1.0
    lo, hi = float(vals.min()), float(vals.max())
    return (lo, hi if hi > lo else lo + 1.0)


def arrow_scale(mv, dv, bounds, mp, dp) -> float:
    """Vector units per plot unit shared by both panels: the largest finite
    arrow of either spans a twentieth of the plot."""
    mags = np.concatenate([np.hypot(mv[:, 0], mv[:, 1]), np.hypot(dv[:, 0], dv[:, 1])])
    mags = mags[np.isfinite(mags)]
    top = float(mags.max()) if mags.size and mags.max() > 0 else 1.0
    if bounds is not None:
        lo, hi = (_plane(np.asarray(b)[None, :])[0] for b in bounds)
        span = float(np.max(hi - lo))
    else:
        pts = np.vstack([mp, dp])
        span = float(np.ptp(pts, axis=0).max()) if len(pts) else 1.0
    return top / (max(span, 1e-12) / 20.0)


def side_by_side(mesh_pos, mesh_val, dev_pos, dev_val, title: str = "",
                 bounds=None, vectors: bool = False, left_label: str = "reference") -> Figure:
    """The reference on its mesh and the swarm on its devices, same colours.

    Scalars are coloured (infinite values grey); vectors are arrows. 3D
    positions are projected on the first two axes.
    """
    fig = _figure((10, 4.4), layout="constrained")
    axes = [fig.add_subplot(1, 2, i + 1) for i in range(2)]
    if np.atleast_2d(np.asarray(mesh_pos)).shape[1] == 1 and not vectors:
        return _side_by_side_1d(fig, axes, mesh_pos, mesh_val, dev_pos, dev_val, title,
                                left_label)
    mp, dp = _plane(mesh_pos), _plane(dev_pos)
    if vectors:
        mv, dv = _plane(mesh_val), _plane(dev_val)
        step = max(1, len(mp) // 1500)
        # one arrow scale for both panels, so equal lengths mean equal vectors
        scale = arrow_scale(mv, dv, bounds, mp, dp)
        axes[0].quiver(mp[::step, 0], mp[::step, 1], mv[::step, 0], mv[::step, 1],
                       color="tab:blue", angles="xy", scale_units="xy", scale=scale)
        axes[1].quiver(dp[:, 0], dp[:, 1], dv[:, 0], dv[:, 1], color="tab:red", angles="xy",
                       scale_units="xy", scale=scale)
    else:
        mval = np.asarray(mesh_val, float)
        dval = np.asarray(dev_val, float)
        vmin, vmax = _finite_limits(mval, dval)
        size = max(0.5, 4000.0 / max(len(mp), 1))
        for ax, p, v, s in ((axes[0], mp, mval, size), (axes[1], dp, dval, 14)):
            fin = np.isfinite(v)
            ax.scatter(p[~fin, 0], p[~fin, 1], s=s, color="0.75")
            sc = ax.scatter(p[fin, 0], p[fin, 1], c=v[fin], s=s, cmap="viridis",
                            vmin=vmin, vmax=vmax)
        fig.colorbar(sc, ax=axes, shrink=0.85)
    axes[0].set_title(f"{left_label} ({len(mp)} mesh points)")
    axes[1].set_title(f"swarm ({len(dp)} devices)")
    for ax in axes:
        ax.set_aspect("equal")
        if bounds is not None:
            lo, hi = (_plane(np.asarray(b)[None, :])[0] for b in bounds)
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
    if title:
        fig.suptitle(title)
    return fig


def _side_by_side_1d(fig, axes, mesh_pos, mesh_val, dev_pos, dev_val, title,
                     left_label="reference"):
    """On an interval the value is a curve: value against position."""
    mx = np.asarray(mesh_pos, float).reshape(-1)
    dx = np.asarray(dev_pos, float).reshape(-1)
    mv, dv = np.asarray(mesh_val, float), np.asarray(dev_val, float)
    order = np.argsort(mx)
    axes[0].plot(mx[order], mv[order], color="tab:blue", lw=1)
    axes[1].plot(mx[order], mv[order], color="tab:blue", lw=0.8, alpha=0.5, label=left_label)
    axes[1].scatter(dx, dv, s=12, color="tab:red", label="swarm")
    axes[1].legend(fontsize=8)
    axes[0].set_title(f"{left_label} ({len(mx)} mesh points)")
    axes[1].set_title(f"swarm ({len(dx)} devices)")
    for ax in axes:
        ax.set_xlabel("position")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("value")
    if title:
        fig.suptitle(title)
    return fig
