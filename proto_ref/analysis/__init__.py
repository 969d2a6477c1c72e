"""Analysis of the approximation error: the experiments of the analysis notebooks.

Each study is a set of importable functions that return tables (lists of
plain dicts, mesa's datacollection style), fit them, and plot them; the
notebooks under ``analysis/`` only call these, and ``tests/analysis`` runs
them at tiny sizes with fixed seeds.

* ``density`` — error against expected neighbourhood size (paper Sect. 2.1:
  about 10 expected neighbours suffice for distance measures).
* ``healing`` — rounds to re-settle after a source move against the
  diameter in hops (the O(diameter / c) self-healing claim, Fig. 12).
* ``paper`` — every experiment of the seed paper (``experiments``, on the
  scenarios under ``examples/paper/``) and the theory rows (``theory``),
  the paper's figure beside ours, measured with ``measures``.
"""

import importlib

# The studies load lazily, so ``python -m proto_ref.analysis.density`` does
# not import its own module twice.
_WHERE = {"density_sweep": "density", "fit_power_law": "density", "plot_density": "density",
          "summarise_density": "density", "healing_sweep": "healing",
          "healing_scenario": "healing", "fit_linear": "healing", "plot_healing": "healing",
          "bound_rounds": "healing", "residual_table": "healing", "paper_table": "paper",
          "format_table": "fits", "fit_rows": "fits"}

__all__ = sorted(_WHERE)


def __getattr__(name):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
