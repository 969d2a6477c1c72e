"""Adequacy and optimisation: the compiled path computes what the program means.

Claim (adequacy): on the ideal platform (synchronous rounds, exact
measurements, lossless delivery, unlimited neighbour tables) the compiled
script run by the batch VM produces, at every device and every round, the
value the reference interpreter gives on the same devices (within 1e-9).

Claim (optimisation): inlining, constant folding and pruning do not change
any value: optimised and unoptimised scripts agree every round.
"""

from hypothesis import event, given

from .harness import assert_same_traces
from .strategies import budget, Flags, programs, small_scenarios


@budget(400)
@given(programs(Flags(library=True)), small_scenarios())
def test_adequacy_generated(prog, sc):
    """Claim: VM on ideal == reference on the same devices, every round (1e-9)."""
    text, typ = prog
    event(f"type {typ}")
    event(f"manifold {sc.manifold_name}")
    assert_same_traces(text, sc.positions(), sc.radius, sc.rounds, seed=sc.seed, scenario=sc)


@budget(100)
@given(programs(Flags(library=False, motion=True, max_depth=3)), small_scenarios(max_devices=30))
def test_adequacy_with_motion(prog, sc):
    """Claim: adequacy holds when the program moves the devices (mov)."""
    from proto_ref.semantics.motion import Motion

    text, _ = prog
    assert_same_traces(text, sc.positions(), sc.radius, sc.rounds, seed=sc.seed,
                       motion=Motion(max_speed=2.0))


@budget(150)
@given(programs(Flags(library=True, max_depth=3)), small_scenarios(max_devices=25))
def test_optimisation_preserves_values(prog, sc):
    """Claim: optimised and unoptimised scripts agree with the reference, hence each other."""
    text, _ = prog
    assert_same_traces(text, sc.positions(), sc.radius, sc.rounds, seed=sc.seed, optimise=False,
                       scenario=sc)
