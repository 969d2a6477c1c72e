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
