"""Round timing policies (kernel/timing.py): how fast a front crosses a
line of devices under each MIT Proto timing, and the 2010 dt / nbr-lag."""

import numpy as np
import pytest

pytest.importorskip("proto_ref.vm.machine")

from proto_ref.kernel import engine  # noqa: E402
from proto_ref.language.errors import PlatformError  # noqa: E402
from proto_ref.language.loader import parse  # noqa: E402
from proto_ref.platforms import load_platform, parse_platform  # noqa: E402
from proto_ref.space.sensors import Environment  # noqa: E402

from .media import make_medium  # noqa: E402

# the falling gradient: a device's value turns finite when the front reaches it
FRONT = "(rep d (inf) (mux (sense 1) 0 (min-hood (+ (nbr d) (nbr-range)))))"
# four devices per communication range, 15 ranges long
SPACING, RADIUS, N = 0.25, 1.0, 60


def _values(program, platform, rounds, seed=0, n=N):
    pos = np.stack([np.arange(n) * SPACING, np.zeros(n)], axis=1)
    env = Environment()
    env.set_region("sense", 1, lambda p: p[:, 0] < 0.1)
    tr = engine.run(parse(program), make_medium(pos, RADIUS), rounds=rounds, environment=env,
                    rng=np.random.default_rng(seed), platform=platform)
    return pos, np.array([np.asarray(r.value, float) for r in tr.rounds])


def rounds_per_hop(platform, seed=0) -> float:
    """Slope of the round each device first holds a finite value against its
    distance in ranges (hops), past the first few ranges."""
    pos, v = _values(FRONT, platform, rounds=40, seed=seed)
    fin = np.isfinite(v)
    assert fin[-1].all(), "the front did not reach the end of the line"
    x = pos[:, 0] / RADIUS
    far = x > 2
    return float(np.polyfit(x[far], fin.argmax(axis=0)[far], 1)[0])


def _timing(name, exports):
    return load_platform(name).with_(timing={"exports": exports})


def test_fronts_move_one_two_and_about_one_point_four_rounds_per_hop():
    triple = rounds_per_hop(_timing("ideal", "triple"))
    broadcast = rounds_per_hop(load_platform("ideal"))
    # the 2010 simulator: random phases, a receiver reads the live exports
    live = [rounds_per_hop("mit2010", seed=s) for s in (0, 1)]
    assert triple == pytest.approx(1.0, abs=0.05)
    assert broadcast == pytest.approx(2.0, abs=0.05)
    assert all(1.2 < r < 1.55 for r in live), live
    # the same random clocks broadcasting instead: slower than live
    assert rounds_per_hop(_timing("mit2010", "broadcast")) > max(live) + 0.2


def test_triple_runs_share_the_round_dt_and_count_three_runs():
    # a dt integral is the same under both timings (the extra runs have dt = 0) ...
    _, a = _values("(rep t 0 (+ t (dt)))", "ideal", rounds=5, n=4)
    _, b = _values("(rep t 0 (+ t (dt)))", _timing("ideal", "triple"), rounds=5, n=4)
    assert np.array_equal(a, b) and a[-1, 0] == 4.0
    # ... but a counter advances once per VM run (as in MIT Proto HEAD)
    _, c = _values("(rep c 0 (+ c 1))", _timing("ideal", "triple"), rounds=5, n=4)
    assert c[:, 0].tolist() == [3.0, 6.0, 9.0, 12.0, 15.0]


def test_mit2010_dt_is_the_period_at_start_and_nbr_lag_is_dt():
    _, dt = _values("(dt)", "mit2010", rounds=3, n=6)
    assert np.allclose(dt, 1.0)
    _, sim_dt = _values("(dt)", "sim", rounds=3, n=6)
    assert np.all(sim_dt[0] == 0.0) and np.allclose(sim_dt[1:], 1.0)
    # every edge, the self edge too, from the first round on
    _, lag = _values("(tup (min-hood (nbr-lag)) (max-hood (nbr-lag)))", "mit2010",
                     rounds=4, n=6)
    assert np.allclose(np.asarray(lag), 1.0)
    _, age = _values("(max-hood+ (nbr-lag))", "sim", rounds=4, n=6)
    assert np.all((age[1:] > 0) & (age[1:] <= 1.5))


def test_live_exports_need_a_blackboard():
    text = ('name = "x"\n[neighbours]\ndiscovery = "table"\n\n[timing]\n'
            'exports = "live"\n')
    with pytest.raises(PlatformError) as e:
        parse_platform(text, "mine.toml")
    assert e.value.key == "timing.exports" and e.value.span.line == 6
    with pytest.raises(PlatformError) as e:
        parse_platform('[timing]\nexports = "twice"\n', "mine.toml")
    assert "broadcast, live, triple" in e.value.message


def test_a_scenario_chooses_the_timing_and_is_checked():
    from proto_ref.compare import scenario as S
    from proto_ref.compare.runner import resolve
    from proto_ref.language.errors import ScenarioError

    base = 'platform = "{p}"\n{e}\n[manifold]\nkind = "box"\nlo = [0, 0]\nhi = [5, 5]\n'
    setup = resolve(S.parse_scenario(base.format(p="sim", e='exports = "triple"'), "s.toml"))
    assert setup.platform.timing.exports == "triple" and setup.scenario.exports == "triple"
    assert resolve(S.parse_scenario(base.format(p="mit2010", e=""))).scenario.exports == "live"
    with pytest.raises(ScenarioError) as e:
        S.parse_scenario(base.format(p="sim", e='exports = "twice"'), "s.toml")
    assert e.value.key == "exports" and e.value.span.line == 2
    with pytest.raises(ScenarioError) as e:
        resolve(S.parse_scenario(base.format(p="mica2", e='exports = "live"'), "s.toml"))
    assert e.value.key == "exports" and "blackboard" in e.value.message
