"""A kernel hood's ranges are einsum's bits, whichever way they are computed,
and the self edges it hands an evaluator are the ones ``is_self`` marks."""

from __future__ import annotations

import numpy as np
import pytest

from proto_ref.kernel.topology import norms


def _einsum(vec):
    return np.sqrt(np.einsum("ij,ij->i", vec, vec))


@pytest.mark.parametrize("layout", ["c", "f", "reversed", "one column", "three columns"])
def test_norms_are_einsums_bits(layout):
    rng = np.random.default_rng(7)
    pool = np.array([0.0, -0.0, np.nan, -np.nan, np.inf, -np.inf, 1e-310, -1e-310, 5e-324,
                     1e308, -1e200, 1.5])
    vec = rng.normal(size=(20000, 3)) * 10.0 ** rng.integers(-170, 170, size=(20000, 3))
    hit = rng.random(vec.shape) < 0.2
    vec[hit] = pool[rng.integers(0, len(pool), int(hit.sum()))]
    vec = {"c": np.ascontiguousarray(vec[:, :2]), "f": np.asfortranarray(vec[:, :2]),
           "reversed": vec[::-1, :2], "one column": np.ascontiguousarray(vec[:, :1]),
           "three columns": vec}[layout]
    with np.errstate(all="ignore"):
        want = _einsum(vec)
    assert np.array_equal(norms(vec).view(np.int64), want.view(np.int64))


def test_hoods_carry_their_self_edges():
    from proto_ref.kernel import engine
    from proto_ref.language.loader import parse
    from tests.vm.helpers import make_medium

    medium = make_medium(60, 2)
    seen = []
    for platform in ("ideal", "swarmbot"):
        k = engine.build_kernel(parse("(min-hood+ (nbr-range))"), medium, platform=platform,
                                rng=np.random.default_rng(1), backend="fused")
        inner = k.executor.machine.step

        def step(inp, inner=inner):
            seen.append((inp.hood.self_idx, np.asarray(inp.hood.is_self)))
            return inner(inp)
        k.executor.machine.step = step
        k.run(4)
    given = [(s, m) for s, m in seen if s is not None]
    assert given
    for idx, is_self in given:
        assert np.array_equal(idx, np.flatnonzero(is_self))
