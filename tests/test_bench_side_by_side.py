"""The side-by-side benchmark's passes: each row keeps its least CPU time
(a behaviour check on a tiny swarm; the timings themselves are not tested)."""

import json
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "bench"


def _bench():
    sys.path.insert(0, str(BENCH))
    try:
        import side_by_side
    finally:
        sys.path.remove(str(BENCH))
    return side_by_side


def test_repeated_passes_keep_each_rows_least_time(tmp_path, capsys):
    sbs = _bench()
    out = tmp_path / "rows.json"
    assert sbs.main(["--sizes", "150", "--paths", "ideal", "reference", "--rounds", "3",
                     "--backend", "fused", "--repeat", "3", "--json", str(out)]) == 0
    rows = {r["path"]: r for r in json.loads(out.read_text())["rows"]}
    assert set(rows) == {"numpy", "ideal/fused", "reference"}
    for r in rows.values():
        passes = r["cpu_seconds_passes"]
        assert len(passes) == 3 and r["cpu_seconds"] == min(passes)
        assert r["ratio"] == r["cpu_seconds"] / rows["numpy"]["cpu_seconds"]
    assert rows["ideal/fused"]["agrees_with_numpy"] and rows["reference"]["agrees_with_numpy"]
    printed = capsys.readouterr().out
    assert printed.count("ideal/fused") >= 1 and "numpy" in printed


def test_one_pass_is_the_default_and_lists_no_passes(tmp_path):
    sbs = _bench()
    out = tmp_path / "rows.json"
    assert sbs.main(["--sizes", "150", "--paths", "ideal", "--rounds", "2",
                     "--backend", "fused", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["path"] for r in rows] == ["numpy", "ideal/fused"]
    assert all("cpu_seconds_passes" not in r for r in rows)


def test_rounds_after_the_first_two_are_timed_apart(tmp_path):
    # the steady rate counts the rounds after STEADY_FROM only, inside the run's
    # own CPU time; a run of no more rounds than that has none
    sbs = _bench()
    out = tmp_path / "rows.json"
    assert sbs.main(["--sizes", "150", "300", "--paths", "ideal", "--rounds", "6",
                     "--backend", "fused", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    for r in (r for r in data["rows"] if r["path"] == "ideal/fused"):
        assert r["steady_rounds"] == 6 - sbs.STEADY_FROM
        assert 0 < r["steady_cpu_seconds"] <= r["cpu_seconds"]
        assert r["steady_device_rounds_per_cpu_s"] == \
            r["devices"] * r["steady_rounds"] / r["steady_cpu_seconds"]
    assert any("rounds after 2" in line for line in data["targets"])
    assert sbs.main(["--sizes", "150", "--paths", "ideal", "--rounds", "2",
                     "--backend", "fused", "--json", str(out)]) == 0
    assert all("steady_rounds" not in r for r in json.loads(out.read_text())["rows"])
