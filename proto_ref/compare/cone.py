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


def cone_nodes(program, roots) -> list:
    """Every node in the dependency cone of ``roots`` (over-approximate: a
    name is followed to every expression bound to it anywhere)."""
    binds = _bindings(program)
    seen_nodes: set = set()
    seen_names: set = set()
    out: list = []
    stack = list(roots)
    while stack:
        n = stack.pop()
        if id(n) in seen_nodes:
            continue
        seen_nodes.add(id(n))
        out.append(n)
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
    return out


def _cone(program, roots) -> set:
    """Primitive names in the dependency cone of ``roots``."""
    return {n.op for n in cone_nodes(program, roots) if isinstance(n, core.Prim)}


# sensor primitive -> the scenario's [sensors] key (sense takes its index)
_SENSOR_PRIMS = {"is-orange": "sense1", "is-purple": "sense2", "is-light": "is-light",
                 "button": "button"}


def sensors_read(program, roots=None) -> set:
    """The scenario sensor keys (``sense1``, ``is-light``, ...) the output
    reads. ``(sense i)`` with ``i`` not a constant (nor a name bound only to
    constants) counts as reading each of sense 1–3."""
    roots = [program.main] if roots is None else roots
    binds = _bindings(program)
    out = set()
    for n in cone_nodes(program, roots):
        if not isinstance(n, core.Prim):
            continue
        if n.op in _SENSOR_PRIMS:
            out.add(_SENSOR_PRIMS[n.op])
        elif n.op == "sense" and n.args:
            out |= {f"sense{int(i)}" for i in _constants(n.args[0], binds)
                    if i in (1, 2, 3)}
    return out


def _constants(e, binds, depth=0) -> set:
    """The constant values an index expression may take (1–3 when unknown)."""
    if isinstance(e, core.Lit) and isinstance(e.value, (int, float)) \
            and not isinstance(e.value, bool):
        return {int(e.value)}
    if isinstance(e, core.Var) and depth < 20 and binds.get(e.name):
        vals = set()
        for b in binds[e.name]:
            vals |= _constants(b, binds, depth + 1)
        return vals
    return {1, 2, 3}


def moves(program) -> bool:
    """Whether ``mov`` reaches the program's output (the robots move)."""
    return "mov" in _cone(program, [program.main])


def abstraction_violations(program, actuator: str | None = None) -> list[str]:
    """Primitives flagged non-continuous that can reach the output."""
    if actuator is None:
        roots = [program.main]
    else:
        roots = [n for r in [program.main, *(d.body for d in program.defs)]
                 for n in core.walk(r) if isinstance(n, core.Prim) and n.op == actuator]
    return violations_in(program, roots)


def violations_in(program, roots) -> list[str]:
    """Non-continuous primitives in the dependency cone of ``roots``."""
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
