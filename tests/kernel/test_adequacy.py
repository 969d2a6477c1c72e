"""Adequacy through the kernel: on the ideal platform, kernel + VM = reference.

The central differential test of the project: the compiled path (compiler →
script → batch VM → discrete kernel on the ``ideal`` platform) and the
reference driver run the same program on the same devices, environment and
seed; every round, every device, the values agree within 1e-9 (infinities
and NaNs in the same places), and so do positions when the program moves.
"""

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("proto_ref.vm.machine")
pytest.importorskip("proto_ref.compiler.api")
reference = pytest.importorskip("proto_ref.semantics.reference")

from proto_ref.language.loader import load, parse  # noqa: E402
from proto_ref.kernel import engine  # noqa: E402
from proto_ref.space.manifold import Box  # noqa: E402
from proto_ref.space.sensors import Environment  # noqa: E402

from .media import make_medium  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
SIDE = 4.0
ARENA = Box([0.0, 0.0], [SIDE, SIDE])


def environment():
    """Sources for the paper's programs: sense 1 at the left, 2 at the right, 3 in the middle."""
    env = Environment()
    env.set_region("sense", 1, lambda p: p[:, 0] < 0.6)
    env.set_region("sense", 2, lambda p: p[:, 0] > SIDE - 0.6)
    env.set_region("sense", 3, lambda p: np.hypot(p[:, 0] - 2, p[:, 1] - 2) < 0.5)
    env.set_region("is-light", None, lambda p: np.hypot(p[:, 0] - 1, p[:, 1] - 3) < 0.6)
    return env


def placement(kind, n, seed):
    rng = np.random.default_rng(seed)
    if kind == "uniform":
        return rng.uniform(0.05, SIDE - 0.05, (n, 2))
    if kind == "grid":
        k = int(np.ceil(np.sqrt(n)))
        g = (np.arange(k) + 0.5) * SIDE / k
        return np.array([(x, y) for x in g for y in g])[:n] + rng.normal(0, 1e-3, (n, 2))
    centres = rng.uniform(0.8, SIDE - 0.8, (3, 2))
    return np.clip(centres[rng.integers(0, 3, n)] + rng.normal(0, 0.35, (n, 2)), 0.05, SIDE - 0.05)


def _rows(value):
    if isinstance(value, tuple):
        return [c for v in value for c in _rows(v)]
    return [np.asarray(value, dtype=float)]


def _describe_script(trace):
    script = trace.info.get("script")
    try:
        from proto_ref.vm.isa import disassemble
        return disassemble(script)
    except Exception:
        return repr(script)[:2000]


def assert_same(program, medium, *, rounds, seed=0, motion=None, env=None):
    """Run both paths; on a difference name the first diverging round and device."""
    env_a, env_b = env or environment(), env or environment()
    ref = reference.run(program, medium, rounds=rounds, environment=env_a,
                        rng=np.random.default_rng(seed), motion=motion)
    vm = engine.run(program, medium, rounds=rounds, environment=env_b,
                    rng=np.random.default_rng(seed), platform="ideal")
    assert len(ref.rounds) == len(vm.rounds) == rounds
    for k, (a, b) in enumerate(zip(ref.rounds, vm.rounds)):
        for ca, cb in zip(_rows(a.value), _rows(b.value)):
            same_special = (np.isnan(ca) == np.isnan(cb)) & (np.isposinf(ca) == np.isposinf(cb)) \
                & (np.isneginf(ca) == np.isneginf(cb))
            finite = np.isfinite(ca) & np.isfinite(cb)
            diff = np.abs(np.where(finite, ca, 0.0) - np.where(finite, cb, 0.0))
            close = diff <= 1e-9 * np.maximum(1, np.abs(np.where(finite, ca, 0)))
            bad = np.flatnonzero(~(same_special & close))
            if bad.size:
                i = bad[0]
                pytest.fail(f"round {k}, device {i}: reference {ca[i]!r}, kernel+VM {cb[i]!r} "
                            f"({bad.size} devices differ)\n{_describe_script(vm)}")
        assert len(_rows(a.value)) == len(_rows(b.value)), f"round {k}: value shapes differ"
        if motion is not None:
            d = np.abs(np.asarray(a.positions) - np.asarray(b.positions))
            assert d.max() <= 1e-9, f"round {k}: positions differ by {d.max()} (device {d.max(1).argmax()})"


STATIC = ["distance-to", "simple-distance-to", "broadcast", "dilate", "distance", "channel",
          "elect-leader-distance", "elect-leader-dilate", "stoplight"]
MOVING = ["disperse", "flock", "cluster-to", "contour-field", "nav-grad", "flock-nav-grad",
          "rand-vec", "cluster-to-leader", "search-and-rescue"]
CASES = [("uniform", 40, 0), ("grid", 64, 1), ("clustered", 90, 2)]


@pytest.mark.parametrize("name", STATIC)
@pytest.mark.parametrize("kind,n,seed", CASES)
def test_static_programs_equal_reference(name, kind, n, seed):
    program = load(EXAMPLES / f"{name}.proto")
    medium = make_medium(placement(kind, n, seed), 1.0, ARENA)
    assert_same(program, medium, rounds=12, seed=seed)


@pytest.mark.parametrize("name", MOVING)
@pytest.mark.parametrize("kind,n,seed", CASES[:2])
def test_moving_programs_equal_reference(name, kind, n, seed):
    from proto_ref.semantics.motion import Motion

    program = load(EXAMPLES / f"{name}.proto")
    medium = make_medium(placement(kind, n, seed), 1.0, ARENA)
    assert_same(program, medium, rounds=10, seed=seed, motion=Motion(manifold=ARENA))


@pytest.mark.parametrize("src", [
    "(rep x 0 (+ x (dt)))",
    "(min-hood (nbr-range))",
    "(max-hood (nbr-lag))",
    "(int-hood (nbr (mid)))",
    "(sum-hood (nbr (mid)))",
    "(if (< (mid) 10) (min-hood (nbr (mid))) (max-hood+ (nbr (mid))))",
    "(all-hood (nbr (> (rnd 0 1) 0.5)))",
    "(nbr-vec)",
])
def test_core_measures_and_feedback_equal_reference(src):
    medium = make_medium(placement("uniform", 50, 3), 1.2, ARENA)
    if src == "(nbr-vec)":
        src = "(tup (min-hood (1st (nbr-vec))) (max-hood (2nd (nbr-vec))))"
    assert_same(parse(src), medium, rounds=6, seed=3)


def test_obstacles_block_line_of_sight_on_both_paths():
    from proto_ref.semantics.medium import Medium
    from proto_ref.space.manifold import Manifold

    room = Manifold.from_spec({"kind": "box", "lo": [0, 0], "hi": [4, 4],
                               "obstacles": [{"kind": "box", "lo": [1.8, 0.0], "hi": [2.2, 3.2]}]})
    pts = room.sample(80, np.random.default_rng(5))
    medium = Medium.from_points(pts, 1.0, manifold=room, line_of_sight=True)
    assert_same(load(EXAMPLES / "distance-to.proto"), medium, rounds=15, seed=5)


@pytest.mark.parametrize("dim", [1, 3])
def test_other_dimensions(dim):
    rng = np.random.default_rng(dim)
    pts = rng.uniform(0, 3, (40, dim))
    # Voronoi weights (the reference's own) in 1D and 3D: int-hood sums them
    medium = make_medium(pts, 1.0, weights="voronoi")
    env = Environment()
    env.set_region("sense", 1, lambda p: p[:, 0] < 0.5)
    assert_same(parse("(tup (distance-to (sense 1)) (int-hood (nbr (vlen (coord)))))"), medium,
                rounds=8, seed=dim, env=env)


def _goldens():
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "test_golden.py"
    if not path.exists():
        return None, []
    spec = importlib.util.spec_from_file_location("_golden_runner", path)
    mod = importlib.util.module_from_spec(spec)
    import sys
    sys.modules[spec.name] = mod   # dataclasses look their module up there
    spec.loader.exec_module(mod)
    files = [g for g in (mod.read_header(p) for p in mod.GOLDEN_FILES)
             if g.kind in ("expect", "expect-each")
             and g.keys.get("platform", "ideal") == "ideal"]
    return mod, files


_GOLDEN_MOD, _GOLDEN_FILES = _goldens()


@pytest.mark.parametrize("golden", _GOLDEN_FILES, ids=[g.path.stem for g in _GOLDEN_FILES])
def test_every_golden_program_equals_reference_every_round(golden):
    import json

    from proto_ref import api

    keys = golden.keys
    seed = int(keys.get("seed", 0))
    rng = np.random.default_rng(seed)
    if "positions" in keys:
        pts = np.asarray(json.loads(keys["positions"]), dtype=float)
    else:
        pts = api.place_devices(int(keys.get("devices", 1)), rng)
    radius = float(keys.get("radius", api.DEFAULT_RANGE))
    program = load(golden.path)
    medium = make_medium(pts, radius)
    rounds = max(int(keys.get("rounds", 1)), 3)
    assert_same(program, medium, rounds=rounds, seed=seed, env=Environment())
