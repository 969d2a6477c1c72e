"""proto-ref: what a Proto swarm program means in the continuum, and how far
a real swarm is from it.

Public API (each name is imported lazily so ``import proto_ref`` stays fast):

* ``parse(source, *, filename="<expr>", path=()) -> Program``
* ``load(file, *, path=()) -> Program``
* ``evaluate(source, *, devices=1, rounds=1, engine="reference", ...) -> list``
* ``reference(program, scenario_or_medium, rounds) -> Trace``
* ``compare(program, scenario=None, **overrides) -> Report``
* ``sweep(sweep_file, out=None, *, executor="pool", ...) -> SweepResult``
* ``budget(program, scenario=None, *, seeds=3, ...) -> Budget``
"""

__version__ = "0.1.0"

_LAZY = {
    "parse": "proto_ref.language.loader",
    "load": "proto_ref.language.loader",
    "evaluate": "proto_ref.api",
    "reference": "proto_ref.api",
    "compare": "proto_ref.compare",
    "sweep": "proto_ref.sweep",
    "budget": "proto_ref.sweep",
}


def __getattr__(name):
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'proto_ref' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(mod), name)


__all__ = list(_LAZY)
