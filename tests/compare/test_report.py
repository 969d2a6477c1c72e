"""The report on synthetic traces: JSON keys, figures, HTML, atomic writes."""

import json

import numpy as np
import pytest

from proto_ref.compare import compare
from proto_ref.compare import report as R

TOP_KEYS = {"schema", "program", "scenario", "reference", "outputs", "timing", "series"}
SCALAR_KEYS = {"name", "kind", "rms", "max_abs_error", "mean_error", "mean_relative_error",
               "p95_relative_error", "reference_self_error", "settle_rounds", "bins"}


@pytest.fixture
def synthetic(fake_paths):
    return compare("(sense 1)", fake_paths)


def test_json_has_the_issue_keys(synthetic):
    d = synthetic.to_json()
    assert TOP_KEYS <= set(d)
    assert d["schema"] == 1
    assert d["scenario"]["seed"] == 1 and d["scenario"]["devices"]["count"] == 60
    assert set(d["reference"]) >= {"mesh_points", "points_per_neighbourhood"}
    assert d["reference"]["mesh_points"] == 900
    (out,) = d["outputs"]
    assert SCALAR_KEYS <= set(out) and out["kind"] == "scalar"
    json.dumps(d, allow_nan=False)       # strictly valid JSON


def test_scalar_figures_match_the_synthetic_error(synthetic):
    out = synthetic.output("value")
    # at the last round the swarm is 1.05 x the true distance: signed error 0.05 d
    assert out["mean_relative_signed_error"] == pytest.approx(out["mean_relative_error"], rel=0.05)
    assert out["mean_error"] > 0
    # the refined reference differs by 0.1 % (plus interpolation): far below
    assert out["reference_self_error"] < out["mean_relative_error"] / 5
    ratios = [b["mean_ratio"] for b in out["bins"] if b["mean_ratio"] is not None]
    # (the band holding the source, where the true value is ~0, is left out)
    assert ratios and all(r == pytest.approx(1.05, abs=0.02) for r in ratios[1:])


def test_settle_after_the_source_move(synthetic):
    settle = synthetic.output("value")["settle_rounds"]
    assert [s["after_round"] for s in settle] == [0, 6]
    assert settle[1]["perturbation"] == "move-source"
    assert settle[1]["rounds"] == 2          # the fake swarm lags two rounds
    assert settle[0]["rounds"] == 0


def test_series_per_round(synthetic):
    s = synthetic.to_json()["series"]
    assert s["rounds"] == list(range(12))
    assert len(s["outputs"]["value"]["mean_relative_error"]) == 12
    assert s["perturbations"] == [6]


def test_summary_table_and_html(synthetic):
    text = synthetic.summary()
    for word in ("output", "metric", "value", "reference uncertainty", "RMS error"):
        assert word in text
    page = synthetic._repr_html_()
    assert page.startswith("<!doctype html>") and "data:image/png;base64," in page


def test_write_puts_json_pngs_and_html(tmp_path, synthetic):
    written = synthetic.write(tmp_path, html_page=True, stem="dist")
    names = {p.name for p in written}
    assert {"dist.json", "dist.html", "dist-error_over_time.png",
            "dist-value_vs_distance.png", "dist-value_side_by_side.png"} <= names
    assert json.loads((tmp_path / "dist.json").read_text())["schema"] == 1
    assert not list(tmp_path.glob(".*tmp"))


def test_interrupted_write_leaves_no_half_report(tmp_path, monkeypatch):
    target = tmp_path / "r.json"
    target.write_text('{"old": true}')

    class Boom(Exception):
        pass

    real_fsync = R.os.fsync

    def boom(fd):
        raise Boom()

    monkeypatch.setattr(R.os, "fsync", boom)
    with pytest.raises(Boom):
        R.atomic_write(target, "x" * 100000)
    monkeypatch.setattr(R.os, "fsync", real_fsync)
    assert target.read_text() == '{"old": true}'       # the old file is intact
    assert list(tmp_path.iterdir()) == [target]         # and no temporary is left


def test_json_safe_turns_non_finite_into_null():
    assert R.json_safe({"a": np.float64("inf"), "b": [np.nan, np.int64(3)]}) == \
        {"a": None, "b": [None, 3]}


def test_abstraction_violations_reach_the_report(fake_paths):
    rep = compare("(+ (sense 1) (rnd 0 1))", fake_paths)
    assert rep.output("value")["abstraction_violations"] == ["rnd"]
    assert any("discretisation" in line for line in rep.violation_lines())


def test_public_api_is_callable_even_after_submodule_imports(fake_paths):
    import proto_ref
    import proto_ref.compare.metrics  # noqa: F401  (binds proto_ref.compare to the package)

    rep = proto_ref.compare("(sense 1)", fake_paths, seed=4)
    assert rep.to_json()["scenario"]["seed"] == 4


def test_figures_are_matplotlib_figures_then_paths(tmp_path, synthetic):
    from matplotlib.figure import Figure

    assert "error_over_time" in synthetic.figures
    assert all(isinstance(f, Figure) for f in synthetic.figures.values())
    synthetic.write(tmp_path)
    assert all(p.exists() for p in synthetic.figures.values())


def test_an_actuator_the_program_never_drives_is_a_located_error(fake_paths):
    from proto_ref.language.errors import ScenarioError

    text = fake_paths + '[[outputs]]\nname = "led"\nactuator = "green"\n'
    with pytest.raises(ScenarioError) as e:
        compare("(sense 1)", text)
    assert "never drives" in e.value.message and e.value.key == "outputs.0.actuator"
    assert e.value.span.line == text.splitlines().index('actuator = "green"') + 1


def test_cli_flags_json_no_plots_html(tmp_path, fake_paths, capsys):
    from proto_ref.cli import main

    sc = tmp_path / "s.toml"
    sc.write_text(fake_paths)
    prog = tmp_path / "p.proto"
    prog.write_text("(sense 1)\n")
    out = tmp_path / "out"
    code = main(["compare", str(prog), "--scenario", str(sc), "-o", str(out), "--no-plots",
                 "--html", "--json", str(tmp_path / "x.json"), "--seed", "5"])
    assert code == 0
    assert json.loads((tmp_path / "x.json").read_text())["scenario"]["seed"] == 5
    run = out / "p-s"
    assert (run / "p.html").exists() and not list(run.glob("*.png"))
    assert (run / "p-devices.csv").read_text().startswith("round,t,device,x,y,value,")
    err = capsys.readouterr().err
    assert "wrote:" in err and "x.json" in err


def test_one_dimensional_side_by_side_is_a_curve():
    from proto_ref.viz.figures import side_by_side

    x = np.linspace(0, 1, 20)[:, None]
    fig = side_by_side(x, x[:, 0], x[::4], x[::4, 0] * 1.1)
    assert len(fig.axes) == 2 and fig.axes[0].lines


def test_sweep_gives_one_row_per_setting(fake_paths):
    from proto_ref.compare.sweep import sweep

    rows = sweep("(sense 1)", fake_paths, seed=(1, 2), count=(40, 60))
    assert [(r["seed"], r["devices"]) for r in rows] == [(1, 40), (1, 60), (2, 40), (2, 60)]
    assert all(r["output"] == "value" and r["settle_rounds"] == [2] for r in rows)
    assert all(r["mean_relative_error"] > r["reference_self_error"] for r in rows)
