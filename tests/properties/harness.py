"""Run one program on both paths and compare them round by round.

A failing comparison raises AssertionError with what a user needs to
reproduce it: the program text, the scenario, the seed, the first differing
device and round, and a ``proto-ref eval`` command line.
"""

from __future__ import annotations

import numpy as np

import proto_ref
from proto_ref.semantics import reference
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment
from proto_ref.vm import ideal


def medium_for(positions: np.ndarray, radius: float, scenario=None) -> Medium:
    """The devices as a medium; a scenario brings its manifold (holes block
    line of sight, disjoint parts disconnect)."""
    if scenario is None or scenario.manifold_name == "box":
        return Medium.from_points(np.asarray(positions, dtype=float), radius)
    return Medium.from_points(np.asarray(positions, dtype=float), radius,
                              manifold=scenario.manifold(), line_of_sight=scenario.line_of_sight)


def value_bits(v) -> list:
    """A runtime value as (shape, bytes) of each leaf: equal only when every
    leaf has the same shape and the same bits."""
    if isinstance(v, tuple):
        return [x for e in v for x in value_bits(e)]
    a = np.asarray(v, dtype=float)
    return [(a.shape, a.tobytes())]


def flat(value) -> np.ndarray:
    """A runtime value as an (n, k) array of its scalar leaves."""
    if isinstance(value, tuple):
        cols = [flat(v) for v in value]
        return np.hstack(cols) if cols else np.zeros((0, 0))
    return np.asarray(value, dtype=float).reshape(-1, 1)


def same(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Per-row agreement: equal within tol, or both the same inf, or both nan."""
    if a.shape != b.shape:
        return np.zeros(max(a.shape[0], b.shape[0]), dtype=bool)
    with np.errstate(invalid="ignore"):
        close = np.abs(a - b) <= tol * np.maximum(1.0, np.abs(a))
    ok = close | (a == b) | (np.isnan(a) & np.isnan(b))
    return ok.all(axis=1) if ok.ndim == 2 else ok


def reproduce(text: str, positions: np.ndarray, radius: float, rounds: int, seed: int = 0,
              scenario=None) -> str:
    """Files and command lines that reproduce a failing example."""
    pts = np.asarray(positions, dtype=float)
    rows = ", ".join("[" + ", ".join(f"{x:.17g}" for x in p) + "]" for p in pts)
    lo, hi = (pts.min(axis=0), pts.max(axis=0)) if len(pts) else (np.zeros(2), np.ones(2))
    spec = scenario.manifold_spec() if scenario is not None else {
        "kind": "box", "lo": [float(min(lo[0], 0)), float(min(lo[1], 0))],
        "hi": [float(max(hi[0], 1)), float(max(hi[1], 1))]}
    manifold = "\n".join(f"{k} = {_toml(v)}" for k, v in spec.items())
    csv = "\n".join(",".join(f"{x:.17g}" for x in p) for p in pts)
    return (f"--- /tmp/prog.proto\n{text}\n"
            f"--- /tmp/scenario.toml\nseed = {seed}\nplatform = \"ideal\"\nrounds = {rounds}\n"
            f"[manifold]\n{manifold}\n[devices]\ncount = {len(pts)}\nrange = {radius}\n"
            f"[placement]\nkind = \"fixed\"\npoints = [{rows}]\n"
            f"--- /tmp/pts.csv\n{csv}\n---\n"
            f"proto-ref compare /tmp/prog.proto --scenario /tmp/scenario.toml\n"
            f"proto-ref eval /tmp/prog.proto --positions /tmp/pts.csv --radius {radius} "
            f"--rounds {rounds} --seed {seed} --engine vm --platform ideal   "
            f"# and --engine reference")


def _toml(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return repr(float(v))


def assert_same_traces(text: str, positions, radius: float, rounds: int, *, seed: int = 0,
                       optimise: bool = True, environment=None, motion=None,
                       scenario=None, backend=None) -> int:
    """Reference vs compiled path on the ideal platform, every round
    (``backend``: the VM backend, None for the default).

    Returns the number of values compared (device-rounds).
    """
    program = proto_ref.parse(text)
    env = environment if environment is not None else Environment()
    m = medium_for(positions, radius, scenario)
    kw = {} if motion is None else {"motion": motion}
    ref = reference.run(program, m, rounds=rounds, environment=env,
                        rng=np.random.default_rng(seed), **kw)
    vm = ideal.run(program, m, rounds=rounds, environment=env,
                   rng=np.random.default_rng(seed), optimise=optimise, backend=backend, **kw)
    for k, (r, v) in enumerate(zip(ref.rounds, vm.rounds)):
        ok = same(flat(r.value), flat(v.value))
        if not ok.all():
            i = int(np.flatnonzero(~ok)[0])
            raise AssertionError(
                f"round {k}, device {i}: reference {flat(r.value)[i].tolist()} "
                f"vs vm {flat(v.value)[i].tolist()}\nprogram: {text}\n"
                f"devices: {len(m.positions)} radius: {radius} seed: {seed}\n"
                f"scenario: {scenario.describe() if scenario else 'fixed positions'}\n"
                f"reproduce:\n{reproduce(text, positions, radius, rounds, seed, scenario)}")
    assert len(ref.rounds) == len(vm.rounds) == rounds
    return rounds * m.n


def run_reference(text: str, positions, radius: float, rounds: int, *, seed: int = 0,
                  environment=None, scenario=None):
    program = proto_ref.parse(text)
    env = environment if environment is not None else Environment()
    return reference.run(program, medium_for(positions, radius, scenario), rounds=rounds,
                         environment=env, rng=np.random.default_rng(seed))
