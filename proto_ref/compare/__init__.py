"""Comparing the discrete swarm with the continuous reference.

``compare(program, scenario=None, **overrides) -> Report`` is the entry
point (``proto-ref compare`` on the command line); ``scenario`` holds the
TOML format, ``metrics`` the approximation-error figures, ``report`` the
table / JSON / figures / HTML.
"""

from .report import Report
from .runner import compare
from .scenario import DEFAULT_TOML, Scenario, load_scenario

__all__ = ["compare", "Report", "Scenario", "load_scenario", "DEFAULT_TOML"]
