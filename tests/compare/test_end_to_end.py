"""The checks of the compare issue, on the real swarm and reference."""

import json
import time

import pytest

pytest.importorskip("proto_ref.semantics.mesh")
pytest.importorskip("proto_ref.kernel.engine")

from proto_ref.cli import main  # noqa: E402
from proto_ref.compare import compare  # noqa: E402

DIST = "examples/distance-to.proto"
SIMPLE = "examples/simple-distance-to.proto"
MOVE = "examples/distance-to.toml"


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    t = time.perf_counter()
    code = main(["compare", DIST, "-o", str(out)])
    # each run writes its own folder <program>-<scenario>
    return code, time.perf_counter() - t, out / "distance-to-default"


def test_default_compare_runs_under_a_minute_and_writes_json_and_figures(default_run):
    code, seconds, out = default_run
    assert code == 0
    assert seconds < 60
    doc = json.loads((out / "distance-to.json").read_text())
    assert doc["schema"] == 1 and doc["outputs"][0]["kind"] == "scalar"
    pngs = {p.name for p in out.glob("*.png")}
    assert {"distance-to-error_over_time.png", "distance-to-value_vs_distance.png",
            "distance-to-value_side_by_side.png"} <= pngs


def test_overestimate_is_a_few_percent_and_shrinks_with_density(default_run):
    _, _, out = default_run
    at15 = json.loads((out / "distance-to.json").read_text())["outputs"][0]
    at30 = compare(DIST, None, neighbours=30).output("value")
    over15 = at15["mean_relative_signed_error"]
    over30 = at30["mean_relative_signed_error"]
    # a few percent of the range, an overestimate (graph paths are longer)
    assert 0.005 < over15 < 0.15, over15
    assert 0 < over30 < over15, (over30, over15)
    # the reference's own error is well below the swarm's
    assert at15["reference_self_error"] < over15 / 3, at15["reference_self_error"]


def test_source_move_heals_for_crf_and_settles_wrong_for_the_simple_version():
    crf = compare(DIST, MOVE).output("value")["settle_rounds"]
    simple = compare(SIMPLE, MOVE).output("value")["settle_rounds"]
    assert crf[1]["perturbation"] == "move-source"
    assert crf[1]["rounds"] is not None and crf[1]["converged"]
    epoch = crf[1]["epoch_rounds"]
    assert crf[1]["rounds"] < epoch
    # the simple version stops changing at once (each run is measured against
    # its own settled value) but what it settles to is wrong far from the
    # new source: the settled error says so
    assert simple[1]["rounds"] < crf[1]["rounds"], (crf[1], simple[1])
    assert simple[1]["final_error"] > 2 * crf[1]["final_error"], (crf[1], simple[1])


def test_boolean_actuator_output_with_agreement_bands():
    rep = compare("examples/dilate.proto", "examples/dilate.toml", rounds=15)
    out = rep.output("green")
    assert out["kind"] == "boolean" and out["source"] == "actuator green"
    assert out["agreement"] > 0.8
    assert out["reference_self_error"] < 1 - out["agreement"] + 0.05
    bands = [b for b in out["bins"] if b["count"]]
    assert bands and all(0 <= b["agreement"] <= 1 for b in bands)
    assert bands[0]["hi"] - bands[0]["lo"] == pytest.approx(0.1)


def test_motion_outputs_report_wasserstein_over_the_last_quarter():
    rep = compare("examples/disperse.proto", "examples/disperse.toml", rounds=32, count=40)
    kinds = {o["name"]: o["kind"] for o in rep.outputs}
    assert kinds == {"value": "vector", "mov": "motion"}
    mov = rep.output("mov")
    assert mov["wasserstein"] > 0 and mov["summary_rounds"] == [24, 31]
    assert mov["reference_self_error"] is not None
    assert len(rep.to_json()["series"]["outputs"]["mov"]["wasserstein"]) == 32


def test_covariate_truth_compares_with_true_distance_to_the_leader():
    rep = compare("examples/elect-leader-distance.proto", "examples/paper/fig22-swarmbot-pen.toml")
    out = rep.output("value")
    assert out["truth"] == "covariate" and out["reference_self_error"] == 0.0
    assert "mid" in out["abstraction_violations"]
    # graph distance over noisy ranging: overestimates, by well under the pen size
    assert 0 < out["mean_error"] < 0.5


def test_run_verb_writes_snapshots_and_a_gif(tmp_path):
    code = main(["run", "examples/flock.proto", "--scenario", "examples/flock.toml",
                 "--rounds", "3", "-n", "30", "-o", str(tmp_path)])
    assert code == 0
    folder = tmp_path / "flock-flock"
    assert len(list(folder.glob("flock-round*.png"))) == 3
    gif = folder / "flock.gif"
    assert gif.exists() and gif.read_bytes()[:3] == b"GIF"
