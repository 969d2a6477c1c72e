"""nbr over a local computed with nbr means the let-lifted program.

Claim: for any local expression e (generated, possibly using nbr, summaries,
feedback and the library inside), `(nbr e)` shares the value e has at the
point, exactly as `(let ((x e)) (nbr x))` does: every nbr inside e is a node
of its own with its own export, so lifting e out of the nbr changes nothing.
Checked every round on the reference and on the compiled path (ideal
platform), against the lifted form on the same engine (MIT Proto's values
equal the lifted forms', issue 17).
"""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import proto_ref
from proto_ref.semantics import reference
from proto_ref.space.sensors import Environment
from proto_ref.vm import ideal

from .harness import flat, medium_for, same
from .strategies import SCALAR, Flags, budget, expression, small_scenarios


def _trace(engine, text, sc):
    m = medium_for(sc.positions(), sc.radius, sc)
    run = reference.run if engine == "reference" else ideal.run
    tr = run(proto_ref.parse(text), m, rounds=sc.rounds, environment=Environment(),
             rng=np.random.default_rng(sc.seed))
    return [flat(r.value) for r in tr.rounds]


@budget(60)
@given(expression(SCALAR, flags=Flags(library=True, max_depth=3)),
       st.sampled_from(["min-hood", "max-hood", "int-hood"]),
       small_scenarios(max_devices=25, max_rounds=5))
def test_nbr_of_an_expression_equals_the_lifted_form(e, summary, sc):
    nested = f"({summary} (nbr {e}))"
    lifted = f"(let ((lifted-x {e})) ({summary} (nbr lifted-x)))"
    for engine in ("reference", "vm"):
        a, b = _trace(engine, nested, sc), _trace(engine, lifted, sc)
        for k, (x, y) in enumerate(zip(a, b)):
            ok = same(x, y)
            assert ok.all(), (f"{engine}, round {k}, device {int(np.flatnonzero(~ok)[0])}:\n"
                              f"{nested}\nvs\n{lifted}\n{sc.describe()}")
