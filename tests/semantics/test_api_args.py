"""API argument validation (issue 16): clear TypeError/ValueError, numpy
integers accepted where ints are, a string path is one entry."""

import numpy as np
import pytest

from proto_ref.api import evaluate
from proto_ref.language.errors import ProtoError


def test_a_string_path_is_one_directory_not_its_characters(tmp_path):
    (tmp_path / "k.proto").write_text("(def k () 7)")
    assert evaluate("(k)", path=str(tmp_path)) == [7.0]
    assert evaluate("(k)", path=tmp_path) == [7.0]
    assert evaluate("(+ 1 2)", path="/etc") == [3.0]


def test_numpy_integers_and_floats_are_accepted():
    out = evaluate("(+ 1 2)", devices=np.int64(3), rounds=np.int32(2), seed=np.uint64(1),
                   radius=np.float32(5.0))
    assert out == [3.0, 3.0, 3.0]


@pytest.mark.parametrize("kw,exc,says", [
    (dict(seed=-1), ValueError, "seed must be between 0"),
    (dict(seed=2**64), ValueError, "seed must be between 0"),
    (dict(devices=2.5), TypeError, "devices must be an integer"),
    (dict(devices=True), TypeError, "devices must be an integer"),
    (dict(rounds=0), ValueError, "rounds must be at least 1"),
    (dict(rounds=10**7), ValueError, "over the limit"),
    (dict(devices=1000, rounds=100_000), ValueError, "every round is kept"),
    (dict(radius=float("inf")), ValueError, "radius must be a finite number"),
    (dict(radius=1e308), ValueError, "radius must be a finite number"),
    (dict(radius="5"), TypeError, "radius must be a number"),
    (dict(path=3), TypeError, "path must be a directory"),
    (dict(path=[None]), TypeError, "path entries must be directories"),
    (dict(engine=None), TypeError, "engine must be a string"),
    (dict(watch="0"), TypeError, "watch must be a list"),
    (dict(positions=[["a", "b"]]), TypeError, "positions must be"),
])
def test_bad_arguments_are_clear_type_or_value_errors(kw, exc, says):
    with pytest.raises(exc, match=says) as e:
        evaluate("(+ 1 2)", **kw)
    assert isinstance(e.value, ProtoError)          # and the CLI reports it, exit 65


def test_a_source_that_is_not_text_is_a_type_error():
    with pytest.raises(TypeError, match="source must be Proto text"):
        evaluate(42)


def test_a_positions_csv_with_a_bom_keeps_device_zero(tmp_path):
    f = tmp_path / "p.csv"
    f.write_bytes(b"\xef\xbb\xbf0,0\n3,4\n")
    assert len(evaluate("(+ 1 2)", positions=f)) == 2
