"""Comparing the discrete swarm with the continuous reference.

``compare(program, scenario=None, **overrides) -> Report`` is the entry
point (``proto-ref compare`` on the command line); ``scenario`` holds the
TOML format, ``metrics`` the approximation-error figures, ``report`` the
table / JSON / figures / HTML.
"""

import sys as _sys
import types as _types

from .report import Report
from .runner import compare
from .scenario import DEFAULT_TOML, Scenario, load_scenario

__all__ = ["compare", "Report", "Scenario", "load_scenario", "DEFAULT_TOML"]


class _CallableModule(_types.ModuleType):
    """``proto_ref.compare(...)`` is the public API, but importing any
    submodule makes ``proto_ref.compare`` this package: so the package
    itself, called, runs ``compare``."""

    def __call__(self, *args, **kwargs):
        return compare(*args, **kwargs)


_sys.modules[__name__].__class__ = _CallableModule
