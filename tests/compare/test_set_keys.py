"""--set: array parts, and errors located at the flag (by key), not at a
line of the scenario file that the flag overrode."""

from __future__ import annotations

import pytest

from proto_ref.compare import scenario as S
from proto_ref.compare.derive import apply_sets, parse_set
from proto_ref.language.errors import ScenarioError, UsageError

FILE = "rounds = 5\n[devices]\ncount = 30\n[[outputs]]\nname = \"value\"\nbin_width = 0.5\n"


def test_a_whole_number_part_indexes_an_array():
    assert parse_set("outputs.0.bin_width=2") == (("outputs", 0, "bin_width"), 2)
    data = apply_sets({"outputs": [{"name": "v"}]}, ["outputs.0.bin_width=2"])
    assert data == {"outputs": [{"name": "v", "bin_width": 2}]}


@pytest.mark.parametrize("item,words", [
    ("outputs.3.kind=x", "outputs is an array of 1; expected an index from 0 to 0 at part 2"),
    ("outputs.name=x", "expected an index from 0 to 0 at part 2"),
    ("devices..count=1", "an empty part"),
    ("rounds", "expected key=value"),
])
def test_a_bad_set_key_is_a_usage_error_at_the_flag(item, words):
    with pytest.raises(UsageError, match=words) as e:
        apply_sets({"outputs": [{"name": "v"}], "devices": {}}, [item])
    assert e.value.key == "--set"


def test_an_empty_array_has_no_index():
    with pytest.raises(UsageError, match="it is empty"):
        apply_sets({"outputs": []}, ["outputs.0.kind=x"])


def test_a_bad_value_from_set_names_the_flag_and_its_key():
    with pytest.raises(ScenarioError) as e:
        S.parse_scenario(FILE, "f.toml", sets=["devices.count=-3"])
    assert e.value.key == "devices.count" and e.value.span.file == "--set"
    assert "-3" in e.value.message
    with pytest.raises(ScenarioError) as e:     # a value from the file keeps its line
        S.parse_scenario(FILE.replace("30", "-3"), "f.toml", sets=["rounds=7"])
    assert e.value.span.file == "f.toml" and e.value.span.line == 3
    with pytest.raises(ScenarioError) as e:     # a key inside what --set gave
        S.parse_scenario(FILE, "f.toml", sets=["devices={count=-1}"])
    assert e.value.span.file == "--set" and "from --set devices" in e.value.message
