"""Self-healing bounds: rounds to re-settle after a source move against the diameter.

The paper claims CRF-Gradient ``distance-to`` heals in O(diameter / c)
rounds (Fig. 12: 74 rounds on ~19 hops). ``healing_sweep`` moves the
source across square boxes of growing side at a fixed expected
neighbourhood size, so the diameter in hops D/r grows while everything
local stays the same, and reads the settle rounds of the swarm and of the
continuous reference from ``compare`` (``compare.metrics.settle_epoch``:
each run against its own settled value, the same criterion for both, so
the two counts are comparable; docs/report-schema.md). ``fit_linear`` fits
rounds ≈ a·D/r + b; ``plot_healing`` draws it beside the proved bound
``B = 12·D/r + 2·D/r + 6`` (docs/semantics.md §8.1: rising at r/12 per
round, falling at one hop per two rounds, plus a constant).

Run ``python -m proto_ref.analysis.healing`` to print the table.
"""

from __future__ import annotations

import math

import numpy as np

from .fits import format_table, least_squares_line

HEALING_COLUMNS = ("size", "seed", "devices", "range", "hops", "move_round", "first_converged",
                   "settle_rounds", "reference_settle_rounds", "bound", "wall_s")

# The base of every box: examples/distance-to.toml's 40 m box holds 150
# devices at 15 expected neighbours; boxes keep that density.
_BASE_SIDE, _BASE_COUNT = 40.0, 150


def bound_rounds(hops) -> float:
    """The healing bound B = 12·D/r + 2·D/r + 6 for D/r = ``hops``."""
    return 12.0 * hops + 2.0 * hops + 6.0


def healing_scenario(size: float, *, neighbours: float = 15.0, seed: int = 0,
                     source_radius: float = 4.0, tolerance: float = 0.05) -> dict:
    """A ``size`` × ``size`` box at the density of examples/distance-to.toml.

    The source disk (a fixed radius, so it holds the same number of devices
    at every size) starts at 20 % of the diagonal and jumps to 75 %, so the
    distance it moves grows with the box. The move waits until the first
    gradient has settled; the run then leaves room for several times the
    expected healing time (about two rounds per hop) but stays well under
    the bound.
    """
    count = max(8, round(_BASE_COUNT * (size / _BASE_SIDE) ** 2))
    range_ = math.sqrt(neighbours * size * size / (math.pi * count))
    hops = math.sqrt(2.0) * size / range_
    move = int(math.ceil(3 * hops)) + 15
    rounds = move + int(math.ceil(5 * hops)) + 30
    return {
        "name": f"healing-{size:g}", "seed": seed, "platform": "sim", "rounds": rounds,
        "description": f"{size:g} m box, {count} devices, ~{neighbours:g} expected neighbours;"
                       f" the source jumps at round {move}",
        "manifold": {"kind": "box", "lo": [0.0, 0.0], "hi": [float(size), float(size)]},
        "devices": {"count": count, "neighbours": float(neighbours)},
        "placement": {"kind": "uniform"},
        "sensors": {"sense1": {"region": {"shape": "disk", "center": [0.2 * size, 0.2 * size],
                                          "radius": float(source_radius)}}},
        "perturbations": [{"round": move, "kind": "move-source", "sensor": "sense1",
                           "to": [0.75 * size, 0.75 * size]}],
        "reference": {"points_per_neighbourhood": 60, "refine": True},
        "outputs": [{"name": "value", "covariate": "source", "tolerance": tolerance}],
    }


def healing_sweep(sizes=(20, 40, 60, 80), seeds=(0, 1), *, program="examples/distance-to.proto",
                  neighbours: float = 15.0, executor=None, workers=None, scheduler=None,
                  dask_local=None, out=None, **scenario_args) -> list[dict]:
    """Settle rounds after a source move on boxes of side ``sizes`` (m).

    The runs are cells of a sweep (``proto_ref.sweep``): a local process
    pool by default, or ``executor="serial"``, or Dask (``scheduler``,
    ``dask_local``); ``out`` keeps them for a rerun.

    Returns:
        One row per (size, seed): ``size``, ``seed``, ``devices``, ``range``,
        ``hops`` (diagonal / range, D/r), ``move_round``, ``settle_rounds``
        (swarm; None if it never converged), ``reference_settle_rounds``,
        ``first_converged`` (whether the first gradient had converged when
        the source moved: the move must come after it), ``epoch_rounds``,
        ``bound`` (B for that D/r) and ``wall_s``.
    """
    from ..sweep.engine import run_scenarios

    cells = [({"size": size, "seed": seed},
              healing_scenario(size, neighbours=neighbours, seed=seed, **scenario_args))
             for size in sizes for seed in seeds]
    result = run_scenarios(program, cells, out, executor=executor, workers=workers,
                           scheduler=scheduler, dask_local=dask_local)
    rows = []
    for t in result.tasks:
        rows.append(_healing_row(t.values["size"], t.values["seed"], result.store.get(t.id)))
    return rows


def _healing_row(size, seed, rec) -> dict:
    """One run's row from its sweep cell: the first output's move-source epoch."""
    if rec["status"] != "ok":
        raise RuntimeError(f"the {size:g} m run (seed {seed}) failed: {rec['error']}")
    first = rec["rows"][0]
    settle = rec["details"][first["output"]]["settle_rounds"] or []
    moved = [s for s in settle if s["perturbation"] == "move-source"]
    if not moved:
        raise RuntimeError(f"the {size:g} m run reports no move-source epoch")
    hops = math.sqrt(2.0) * size / first["range"]
    return {"size": size, "seed": seed, "devices": first["devices"], "range": first["range"],
            "hops": hops, "move_round": moved[0]["after_round"],
            "first_converged": bool(settle[0].get("converged")
                                    and settle[0].get("reference_converged")),
            "settle_rounds": moved[0]["rounds"],
            "reference_settle_rounds": moved[0]["reference_rounds"],
            "epoch_rounds": moved[0]["epoch_rounds"], "bound": bound_rounds(hops),
            "wall_s": rec["wall_s"]}


def fit_linear(rows, x="hops", y="settle_rounds") -> dict:
    """Fit ``y ≈ slope · x + intercept`` (rounds per hop and a constant).

    Rows where ``y`` is None (never settled) are left out and counted in
    ``dropped``. Returns ``slope`` (a), ``intercept`` (b), their standard
    errors, ``residuals`` (one per used row), ``r2``, ``n``, ``dropped``,
    and ``bound_slope`` (14, the bound's rounds per hop) for comparison.
    """
    used = [r for r in rows if r.get(y) is not None]
    fit = least_squares_line([r[x] for r in used], [r[y] for r in used])
    return {**fit, "dropped": len(rows) - len(used), "bound_slope": 14.0}


def residual_table(rows) -> list[dict]:
    """Per run: the swarm's and the reference's residual against their
    linear fits (None where a run never settled)."""
    out = [{k: r[k] for k in ("size", "seed", "hops", "settle_rounds", "reference_settle_rounds")}
           for r in rows]
    for key, col in (("settle_rounds", "swarm_residual"),
                     ("reference_settle_rounds", "reference_residual")):
        residuals = iter(fit_linear(rows, y=key)["residuals"])
        for r, o in zip(rows, out):
            o[col] = next(residuals) if r[key] is not None else None
    return out


def plot_healing(rows, ax=None):
    """Settle rounds against D/r for the swarm and the reference, the linear
    fits, and the bound B = 14·D/r + 6. Returns the axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    hops = np.array([r["hops"] for r in rows], float)
    grid = np.linspace(0.0, hops.max() * 1.05, 50)
    for key, label, marker in (("settle_rounds", "swarm", "o"),
                               ("reference_settle_rounds", "reference", "s")):
        pts = [(r["hops"], r[key]) for r in rows if r[key] is not None]
        if not pts:
            continue
        line = ax.scatter(*zip(*pts), marker=marker, label=label)
        if len({p[0] for p in pts}) >= 2:
            fit = fit_linear(rows, y=key)
            ax.plot(grid, fit["slope"] * grid + fit["intercept"], "--",
                    color=line.get_facecolor()[0], label=f"{label} fit {fit['slope']:.2f}·D/r + {fit['intercept']:.1f}")
    ax.plot(grid, bound_rounds(grid), "k-", lw=1, label="bound 12·D/r + 2·D/r + 6")
    ax.set_xlabel("diameter in hops D/r")
    ax.set_ylabel("rounds to settle after the move")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize="small")
    return ax


def main() -> None:
    rows = healing_sweep()
    print(format_table(rows, HEALING_COLUMNS))
    for key in ("settle_rounds", "reference_settle_rounds"):
        fit = fit_linear(rows, y=key)
        print(f"\n{key} ≈ {fit['slope']:.3f}·D/r + {fit['intercept']:.2f} "
              f"(slope ± {fit['slope_stderr']:.3f}, r² = {fit['r2']:.3f}, {fit['n']} runs, "
              f"{fit['dropped']} never settled; the bound's slope is 14)")


if __name__ == "__main__":
    main()
