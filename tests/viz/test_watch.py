"""Watching devices: both engines report the same rounds, probes and exports."""

import json

import numpy as np
import pytest

from proto_ref.api import evaluate_run
from proto_ref.cli import main

LINE = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])
PROGRAM = "(probe (min-hood (nbr (mid))) 1)"


def _run(engine):
    kw = {"platform": "ideal"} if engine == "vm" else {}
    return evaluate_run(PROGRAM, rounds=3, engine=engine, positions=LINE, radius=1.5,
                        watch=[1, 3], **kw)


def _strip_keys(snaps):
    # export names differ by design (alignment path vs export slot)
    return [{**s, "received": sorted(tuple(sorted(v.items())) for v in s["received"].values())}
            for s in snaps]


def test_watch_is_the_same_on_both_engines_and_hand_computed():
    ref, vm = _run("reference"), _run("vm")
    assert ref.values == vm.values == [0.0, 0.0, 1.0, 2.0]
    for d in (1, 3):
        assert _strip_keys(ref.watch[d]) == _strip_keys(vm.watch[d])
    r0, r1 = ref.watch[1][0], ref.watch[1][1]
    assert r0["neighbours"] == [0, 2] and r0["received"] == {}     # round 0: heard no one
    assert r0["value"] == 1.0 and r0["probes"] == {"1": 1.0}
    (heard,) = r1["received"].values()
    assert heard == {0: 0.0, 2: 2.0}                              # mids of round 0
    assert ref.watch[3][1]["neighbours"] == [2]
    assert ref.probes[3] == vm.probes[3] == {"1": 2.0}


def test_eval_cli_watch_and_probe(capsys, tmp_path):
    f = tmp_path / "line.csv"
    f.write_text("\n".join(f"{x},{y}" for x, y in LINE) + "\n")
    assert main(["eval", PROGRAM, "--positions", str(f), "--radius", "1.5", "--rounds", "2",
                 "--watch", "1", "--probe"]) == 0
    out = capsys.readouterr().out
    assert "device 1, round 1 (t = 1 s): value 0  probe 1 = 0" in out
    assert "heard at nbr" in out and "0: 0, 2: 2" in out
    assert "3: 2  probe 1 = 2" in out
    assert main(["eval", PROGRAM, "--positions", str(f), "--radius", "1.5", "--json",
                 "--watch", "0", "--probe", "--engine", "vm", "--platform", "ideal",
                 "--rounds", "2"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["probes"][2] == {"1": 1.0} and doc["watch"]["0"][0]["neighbours"] == [1]


def test_watch_of_a_missing_device_is_a_located_error(capsys):
    assert main(["eval", "(mid)", "-n", "3", "--watch", "7"]) != 0
    err = capsys.readouterr().err
    assert "watch device 7 does not exist" in err and "Traceback" not in err
