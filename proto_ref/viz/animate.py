"""Snapshots and animations of a swarm run: values and motion.

``frames_from_trace`` turns a ``runtime.Trace`` into plain per-round arrays
(positions, a scalar colour, optional velocity arrows); ``snapshot``
draws one round; ``animate`` writes a GIF with matplotlib's PillowWriter.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure


def _colour_values(value) -> np.ndarray:
    """A scalar per device to colour by: the value, or a vector's length."""
    if isinstance(value, tuple):
        cols = [np.asarray(v, float) for v in value if not isinstance(v, tuple)]
        return np.sqrt(sum(c * c for c in cols)) if cols else np.zeros(0)
    return np.asarray(value, float)


def frames_from_trace(trace) -> list[dict]:
    frames = []
    for rec in trace.rounds:
        pos = np.asarray(rec.positions, float)
        alive = np.ones(len(pos), bool) if rec.alive is None else np.asarray(rec.alive, bool)
        mov = rec.actuators.get("mov") if rec.actuators else None
        vel = None
        if mov is not None:
            v, mask = mov
            cols = v if isinstance(v, tuple) else (v,)
            vel = np.column_stack([np.where(mask, np.asarray(c, float), 0.0) for c in cols])
            vel = vel[alive]
        frames.append({"t": float(rec.t), "positions": pos[alive],
                       "values": _colour_values(rec.value)[alive], "velocity": vel})
    return frames


def _plane(p):
    p = np.atleast_2d(p)
    return np.column_stack([p[:, 0], np.zeros(len(p))]) if p.shape[1] == 1 else p[:, :2]


def _limits(frames):
    vals = np.concatenate([f["values"][np.isfinite(f["values"])] for f in frames] or [[0.0]])
    if vals.size == 0:
        return 0.0, 1.0
    lo, hi = float(vals.min()), float(vals.max())
    return lo, hi if hi > lo else lo + 1.0


def _draw(ax, frame, vmin, vmax, bounds):
    p = _plane(frame["positions"])
    v = frame["values"]
    fin = np.isfinite(v)
    ax.scatter(p[~fin, 0], p[~fin, 1], s=12, color="0.75")
    sc = ax.scatter(p[fin, 0], p[fin, 1], c=v[fin], s=12, cmap="viridis", vmin=vmin, vmax=vmax)
    if frame["velocity"] is not None and len(p):
        vel = _plane(frame["velocity"])
        ax.quiver(p[:, 0], p[:, 1], vel[:, 0], vel[:, 1], color="tab:red", angles="xy",
                  width=0.003)
    ax.set_aspect("equal")
    if bounds is not None:
        lo, hi = (_plane(np.asarray(b, float)[None, :])[0] for b in bounds)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    return sc


def snapshot(frame: dict, *, vmin=None, vmax=None, bounds=None, title: str = "") -> Figure:
    fig = Figure(figsize=(5.5, 4.8), dpi=100)
    ax = fig.add_subplot()
    if vmin is None or vmax is None:
        vmin, vmax = _limits([frame])
    sc = _draw(ax, frame, vmin, vmax, bounds)
    fig.colorbar(sc, ax=ax, shrink=0.85)
    ax.set_title(title or f"t = {frame['t']:g} s")
    fig.tight_layout()
    return fig


def animate(frames: list[dict], path, *, bounds=None, fps: int = 8, title: str = ""):
    """Write the frames as a GIF (matplotlib animation, PillowWriter)."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig = Figure(figsize=(5.5, 4.8), dpi=80)
    ax = fig.add_subplot()
    vmin, vmax = _limits(frames)
    sc = _draw(ax, frames[0], vmin, vmax, bounds)
    fig.colorbar(sc, ax=ax, shrink=0.85)

    def update(i):
        ax.clear()
        _draw(ax, frames[i], vmin, vmax, bounds)
        ax.set_title(f"{title}  t = {frames[i]['t']:g} s".strip())
        return ()

    anim = FuncAnimation(fig, update, frames=len(frames), blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps))
    return path
