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
    return code, time.perf_counter() - t, out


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


def test_source_move_settles_for_crf_and_not_for_the_simple_version():
    crf = compare(DIST, MOVE).output("value")["settle_rounds"]
    simple = compare(SIMPLE, MOVE).output("value")["settle_rounds"]
    assert crf[1]["perturbation"] == "move-source"
    assert crf[1]["rounds"] is not None
    epoch = crf[1]["epoch_rounds"]
    assert simple[1]["rounds"] is None or simple[1]["rounds"] > 3 * crf[1]["rounds"], \
        (crf[1], simple[1])
    assert crf[1]["rounds"] < epoch
