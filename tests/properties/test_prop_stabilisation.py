"""Self-stabilisation of the CRF distance estimate (seed paper Sect. 4.2).

Claim (arbitrary start): the CRF ``distance-to`` started from a random
initial state reaches the same values as started from its initial state.

Claim (healing bound): after the source moves, every device settles within
``B = 12·D/r + 2·D/r + 6`` rounds, where D is the network diameter in
metres and r the range: falling values travel one hop every two rounds (a
neighbour's export of a rep variable is one round old) and a shortest path
of length D has about D/r hops on these grids, so 2·D/r rounds; rising
values climb at the rise rate v0 = r / (12·dt) of the program, so a rise
of at most D takes 12·D/r rounds; the constant covers the first round (no
neighbours heard) and the slack of the constraint test. This is the O(diameter/c) bound of
the paper with its constants made explicit.
"""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from proto_ref.space.sensors import Environment

from .strategies import budget
from .harness import run_reference

CRF_RANDOM_START = """
(def crf (source)
  (1st (rep (tup d v) (tup (rnd 0 200) 0)
    (mux source (tup 0 0)
      (mux (max-hood+ (<= (+ (nbr d) (nbr-range) (* v (+ (nbr-lag) (dt)))) d))
           (tup (min-hood+ (+ (nbr d) (nbr-range))) 0)
           (let ((v0 (/ (hood-radius) (* (dt) 12))))
             (tup (+ d (* v0 (dt))) v0)))))))
(crf (> (sense 1) 0))
"""


def _grid(n_side: int, spacing: float) -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(n_side), np.arange(n_side))
    return np.c_[xs.ravel(), ys.ravel()].astype(float) * spacing


def _source_env(center, radius):
    env = Environment()
    c = np.asarray(center, dtype=float)
    env.set_region("sense", 1, lambda p: np.linalg.norm(p - c, axis=1) <= radius)
    return env


@budget(25)
@given(st.integers(4, 9), st.integers(0, 1000))
def test_crf_from_random_state_reaches_the_same_values(n_side, seed):
    """Claim: CRF distance-to from a random start converges to the start-from-inf values."""
    pts = _grid(n_side, 1.0)
    r = 1.5
    env = _source_env((0, 0), 0.1)
    diameter = float(np.ptp(pts, axis=0).max() * np.sqrt(2))
    rounds = int(12 * diameter / r + 2 * diameter / r + 6) + 5
    base = run_reference("(distance-to (> (sense 1) 0))", pts, r, rounds, environment=env)
    rand = run_reference(CRF_RANDOM_START, pts, r, rounds, seed=seed, environment=env)
    a, b = np.asarray(base.final.value), np.asarray(rand.final.value)
    assert np.allclose(a, b, rtol=1e-9, atol=1e-9), (a, b)


@budget(8)
@given(st.integers(5, 9))
def test_crf_heals_within_the_bound_after_a_source_move(n_side):
    """Claim: after a source move every device settles within B rounds (B above)."""
    pts = _grid(n_side, 1.0)
    r = 1.5
    far = pts.max(axis=0)
    diameter = float(np.linalg.norm(far))
    bound = int(np.ceil(12 * diameter / r + 2 * diameter / r + 6))
    before = 2 * bound
    env = Environment()
    env.set_region("sense", 1, lambda p, t: np.where(
        t < before, np.linalg.norm(p, axis=1) <= 0.1, np.linalg.norm(p - far, axis=1) <= 0.1))
    trace = run_reference("(distance-to (> (sense 1) 0))", pts, r, before + bound + 1,
                          environment=env)
    settled = np.asarray(trace.rounds[-1].value)
    # the fixpoint: shortest paths over the unit-disk graph
    from scipy.sparse.csgraph import dijkstra
    from scipy.spatial.distance import cdist

    d = cdist(pts, pts)
    w = np.where(d <= r, d, 0.0)
    src = int(np.argmin(np.linalg.norm(pts - far, axis=1)))
    exact = dijkstra(w, indices=src)
    assert np.allclose(settled, exact, rtol=1e-9, atol=1e-9), (settled - exact)
