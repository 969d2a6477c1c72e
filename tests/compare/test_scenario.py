"""Scenario validation: every bad key is an error naming file, line and key."""

import pytest

from proto_ref.cli import main
from proto_ref.compare import scenario as S
from proto_ref.compare.locate import KeyLocator
from proto_ref.language.errors import ScenarioError

GOOD = """\
seed = 3
rounds = 30
[manifold]
kind = "box"
lo = [0.0, 0.0]
hi = [50.0, 50.0]
[devices]
neighbours = 12
count = 200
[sensors.sense1]
region = { shape = "disk", center = [10.0, 10.0], radius = 4.0 }
[[perturbations]]
round = 10
kind = "move-source"
to = [40.0, 40.0]
[[outputs]]
name = "value"
tolerance = 0.03
"""


def _err(text, name="bad.toml") -> ScenarioError:
    with pytest.raises(ScenarioError) as e:
        S.parse_scenario(text, name)
    return e.value


def test_good_scenario_parses_and_move_source_jumps():
    sc = S.parse_scenario(GOOD, "good.toml")
    S.finish_times(sc, 1.0)
    assert (sc.seed, sc.rounds, sc.count, sc.neighbours) == (3, 30, 200, 12.0)
    s = sc.sensors["sense1"]
    assert s.center_at(9).tolist() == [10.0, 10.0]
    assert s.center_at(10).tolist() == [40.0, 40.0]
    assert sc.outputs[0].tolerance == 0.03
    assert sc.perturbation_rounds() == [10]


@pytest.mark.parametrize("text,line,key", [
    ("seed = 0\ncolour = 3\n", 2, "colour"),                                  # unknown key
    ("rounds = 'ten'\n", 1, "rounds"),                                        # wrong type
    ("[devices]\ncount = -5\n", 2, "devices.count"),                          # negative count
    ("[devices]\nneighbours = true\n", 2, "devices.neighbours"),              # bool is no number
    ("[sensors.sense1]\nregion = { shape = 'disk', center = [1, 1], radius = -2 }\n", 2,
     "sensors.sense1.region.radius"),
    ("[[perturbations]]\nround = 1\nkind = 'add'\ncount = 2\n[[perturbations]]\nround = 2\n"
     "kind = 'remove'\ncount = -1\n", 8, "perturbations.1.count"),
    ("[[perturbations]]\nround = 1\nkind = 'explode'\n", 3, "perturbations.0.kind"),
    ("[reference]\npoints_per_neighbourhood = 0\n", 2, "reference.points_per_neighbourhood"),
    ("[sensors.sense9]\nregion = {}\n", 1, "sensors.sense9"),
])
def test_bad_keys_name_line_and_key(text, line, key):
    e = _err(text)
    assert e.span.file == "bad.toml"
    assert e.span.line == line, e.format()
    assert e.key == key
    assert key in e.format() and f"bad.toml:{line}:" in e.format()


def test_path_point_error_inside_multiline_array():
    text = ("[sensors.sense1]\nregion = {shape='disk', center=[1.0,1.0], radius=1.0}\n"
            "path = [ {round = 0, center = [1.0, 1.0]},\n"
            "         {round = 5, centre = [2.0, 2.0]} ]\n")
    e = _err(text)
    assert (e.span.line, e.key) == (4, "sensors.sense1.path.1.centre")


def test_locator_follows_array_tables_and_subtables():
    text = "[[a]]\nx = 1\n[[a]]\nx = 2\n[a.b]\ny = 3\n"
    loc = KeyLocator(text)
    assert loc.find(("a", 0, "x"))[0] == 2
    assert loc.find(("a", 1, "x"))[0] == 4
    assert loc.find(("a", 1, "b", "y"))[0] == 6


def test_overrides_replace_and_reopen_the_derived_setting():
    sc = S.parse_scenario(GOOD, "good.toml")
    sc2 = S.apply_overrides(sc, count=500, rounds=12, seed=9)
    assert (sc2.count, sc2.rounds, sc2.seed, sc2.range) == (500, 12, 9, None)
    with pytest.raises(ScenarioError, match="--rounds"):
        S.apply_overrides(sc, rounds=-1)


def test_dict_scenarios_go_through_the_same_validation():
    sc = S.load_scenario({"seed": 1, "manifold": {"kind": "box", "lo": [0, 0], "hi": [1, 1]},
                          "sensors": {"sense1": {"region": {"shape": "disk",
                                                            "center": [0.5, 0.5],
                                                            "radius": 0.1}}}})
    assert sc.sensors["sense1"].region.radius == 0.1
    with pytest.raises(ScenarioError, match="unknown key 'sede'"):
        S.load_scenario({"sede": 1})


def test_default_scenario_is_valid():
    sc = S.default_scenario()
    assert sc.manifold["kind"] == "box" and "sense1" in sc.sensors and sc.rounds


@pytest.mark.parametrize("body,key", [
    ("[devices]\ncount = -3\n", "devices.count"),
    ("seed = 0\nwat = 1\n", "wat"),
    ("motion = 'yes'\n", "motion"),
])
def test_cli_exits_65_with_file_line_and_key(tmp_path, capsys, body, key):
    prog = tmp_path / "p.proto"
    prog.write_text("(sense 1)\n")
    sc = tmp_path / "bad.toml"
    sc.write_text(body)
    code = main(["compare", str(prog), "--scenario", str(sc), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 65
    assert f"{sc}:" in err and key in err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_region_outside_the_manifold_is_located(tmp_path, capsys):
    pytest.importorskip("proto_ref.space.manifold")
    from proto_ref.compare.runner import resolve

    text = ("rounds = 5\n[manifold]\nkind = 'box'\nlo = [0.0, 0.0]\nhi = [10.0, 10.0]\n"
            "[sensors.sense1]\nregion = { shape = 'disk', center = [50.0, 50.0], radius = 2.0 }\n")
    sc = S.parse_scenario(text, "out.toml")
    with pytest.raises(ScenarioError) as e:
        resolve(sc)
    assert e.value.span.line == 7
    assert "outside the manifold" in e.value.message and e.value.key == "sensors.sense1.region"


def test_manifold_errors_are_located_in_the_file():
    pytest.importorskip("proto_ref.space.manifold")
    from proto_ref.compare.runner import resolve

    text = "rounds = 5\n[manifold]\nkind = 'box'\nlo = [0.0, 0.0]\nhi = 'far'\n"
    with pytest.raises(ScenarioError) as e:
        resolve(S.parse_scenario(text, "m.toml"))
    assert e.value.span.line == 5 and e.value.key.startswith("manifold.hi")


def test_environment_moves_sources_along_paths_and_jumps():
    pytest.importorskip("proto_ref.space.sensors")
    import numpy as np

    from proto_ref.compare.runner import build_environment

    text = ("[sensors.sense1]\nregion = { shape = 'disk', center = [0.0, 0.0], radius = 1.0 }\n"
            "path = [ { round = 0, center = [0.0, 0.0] }, { round = 10, center = [10.0, 0.0] } ]\n"
            "[sensors.is-light]\nregion = { shape = 'box', min = [0.0, 0.0], max = [1.0, 1.0] }\n"
            "[[perturbations]]\ntime = 4.0\nkind = 'move-source'\nsensor = 'is-light'\n"
            "to = [5.5, 5.5]\n")
    sc = S.parse_scenario(text, "env.toml")
    S.finish_times(sc, 2.0)                      # 2 s per round: time 4 s is round 2
    assert sc.perturbations[0].round == 2
    env = build_environment(sc, 2.0)
    pts = np.array([[0.0, 0.0], [5.0, 0.0], [5.5, 5.5]])
    read = lambda name, t: env.values(name, (np.ones(3),) if name == "sense" else (),  # noqa
                                      pts, t, np.arange(3), None)
    assert read("sense", 0.0).tolist() == [1.0, 0.0, 0.0]
    assert read("sense", 10.0).tolist() == [0.0, 1.0, 0.0]     # round 5: centre (5, 0)
    assert read("is-light", 2.0).tolist() == [1.0, 0.0, 0.0]   # round 1: not moved yet
    assert read("is-light", 4.0).tolist() == [0.0, 0.0, 1.0]   # round 2: moved


def test_a_mesh_too_large_fails_before_any_run_at_the_reference_table():
    pytest.importorskip("proto_ref.semantics.mesh")
    from proto_ref.compare import compare

    text = ("rounds = 3\n[manifold]\nkind = 'box'\nlo = [0.0, 0.0]\nhi = [1000.0, 1000.0]\n"
            "[devices]\ncount = 50\nrange = 5.0\n[reference]\npoints_per_neighbourhood = 5000\n")
    with pytest.raises(ScenarioError) as e:
        compare("(sense 1)", text)
    assert e.value.span.line == 9 and e.value.key.startswith("reference.")
