"""Mutation check of the property suite: does each property catch a broken build?

Each mutant breaks one rule of the semantics (in memory, by patching one
function; no file is changed) and runs the properties meant to catch it in
a fresh interpreter. A mutant is *caught* when at least one of its
properties fails. Run on request (minutes, not part of the test run):

    python bench/mutants.py            # every mutant
    python bench/mutants.py nbr-current feedback-no-reset
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# name -> (patch source run before pytest, property tests expected to catch it)
MUTANTS = {
    "feedback-no-reset": ("""
        # feedback keeps its state where the point left the domain (no reset)
        from proto_ref.semantics import interpret as I
        orig = I.Evaluator._rep
        def _rep(self, node, env, mask, path):
            key = I.path_key(path)
            prev = self._state.get(key)
            if prev is not None:
                self._state[key] = (prev[0], prev[1] | True)
            return orig(self, node, env, mask, path)
        I.Evaluator._rep = _rep
        """, ["test_prop_feedback.py", "test_prop_adequacy.py::test_adequacy_generated"]),
    "nbr-current": ("""
        # nbr reads neighbours' current values instead of their previous round's
        from proto_ref.semantics import interpret as I
        from proto_ref.semantics.values import Field, take
        import numpy as np
        def _gather(self, key, value, node):
            hood = self._hood
            vals = take(value, hood.dst)
            return Field(vals, np.ones(hood.n_edges, dtype=bool))
        I.Evaluator._gather = _gather
        """, ["test_prop_adequacy.py::test_adequacy_generated",
              "test_prop_alignment.py"]),
    "nbr-ignores-restriction": ("""
        # a neighbour outside the nbr's domain is not absent
        from proto_ref.semantics import interpret as I
        orig = I.Evaluator._gather
        def _gather(self, key, value, node):
            f = orig(self, key, value, node)
            got = self._inp.received(key)
            if got is not None and got[0] is not None:
                f.valid[:] = True
            return f
        I.Evaluator._gather = _gather
        """, ["test_prop_alignment.py"]),
    "vm-ignores-restriction": ("""
        # the VM evaluates a restricted branch on every device
        from proto_ref.vm import machine as M
        orig = M._restrict
        def _restrict(m, o, pc, t):
            saved = m.mask
            out = orig(m, o, pc, t)
            if out is None and saved is not None:
                m.mask = saved
            return out
        M._restrict = _restrict
        for k, v in list(M._HANDLERS.items()):
            if v is orig:
                M._HANDLERS[k] = _restrict
        """, ["test_prop_alignment.py", "test_prop_adequacy.py::test_adequacy_generated"]),
    "fold-swaps-arguments": ("""
        # constant folding evaluates non-commutative primitives with swapped arguments
        from proto_ref.compiler.passes import fold as F
        from proto_ref.compiler import graph as G
        orig = F._fold_op
        def _fold_op(n):
            if n.op in ("-", "/", "<", "mod") and len(n.args) == 2:
                n = G.Op(n.op, (n.args[1], n.args[0]), span=n.span, type=n.type, depth=n.depth)
            return orig(n)
        F._fold_op = _fold_op
        """, ["test_prop_adequacy.py::test_optimisation_preserves_values",
              "test_prop_adequacy.py::test_adequacy_generated"]),
    "dt-always-zero": ("""
        # dt reads 0 in every round
        from proto_ref.semantics import interpret as I
        import numpy as np
        def _time(self, node, p, args, mask, path):
            return np.zeros(self._hood.n)
        I.Evaluator._time = _time
        """, ["test_prop_stabilisation.py"]),
    "min-hood-first-edge": ("""
        # min-hood returns the first valid neighbour's value (order dependent)
        from proto_ref.language import primitives as P
        import numpy as np
        def first(values, hood, valid):
            out = np.full(hood.n, np.inf)
            ok = np.asarray(valid)
            idx = np.flatnonzero(ok)
            src = hood.src[idx]
            _, first_idx = np.unique(src[::-1], return_index=True)
            pick = idx[::-1][first_idx]
            out[hood.src[pick]] = np.asarray(values)[pick]
            return out
        for name in ("min-hood",):
            object.__setattr__(P.TABLE[name], "impl", first)
        """, ["test_prop_metamorphic.py::test_permutation_of_device_ids",
              "test_prop_metamorphic.py::test_permutation_on_every_summary"]),
    "range-from-x-only": ("""
        # nbr-range measures only the x component (not rotation invariant)
        from proto_ref.language import primitives as P
        import numpy as np
        def rng_x(hood):
            return np.abs(np.asarray(hood.vec)[:, 0])
        object.__setattr__(P.TABLE["nbr-range"], "impl", rng_x)
        """, ["test_prop_metamorphic.py::test_rotation_and_translation"]),
    "ranging-noise-x10": ("""
        # the kernel's ranging noise is ten times what the platform says
        from proto_ref.kernel import neighbourhood as N
        import dataclasses
        orig = N.Localiser.__init__
        def __init__(self, loc, comm_range, rng):
            loc = dataclasses.replace(loc, range_error=loc.range_error * 10)
            orig(self, loc, comm_range, rng)
        N.Localiser.__init__ = __init__
        """, ["test_prop_robustness.py::test_ranging_error_bound"]),
    "connectivity-ranges": ("""
        # the sim platform measures every neighbour at the comm range
        from proto_ref.kernel import neighbourhood as N
        import numpy as np
        def measure(self, true_vec, sender_fix=None, receiver_fix=None):
            r = np.linalg.norm(true_vec, axis=1, keepdims=True)
            unit = np.divide(true_vec, r, out=np.zeros_like(true_vec), where=r > 0)
            return unit * self.comm_range
        N.Localiser.measure = measure
        N.Localiser.noisy = property(lambda self: True)
        """, ["test_prop_consistency.py"]),
    "summarised-local-everyone": ("""
        # a local given to a summary is a field over every neighbour in range
        # (no presence of its own): the behaviour MIT Proto disagreed with
        from proto_ref.semantics import interpret as I
        def _summarised(self, v, mask, path):
            return self._as_field(v)
        I.Evaluator._summarised = _summarised
        """, ["test_prop_presence.py", "test_prop_adequacy.py::test_adequacy_generated"]),
    "reader-leaks-lark-errors": ("""
        # the reader lets lark's own exceptions escape
        from proto_ref.language import reader as R
        import lark
        orig = R.read
        def read(text, filename="<expr>"):
            if text.count("(") != text.count(")"):
                raise lark.exceptions.UnexpectedEOF([])
            return orig(text, filename)
        R.read = read
        import proto_ref.language.loader as L
        L.read = read
        """, ["test_never_crash.py"]),
}


def run(name: str) -> tuple[bool, float, str]:
    patch, tests = MUTANTS[name]
    targets = [str(ROOT / "tests" / "properties" / t) for t in tests]
    code = textwrap.dedent(patch) + textwrap.dedent(f"""
        import sys, pytest
        sys.exit(pytest.main({targets!r} + ["-x", "-q", "-p", "no:cacheprovider",
                                            "-W", "ignore::DeprecationWarning", "-rf"]))
        """)
    t0 = time.time()
    # a fresh example database: a failure found by an earlier run must not be
    # replayed, or a weak property would look strong
    with tempfile.TemporaryDirectory() as db:
        env = dict(os.environ, HYPOTHESIS_STORAGE_DIRECTORY=db)
        r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                           text=True, env=env)
    lines = (r.stdout + r.stderr).strip().splitlines()
    # name what caught it (a failed property), or show why nothing ran
    why = [ln for ln in lines if ln.startswith(("FAILED", "ERROR"))] or lines[-1:] or [""]
    caught = r.returncode == 1 and any(ln.startswith("FAILED") for ln in lines)
    return caught, time.time() - t0, why[0][:110]


def main(argv: list[str]) -> int:
    names = argv or list(MUTANTS)
    missed = 0
    for name in names:
        caught, secs, tail = run(name)
        missed += not caught
        print(f"{name:26s} {'caught' if caught else 'MISSED':7s} {secs:6.1f}s  {tail}")
    return 1 if missed else 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
