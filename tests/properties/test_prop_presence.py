"""The presence rule against an independent oracle, on both engines.

Claim: a neighbour is present in a neighbourhood field — a value of `nbr`
or a measure alike — iff its export for that place of the program arrived,
i.e. it was in that expression's domain at its previous evaluation; in the
first round a device sees itself alone (docs/semantics.md §3.2).

The adequacy property only says the two engines agree; here the expected
values are computed directly from the positions and a test that changes
from round to round, by numpy on the distance matrix, with no evaluator in
the loop. Four programs: a measure inside a branch, an `if` whose two
branches are both `nbr` fields, a `+` summary of a measure in the first
rounds, and a summary of a local inside both branches of an `if` (a local
summarised is a place of the program with its own presence, as in MIT
Proto).
"""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import proto_ref
from proto_ref.semantics import reference
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment
from proto_ref.vm import ideal

from .strategies import budget


def _test_bits(seed: int):
    """A boolean sensor that differs per device and per round (a hash of the
    position and the time), so devices enter and leave the branch."""
    def bits(p, t):
        h = np.sin(p[:, 0] * 12.9898 + p[:, 1] * 78.233 + t * 37.719 + seed) * 43758.5453
        return (h - np.floor(h) < 0.5).astype(float)
    return bits


def _branching(pos, seed, radius):
    """The per-round test, its environment (sense 1) and the in-range
    neighbour matrix (self excluded) of a layout."""
    bits = _test_bits(seed)
    env = Environment().set("sense", bits, index=1)
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    return bits, env, (d <= radius) & ~np.eye(len(pos), dtype=bool)


def _engines(text, positions, radius, rounds, env):
    program = proto_ref.parse(text)
    m = Medium.from_points(positions, radius)
    ref = reference.run(program, m, rounds=rounds, environment=env, rng=np.random.default_rng(0))
    vm = ideal.run(program, m, rounds=rounds, environment=env, rng=np.random.default_rng(0))
    return [np.asarray(r.value, dtype=float) for r in ref.rounds], \
        [np.asarray(r.value, dtype=float) for r in vm.rounds]


layouts = st.builds(
    lambda n, seed, width: np.random.default_rng(seed).uniform(0, width, size=(n, 2)),
    st.integers(1, 25), st.integers(0, 2**16), st.sampled_from([5.0, 15.0, 30.0]))


@budget(40)
@given(layouts, st.integers(0, 999), st.sampled_from([3.0, 6.0]), st.integers(1, 4))
def test_measure_in_a_branch_sees_only_that_branch(pos, seed, near, rounds):
    """Count of neighbours within `near` inside (if (sense 1) ...)."""
    radius = 8.0
    bits = _test_bits(seed)
    env = Environment().set("sense", bits, index=1)
    text = f"(if (sense 1) (sum-hood (< (nbr-range) {near})) -1)"
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    hood = (d <= radius) & ~np.eye(len(pos), dtype=bool)
    prev = None
    expect = []
    for k in range(rounds):
        s = bits(pos, float(k)) > 0
        heard = np.zeros_like(hood) if prev is None else hood & prev[None, :]
        count = 1 + (heard & (d < near)).sum(axis=1)
        expect.append(np.where(s, count, -1.0))
        prev = s
    ref, vm = _engines(text, pos, radius, rounds, env)
    for k in range(rounds):
        assert np.array_equal(ref[k], expect[k]), f"reference, round {k}"
        assert np.array_equal(vm[k], expect[k]), f"vm, round {k}"


@budget(40)
@given(layouts, st.integers(0, 999), st.integers(1, 4))
def test_if_with_two_nbr_branches_keeps_the_branch_taken(pos, seed, rounds):
    """(min-hood (if c (nbr (mid)) (nbr (+ 100 (mid))))): the min over the
    device and the neighbours that took the same branch last round."""
    radius = 8.0
    bits, env, hood = _branching(pos, seed, radius)
    text = "(min-hood (if (sense 1) (nbr (mid)) (nbr (+ 100 (mid)))))"
    n = len(pos)
    ids = np.arange(n, dtype=float)
    prev = None
    ref, vm = _engines(text, pos, radius, rounds, env)
    for k in range(rounds):
        s = bits(pos, float(k)) > 0
        own = np.where(s, ids, ids + 100)
        expect = own.copy()
        if prev is not None:
            for x in range(n):
                same = hood[x] & (prev == s[x])
                if same.any():
                    vals = (ids if s[x] else ids + 100)[same]
                    expect[x] = min(own[x], vals.min())
        prev = s
        assert np.array_equal(ref[k], expect), f"reference, round {k}"
        assert np.array_equal(vm[k], expect), f"vm, round {k}"


@budget(40)
@given(layouts, st.integers(1, 3))
def test_first_round_sees_itself_alone(pos, rounds):
    """(min-hood+ (nbr-range)): inf in round 0, the nearest neighbour after."""
    radius = 8.0
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=2)
    d[np.eye(len(pos), dtype=bool) | (d > radius)] = np.inf
    ref, vm = _engines("(min-hood+ (nbr-range))", pos, radius, rounds, Environment())
    for k in range(rounds):
        expect = np.full(len(pos), np.inf) if k == 0 else d.min(axis=1)
        np.testing.assert_allclose(ref[k], expect, rtol=1e-12)
        np.testing.assert_allclose(vm[k], expect, rtol=1e-12)


@budget(40)
@given(layouts, st.integers(0, 999), st.integers(1, 4))
def test_a_summarised_local_counts_the_neighbours_heard_at_that_place(pos, seed, rounds):
    """(if c (sum-hood 1) (+ 100 (max-hood (mid)))): the count of the
    device and the neighbours that took the same branch last round; in the
    other branch the device's own id (a local lifted is the device's own
    value at every present neighbour)."""
    radius = 8.0
    bits, env, hood = _branching(pos, seed, radius)
    text = "(if (sense 1) (sum-hood 1) (+ 100 (max-hood (mid))))"
    ids = np.arange(len(pos), dtype=float)
    prev = None
    ref, vm = _engines(text, pos, radius, rounds, env)
    for k in range(rounds):
        s = bits(pos, float(k)) > 0
        same = np.zeros_like(hood) if prev is None else hood & (prev[None, :] == s[:, None])
        expect = np.where(s, 1.0 + same.sum(axis=1), 100.0 + ids)
        prev = s
        assert np.array_equal(ref[k], expect), f"reference, round {k}"
        assert np.array_equal(vm[k], expect), f"vm, round {k}"
