"""Analysis of the approximation error: the experiments of the analysis notebooks.

Each study is a set of importable functions that return tables (lists of
plain dicts, mesa's datacollection style), fit them, and plot them; the
notebooks under ``analysis/`` only call these, and ``tests/analysis`` runs
them at tiny sizes with fixed seeds.

* ``density`` — error against expected neighbourhood size (paper Sect. 2.1:
  about 10 expected neighbours suffice for distance measures).
* ``healing`` — rounds to re-settle after a source move against the
  diameter in hops (the O(diameter / c) self-healing claim, Fig. 12).
* ``paper`` — small versions of a few rows of the paper's experiments,
  the paper's figure beside ours.
"""

from .density import density_sweep, fit_power_law, plot_density, summarise_density
from .fits import format_table
from .healing import bound_rounds, fit_linear, healing_scenario, healing_sweep, plot_healing
from .paper import paper_table

__all__ = ["density_sweep", "fit_power_law", "plot_density", "summarise_density",
           "healing_sweep", "healing_scenario", "fit_linear", "plot_healing", "bound_rounds",
           "paper_table", "format_table"]
