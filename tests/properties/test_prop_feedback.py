"""Feedback resets where the point leaves its domain (SEMANTICS-MODEL.md).

Claim: a ``rep`` inside a branch of an ``if`` restarts from its initial
value every time a device re-enters the branch: a counter there equals the
number of consecutive rounds the device has spent in the branch. Checked
against a brute-force model on both paths, with a random in/out schedule
per device.
"""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from proto_ref.space.sensors import Environment

from .strategies import budget
from .harness import assert_same_traces, run_reference

PROGRAM = "(if (> (sense 1) 0) (rep c 0 (+ c 1)) -1)"


@budget(80)
@given(st.integers(1, 30), st.integers(2, 12), st.integers(0, 2**16))
def test_feedback_restarts_on_reentry(n, rounds, seed):
    """Claim: a counter in a branch counts the rounds since the device last entered it."""
    rng = np.random.default_rng(seed)
    schedule = rng.random((rounds, n)) < 0.6      # in the branch at round k?
    pts = rng.uniform(0, 20, size=(n, 2))
    env = Environment()
    env.set("sense", lambda p, t: schedule[min(int(round(t)), rounds - 1)].astype(float)[
        np.argsort(np.argsort(p[:, 0] + 1e-9 * p[:, 1]))], index=1)
    order = np.argsort(np.argsort(pts[:, 0] + 1e-9 * pts[:, 1]))
    inside = schedule[:, order]
    count = np.zeros(n)
    for k in range(rounds):          # the model: one row per round, not per device
        count = np.where(inside[k], count + 1, 0)
    expected = np.where(inside[-1], count, -1.0)
    value = np.asarray(run_reference(PROGRAM, pts, 5.0, rounds, environment=env).final.value)
    assert np.array_equal(value, expected), (value, expected)
    assert_same_traces(PROGRAM, pts, 5.0, rounds, environment=env)
