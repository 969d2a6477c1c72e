"""The report says what it measures: uncertainties only in the uncertainty
column, tuples element by element, the covariate the output reads, y = x
only where it means agreement, one arrow scale, captions in words, and the
per-device table."""

import csv
import io
from types import SimpleNamespace

import numpy as np
import pytest

from proto_ref import compare, parse
from proto_ref.compare import scenario as S
from proto_ref.compare.outputs import output_plan
from proto_ref.compare.report import caption
from proto_ref.runtime import RoundRecord, Trace


@pytest.fixture
def report(fake_paths):
    return compare("(sense 1)", fake_paths)


def test_uncertainty_column_holds_only_uncertainties(report):
    text = report.summary()
    rows = [line for line in text.splitlines() if "rounds to settle" in line
            or "the reference's own" in line]
    assert rows and all(line.rstrip(" │").endswith("n/a") for line in rows)
    rms = next(line for line in text.splitlines() if "RMS error" in line)
    assert "±" in rms


def test_covariate_truth_has_no_reference_uncertainty(fake_paths):
    rep = compare("(sense 1)", fake_paths + '[[outputs]]\nname = "value"\ntruth = "covariate"\n')
    lines = [line for line in rep.summary().splitlines() if "RMS error" in line]
    assert lines and lines[0].rstrip(" │").endswith("n/a")


def test_device_table_is_tidy_and_reads_the_reference_at_each_device(report):
    t = report.devices()
    n = len(t["round"])
    assert set(t) >= {"round", "t", "device", "x", "y", "value", "value_reference"}
    assert all(len(v) == n for v in t.values())
    assert n == 12 * 60 and set(np.unique(t["round"])) == set(range(12))
    # the fake swarm is 1.05 x the fake reference (true distance), read at the
    # devices by the k-nearest interpolation of a 0.34 m grid
    last = (t["round"] == 11) & np.isfinite(t["value_reference"])
    assert np.allclose(t["value"][last], 1.05 * t["value_reference"][last], atol=0.3)
    files = report.device_files()
    rows = list(csv.DictReader(io.StringIO(files["program-devices.csv"])))
    assert len(rows) == n and rows[0]["round"] == "0"


def test_files_are_named_after_the_program_and_the_run(report, tmp_path):
    assert report.stem == "program" and report.run_name == "program-synthetic"
    written = report.write(tmp_path, plots=False)
    assert {p.name for p in written} >= {"program.json", "program-devices.csv"}


def test_captions_are_words():
    assert caption("value_side_by_side") == \
        "value: the reference and the swarm on the manifold at the last round"
    assert "_" not in caption("error_over_time")


def test_distance_outputs_get_y_equals_x(report):
    assert report.output("value")["distance_like"] is True


def _swarm(value):
    return SimpleNamespace(rounds=[SimpleNamespace(value=value, actuators={},
                                                   positions=np.zeros((3, 2)))])


def test_a_tuple_is_compared_element_by_element():
    sc = S.load_scenario(None)
    prog = parse("(tup (distance-to (sense 1)) (> (sense 1) 0))")
    plan = output_plan(prog, sc, _swarm((np.zeros(3), np.zeros(3))), None)
    assert [(p.name, p.kind, p.element) for p in plan] == \
        [("value_0", "scalar", 0), ("value_1", "boolean", 1)]
    # figure titles say which element is which
    from proto_ref.compare.report import output_label
    assert [p.expression for p in plan] == ["(distance-to (sense 1))", "(> (sense 1) 0)"]
    assert output_label({"name": "value_0", "expression": plan[0].expression}) == \
        "value_0 = (distance-to (sense 1))"
    assert output_label({"name": "value", "expression": None}) == "value"
    assert len(output_label({"name": "v_1", "expression": "(+ 1 " * 30})) == len("v_1 = ") + 48
    # marked a vector by the scenario: one output
    sc = S.load_scenario('[[outputs]]\nname = "v"\nkind = "vector"\n')
    plan = output_plan(prog, sc, _swarm((np.zeros(3), np.zeros(3))), None)
    assert [(p.name, p.kind) for p in plan] == [("v", "vector")]


def test_the_covariate_is_the_sensor_the_output_reads():
    sc = S.load_scenario(None)          # defines sense1 and is-light
    plan = output_plan(parse("(dilate (is-light) 5)"), sc, _swarm(np.zeros(3)), None)
    assert plan[0].sensor == "is-light"
    plan = output_plan(parse("(+ 1 2)"), sc, _swarm(np.zeros(3)), None)
    assert plan[0].sensor is None       # no source: set against the reference value


def test_both_arrow_panels_share_one_scale():
    from proto_ref.viz.figures import side_by_side

    mp = np.random.default_rng(0).uniform(0, 10, (50, 2))
    fig = side_by_side(mp, np.column_stack([np.ones(50), np.zeros(50)]), mp[:10],
                       np.column_stack([5 * np.ones(10), np.zeros(10)]), vectors=True,
                       bounds=([0, 0], [10, 10]))
    scales = [c.scale for ax in fig.axes for c in ax.collections if hasattr(c, "scale")]
    assert len(scales) == 2 and scales[0] == scales[1]


def test_a_value_that_drives_mov_is_a_vector():
    sc = S.load_scenario(None)
    plan = output_plan(parse("(mov (tup (sense 1) 0))"), sc,
                       _swarm((np.zeros(3), np.zeros(3))), None)
    assert [(p.name, p.kind) for p in plan] == [("value", "vector")]


def test_parquet_holds_the_same_table_when_pyarrow_is_installed(report):
    pq = pytest.importorskip("pyarrow.parquet")
    import pyarrow as pa

    data = report.device_files()["program-devices.parquet"]
    table = pq.read_table(pa.BufferReader(data))
    assert table.column_names == list(report.devices())
    assert table.num_rows == len(report.devices()["round"])
