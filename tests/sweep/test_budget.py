"""The error budget: the ladder of platforms, the arithmetic of shares, and
a small run whose total is the full platform's own comparison."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from proto_ref.language.errors import ScenarioError
from proto_ref.platforms import load_platform
from proto_ref.sweep import error_budget as B

ROOT = Path(__file__).resolve().parents[2]
PEN = str(ROOT / "tests" / "sweep" / "pen.toml")
LEADER = str(ROOT / "examples" / "elect-leader-distance.proto")


def test_the_ladder_starts_ideal_and_ends_at_the_target():
    target = load_platform("swarmbot")
    base = B.stage_platform(target, B.NAMES[:1])
    ideal = load_platform("ideal")
    assert base.comm.range == target.comm.range and base.clock.period == target.clock.period
    assert base.devices == target.devices
    assert base.clock.synchronous and base.comm.rx_loss == 0 and base.localisation == ideal.localisation
    assert base.neighbours == ideal.neighbours and base.body == ideal.body
    assert B._same_model(B.stage_platform(target, B.NAMES), target)
    noise = B.stage_platform(target, ("discretisation", "ranging and localisation noise"))
    assert noise.localisation.range_error == target.localisation.range_error
    assert noise.localisation.weights == "medium" and noise.clock == base.clock
    # lossy links need the table: unlimited, until its own figures are on
    loss = B.stage_platform(target, ("discretisation", "message loss and packets"))
    assert loss.comm == target.comm and loss.neighbours.discovery == "table"
    assert math.isinf(loss.neighbours.capacity)
    both = B.stage_platform(target, ("discretisation", "message loss and packets",
                                     "neighbour-table capacity and timeouts"))
    assert both.neighbours == target.neighbours


def test_shares_are_effects_alone_and_the_interaction_closes_the_sum():
    seeds = [0, 1]
    n = len(B.NAMES)
    cum = {f"cumulative: {name}": [0.1 * (i + 1) + 0.01 * s for s in seeds]
           for i, name in enumerate(B.NAMES)}
    alone = {f"alone: {name}": [0.1 + 0.05 + 0.02 * s for s in seeds] for name in B.NAMES[2:]}
    b = B._shares({**cum, **alone}, seeds, "rms", "value", "swarmbot")
    assert [s["source"] for s in b.shares] == list(B.NAMES)
    assert b.shares[0]["share"] == pytest.approx(0.105)
    assert b.shares[1]["share"] == pytest.approx(0.1)            # cumulative 2 - 1
    assert b.shares[3]["share"] == pytest.approx(0.055)           # alone - discretisation
    assert b.shares[3]["spread"] == pytest.approx(np.std([0.05, 0.06], ddof=1))
    assert b.total == pytest.approx(0.1 * n + 0.005)
    assert sum(s["share"] for s in b.shares) + b.interaction == b.total
    d = json.loads(json.dumps(b.to_json()))
    assert sum(s["share"] for s in d["shares"]) + d["interaction"] == d["total"]
    assert set(d) >= {"total", "shares", "interaction"}
    assert set(d["shares"][0]) == {"source", "share", "spread"}


def test_the_interaction_closes_any_sum_of_shares():
    rng = np.random.default_rng(0)
    for _ in range(500):
        # shares of a total: its own order of magnitude or smaller, either sign
        total = float(rng.uniform(0.01, 10.0)) * 10.0 ** float(rng.integers(-6, 4))
        parts = list(total * rng.uniform(-0.3, 1.0, size=7) * 10.0 ** -rng.integers(0, 6, 7))
        closed, rest = B.close_sum(total, parts)
        assert sum(closed) + rest == total
        assert all(abs(a - b) <= 4 * math.ulp(b) for a, b in zip(closed, parts))


@pytest.fixture(scope="module")
def pen(tmp_path_factory):
    out = tmp_path_factory.mktemp("budget")
    b = B.budget(LEADER, PEN, seeds=1, executor="serial", out=out / "elect-leader-distance-budget-cells")
    return b, out


def test_the_total_is_the_full_platform_comparison(pen):
    from proto_ref.compare import compare

    b, _ = pen
    full = compare(LEADER, PEN).output("value")["rms"]
    assert b.totals == [full] and b.total == full
    assert sum(s["share"] for s in b.shares) + b.interaction == b.total
    # the swarmbot's ranging noise is a real part of its error; its clocks
    # and table cannot be seen in a settled gradient on a still swarm
    shares = {s["source"]: s["share"] for s in b.shares}
    assert shares["discretisation"] > 0 and shares["ranging and localisation noise"] > 0
    assert shares["motion"] == 0.0


def test_the_cli_writes_the_json_and_the_waterfall(pen, tmp_path):
    from proto_ref.cli import main

    b, out = pen
    j = tmp_path / "b.json"
    rc = main(["budget", LEADER, "--scenario", PEN, "--seeds", "1", "--executor", "serial",
               "-o", str(out), "--json", str(j), "--html", "--quiet"])
    assert rc == 0
    d = json.loads(j.read_text())
    assert d["total"] == b.total and [s["share"] for s in d["shares"]] == \
        [s["share"] for s in b.shares]
    assert sum(s["share"] for s in d["shares"]) + d["interaction"] == d["total"]
    assert (out / "elect-leader-distance-budget-waterfall.png").stat().st_size > 1000
    assert "waterfall" in (out / "elect-leader-distance-budget.html").read_text()


def test_an_undefined_error_stops_after_the_full_platform_runs(tmp_path):
    # distance-to of (sense 1) with no sense1 in the scenario: infinite everywhere
    prog = str(ROOT / "examples" / "distance-to.proto")
    with pytest.raises(ScenarioError, match="no finite rms on the full platform run") as e:
        B.budget(prog, PEN, seeds=1, executor="serial", out=tmp_path)
    assert "sensors" in e.value.hint
    assert len(list(tmp_path.glob("cells/*.json"))) == 1


def test_compare_budget_adds_the_budget_to_the_report(pen):
    from proto_ref.cli import main

    b, out = pen
    # the budget's cells are the fixture's (same directory): only compare runs
    rc = main(["compare", LEADER, "--scenario", PEN, "--budget", "--seeds", "1", "-o", str(out),
               "--html", "--force"])
    assert rc == 0
    d = json.loads(next(out.glob("**/elect-leader-distance.json")).read_text())
    assert d["budget"]["total"] == b.total == d["outputs"][0]["rms"]
    assert list(out.glob("**/*budget_waterfall.png"))
    assert "budget waterfall" in next(out.glob("*/elect-leader-distance.html")).read_text()


def test_the_issue_command_splits_distance_to_in_the_fig22_pen(tmp_path, monkeypatch):
    """`proto-ref budget examples/distance-to.proto --scenario
    examples/fig22-swarmbot-pen.toml` (the top-level file extends the paper's
    pen with a sense-1 source): its total is the full platform's own
    comparison, and the shares with the interaction add up to it. Fewer
    rounds and a coarse reference keep it cheap."""
    from proto_ref.cli import main
    from proto_ref.compare import compare

    monkeypatch.chdir(ROOT)                  # the issue's relative paths, as typed
    sets = ["--set", "rounds=10", "--set", "reference.points_per_neighbourhood=12",
            "--set", "reference.refine=false"]
    j = tmp_path / "b.json"
    rc = main(["budget", "examples/distance-to.proto", "--scenario",
               "examples/fig22-swarmbot-pen.toml", *sets, "--seeds", "1", "--executor",
               "serial", "-o", str(tmp_path), "--json", str(j), "--no-plots", "--quiet"])
    assert rc == 0
    d = json.loads(j.read_text())
    assert sum(s["share"] for s in d["shares"]) + d["interaction"] == d["total"]
    full = compare("examples/distance-to.proto", "examples/fig22-swarmbot-pen.toml",
                   sets=sets[1::2]).output("value")["rms"]
    assert d["total"] == full and d["totals"] == [full] and 0 < full < 1
    shares = {s["source"]: s["share"] for s in d["shares"]}
    assert shares["discretisation"] > 0 and shares["ranging and localisation noise"] > 0


def test_a_bad_budget_set_names_the_flag(tmp_path):
    with pytest.raises(ScenarioError) as e:
        B.budget(LEADER, PEN, seeds=1, executor="serial", sets=["devices.count=-3"])
    assert (e.value.span.file, e.value.key) == ("--set", "devices.count")
    with pytest.raises(ScenarioError) as e:
        B.budget(LEADER, PEN, seeds=1, executor="serial", rounds=-2)
    assert e.value.key == "--rounds"


def test_a_platform_that_does_not_load_names_where_it_was_given(tmp_path):
    with pytest.raises(ScenarioError) as e:
        B.budget(LEADER, PEN, seeds=1, executor="serial", platform="nope")
    assert e.value.key == "--platform"
    with pytest.raises(ScenarioError) as e:
        B.budget(LEADER, PEN, seeds=1, executor="serial", sets=["platform=nope"])
    assert (e.value.span.file, e.value.key) == ("--set", "platform")
    f = tmp_path / "p.toml"
    f.write_text(Path(PEN).read_text().replace('platform = "swarmbot"', 'platform = "nope"'))
    with pytest.raises(ScenarioError) as e:
        B.budget(LEADER, str(f), seeds=1, executor="serial")
    assert (e.value.span.file, e.value.span.line) == (str(f), 5)
