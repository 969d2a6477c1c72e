"""Rounds to settle on the Fig. 12 scenario, checked against a count made
here from the swarm's per-device values (examples/paper/fig12-source-move.toml
scaled down: same range and density, the move before the first gradient
has converged)."""

import tomllib

import numpy as np
import pytest

import proto_ref
from proto_ref.compare.runner import swarm_only

PROGRAM = "examples/distance-to.proto"
TOLERANCE = 0.05


def fig12(scale=0.45, move=15, rounds=75):
    """The Fig. 12 scenario on a box ``scale`` times the side (and
    ``scale**2`` the devices), the source moving at round ``move``."""
    with open("examples/paper/fig12-source-move.toml", "rb") as f:
        sc = tomllib.load(f)
    sc["manifold"]["hi"] = [scale * x for x in sc["manifold"]["hi"]]
    sc["devices"]["count"] = round(sc["devices"]["count"] * scale ** 2)
    src = sc["sensors"]["sense1"]["region"]
    src["center"] = [scale * x for x in src["center"]]
    src["radius"] = 3.0
    sc["perturbations"][0].update(round=move, to=[scale * x for x in sc["perturbations"][0]["to"]])
    sc.update(rounds=rounds, reference={"points_per_neighbourhood": 20, "refine": False})
    sc["outputs"][0]["tolerance"] = TOLERANCE
    return sc


def independent_count(values: np.ndarray, start: int) -> int:
    """Rounds after ``start`` until the mean over devices of |v - v_end| /
    (range of v_end) stays within the tolerance to the end, a device that is
    finite in one and not the other counting 1."""
    end = values[-1]
    fin = np.isfinite(end)
    scale = end[fin].max() - end[fin].min()
    dist = []
    for v in values[start:]:
        both = np.isfinite(v) & fin
        e = (np.isfinite(v) != fin).astype(float)
        e[both] = np.minimum(np.abs(v[both] - end[both]) / scale, 1.0)
        dist.append(e.mean())
    late = np.flatnonzero(np.asarray(dist) > TOLERANCE)
    return int(late[-1] + 1) if late.size else 0


@pytest.fixture(scope="module")
def runs():
    sc = fig12()
    report = proto_ref.compare(PROGRAM, sc)
    trace, _ = swarm_only(PROGRAM, sc)
    values = np.array([np.asarray(r.value, float) for r in trace.rounds])
    return sc, report.output("value")["settle_rounds"], values


def test_swarm_and_reference_settle_counts_agree_with_an_independent_count(runs):
    sc, settle, values = runs
    move = sc["perturbations"][0]["round"]
    after = settle[1]
    assert after["perturbation"] == "move-source" and after["after_round"] == move
    mine = independent_count(values, move)
    assert after["converged"] and after["reference_converged"]
    assert abs(after["rounds"] - mine) <= 4, (after, mine)
    assert abs(after["rounds"] - after["reference_rounds"]) <= 4, after
    # healing cannot beat one hop a round across the box
    assert after["rounds"] > after["diameter_hops"]


def test_an_epoch_cut_short_is_reported_as_never_converged(runs):
    sc, settle, values = runs
    first = settle[0]
    # at the move, devices far from the first source are still at infinity
    assert not np.isfinite(values[sc["perturbations"][0]["round"] - 1]).all()
    assert first["rounds"] is None and not first["converged"]
    assert first["stable_rounds"] < first["hold_rounds"]


def test_the_summary_states_the_criterion(runs):
    sc, _, _ = runs
    text = proto_ref.compare("(sense 1)", {**sc, "rounds": 20,
                                           "perturbations": [{**sc["perturbations"][0],
                                                              "round": 10}]}).summary()
    assert "of its own value at the epoch's end" in " ".join(text.split())
