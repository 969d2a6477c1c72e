"""The differential helper: the VM on an ideal platform against the reference.

``assert_same(program, medium, rounds, seed)`` runs both engines on the same
medium, environment and seed and compares every round's value at every
device within 1e-9 (infinities and NaNs must match exactly). On a
difference it fails with the script's disassembly and the first differing
round and device.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from proto_ref.compiler.api import compile_program
from proto_ref.runtime import Neighbourhood, to_python
from proto_ref.vm import ideal
from proto_ref.vm.isa import disassemble

TOL = 1e-9


class GridMedium:
    """A small stand-in Medium (exact measurements, unit weights) used when
    ``semantics.medium`` is not available."""

    def __init__(self, positions, radius, period=1.0):
        self.positions = np.asarray(positions, dtype=float)
        self.radius, self.period = float(radius), period
        self.n, self.dim = self.positions.shape
        self.weights = np.ones(self.n)

    def neighbourhood(self) -> Neighbourhood:
        tree = cKDTree(self.positions)
        lists = tree.query_ball_point(self.positions, self.radius)
        src = np.concatenate([np.full(len(l), i) for i, l in enumerate(lists)]).astype(np.int64)
        dst = np.concatenate([np.sort(l) for l in lists]).astype(np.int64)
        indptr = np.concatenate([[0], np.cumsum([len(l) for l in lists])]).astype(np.int64)
        vec = self.positions[dst] - self.positions[src]
        lag = np.where(src == dst, 0.0, self.period)
        return Neighbourhood(self.n, indptr, src, dst, vec, lag, self.weights[dst])


def make_medium(n: int, seed: int, *, radius: float = 0.35, dim: int = 2):
    """``n`` devices uniform in the unit square (or line/cube), range ``radius``."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.0, 1.0, size=(n, dim))
    try:
        from proto_ref.semantics.medium import Medium
    except ImportError:
        return GridMedium(pts, radius)
    return Medium.from_points(pts, radius, period=1.0)


def _leaves(v):
    if isinstance(v, tuple):
        out = []
        for x in v:
            out.extend(_leaves(x))
        return out
    return [np.asarray(v, dtype=float)]


def first_difference(a, b):
    """(device, leaf, a value, b value) of the first difference, or None."""
    la, lb = _leaves(a), _leaves(b)
    if len(la) != len(lb):
        return (None, None, f"{len(la)} leaves", f"{len(lb)} leaves")
    for k, (x, y) in enumerate(zip(la, lb)):
        x, y = np.broadcast_arrays(x, y)
        with np.errstate(invalid="ignore"):
            same = (x == y) | (np.isnan(x) & np.isnan(y)) | (np.abs(x - y) <= TOL)
        if not same.all():
            i = int(np.flatnonzero(~same)[0])
            return (i, k, float(x.reshape(-1)[i]), float(y.reshape(-1)[i]))
    return None


def run_both(program, medium, rounds: int, seed: int, *, optimise=True, environment=None):
    from proto_ref.semantics import reference

    ref = reference.run(program, medium, rounds=rounds, environment=environment,
                        rng=np.random.default_rng(seed))
    vm = ideal.run(program, medium, rounds=rounds, environment=environment,
                   rng=np.random.default_rng(seed), optimise=optimise)
    return ref, vm


def assert_same(program, medium, rounds: int = 5, seed: int = 0, *, optimise=True,
                environment=None):
    """Fail, with the disassembly and the first differing round and device,
    unless the VM on the ideal platform equals the reference round by round."""
    ref, vm = run_both(program, medium, rounds, seed, optimise=optimise,
                       environment=environment)
    for k, (r, v) in enumerate(zip(ref.rounds, vm.rounds)):
        diff = first_difference(r.value, v.value)
        if diff is None:
            for name, (rv, rm) in r.actuators.items():
                vv, vmask = v.actuators.get(name, (None, None))
                if vv is None or not np.array_equal(rm, vmask) or \
                        first_difference(rv, vv) is not None:
                    diff = ("actuator " + name, None, "", "")
                    break
        if diff is not None:
            script = compile_program(program, optimise=optimise)
            i = diff[0]
            detail = ""
            if isinstance(i, int):
                detail = (f"reference {to_python(r.value, i)!r} vs vm "
                          f"{to_python(v.value, i)!r}")
            raise AssertionError(
                f"VM differs from the reference in round {k}, device {i} (leaf {diff[1]}): "
                f"{diff[2]!r} vs {diff[3]!r} {detail}\n--- script ---\n{disassemble(script)}")
    assert len(ref.rounds) == len(vm.rounds)
