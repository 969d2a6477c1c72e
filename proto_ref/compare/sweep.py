"""Sweeps: one comparison per setting, gathered as a table.

``sweep(program, scenario, neighbours=(8, 15, 30))`` runs ``compare`` at
each expected neighbourhood size (or any other override: ``count``,
``seed``, ``platform`` ...) and returns one row per run and output, the
way notebooks plot error against density (mesa's datacollection style:
plain dicts, ready for a DataFrame).
"""

from __future__ import annotations

import itertools

from .runner import compare

ROW_KEYS = ("rms", "mean_error", "mean_relative_error", "mean_relative_signed_error",
            "p95_relative_error", "reference_self_error", "agreement", "mean_angle_error",
            "magnitude_ratio", "wasserstein")


def sweep(program, scenario=None, *, progress=None, path=(), **axes) -> list[dict]:
    """Compare at every combination of the override values in ``axes``.

    Example: ``sweep("examples/distance-to.proto", None, neighbours=(10, 20),
    seed=(0, 1))`` runs four comparisons.

    Returns:
        One dict per (run, output): the override values, ``output``,
        ``kind``, ``devices``, ``range``, and the output's headline figures.
    """
    names = list(axes)
    values = [v if isinstance(v, (list, tuple)) else (v,) for v in axes.values()]
    rows = []
    for combo in itertools.product(*values):
        setting = dict(zip(names, combo))
        rep = compare(program, scenario, progress=progress, path=path, **setting)
        devices = rep.data["scenario"]["devices"]
        for o in rep.outputs:
            row = {**setting, "output": o["name"], "kind": o["kind"],
                   "devices": devices["count"], "range": devices["range"],
                   "neighbours_expected": devices["neighbours"]}
            row.update({k: o[k] for k in ROW_KEYS if k in o})
            settle = [s["rounds"] for s in o.get("settle_rounds") or () if s["perturbation"]]
            if settle:
                row["settle_rounds"] = settle
            rows.append(row)
    return rows
