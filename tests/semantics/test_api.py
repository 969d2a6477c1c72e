"""proto_ref.evaluate / reference and the `proto-ref eval` verb."""

import json

import numpy as np
import pytest

import proto_ref
from proto_ref.api import ENGINES, evaluate, get_engine
from proto_ref.cli import main
from proto_ref.language.errors import ProtoError


def test_one_device_at_the_origin():
    assert evaluate("(+ 1 2)") == [3.0]
    assert evaluate("(coord)") == [[0.0, 0.0]]


def test_tuples_come_back_as_nested_lists():
    assert evaluate("(tup 1 (tup 2 3))") == [[1.0, [2.0, 3.0]]]


def test_devices_in_the_default_arena():
    got = evaluate("(coord)", devices=50, seed=1)
    xy = np.array(got)
    assert xy.shape == (50, 2)
    assert np.all(np.abs(xy[:, 0]) <= 66) and np.all(np.abs(xy[:, 1]) <= 50)
    assert evaluate("(hood-radius)", devices=3) == [15.0] * 3


def test_same_seed_same_placement_other_seed_other():
    assert evaluate("(coord)", devices=5, seed=2) == evaluate("(coord)", devices=5, seed=2)
    assert evaluate("(coord)", devices=5, seed=2) != evaluate("(coord)", devices=5, seed=3)


def test_positions_fix_placement_and_radius_overrides_range():
    pos = [[0, 0], [1, 0], [5, 0]]
    assert evaluate("(sum-hood (nbr 1))", positions=pos, rounds=2, radius=1.5) == \
        [2.0, 2.0, 1.0]


def test_positions_from_csv(tmp_path):
    f = tmp_path / "pos.csv"
    f.write_text("x,y\n0,0\n3,4\n")
    assert evaluate("(max-hood (nbr-range))", positions=str(f), radius=10, rounds=2) == [5.0, 5.0]


def test_source_may_be_a_file(tmp_path):
    f = tmp_path / "prog.proto"
    f.write_text("(def twice (x) (* 2 x))\n(twice 21)\n")
    assert evaluate(str(f)) == [42.0]


def test_distance_to_on_a_line_of_devices():
    pos = [[0, 0], [1, 0], [2, 0], [3, 0]]
    got = evaluate("(distance-to (= (mid) 0))", positions=pos, radius=1.5, rounds=12)
    assert np.allclose(got, [0, 1, 2, 3])


def test_unknown_engine_names_the_available_ones():
    with pytest.raises(ProtoError, match="unknown engine 'warp'.*reference"):
        evaluate("1", engine="warp")
    assert get_engine("reference") is ENGINES["reference"]


def test_reference_returns_a_trace():
    from proto_ref.semantics.medium import Medium

    medium = Medium.from_points(np.array([[0.0, 0.0], [1.0, 0.0]]), 1.5)
    tr = proto_ref.reference("(rep t 0 (+ t 1))", medium, 3)
    assert tr.engine == "reference" and len(tr.rounds) == 3
    assert tr.final.value.tolist() == [3.0, 3.0]


def test_cli_eval_prints_the_value(capsys):
    assert main(["eval", "(+ 1 2)"]) == 0
    assert capsys.readouterr().out.strip() == "3"


def test_cli_eval_json(capsys):
    assert main(["eval", "(tup (mid) inf)", "-n", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["values"] == [[0, "inf"], [1, "inf"]]


def test_cli_eval_summarises_many_devices(capsys):
    assert main(["eval", "(mid)", "-n", "100", "--rounds", "1"]) == 0
    out = capsys.readouterr().out
    assert "(100 devices)" in out and "min 0  mean 49.5  max 99" in out


def test_cli_eval_errors_exit_65(capsys):
    assert main(["eval", "(+ (tup 1 2) 3)"]) == 65
    # an unknown engine is a bad flag value: a usage error listing the choices
    with pytest.raises(SystemExit) as e:
        main(["eval", "1", "--engine", "warp"])
    assert e.value.code == 64
    err = capsys.readouterr().err
    assert "Traceback" not in err and "invalid choice: 'warp'" in err and "vm" in err


def test_reference_on_a_scenario_runs_on_its_fine_mesh():
    tr = proto_ref.reference("(sense 1)", None, 2)     # None: the default scenario
    mesh = tr.info["medium"]
    assert mesh.n > 100 and tr.final.positions.shape == (mesh.n, mesh.dim)
    assert set(np.unique(tr.final.value)) <= {0.0, 1.0}


@pytest.mark.parametrize("kwargs, key", [
    ({"devices": 0}, "devices"),
    ({"rounds": 0}, "rounds"),
    ({"radius": 0.0, "devices": 3}, "radius"),
    ({"positions": [[0.0, 0.0, 0.0, 0.0]]}, "positions"),
    ({"positions": [[0.0, float("nan")]]}, "positions"),
])
def test_bad_parameters_are_named(kwargs, key):
    with pytest.raises(ProtoError) as err:
        evaluate("1", **kwargs)
    assert err.value.key == key or key in err.value.message
