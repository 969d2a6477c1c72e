"""Theoretical anchors the paper's figures can be checked against, measured
by our code on our runs.

* Greedy progress per hop at 15 expected neighbours (Kleinrock and
  Silvester: about 0.78 of the range), on our placement and unit disk.
* The CRF-Gradient rise rate, r / (12 dt) in the library's distance-to,
  read from the increments of the swarm's estimates after the source of
  Fig. 12 jumps away.
* The overestimate of distance-to against the straight-line distance far
  from the source at 15, 20 and 30 expected neighbours (the literature:
  about 3-5 %, 2 % and under 1 %).
"""

from __future__ import annotations

import math
import time

import numpy as np

from . import measures as M
from .experiments import _row, _setting

KLEINROCK_SILVESTER = 0.78
LITERATURE_OVERESTIMATE = {15: "≈ 3–5 %", 20: "≈ 2 %", 30: "< 1 %"}


def _square(side: float, count: int, neighbours: float, rounds: int, source=None,
            move=None) -> dict:
    """A square scenario (a dict for the loader) with a source disk in a corner."""
    sc = {"name": "theory", "seed": 7, "platform": "sim", "rounds": rounds,
          "manifold": {"kind": "box", "lo": [0.0, 0.0], "hi": [side, side]},
          "devices": {"count": count, "neighbours": neighbours},
          "sensors": {"sense1": {"region": {"shape": "disk",
                                            "center": source or [0.1 * side, 0.9 * side],
                                            "radius": 0.1 * side}}},
          "reference": {"points_per_neighbourhood": 10}}
    if move:
        sc["perturbations"] = [{"round": move[0], "kind": "move-source", "to": move[1]}]
    return sc


def _swarm(program: str, scenario: dict):
    from ..compare.runner import swarm_only

    t0 = time.perf_counter()
    trace, setup = swarm_only(program, scenario)
    return trace, setup, time.perf_counter() - t0


def hop_progress_rows(small: bool = False, neighbours: float = 15.0) -> list[dict]:
    """Mean greedy progress per hop toward a far corner, in ranges."""
    from ..compare import scenario as S
    from ..compare.runner import _place, resolve

    t0 = time.perf_counter()
    side, count = (40.0, 250) if small else (100.0, 2000)
    setup = resolve(S.load_scenario(_square(side, count, neighbours, 1)))
    pos = _place(setup)
    prog = M.greedy_progress(pos, setup.radius, [side, side], far=3 * setup.radius)
    src = np.linalg.norm(pos - [side, side], axis=1) <= setup.radius
    hops = M.hop_counts(pos, setup.radius, src)
    d = np.linalg.norm(pos - [side, side], axis=1)
    far = np.isfinite(hops) & (d > 0.5 * side)
    per_hop = float(np.mean(d[far] / hops[far]) / setup.radius) if far.any() else None
    return [_row("Fig. 22", f"theory: greedy progress per hop at k={neighbours:g} (ranges)",
                 f"Kleinrock–Silvester ≈ {KLEINROCK_SILVESTER} r", float(np.mean(prog)),
                 _setting(count, setup.radius, setup.neighbours, extra="uniform placement"),
                 time.perf_counter() - t0,
                 note=f"{prog.size} devices 3+ ranges from the target; straight-line distance "
                      f"per hop of the fewest-hop path: {per_hop:.3f} r" if per_hop else None)]


def rise_rate_rows(small: bool = False) -> list[dict]:
    """The CRF rise rate after Fig. 12's source moves, in ranges per round."""
    side, count = (40.0, 160) if small else (100.0, 1000)
    rounds, at = (40, 15) if small else (100, 30)
    k = 1000 * math.pi * 7.5 ** 2 / 100 ** 2          # Fig. 12's density
    sc = _square(side, count, k, rounds, move=(at, [0.9 * side, 0.1 * side]))
    trace, setup, wall = _swarm("(distance-to (sense 1))", sc)
    v = np.array([np.asarray(r.value, float) for r in trace.rounds])
    with np.errstate(invalid="ignore"):       # inf - inf before a device is reached
        dv = np.diff(v[at:], axis=0)
    # a CRF rise adds exactly r/12 per execution; a triangle-inequality step
    # is any other size: the increments of the rising phase are the mode
    rising = dv[np.isfinite(dv) & (dv > 1e-9)] / setup.radius
    rate = float(np.median(rising)) if rising.size else None
    share = float(np.mean(np.abs(rising - 1 / 12) < 1e-6)) if rising.size else 0.0
    return [_row("Fig. 12", "theory: CRF rise per round after the source moves (ranges)",
                 f"r / (12 dt) = {1 / 12:.4f} r", rate,
                 _setting(count, setup.radius, setup.neighbours, extra=f"move at round {at}"),
                 wall, reference=1 / 12,
                 note=f"median of {rising.size} positive increments; {100 * share:.0f} % are "
                      "exactly r/12 (one execution per round)")]


def overestimate_rows(small: bool = False, ks=(15, 20, 30)) -> list[dict]:
    """Distance-to over straight-line distance, far from the source."""
    side, count = (40.0, 160) if small else (100.0, 1200)
    rows = []
    for k in ks:
        sc = _square(side, count, float(k), 25 if small else 60, source=[0.0, 0.0])
        # a quarter disk in the corner, a few devices at the small size
        sc["sensors"]["sense1"]["region"]["radius"] = 0.15 * side
        trace, setup, wall = _swarm("(distance-to (sense 1))", sc)
        est = np.asarray(trace.final.value, float)
        region = setup.scenario.sensors["sense1"].region
        true = np.asarray(region.distance(trace.final.positions), float)
        far = np.isfinite(est) & (true > 0.5 * side)
        over = float(np.mean(est[far] / true[far] - 1.0)) if far.any() else None
        rows.append(_row("Fig. 22", f"theory: distance-to overestimate far from the source, "
                                    f"k={k}", LITERATURE_OVERESTIMATE.get(k, "—"), over,
                         _setting(count, setup.radius, setup.neighbours,
                                  extra=f"{int(far.sum())} devices beyond {0.5 * side:g} m"),
                         wall, note="mean estimate / true − 1, as a fraction"))
    return rows


def theory_rows(small: bool = False) -> list[dict]:
    return [*hop_progress_rows(small), *rise_rate_rows(small), *overestimate_rows(small)]
