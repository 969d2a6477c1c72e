"""The player's data: quantisation keeps what matters, sizes stay bounded."""

import json

import numpy as np
import pytest

from proto_ref.viz.player import Layer, Run, dequantise, pack, page, quantise
from proto_ref.viz.player.pack import sample_points, sample_rounds


def test_quantise_round_trip_keeps_infinities_and_nan():
    a = np.array([0.0, 1.5, 3.0, np.inf, -np.inf, np.nan, 2.25])
    b = dequantise(quantise(a))
    assert np.isposinf(b[3]) and np.isneginf(b[4]) and np.isnan(b[5])
    finite = np.isfinite(a)
    assert np.max(np.abs(b[finite] - a[finite])) <= 3.0 / 65532


def test_quantise_constant_and_empty_arrays():
    assert np.allclose(dequantise(quantise(np.full(4, 7.0))), 7.0)
    assert dequantise(quantise(np.full(3, np.inf))).tolist() == [np.inf] * 3
    assert dequantise(quantise(np.zeros((0, 3)))).shape == (0, 3)


def test_sampled_rounds_keep_perturbations_and_the_last():
    ks = sample_rounds(1000, keep=(137, 600), limit=50)
    assert len(ks) <= 52 and {0, 137, 600, 999} <= set(ks.tolist())
    assert sample_rounds(30, limit=50).tolist() == list(range(30))
    with pytest.raises(ValueError):
        sample_rounds(10, limit=1)


def test_mesh_sample_is_fixed():
    assert sample_points(10, 20).tolist() == list(range(10))
    a, b = sample_points(10_000, 300), sample_points(10_000, 300)
    assert len(a) == 300 and np.array_equal(a, b)


def _run(n=1000, rounds=200, mesh=3000, seed=0):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 100, (n, 2))
    mpos = rng.uniform(0, 100, (mesh, 2))
    vals = np.linalg.norm(pos, axis=1)[None, :] + np.arange(rounds)[:, None]
    mvals = np.linalg.norm(mpos, axis=1)[None, :] + np.arange(rounds)[:, None]
    return Run(title="t", platform="sim", range=10.0, bounds=([0, 0], [100, 100]),
               rounds=np.arange(rounds), t=np.arange(rounds) * 1.0, swarm_positions=pos,
               mesh_positions=mpos, perturbations=[(60, "move-source")],
               layers=[Layer("value", "output value", "scalar", vals, mvals, vals + 0.1)],
               error={"value": ("RMS error", np.full(rounds, 0.1))})


def test_page_of_1000_devices_by_200_rounds_is_a_few_mb():
    html = page(_run())
    assert len(html) < 6e6
    assert "<script" in html and "http" not in html.split("<body>")[1].replace(
        "http-equiv", "")


def test_packed_document_is_plain_json_with_derived_error_layer():
    doc = pack(_run(n=20, rounds=10, mesh=50))
    json.dumps(doc, allow_nan=False)
    names = [L["name"] for L in doc["layers"]]
    assert names == ["value", "|error| of value"]
    assert doc["perturbations"] == [{"round": 60, "kind": "move-source"}]
    got = dequantise(doc["layers"][0]["swarm"])
    assert got.shape == (10, 20)


def test_script_text_cannot_close_its_element():
    run = _run(n=5, rounds=3, mesh=5)
    run.title = "</script><b>x"
    out = page(run)
    assert "</script><b>" not in out
