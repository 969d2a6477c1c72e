"""Sweeps by ``compare`` override names (the older, in-process API).

``sweep(program, scenario, neighbours=(8, 15, 30), seed=(0, 1))`` runs one
comparison per combination and returns plain dicts, one per run and
output. It is a thin layer over ``proto_ref.sweep`` (the sweep engine:
sweep files, any scenario key, process pools and Dask, resumable
directories), kept for notebooks written against it; it runs serially in
this process.
"""

from __future__ import annotations

from ..language.errors import ScenarioError

# compare's override names -> the scenario keys they set
KEYS = {"count": "devices.count", "n": "devices.count", "neighbours": "devices.neighbours",
        "range": "devices.range", "platform": "platform", "rounds": "rounds", "seed": "seed",
        "motion": "motion", "duration": "duration",
        "points_per_neighbourhood": "reference.points_per_neighbourhood",
        "refine": "reference.refine"}

ROW_KEYS = ("rms", "mean_error", "mean_relative_error", "mean_relative_signed_error",
            "p95_relative_error", "reference_self_error", "agreement", "mean_angle_error",
            "magnitude_ratio", "wasserstein")


def sweep(program, scenario=None, *, progress=None, path=(), executor="serial",
          **axes) -> list[dict]:
    """Compare at every combination of the override values in ``axes``.

    Example: ``sweep("examples/distance-to.proto", None, neighbours=(10, 20),
    seed=(0, 1))`` runs four comparisons.

    Returns:
        One dict per (run, output): the override values, ``output``,
        ``kind``, ``devices``, ``range``, ``neighbours_expected``, the
        output's headline figures, and ``settle_rounds`` (a list, one per
        perturbation) where it has them.
    """
    from ..sweep import run_sweep
    from ..sweep.spec import SweepSpec, scenario_dict

    for name in axes:
        if name not in KEYS:
            raise ScenarioError(f"unknown scenario override '{name}'", key=name,
                                hint="expected one of: " + ", ".join(sorted(KEYS)))
    values = {KEYS[k]: list(v) if isinstance(v, (list, tuple)) else [v]
              for k, v in axes.items()}
    spec = SweepSpec(program=str(program), base=scenario_dict(scenario, str(program), path),
                     axes=values,
                     path=tuple(path))
    result = run_sweep(spec, None, executor=executor)
    names = {KEYS[k]: k for k in axes}
    out = []
    for row in result.rows:
        if row["status"] != "ok":
            raise ScenarioError(f"cell {row['cell']}: {row['error']}")
        new = {names[a]: row[a] for a in values}
        new.update({k: row[k] for k in ("output", "kind", "devices", "range",
                                        "neighbours_expected")})
        new.update({k: row[k] for k in ROW_KEYS if k in row})
        settle = [row[k] for k in sorted(row, key=_settle_order)
                  if k == "settle_rounds" or k.startswith("settle_rounds_")]
        if settle:
            new["settle_rounds"] = settle
        out.append(new)
    return out


def _settle_order(k: str) -> int:
    return int(k.rsplit("_", 1)[1]) if k.startswith("settle_rounds_") else 0
