"""Error against device density (paper Sect. 2.1).

The paper states that about 10 expected neighbours is a good threshold for
distance measures: below it the discrete estimate strays from the continuum
quickly, above it extra devices buy little. ``density_sweep`` measures the
swarm's error against the fine-mesh reference at several expected
neighbourhood sizes k (and seeds), ``fit_power_law`` fits error ∝ k^-a, and
``plot_density`` draws it with the reference's own error (the floor below
which a difference means nothing).

Run ``python -m proto_ref.analysis.density`` to print the table.
"""

from __future__ import annotations

import math

import numpy as np

from .fits import format_table, least_squares_line

DENSITY_COLUMNS = ("neighbours", "seed", "devices", "range", "mean_relative_error",
                   "p95_relative_error", "infinite_agreement", "reference_self_error", "wall_s")


def density_sweep(program="examples/distance-to.proto", neighbours=(6, 10, 15, 30, 60),
                  seeds=(0, 1, 2), scenario=None, *, output=None, executor=None, workers=None,
                  scheduler=None, dask_local=None, out=None, **overrides) -> list[dict]:
    """Compare ``program`` with the reference at each expected neighbourhood size and seed.

    The runs are cells of a sweep (``proto_ref.sweep``) over
    ``devices.neighbours`` × ``seed``: they run on a local process pool by
    default, or serially, or on Dask, with the same rows.

    Args:
        program: a Proto file or text.
        neighbours: expected neighbourhood sizes k (the device count stays the
            scenario's, so the range shrinks as k falls).
        seeds: scenario seeds (placement and everything random).
        scenario: a scenario path / TOML / dict (None: the default scenario).
        output: the output to tabulate (None: the first scalar output).
        executor, workers, scheduler, dask_local: where the runs go (see
            ``proto_ref.sweep``).
        out: a directory that keeps the runs (a rerun reads them back).
        **overrides: further ``compare`` overrides (``count``, ``rounds`` ...).

    Returns:
        One row per (k, seed): ``neighbours``, ``seed``, ``devices``,
        ``range``, ``mean_relative_error``, ``p95_relative_error``,
        ``infinite_agreement`` (the fraction of devices that agree with the
        reference on being reachable: below 1 the swarm is cut into pieces
        and the error figures only cover the devices that agree),
        ``reference_self_error``, ``wall_s`` (seconds for the comparison).
    """
    from ..compare.sweep import KEYS
    from ..sweep import run_sweep
    from ..sweep.spec import SweepSpec, scenario_dict, set_key, split

    base = scenario_dict(scenario, str(program))
    for k, v in overrides.items():
        if k not in KEYS:
            raise ValueError(f"unknown override '{k}': expected one of {', '.join(KEYS)}")
        if v is not None:
            set_key(base, split(KEYS[k]), v)
    spec = SweepSpec(program=str(program), base=base, name="density",
                     axes={"devices.neighbours": list(neighbours), "seed": list(seeds)})
    result = run_sweep(spec, out, executor=executor, workers=workers, scheduler=scheduler,
                       dask_local=dask_local)
    cells: dict = {}
    for r in result.rows_with_wall():
        if r["status"] != "ok":
            raise RuntimeError(f"the run at k = {r['devices.neighbours']}, seed {r['seed']} "
                               f"failed: {r['error']}")
        cells.setdefault(r["cell"], []).append(r)
    rows = []
    for cell in sorted(cells):
        out_row = _pick(cells[cell], output)
        rows.append({"neighbours": out_row["devices.neighbours"], "seed": out_row["seed"],
                     "devices": out_row["devices"], "range": out_row["range"],
                     **{key: out_row[key] for key in DENSITY_COLUMNS[4:-1]},
                     "wall_s": out_row["wall_s"]})
    return rows


def _pick(outputs: list[dict], output) -> dict:
    """The first scalar output's row, or the named one's (rows carry
    ``output`` and ``kind``)."""
    for out in outputs:
        name = out.get("output", out.get("name"))
        if (output is None and out["kind"] == "scalar") or name == output:
            return out
    names = ", ".join(f"{o.get('output', o.get('name'))} ({o['kind']})" for o in outputs)
    raise ValueError(f"no {'scalar output' if output is None else repr(output)} "
                     f"among the outputs: {names}")


def _finite_positive(rows, key):
    return [r for r in rows if r.get(key) is not None and math.isfinite(r[key]) and r[key] > 0]


def fit_power_law(rows, x="neighbours", y="mean_relative_error", *, at_least=None,
                  min_agreement=None) -> dict:
    """Fit ``y ≈ prefactor · x^-exponent`` by least squares in log-log.

    Every row is a point (seeds are not averaged first, so their spread
    enters the standard error). Rows whose ``y`` is missing, zero or not
    finite are left out (counted in ``dropped``); ``at_least`` keeps only
    rows with ``x >= at_least`` (the fit above a threshold, e.g. 10);
    ``min_agreement`` keeps only runs whose ``infinite_agreement`` is at
    least that (a swarm cut into pieces reports the error of the devices it
    still reaches, which can look small).

    Returns:
        ``exponent`` (a, positive when the error falls with k),
        ``exponent_stderr``, ``prefactor``, ``r2``, ``n``, ``dropped`` and
        ``residuals`` (of log y).
    """
    if at_least is not None:
        rows = [r for r in rows if r[x] >= at_least]
    if min_agreement is not None:
        rows = [r for r in rows if r["infinite_agreement"] >= min_agreement]
    used = _finite_positive(rows, y)
    line = least_squares_line(np.log([r[x] for r in used]), np.log([r[y] for r in used]))
    return {"exponent": -line["slope"], "exponent_stderr": line["slope_stderr"],
            "prefactor": math.exp(line["intercept"]), "r2": line["r2"], "n": line["n"],
            "dropped": len(rows) - len(used), "residuals": line["residuals"]}


def summarise_density(rows, y="mean_relative_error") -> list[dict]:
    """Per k: mean and spread over seeds, the reference floor, and the ratio
    of the error to the densest setting's (how much more density would buy)."""
    ks = sorted({r["neighbours"] for r in rows})
    out = []
    for k in ks:
        ys = np.array([r[y] for r in rows if r["neighbours"] == k], float)
        ref = np.array([r["reference_self_error"] for r in rows if r["neighbours"] == k], float)
        agree = [r.get("infinite_agreement", math.nan) for r in rows if r["neighbours"] == k]
        out.append({"neighbours": k, "runs": int(ys.size), y: float(np.nanmean(ys)),
                    f"{y}_std": float(np.nanstd(ys)), "infinite_agreement": float(np.min(agree)),
                    "reference_self_error": float(np.nanmean(ref))})
    densest = out[-1][y]
    for row in out:
        row["ratio_to_densest"] = row[y] / densest if densest > 0 else math.nan
    return out


def plot_density(rows, ax=None, y="mean_relative_error"):
    """Error against expected neighbours (log-log): each run, the mean over
    seeds, the fitted power law, the reference self-error band and the
    paper's 10-neighbour threshold. Returns the axes."""
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    summary = summarise_density(rows, y)
    ks = np.array([s["neighbours"] for s in summary], float)
    whole = [r for r in rows if r.get("infinite_agreement", 1.0) == 1.0]
    cut = [r for r in rows if r.get("infinite_agreement", 1.0) < 1.0]
    ax.scatter([r["neighbours"] for r in whole], [r[y] for r in whole], s=12, alpha=0.5,
               label="one run")
    if cut:
        ax.scatter([r["neighbours"] for r in cut], [r[y] for r in cut], s=16, marker="x",
                   label="one run, some devices unreachable")
    ax.plot(ks, [s[y] for s in summary], "o-", label="mean over seeds")
    ref = [[r["reference_self_error"] for r in rows if r["neighbours"] == k] for k in ks]
    ax.fill_between(ks, [min(v) for v in ref], [max(v) for v in ref], color="grey", alpha=0.3,
                    label="reference self-error")
    if len(_finite_positive(rows, y)) >= 2 and len(ks) >= 2:
        fit = fit_power_law(rows, y=y)
        grid = np.geomspace(ks.min(), ks.max(), 50)
        ax.plot(grid, fit["prefactor"] * grid ** -fit["exponent"], "--",
                label=f"fit k^-{fit['exponent']:.2f}±{fit['exponent_stderr']:.2f}")
    ax.axvline(10, color="k", lw=0.8, ls=":", label="paper: 10 neighbours")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("expected neighbours k")
    ax.set_ylabel(y.replace("_", " "))
    ax.legend(fontsize="small")
    return ax


def main() -> None:
    rows = density_sweep()
    print(format_table(rows, DENSITY_COLUMNS))
    print()
    print(format_table(summarise_density(rows)))
    fit = fit_power_law(rows)
    print(f"\nmean relative error ∝ k^-a: a = {fit['exponent']:.3f} ± {fit['exponent_stderr']:.3f}"
          f" (r² = {fit['r2']:.3f}, {fit['n']} runs, {fit['dropped']} dropped)")
    above = fit_power_law(rows, at_least=10)
    print(f"from 10 neighbours up: a = {above['exponent']:.3f} ± {above['exponent_stderr']:.3f}"
          f" ({above['n']} runs)")


if __name__ == "__main__":
    main()
