"""The run player: one self-contained HTML page that plays a run.

The reference (the fine mesh) and the swarm side by side or overlaid, one
colour scale per layer for both, a time slider, perturbations marked on
the timeline, hover for a device's values and click to pin it. The
JavaScript and CSS are package data files beside this module, inlined
into the page, so it opens offline: no network, no CDN.

``section(run)`` is the fragment the compare report embeds;
``page(run)`` a whole page for ``run --html``.
"""

from __future__ import annotations

import html
import json
from importlib import resources

from .pack import MAX_MESH_POINTS, MAX_ROUNDS, Layer, Run, dequantise, pack, quantise

__all__ = ["Layer", "Run", "from_frames", "pack", "quantise", "dequantise", "section", "page",
           "MAX_ROUNDS", "MAX_MESH_POINTS"]


def _asset(name: str) -> str:
    return resources.files(__package__).joinpath(name).read_text(encoding="utf-8")


def _script_json(doc: dict) -> str:
    # inside <script> only "</" can end the element early; "<!--" would
    # open a comment state in old parsers
    return json.dumps(doc, separators=(",", ":"), allow_nan=False) \
        .replace("</", "<\\/").replace("<!--", "<\\!--")


def section(run: Run, *, max_rounds: int = MAX_ROUNDS,
            max_mesh_points: int = MAX_MESH_POINTS, sampled_of: int | None = None) -> str:
    """The player as an HTML fragment (data, style and script inline).

    ``sampled_of``: how many rounds the run had, when ``run`` holds a
    sample of them already (the page says so).
    """
    doc = pack(run, max_rounds=max_rounds, max_mesh_points=max_mesh_points)
    total = max(sampled_of or 0, doc["meta"]["rounds_total"])
    note = ""
    if len(doc["rounds"]) < total:
        note = (f"<p class=pp-note>{len(doc['rounds'])} of {total} rounds shown, evenly "
                "spread with every perturbation kept (raise the limit with "
                "--player-rounds).</p>")
    return (f"<section class=pp-section><h2>Player</h2>{note}"
            f"<style>{_asset('player.css')}</style>"
            "<div id=proto-player></div>"
            f"<script type=application/json id=proto-player-data>{_script_json(doc)}</script>"
            f"<script>{_asset('player.js')}</script></section>")


def from_frames(fr, *, title: str, platform: str, range: float, bounds) -> Run:
    """A ``Run`` from ``compare.frames.Frames`` (plain arrays per round)."""
    layers = []
    for L in fr.layers:
        kind = L.kind if L.kind in ("scalar", "boolean") else "vector"
        sw, at, me = L.swarm, L.ref_at, L.mesh
        if kind == "vector":
            if sw.ndim != 3:   # a one-element tuple: nothing to draw as an arrow
                kind = "scalar"
            else:
                sw, at, me = (None if a is None else _planar(a) for a in (sw, at, me))
        layers.append(Layer(L.name, L.label, kind, sw, me, at))
    return Run(title=title, platform=platform, range=range, bounds=tuple(bounds),
               rounds=fr.rounds, t=fr.t, swarm_positions=fr.positions, layers=layers,
               mesh_positions=fr.mesh_positions, alive=fr.alive,
               perturbations=list(fr.perturbations), error=dict(fr.error))


def _planar(a):
    """The first two components (the player draws arrows in the plane)."""
    import numpy as np

    out = np.zeros(a.shape[:-1] + (2,))
    out[..., :min(2, a.shape[-1])] = a[..., :2]
    return out


def page(run: Run, **limits) -> str:
    """A whole page holding only the player."""
    title = html.escape(run.title)
    return (f"<!doctype html><html><head><meta charset=utf-8><title>{title}</title>"
            "<style>body{font-family:sans-serif;margin:1em 2em}</style></head><body>"
            f"<h1>{title}</h1>{section(run, **limits)}</body></html>\n")
