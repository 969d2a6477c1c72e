"""The analysis notebooks' functions, at tiny sizes with fixed seeds (mesa's
tests/test_examples.py: the notebook logic is importable and tested)."""

import ast
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from proto_ref.analysis import (  # noqa: E402
    bound_rounds, density_sweep, fit_linear, fit_power_law, format_table, healing_scenario,
    healing_sweep, paper_table, plot_density, plot_healing, residual_table, summarise_density)
from proto_ref.analysis.fits import fit_rows  # noqa: E402
from proto_ref.analysis.paper import PAPER_COLUMNS  # noqa: E402
from proto_ref.analysis import fits  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = sorted((ROOT / "analysis").glob("*.ipynb"))


@pytest.fixture(scope="module")
def density_rows():
    return density_sweep(neighbours=(6, 30), seeds=(0,), count=150, rounds=30)


@pytest.fixture(scope="module")
def healing_rows():
    return healing_sweep(sizes=(20, 60), seeds=(0,))


def test_density_rows_have_the_keys_and_the_error_falls_with_density(density_rows):
    keys = {"neighbours", "seed", "devices", "range", "mean_relative_error",
            "p95_relative_error", "infinite_agreement", "reference_self_error", "wall_s"}
    assert [set(r) for r in density_rows] == [keys, keys]
    sparse, dense = density_rows
    assert sparse["devices"] == dense["devices"] == 150
    assert dense["range"] > sparse["range"]
    assert dense["mean_relative_error"] < sparse["mean_relative_error"]
    # the swarm's error is real: far above the reference's own uncertainty
    assert sparse["mean_relative_error"] > 10 * sparse["reference_self_error"]


def test_power_law_fit_recovers_a_known_exponent():
    rng = np.random.default_rng(3)
    noise = lambda: math.exp(rng.normal(0, 0.02))  # noqa: E731
    rows = [{"neighbours": k, "mean_relative_error": 2.0 * k ** -0.7 * noise()}
            for k in (6, 10, 15, 30, 60) for _ in range(3)]
    rows.append({"neighbours": 8, "mean_relative_error": None})
    fit = fit_power_law(rows)
    assert fit["exponent"] == pytest.approx(0.7, abs=0.03)
    assert fit["prefactor"] == pytest.approx(2.0, rel=0.1)
    assert 0 < fit["exponent_stderr"] < 0.03
    assert fit["n"] == 15 and fit["dropped"] == 1
    assert fit_power_law(rows, at_least=15)["n"] == 9


def test_power_law_fit_can_leave_out_cut_swarms():
    rows = [{"neighbours": k, "mean_relative_error": k ** -1.0, "infinite_agreement": 1.0}
            for k in (8, 16, 32)]
    rows.append({"neighbours": 4, "mean_relative_error": 0.01, "infinite_agreement": 0.1})
    assert fit_power_law(rows)["exponent"] < 0.5
    whole = fit_power_law(rows, min_agreement=1.0)
    assert whole["exponent"] == pytest.approx(1.0) and whole["n"] == 3


def test_exact_power_law_has_zero_residuals():
    rows = [{"neighbours": k, "mean_relative_error": 5.0 * k ** -1.5} for k in (4, 8, 16)]
    fit = fit_power_law(rows)
    assert fit["exponent"] == pytest.approx(1.5)
    assert fit["exponent_stderr"] == pytest.approx(0.0, abs=1e-9)
    assert max(map(abs, fit["residuals"])) < 1e-12


def test_summary_is_per_density_and_relative_to_the_densest():
    rows = [{"neighbours": k, "seed": s, "mean_relative_error": e, "reference_self_error": 0.001}
            for k, s, e in ((10, 0, 0.2), (10, 1, 0.4), (40, 0, 0.1), (40, 1, 0.1))]
    summary = summarise_density(rows)
    assert [s["neighbours"] for s in summary] == [10, 40]
    assert summary[0]["mean_relative_error"] == pytest.approx(0.3)
    assert summary[0]["mean_relative_error_std"] == pytest.approx(0.1)
    assert summary[0]["ratio_to_densest"] == pytest.approx(3.0)


def test_plot_density_returns_axes(density_rows):
    ax = plot_density(density_rows)
    assert ax.get_xscale() == "log"
    assert any("reference" in t.get_text() for t in ax.get_legend().get_texts())
    matplotlib.pyplot.close(ax.figure)


def test_healing_scenario_keeps_the_density_and_moves_the_source_across():
    small, big = healing_scenario(20), healing_scenario(60)
    density = [s["devices"]["count"] / s["manifold"]["hi"][0] ** 2 for s in (small, big)]
    assert density[0] == pytest.approx(density[1], rel=0.05)
    move = big["perturbations"][0]
    assert move["kind"] == "move-source" and move["to"] == [45.0, 45.0]
    assert move["round"] < big["rounds"] and big["rounds"] > small["rounds"]


def test_healing_rows_grow_with_the_diameter_and_stay_under_the_bound(healing_rows):
    assert [r["size"] for r in healing_rows] == [20, 60]
    for r in healing_rows:
        assert {"hops", "settle_rounds", "reference_settle_rounds", "bound"} <= set(r)
        assert r["bound"] == pytest.approx(bound_rounds(r["hops"]))
        assert r["settle_rounds"] is not None and r["settle_rounds"] <= r["bound"]
        # the move comes after the first gradient converged, and swarm and
        # reference, measured the same way, heal in about the same time
        assert r["first_converged"]
        assert abs(r["settle_rounds"] - r["reference_settle_rounds"]) \
            <= max(4, 0.2 * r["reference_settle_rounds"]), r
    near, far = healing_rows
    assert far["hops"] > 2.5 * near["hops"]
    assert far["settle_rounds"] > near["settle_rounds"]
    assert far["reference_settle_rounds"] > near["reference_settle_rounds"]


def test_linear_fit_recovers_a_known_slope_and_drops_unsettled_rows():
    rows = [{"hops": h, "settle_rounds": 2.5 * h + 4 + d} for h, d in
            ((4, 0.5), (8, -0.5), (12, 0.5), (16, -0.5))]
    rows.append({"hops": 20, "settle_rounds": None})
    fit = fit_linear(rows)
    assert fit["slope"] == pytest.approx(2.5, abs=0.1)
    assert fit["intercept"] == pytest.approx(4.0, abs=1.0)
    assert len(fit["residuals"]) == 4 and fit["dropped"] == 1
    assert sum(fit["residuals"]) == pytest.approx(0.0, abs=1e-9)
    assert fit["slope_stderr"] > 0


def test_a_line_needs_two_distinct_points():
    with pytest.raises(ValueError, match="two distinct"):
        fits.least_squares_line([3.0, 3.0], [1.0, 2.0])


def test_plot_healing_draws_the_bound(healing_rows):
    ax = plot_healing(healing_rows)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(lbl.startswith("bound") for lbl in labels)
    assert any(lbl.startswith("swarm fit") for lbl in labels)
    matplotlib.pyplot.close(ax.figure)


PAPER_FIGURES = [f"Fig. {n}" for n in (10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 22, 23, 24)]


def test_every_experiment_of_the_paper_has_a_run_and_a_scenario():
    from proto_ref.analysis.experiments import EXPERIMENTS, SCENARIOS

    assert list(EXPERIMENTS) == PAPER_FIGURES
    named = {p.name.split("-")[0].rstrip("abcde") for p in SCENARIOS.glob("fig*.toml")}
    assert named == {f"fig{f.split()[1]}" for f in PAPER_FIGURES}


@pytest.mark.parametrize("path", sorted((ROOT / "examples" / "paper").glob("*.toml")),
                         ids=lambda p: p.stem)
def test_paper_scenario_loads_and_names_a_program_that_exists(path):
    import re

    from proto_ref.compare import scenario as S

    sc = S.load_scenario(str(path))
    assert sc.name == path.stem
    text = path.read_text(encoding="utf-8")
    m = re.search(r"proto-ref (?:compare|run) (examples/[\w-]+\.proto) --scenario "
                  r"examples/paper/([\w-]+)\.toml", text)
    assert m and m.group(2) == path.stem, "the file says how to run it"
    assert (ROOT / m.group(1)).is_file()


def test_paper_table_small_rows_are_measured_and_written_as_json(tmp_path, capsys):
    from proto_ref.analysis.paper import main

    out = tmp_path / "rows.json"
    assert main(["--small", "--only", "Fig. 12", "--only", "Fig. 22", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert "Fig. 22" in capsys.readouterr().out
    figures = [r["figure"] for r in rows]
    assert figures.count("Fig. 12") == 1 and figures.count("Fig. 22") == 5
    for r in rows:
        assert set(r) == set(PAPER_COLUMNS)
        assert r["ours"] is not None
    fig12 = rows[0]
    assert fig12["paper"] == 74 and 0 < fig12["ours"] < 200
    leaders = [r for r in rows if r["quantity"].startswith("robots with estimate 0")]
    assert leaders and leaders[0]["ours"] == 1
    assert "74" in format_table(rows)


def test_paper_main_help_does_not_run(capsys):
    from proto_ref.analysis.paper import main

    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    assert "--json" in capsys.readouterr().out


def test_paper_main_rejects_an_unknown_figure(capsys):
    from proto_ref.analysis.paper import main

    with pytest.raises(SystemExit) as e:
        main(["--only", "Fig. 21"])
    assert e.value.code == 2 and "unknown figure" in capsys.readouterr().err


def test_format_table_aligns_and_marks_missing():
    text = format_table([{"a": 1, "b": None}, {"a": 2.5, "b": [1, 2]}])
    lines = text.splitlines()
    assert len({len(line) for line in lines}) == 1
    assert lines[2].split() == ["1", "-"] and lines[3].split() == ["2.5", "1,2"]


def test_there_are_the_three_notebooks():
    assert [p.name for p in NOTEBOOKS] == ["density.ipynb", "healing.ipynb", "paper.ipynb"]


def _called_names(tree):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            while isinstance(f, ast.Attribute):
                f = f.value
            if isinstance(f, ast.Name):
                yield f.id


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_unexecuted_v4_and_only_calls_the_analysis_functions(path):
    """Every number and picture comes from code under test."""
    nb = json.loads(path.read_text(encoding="utf-8"))
    assert nb["nbformat"] == 4
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert code and any(c["cell_type"] == "markdown" for c in nb["cells"])
    imported, allowed = set(), {"print", "display"}   # display: IPython's, for figures
    for cell in code:
        assert cell.get("outputs") == [] and cell.get("execution_count") is None, \
            "notebooks are committed without outputs"
        tree = ast.parse("".join(cell["source"]))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                assert all(a.name == "matplotlib.pyplot" for a in node.names), ast.unparse(node)
                imported |= {a.asname or a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                # the studies, and the pictures drawn from their arrays
                assert node.module.startswith(("proto_ref.analysis", "proto_ref.viz")), \
                    ast.unparse(node)
                imported |= {a.asname or a.name for a in node.names}
        assigned = {t.id for n in ast.walk(tree) if isinstance(n, ast.Assign)
                    for t in n.targets if isinstance(t, ast.Name)}
        allowed |= assigned
    for cell in code:
        for name in _called_names(ast.parse("".join(cell["source"]))):
            assert name in imported | allowed, f"{path.name} calls {name}"


def test_residual_table_lines_up_with_the_runs():
    rows = [{"size": s, "seed": 0, "hops": h, "settle_rounds": y, "reference_settle_rounds": 3 * h}
            for s, h, y in ((10, 2, 5), (20, 4, None), (30, 6, 13), (40, 8, 16))]
    table = residual_table(rows)
    assert table[1]["swarm_residual"] is None
    assert table[0]["reference_residual"] == pytest.approx(0.0, abs=1e-9)
    assert sum(t["swarm_residual"] for t in table if t["swarm_residual"] is not None) \
        == pytest.approx(0.0, abs=1e-9)


def test_fit_rows_drop_the_residuals():
    rows = fit_rows({"a": {"slope": 1.0, "residuals": [0.1]}, "b": {"slope": 2.0, "residuals": []}})
    assert rows == [{"fit": "a", "slope": 1.0}, {"fit": "b", "slope": 2.0}]
