"""Pictures like the seed paper's figures, from the arrays of
``proto_ref.analysis.experiments`` (plain arrays in, a Figure out).

* ``quiver_field``   — a vector field on the robots, swarm beside reference (Fig. 10)
* ``snapshots``      — robots at a few rounds with their headings (Figs. 11, 14, 19)
* ``series``         — a quantity over rounds, an event marked (Figs. 11, 14, 17)
* ``magnitudes``     — force magnitude histograms at two densities (Fig. 13)
* ``scatter3d``      — robots and headings in 3D (Fig. 15)
* ``trajectories``   — paths of chosen robots over the others (Figs. 18, 20, 24)
* ``ratio_vs_shortest`` — actual / shortest path against the shortest (Fig. 24b)

Figs. 22 and 23 use ``figures.error_vs_distance`` and ``figures.agreement_bands``.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle


def _xy(v) -> np.ndarray:
    """The first two columns of an (n, d) array or of a runtime tuple of columns."""
    if isinstance(v, tuple):
        v = np.column_stack([np.asarray(c, float) for c in v])
    m = np.asarray(v, float)
    return m[:, :2] if m.ndim == 2 else np.column_stack([m, np.zeros_like(m)])


def _unit(v) -> np.ndarray:
    v = _xy(v)
    n = np.linalg.norm(v, axis=1, keepdims=True)
    return np.where(n > 1e-12, v / np.where(n > 1e-12, n, 1.0), 0.0)


def _region(ax, spec, **kw):
    """Draw a disk region given as its ``to_dict()``."""
    if spec and spec.get("shape") == "disk":
        ax.add_patch(Circle(spec["center"][:2], spec["radius"], fill=False, lw=1.5, **kw))


def quiver_field(positions, swarm, reference=None, title: str = "") -> Figure:
    """Unit arrows of the swarm's field (and the reference's, beside it)."""
    panels = [("swarm", swarm)] + ([("reference", reference)] if reference is not None else [])
    fig = Figure(figsize=(4.2 * len(panels), 4.2), dpi=100)
    p = _xy(positions)
    for i, (label, v) in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), i + 1)
        u = _unit(v)
        ax.quiver(p[:, 0], p[:, 1], u[:, 0], u[:, 1], angles="xy", scale=40, width=0.003,
                  color="tab:red" if label == "swarm" else "tab:blue")
        ax.set_aspect("equal")
        ax.set_title(f"{title} — {label}" if title else label, fontsize=9)
    fig.tight_layout()
    return fig


def snapshots(frames, titles=(), velocities=None, highlight=None, regions=(),
              suptitle: str = "") -> Figure:
    """Robots at a few rounds: ``frames`` a list of (n, d) positions,
    ``velocities`` matching headings (arrows), ``highlight`` a mask drawn
    orange, ``regions`` disk specs drawn on every panel."""
    fig = Figure(figsize=(3.4 * len(frames), 3.5), dpi=100)
    for i, pos in enumerate(frames):
        ax = fig.add_subplot(1, len(frames), i + 1)
        p = _xy(pos)
        ok = np.isfinite(p).all(axis=1)
        hl = np.zeros(len(p), bool) if highlight is None else np.asarray(highlight, bool)[:len(p)]
        ax.scatter(p[ok & ~hl, 0], p[ok & ~hl, 1], s=3, color="tab:blue")
        ax.scatter(p[ok & hl, 0], p[ok & hl, 1], s=8, color="tab:orange")
        if velocities is not None:
            u = _unit(velocities[i])
            ax.quiver(p[ok, 0], p[ok, 1], u[ok, 0], u[ok, 1], angles="xy", scale=45,
                      width=0.003, color="0.3")
        for spec, colour in regions:
            _region(ax, spec, color=colour)
        ax.set_aspect("equal")
        if i < len(titles):
            ax.set_title(titles[i], fontsize=9)
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    fig.tight_layout()
    return fig


def series(values, ylabel: str, marks=(), title: str = "", hline=None) -> Figure:
    """One quantity over rounds; ``marks`` rounds get a vertical line."""
    fig = Figure(figsize=(6, 3.2), dpi=100)
    ax = fig.add_subplot()
    ax.plot(np.arange(len(values)), np.asarray(values, float), lw=1.5)
    for m in marks:
        ax.axvline(m, color="tab:red", lw=1, alpha=0.7)
    if hline is not None:
        for h in np.atleast_1d(hline):
            ax.axhline(h, color="0.4", ls="--", lw=1)
    ax.set_xlabel("round")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def magnitudes(samples: dict, title: str = "") -> Figure:
    """Overlaid histograms of |force| per label (Fig. 13's two densities)."""
    fig = Figure(figsize=(6, 3.4), dpi=100)
    ax = fig.add_subplot()
    hi = max(float(np.nanmax(v)) for v in samples.values())
    bins = np.linspace(0, hi, 30)
    for label, v in samples.items():
        ax.hist(np.asarray(v, float), bins=bins, alpha=0.55, density=True, label=str(label))
    ax.set_xlabel("|force| (mov)")
    ax.set_ylabel("density")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    return fig


def scatter3d(positions, velocities=None, title: str = "") -> Figure:
    """Robots in 3D, with heading arrows (Fig. 15)."""
    fig = Figure(figsize=(5, 4.6), dpi=100)
    ax = fig.add_subplot(projection="3d")
    p = np.asarray(positions, float)
    ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=4, color="tab:blue")
    if velocities is not None:
        v = np.asarray(velocities, float)
        n = np.linalg.norm(v, axis=1, keepdims=True)
        u = np.where(n > 1e-12, v / np.where(n > 1e-12, n, 1.0), 0.0)
        span = float(np.ptp(p, axis=0).max()) / 25
        ax.quiver(p[:, 0], p[:, 1], p[:, 2], u[:, 0], u[:, 1], u[:, 2], length=span,
                  color="tab:red", linewidth=0.6)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def trajectories(paths, background=None, regions=(), title: str = "") -> Figure:
    """Paths (each an (T, d) array) over the other robots' positions."""
    fig = Figure(figsize=(5, 4.6), dpi=100)
    ax = fig.add_subplot()
    if background is not None:
        b = _xy(background)
        ok = np.isfinite(b).all(axis=1)
        ax.scatter(b[ok, 0], b[ok, 1], s=3, color="0.7")
    for i, path in enumerate(paths):
        q = _xy(path)
        q = q[np.isfinite(q).all(axis=1)]
        if len(q):
            ax.plot(q[:, 0], q[:, 1], lw=1.2)
            ax.plot(q[0, 0], q[0, 1], "o", ms=3, color="k")
    for spec, colour in regions:
        _region(ax, spec, color=colour)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def ratio_vs_shortest(shortest, ratio, title: str = "") -> Figure:
    """Actual / shortest path against the shortest path (Fig. 24b)."""
    fig = Figure(figsize=(5, 3.6), dpi=100)
    ax = fig.add_subplot()
    ax.scatter(np.asarray(shortest, float), np.asarray(ratio, float), s=16, color="tab:red")
    ax.axhline(1.0, color="0.4", ls="--", lw=1)
    ax.set_xlabel("shortest path (m)")
    ax.set_ylabel("actual / shortest")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def tidy_log_axes(ax, xticks=None):
    """A log-scale plot readable: major ticks at ``xticks`` written as plain
    numbers (no overlapping 10^x minor labels), and the legend outside the
    axes on the right, where it covers no data."""
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    if xticks is not None:
        ax.xaxis.set_major_locator(FixedLocator(sorted(float(t) for t in xticks)))
        fmt = ScalarFormatter()
        fmt.set_scientific(False)
        ax.xaxis.set_major_formatter(fmt)
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax.tick_params(axis="x", labelsize=8)
    if ax.get_legend() is not None or ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.figure.tight_layout()
    return ax
