"""Scenario inheritance (``extends``): a file changes only what differs from
another, relative to itself; errors name the file the bad key is in;
cycles and missing files are located refusals."""

from pathlib import Path

import pytest

from proto_ref.compare import scenario as S
from proto_ref.language.errors import ScenarioError

ROOT = Path(__file__).resolve().parents[2]

BASE = """\
name = "base"
seed = 3
platform = "swarmbot"
rounds = 12

[manifold]
kind = "box"
lo = [0.0, 0.0]
hi = [4.0, 4.0]

[devices]
count = 30

[sensors.is-light]
region = { shape = "disk", center = [3.0, 3.0], radius = 0.5 }

[reference]
points_per_neighbourhood = 20
refine = false
"""


def _write(path: Path, text: str) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return str(path)


def test_a_file_changes_only_what_differs_and_its_path_is_its_own(tmp_path, monkeypatch):
    _write(tmp_path / "lib" / "base.toml", BASE)
    child = _write(tmp_path / "child.toml", 'extends = "lib/base.toml"\nname = "child"\n'
                   'duration = 5.0\n[sensors.sense1]\n'
                   'region = { shape = "disk", center = [1.0, 1.0], radius = 0.5 }\n'
                   '[reference]\nk_interpolate = 2\n')
    monkeypatch.chdir(tmp_path / "lib")          # relative to the file, not the cwd
    sc = S.load_scenario(child)
    assert (sc.name, sc.seed, sc.platform, sc.count) == ("child", 3, "swarmbot", 30)
    assert sc.rounds is None and sc.duration == 5.0            # duration replaces rounds
    assert list(sc.sensors) == ["sense1"]                      # a table replaces the base's
    assert (sc.points_per_neighbourhood, sc.refine, sc.k_interpolate) == (20, False, 2)
    assert "extends" not in sc.data and sc.data["manifold"]["hi"] == [4.0, 4.0]


def test_a_chain_of_three_files(tmp_path):
    _write(tmp_path / "a.toml", BASE)
    _write(tmp_path / "sub" / "b.toml", 'extends = "../a.toml"\nseed = 9\n')
    c = _write(tmp_path / "sub" / "deeper" / "c.toml", 'extends = "../b.toml"\nrounds = 4\n')
    sc = S.load_scenario(c)
    assert (sc.seed, sc.rounds, sc.count) == (9, 4, 30)
    assert [Path(layer.file).name for layer in sc.layers] == ["c.toml", "b.toml", "a.toml"]


def test_an_inherited_bad_value_names_the_base_file_line(tmp_path):
    base = _write(tmp_path / "base.toml", BASE.replace("count = 30", "count = -4"))
    child = _write(tmp_path / "child.toml", 'extends = "base.toml"\nseed = 1\n')
    with pytest.raises(ScenarioError) as e:
        S.load_scenario(child)
    assert e.value.key == "devices.count"
    assert e.value.span.file == base and e.value.span.line == BASE.splitlines().index(
        "count = 30") + 1
    # and the child's own bad value names the child's line
    bad = _write(tmp_path / "bad.toml", 'extends = "base.toml"\n\nseed = "x"\n')
    with pytest.raises(ScenarioError) as e:
        S.load_scenario(bad)
    assert (e.value.key, e.value.span.file, e.value.span.line) == ("seed", bad, 3)


@pytest.mark.parametrize("target, words", [
    ("missing.toml", "no scenario file 'missing.toml'"),
    ("base.proto", "not a scenario file"),
    ("", "expected the path"),
    (3, "expected the path"),
])
def test_a_bad_extends_is_located_at_its_key(tmp_path, target, words):
    _write(tmp_path / "base.proto", "(sense 1)\n")
    value = f'"{target}"' if isinstance(target, str) else str(target)
    child = _write(tmp_path / "child.toml", f'name = "c"\nextends = {value}\n')
    with pytest.raises(ScenarioError, match=words) as e:
        S.load_scenario(child)
    assert (e.value.key, e.value.span.file, e.value.span.line) == ("extends", child, 2)


def test_cycles_are_refused_where_they_close(tmp_path):
    a = _write(tmp_path / "a.toml", 'extends = "b.toml"\n')
    b = _write(tmp_path / "b.toml", 'seed = 1\nextends = "./a.toml"\n')
    with pytest.raises(ScenarioError, match=r"a cycle of extends: a.toml -> b.toml -> a.toml") \
            as e:
        S.load_scenario(a)
    assert (e.value.span.file, e.value.span.line) == (b, 2)
    me = _write(tmp_path / "me.toml", 'extends = "me.toml"\n')
    with pytest.raises(ScenarioError, match="cycle"):
        S.load_scenario(me)


def test_a_chain_deeper_than_the_limit_is_refused(tmp_path):
    from proto_ref.compare.extends import MAX_DEPTH

    _write(tmp_path / "f0.toml", BASE)
    for i in range(1, MAX_DEPTH + 3):
        _write(tmp_path / f"f{i}.toml", f'extends = "f{i - 1}.toml"\n')
    assert S.load_scenario(str(tmp_path / f"f{MAX_DEPTH}.toml")).count == 30
    with pytest.raises(ScenarioError, match="deep"):
        S.load_scenario(str(tmp_path / f"f{MAX_DEPTH + 2}.toml"))


def test_a_base_that_is_not_toml_names_its_own_line(tmp_path):
    base = _write(tmp_path / "base.toml", 'seed = 1\nrounds = = 3\n')
    child = _write(tmp_path / "child.toml", 'extends = "base.toml"\n')
    with pytest.raises(ScenarioError, match="not valid TOML") as e:
        S.load_scenario(child)
    assert (e.value.span.file, e.value.span.line) == (base, 2)


def test_set_cannot_change_the_base(tmp_path):
    child = _write(tmp_path / "child.toml", 'extends = "x.toml"\n')
    _write(tmp_path / "x.toml", BASE)
    with pytest.raises(ScenarioError, match="--set extends") as e:
        S.load_scenario(child, sets=["extends=y.toml"])
    assert e.value.key == "--set"


def test_the_top_level_paper_names_point_at_the_paper_files():
    top = S.load_scenario(str(ROOT / "examples" / "fig12-source-move.toml"))
    paper = S.load_scenario(str(ROOT / "examples" / "paper" / "fig12-source-move.toml"))
    assert {**top.to_dict(), "file": ""} == {**paper.to_dict(), "file": ""}
    pen = S.load_scenario(str(ROOT / "examples" / "fig22-swarmbot-pen.toml"))
    fig22 = S.load_scenario(str(ROOT / "examples" / "paper" / "fig22-swarmbot-pen.toml"))
    same = ("seed", "platform", "rounds", "manifold", "devices", "placement", "reference")
    assert all(pen.to_dict()[k] == fig22.to_dict()[k] for k in same)
    # a source for distance-to, compared with the continuum
    assert "sense1" in pen.sensors and not fig22.sensors
    assert (pen.outputs[0].covariate, pen.outputs[0].truth) == ("source", "reference")


def test_a_sweep_cell_carries_the_folded_scenario(tmp_path):
    from proto_ref.sweep import load_sweep

    _write(tmp_path / "lib" / "base.toml", BASE)
    _write(tmp_path / "child.toml", 'extends = "lib/base.toml"\nseed = 7\n')
    sweep = _write(tmp_path / "s.toml", f'program = "{ROOT / "examples" / "distance-to.proto"}"\n'
                   '[scenario]\nfile = "child.toml"\nrounds = 5\n[axes]\nseed = [1, 2]\n')
    spec = load_sweep(sweep)
    assert "extends" not in spec.base
    assert (spec.base["seed"], spec.base["rounds"], spec.base["devices"]) == (7, 5, {"count": 30})
    bad = _write(tmp_path / "s2.toml", 'program = "(sense 1)"\n[scenario]\n'
                 'extends = "child.toml"\n')
    with pytest.raises(ScenarioError, match="file =") as e:
        load_sweep(bad)
    assert e.value.span.line == 3
