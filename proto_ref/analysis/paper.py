"""A few rows of the paper's experiments (docs: PAPER-EXPERIMENTS.md), ours beside theirs.

``paper_table()`` runs the bundled scenarios of Fig. 12 (self-healing
settle rounds), Fig. 16 (dilate at 100 and 1,000 robots) and Fig. 22
(SwarmBot distance-to against true distance). ``small=True`` shrinks the
device counts (keeping the density) so a test runs them in seconds; the
paper's figure is then beside a smaller experiment, which the ``setting``
column says.

Run ``python -m proto_ref.analysis.paper`` to print the table.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from ..compare.runner import compare
from .fits import format_table, least_squares_line

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
PAPER_COLUMNS = ("figure", "quantity", "paper", "ours", "reference", "setting", "wall_s")


def _run(program, scenario, **overrides):
    t0 = time.perf_counter()
    rep = compare(str(EXAMPLES / program), str(EXAMPLES / "paper" / scenario), **overrides)
    return rep, time.perf_counter() - t0


def _setting(rep) -> str:
    d = rep.data["scenario"]["devices"]
    return f"{d['count']} devices, k≈{d['neighbours']:.1f}, {rep.data['scenario']['platform']}"


def fig12_rows(small: bool = False) -> list[dict]:
    """Rounds to re-settle after the source jumps (paper: 74 on ~19 hops)."""
    # Small: a quarter of the devices at the same density (half the hops).
    over = {"count": 250, "neighbours": 1000 * math.pi * 7.5 ** 2 / 100 ** 2} if small else {}
    rep, wall = _run("distance-to.proto", "fig12-source-move.toml", **over)
    moved = [s for s in rep.outputs[0]["settle_rounds"] if s["perturbation"]][0]
    setting = f"{_setting(rep)}, {moved['diameter_hops']} hops across"
    return [{"figure": "Fig. 12", "quantity": "rounds to settle after the source moves",
             "paper": 74, "ours": moved["rounds"], "reference": moved["reference_rounds"],
             "setting": setting, "wall_s": wall}]


def fig16_rows(small: bool = False) -> list[dict]:
    """Dilate agreement with the 0.5 m disk at 100 and 1,000 robots."""
    rows = []
    for scenario, over in (("fig16-dilate-100.toml", {}),
                           ("fig16-dilate-1000.toml", {"count": 300} if small else {})):
        rep, wall = _run("dilate.proto", scenario, **over)
        out = rep.outputs[0]
        rows.append({"figure": "Fig. 16", "quantity": "in/out agreement of green with the reference",
                     "paper": "agrees at both densities", "ours": out["agreement"],
                     "reference": 1.0 - out["reference_self_error"],
                     "setting": _setting(rep), "wall_s": wall})
    return rows


def fig22_rows(small: bool = False) -> list[dict]:
    """SwarmBot distance estimates against the true distance to the leader.

    The paper shows estimates close to the truth that grow into
    overestimates over four hops; ours: the mean ratio estimate / truth in
    the nearest and farthest populated bands, the band of the largest mean
    error, and the least-squares slope of the band mean errors over true
    distance (positive: a growing overestimate).
    """
    # Already small (40 robots): ``small`` changes nothing here.
    rep, wall = _run("elect-leader-distance.proto", "fig22-swarmbot-pen.toml")
    out = rep.outputs[0]
    bins = [b for b in out["bins"] if b["count"] and b["mean_ratio"] is not None]
    growth = least_squares_line([b["mean_true"] for b in bins], [b["mean_error"] for b in bins])
    worst = max(bins, key=lambda b: b["mean_error"])
    base = {"figure": "Fig. 22", "reference": None, "setting": _setting(rep), "wall_s": wall}

    def band(b):
        return f"{b['lo']:.2f}-{b['hi']:.2f} m, {b['count']} robots"

    return [
        {**base, "quantity": "mean error of the estimate (m; > 0: overestimate)",
         "paper": "overestimates", "ours": out["mean_error"]},
        {**base, "quantity": f"mean estimate / true distance, nearest band ({band(bins[0])})",
         "paper": "close to 1", "ours": bins[0]["mean_ratio"]},
        {**base, "quantity": f"mean estimate / true distance, farthest band ({band(bins[-1])})",
         "paper": "overestimate (> 1)", "ours": bins[-1]["mean_ratio"]},
        {**base, "quantity": f"largest band mean error (m) ({band(worst)})",
         "paper": None, "ours": worst["mean_error"]},
        {**base, "quantity": "slope of band mean error over true distance (m/m)",
         "paper": "grows over 4 hops (> 0)", "ours": growth["slope"]},
    ]


def paper_table(small: bool = False) -> list[dict]:
    """Rows ``figure``, ``quantity``, ``paper``, ``ours``, ``reference`` (the
    continuous reference's own figure where there is one), ``setting`` and
    ``wall_s`` for Fig. 12, Fig. 16 and Fig. 22 from the bundled examples."""
    return [*fig12_rows(small), *fig16_rows(small), *fig22_rows(small)]


def main() -> None:
    print(format_table(paper_table(), PAPER_COLUMNS))


if __name__ == "__main__":
    main()
