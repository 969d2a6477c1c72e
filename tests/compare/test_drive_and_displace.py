"""Drive perturbations (Fig. 23's moving leader) and the reference's side
of displace (matter displaced with motion on)."""

import numpy as np
import pytest

pytest.importorskip("proto_ref.semantics.mesh")
pytest.importorskip("proto_ref.kernel.engine")

from proto_ref.compare import compare, runner  # noqa: E402
from proto_ref.compare.scenario import parse_scenario  # noqa: E402
from proto_ref.kernel.faults import path_point  # noqa: E402
from proto_ref.language.errors import ScenarioError  # noqa: E402

FIG23 = "examples/paper/fig23-swarmbot-dilate.toml"
LEADER = "examples/elect-leader-dilate.proto"

BOX = """\
seed = 3
rounds = 10
[manifold]
kind = "box"
lo = [0.0, 0.0]
hi = [10.0, 10.0]
[devices]
count = 30
range = 3.0
"""


def _err(text) -> ScenarioError:
    with pytest.raises(ScenarioError) as e:
        sc = parse_scenario(text, "bad.toml")
        runner.resolve(sc)
    return e.value


@pytest.mark.parametrize("body,line,key", [
    ('kind = "drive"\nround = 1\npath = [[1.0, 1.0], [2.0, 2.0]]\n', 10, "perturbations.0"),
    ('kind = "drive"\nround = 1\npath = [[1.0, 1.0], [2.0, 2.0]]\nspeed = -1.0\n', 14,
     "perturbations.0.speed"),
    ('kind = "drive"\nround = 1\npath = [[1.0, 1.0]]\nspeed = 1.0\n', 13,
     "perturbations.0.path"),
    ('kind = "drive"\nround = 1\ndevice = "boss"\npath = [[1.0, 1.0], [2.0, 2.0]]\nspeed = 1.0\n',
     13, "perturbations.0.device"),
    ('kind = "drive"\nround = 1\ndevice = 30\npath = [[1.0, 1.0], [2.0, 2.0]]\nspeed = 1.0\n',
     13, "perturbations.0.device"),
    ('kind = "drive"\nround = 1\npath = [[1.0, 1.0], [20.0, 2.0]]\nspeed = 1.0\n', 13,
     "perturbations.0.path.1"),
    ('kind = "drive"\nround = 1\npath = [[1.0, 1.0], [2.0, 2.0, 0.0]]\nspeed = 1.0\n', 13,
     "perturbations.0.path.1"),
    ('kind = "drive"\nround = 1\npath = [[1.0, 1.0], [2.0, 2.0]]\nspeed = 1.0\nby = [1.0, 0.0]\n',
     15, "perturbations.0.by"),
])
def test_bad_drives_name_line_and_key(body, line, key):
    e = _err(BOX + "[[perturbations]]\n" + body)
    assert e.span.file == "bad.toml" and e.key == key
    assert e.span.line == line, e.format()


def test_drive_reaches_the_kernel_as_a_drive_of_the_leader():
    sc = parse_scenario(BOX + '[[perturbations]]\ntime = 2.0\nkind = "drive"\n'
                        'path = [[1.0, 1.0], [5.0, 1.0]]\nspeed = 0.5\n', "ok.toml")
    setup = runner.resolve(sc)
    (ev,) = runner._faults(sc, setup, np.zeros((30, 2)))
    assert type(ev).__name__ == "Drive" and ev.devices == (0,) and ev.speed == 0.5
    assert ev.t == pytest.approx(2.0) and ev.end == pytest.approx(10.0)
    d = sc.to_dict()["perturbations"][0]
    assert d["kind"] == "drive" and d["path"] == [[1.0, 1.0], [5.0, 1.0]]


@pytest.fixture(scope="module")
def fig23():
    return compare(LEADER, FIG23)


def test_fig23_reports_agreement_per_tenth_of_a_metre_to_the_moving_leader(fig23):
    out = fig23.output("value")
    assert out["kind"] == "boolean" and out["truth"] == "covariate"
    bins = out["pooled_bins"]
    assert bins and all(b["hi"] - b["lo"] == pytest.approx(0.1) for b in bins)
    for b in bins:
        assert b["agreement"] is None or 0.0 <= b["agreement"] <= 1.0
    # the covariate follows the leader: row 0 (device 0) is at distance 0, on
    # the drive's path, and far from where it was placed
    arr = fig23.arrays["value"]
    pos, cov = arr["positions"], arr["covariate"]
    assert cov[0] == 0.0
    assert np.allclose(cov, np.linalg.norm(pos - pos[0], axis=1))
    path = np.array([[0.4, 0.4], [2.0, 2.0], [2.0, 0.4], [0.4, 2.0]])
    on_path = path_point(path, np.linspace(0, 6.2, 6201))
    assert np.min(np.linalg.norm(on_path - pos[0], axis=1)) < 1e-6
    # ... and it has moved: at 0.08 m/s for about 79 s it is near the path's end
    assert np.linalg.norm(pos[0] - path[-1]) < 0.1
    # decisions far from the 0.8 m edge are right more often than at the edge
    def agreement(lo, hi):
        sel = [b for b in bins if lo <= b["lo"] < hi - 1e-9 and b["count"]]
        return sum(b["agreement"] * b["count"] for b in sel) / sum(b["count"] for b in sel)

    assert agreement(0.0, 0.5) > agreement(0.6, 0.9)
    assert agreement(1.1, 2.5) > agreement(0.6, 0.9)


def test_the_leader_is_the_least_id_that_elect_leader_elects(fig23):
    # what the swarm elected: where the output is true the leader is within
    # 0.8 m, so device 0 (the one driven) is inside every settled true region
    arr = fig23.arrays["value"]
    assert arr["output"][0] == 1.0


# ---------------------------------------------------------------------------
# displace: the reference's matter moves with the devices when motion is on

DISPLACE = """\
seed = 5
rounds = 8
motion = true
platform = "ideal"
[manifold]
kind = "box"
lo = [0.0, 0.0]
hi = [20.0, 20.0]
[devices]
count = 120
range = 3.0
[[perturbations]]
round = 4
kind = "displace"
region = { shape = "disk", center = [6.0, 6.0], radius = 4.0 }
by = [8.0, 7.0]
[reference]
points_per_neighbourhood = 30
refine = false
"""
STILL = "(mov (tup 0 0))"


def test_displace_moves_the_reference_matter_inside_the_region_at_that_round():
    sc = parse_scenario(DISPLACE, "d.toml")
    setup = runner.resolve(sc)
    mesh, _ = runner.make_meshes(setup)
    from proto_ref.compare.runner import load_program

    prog, _, _ = load_program(STILL)
    tr = runner.run_reference(prog, mesh, setup, None, np.random.default_rng(0))
    p0 = np.asarray(mesh.positions)
    inside = np.linalg.norm(p0 - [6.0, 6.0], axis=1) < 4.0
    moved = tr.info["moved_before"]
    assert list(moved) == [4]
    want = p0 + np.where(inside[:, None], [8.0, 7.0], 0.0)
    assert np.array_equal(moved[4], want)
    assert np.array_equal(tr.rounds[3].positions, p0)      # not before
    assert np.array_equal(tr.rounds[7].positions, want)    # and it stays


def test_with_motion_off_the_reference_is_not_displaced():
    sc = parse_scenario(DISPLACE.replace("motion = true", "motion = false"), "d.toml")
    setup = runner.resolve(sc)
    assert runner._matter_events(setup) is None


def test_displaced_matter_keeps_robots_and_reference_together(monkeypatch):
    rep = compare(STILL, DISPLACE)
    with_ref = rep.data["series"]["outputs"]["mov"]["wasserstein"]
    monkeypatch.setattr(runner, "_matter_events", lambda setup: None)
    alone = compare(STILL, DISPLACE).data["series"]["outputs"]["mov"]["wasserstein"]
    w0 = with_ref[0]   # before the displace: 120 robots against the matter they sample
    assert alone[:3] == with_ref[:3]
    # the same displacement on both sides: from round 3 (whose record holds
    # the positions before round 4) the distance stays at the sampling level;
    # the swarm alone displaced leaves a disk of robots away from the matter
    assert max(with_ref[3:]) <= 1.1 * w0
    assert min(alone[3:]) > 1.3 * w0


def test_reference_hook_is_bit_identical_when_it_moves_nothing():
    from proto_ref.compare.runner import load_program
    from proto_ref.semantics import reference

    sc = parse_scenario(DISPLACE.replace("motion = true", "motion = false"), "d.toml")
    setup = runner.resolve(sc)
    mesh, _ = runner.make_meshes(setup)
    prog, _, _ = load_program("(rep d 0 (+ (min-hood (nbr d)) (rnd 0 1)))")
    calls = []
    plain = reference.run(prog, mesh, rounds=5, rng=np.random.default_rng(1))
    hooked = reference.run(prog, mesh, rounds=5, rng=np.random.default_rng(1),
                           on_round=lambda k, t, m: calls.append((k, t)))
    assert calls == [(k, float(k)) for k in range(5)]
    for a, b in zip(plain.rounds, hooked.rounds):
        assert np.array_equal(a.value, b.value) and np.array_equal(a.positions, b.positions)
    assert "moved_before" not in hooked.info


def test_no_settle_time_while_a_device_is_driven():
    """A driven leader keeps the answer moving: no settle rounds are reported."""
    import proto_ref

    report = proto_ref.compare("examples/elect-leader-dilate.proto",
                               "examples/paper/fig23-swarmbot-dilate.toml", rounds=12)
    for o in report.to_json()["outputs"]:
        assert not o.get("settle_rounds")
