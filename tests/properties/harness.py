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


def medium_for(positions: np.ndarray, radius: float) -> Medium:
    return Medium.from_points(np.asarray(positions, dtype=float), radius)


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


def reproduce(text: str, positions: np.ndarray, radius: float, rounds: int) -> str:
    pts = ";".join(",".join(f"{x:.17g}" for x in p) for p in np.asarray(positions))
    return (f"printf '%s' \"{pts}\" | tr ';' '\\n' > /tmp/pts.csv && proto-ref eval "
            f"-e '{text}' --positions /tmp/pts.csv --radius {radius} --rounds {rounds} "
            f"--engine vm --platform ideal   # and --engine reference")


def assert_same_traces(text: str, positions, radius: float, rounds: int, *, seed: int = 0,
                       optimise: bool = True, environment=None, motion=None) -> int:
    """Reference vs compiled path on the ideal platform, every round.

    Returns the number of values compared (device-rounds).
    """
    program = proto_ref.parse(text)
    env = environment if environment is not None else Environment()
    m = medium_for(positions, radius)
    kw = {} if motion is None else {"motion": motion}
    ref = reference.run(program, m, rounds=rounds, environment=env,
                        rng=np.random.default_rng(seed), **kw)
    vm = ideal.run(program, m, rounds=rounds, environment=env,
                   rng=np.random.default_rng(seed), optimise=optimise, **kw)
    for k, (r, v) in enumerate(zip(ref.rounds, vm.rounds)):
        ok = same(flat(r.value), flat(v.value))
        if not ok.all():
            i = int(np.flatnonzero(~ok)[0])
            raise AssertionError(
                f"round {k}, device {i}: reference {flat(r.value)[i].tolist()} "
                f"vs vm {flat(v.value)[i].tolist()}\nprogram: {text}\n"
                f"devices: {len(m.positions)} radius: {radius} seed: {seed}\n"
                f"reproduce: {reproduce(text, positions, radius, rounds)}")
    assert len(ref.rounds) == len(vm.rounds) == rounds
    return rounds * m.n


def run_reference(text: str, positions, radius: float, rounds: int, *, seed: int = 0,
                  environment=None):
    program = proto_ref.parse(text)
    env = environment if environment is not None else Environment()
    return reference.run(program, medium_for(positions, radius), rounds=rounds,
                         environment=env, rng=np.random.default_rng(seed))
