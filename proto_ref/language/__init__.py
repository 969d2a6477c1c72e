"""The Proto front end: text → syntax tree (reader) → core language (expand).

``parse(source, *, filename="<expr>", path=())`` and ``load(file, *, path=())``
(from ``loader``) give a ``core.Program``; both raise located ``ProtoError``s.
"""


def __getattr__(name):
    if name in ("parse", "load", "parse_expr_as_core"):
        from . import loader

        return getattr(loader, name)
    raise AttributeError(f"module 'proto_ref.language' has no attribute {name!r}")
