"""What reaches an output: the dependency cone of a program's value or of
one actuator, its abstraction-violating primitives, and whether a result
is statically Boolean (to pick an output's kind)."""

from __future__ import annotations

from ..language import core
from ..language.primitives import lookup


def _bindings(program) -> dict:
    """Every name bound anywhere in the program → the expressions it may hold."""
    out: dict = {}
    roots = [program.main, *(d.body for d in program.defs)]
    for root in roots:
        for n in core.walk(root):
            if isinstance(n, core.Let):
                for name, e in n.bindings:
                    out.setdefault(name, []).append(e)
            elif isinstance(n, core.Rep):
                out.setdefault(n.var, []).extend([n.init, n.evolve])
            elif isinstance(n, core.Call) and isinstance(n.fn, core.Var):
                d = program.lookup(n.fn.name)
                if d is not None:
                    for p, a in zip(d.params, n.args):
                        out.setdefault(p, []).append(a)
            if isinstance(n, core.Call) and isinstance(n.fn, core.Lambda):
                for p, a in zip(n.fn.params, n.args):
                    out.setdefault(p, []).append(a)
    return out


def _cone(program, roots) -> set:
    """Primitive names in the dependency cone of ``roots`` (over-approximate:
    a name is followed to every expression bound to it anywhere)."""
    binds = _bindings(program)
    seen_nodes: set = set()
    seen_names: set = set()
    ops: set = set()
    stack = list(roots)
    while stack:
        n = stack.pop()
        if id(n) in seen_nodes:
            continue
        seen_nodes.add(id(n))
        if isinstance(n, core.Prim):
            ops.add(n.op)
        if isinstance(n, core.Var) and n.name not in seen_names:
            seen_names.add(n.name)
            stack.extend(binds.get(n.name, ()))
            d = program.lookup(n.name)
            if d is not None:
                stack.append(d.body)
        if isinstance(n, core.Call) and isinstance(n.fn, core.Var):
            d = program.lookup(n.fn.name)
            if d is not None:
                stack.append(d.body)
        stack.extend(core.children(n))
    return ops


def abstraction_violations(program, actuator: str | None = None) -> list[str]:
    """Primitives flagged non-continuous that can reach the output."""
    if actuator is None:
        roots = [program.main]
    else:
        roots = [n for r in [program.main, *(d.body for d in program.defs)]
                 for n in core.walk(r) if isinstance(n, core.Prim) and n.op == actuator]
    bad = set()
    for op in _cone(program, roots):
        p = lookup(op)
        if p is not None and not p.continuous:
            bad.add(p.name)
    return sorted(bad)


def returns_boolean(program, e, depth=0) -> bool:
    """Whether the expression's result is statically a Boolean."""
    if depth > 50:
        return False
    if isinstance(e, core.Prim):
        p = lookup(e.op)
        if p is None:
            return False
        if p.kind == "actuator" and e.args:
            return returns_boolean(program, e.args[0], depth + 1)
        if p.name == "mux" and len(e.args) == 3:
            return all(returns_boolean(program, a, depth + 1) for a in e.args[1:])
        return p.signature.replace(" ", "").endswith("->bool")
    if isinstance(e, core.Let):
        return returns_boolean(program, e.body, depth + 1)
    if isinstance(e, core.Restrict):
        return returns_boolean(program, e.body, depth + 1)
    if isinstance(e, core.Rep):
        return returns_boolean(program, e.evolve, depth + 1)
    if isinstance(e, core.Call):
        if isinstance(e.fn, core.Lambda):
            return returns_boolean(program, e.fn.body, depth + 1)
        if isinstance(e.fn, core.Var) and program.lookup(e.fn.name) is not None:
            return returns_boolean(program, program.lookup(e.fn.name).body, depth + 1)
    return False


def driven(program) -> set:
    """Primitive names anywhere in the program (its actuators among them)."""
    return {n.op for r in [program.main, *(d.body for d in program.defs)]
            for n in core.walk(r) if isinstance(n, core.Prim)}
