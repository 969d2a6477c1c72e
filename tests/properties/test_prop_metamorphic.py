"""Metamorphic properties: what a program means does not depend on names or frames.

Both claims are checked on generated programs mixed with a fixed set of
neighbourhood programs (every summary over ``nbr-range``), so every run
exercises the measures and summaries themselves.

Claim (permutation): for programs that read neither ``mid`` nor ``rnd``,
relabelling the devices permutes the outputs and changes nothing else.

Claim (rigid motion): for programs that read neither ``coord`` nor
``nbr-vec``/``nbr-angle`` (only ranges), rotating and translating the whole
scenario leaves every output unchanged.

Claim (firing order): devices that fire in the same instant form one batch;
the order of the rows in that batch does not matter — the same as the
permutation claim, checked on the compiled path too.
"""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st


from .harness import flat, run_reference, same, assert_same_traces
from .strategies import budget, Flags, programs, small_scenarios

invariant = Flags(coords=False, ids=False, library=True, max_depth=3)
# Range-only programs of the library kind, mixed in so every run checks the
# measures themselves, not only what generated programs happen to use.
_HOOD = [
    ("(max-hood (nbr-range))", "scalar"), ("(int-hood (nbr-range))", "scalar"),
    ("(sum-hood (* (nbr-range) (nbr-range)))", "scalar"),
    ("(min-hood+ (+ (nbr (dt)) (nbr-range)))", "scalar"), ("(min-hood (nbr-range))", "scalar"),
    ("(min-hood+ (nbr-range))", "scalar"), ("(max-hood+ (- 0 (nbr-range)))", "scalar"),
    ("(vlen (disperse))", "scalar"),
]
# id-free programs for the permutation claim; the rigid-motion claim may also
# name a device, since a rotation keeps the indices
permutation_programs = st.one_of(programs(invariant), st.sampled_from(_HOOD))
invariant_programs = st.one_of(programs(invariant),
                               st.sampled_from(_HOOD + [("(distance-to (< (mid) 1))", "scalar")]))




@budget(150)
@given(permutation_programs, small_scenarios(max_devices=40), st.randoms(use_true_random=False))
def test_permutation_of_device_ids(prog, sc, rnd):
    """Claim: permuting device indices permutes the outputs (no mid/rnd)."""
    text, _ = prog
    pts = sc.positions()
    perm = np.arange(len(pts))
    rnd.shuffle(perm)
    a = run_reference(text, pts, sc.radius, sc.rounds, seed=sc.seed)
    b = run_reference(text, pts[perm], sc.radius, sc.rounds, seed=sc.seed)
    assert same(flat(a.final.value)[perm], flat(b.final.value), tol=1e-9).all(), text


@budget(150)
@given(invariant_programs, small_scenarios(max_devices=40),
       st.floats(0.1, 2 * np.pi - 0.1), st.floats(-100, 100), st.floats(-100, 100))
def test_rotation_and_translation(prog, sc, angle, dx, dy):
    """Claim: a rigid motion of the scenario leaves outputs unchanged (ranges only)."""
    text, _ = prog
    pts = sc.positions()
    c, s = np.cos(angle), np.sin(angle)
    moved = pts @ np.array([[c, -s], [s, c]]).T + np.array([dx, dy])
    a = run_reference(text, pts, sc.radius, sc.rounds, seed=sc.seed)
    b = run_reference(text, moved, sc.radius, sc.rounds, seed=sc.seed)
    # Rounding of rotated coordinates moves ranges by ~1e-13; a pair at
    # almost exactly the range may then flip in or out, so compare loosely
    # and only where no pair sits within 1e-9 of the range.
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    if np.any(np.abs(d - sc.radius) < 1e-6):
        return
    assert same(flat(a.final.value), flat(b.final.value), tol=1e-6).all(), text


@budget(80)
@given(programs(invariant), small_scenarios(max_devices=30), st.randoms(use_true_random=False))
def test_batch_row_order_on_vm(prog, sc, rnd):
    """Claim: reordering devices firing together does not change the compiled path."""
    text, _ = prog
    pts = sc.positions()
    perm = np.arange(len(pts))
    rnd.shuffle(perm)
    assert_same_traces(text, pts[perm], sc.radius, sc.rounds, seed=sc.seed)


@pytest.mark.parametrize("text", [t for t, _ in _HOOD])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_permutation_on_every_summary(text, seed):
    """Claim: the permutation property holds for each summary over measures, on
    a swarm dense enough that every device has several neighbours."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 30, size=(30, 2))
    perm = rng.permutation(len(pts))
    a = run_reference(text, pts, 10.0, 3, seed=seed)
    b = run_reference(text, pts[perm], 10.0, 3, seed=seed)
    assert same(flat(a.final.value)[perm], flat(b.final.value), tol=1e-9).all(), text
