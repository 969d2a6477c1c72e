"""The report with hostile names (issue 16): rich markup and terminal
controls in scenario and output names never crash or reach the terminal."""

import io

from proto_ref.compare import compare


def test_markup_in_scenario_and_output_names_is_shown_literally(fake_paths):
    text = fake_paths.replace('name = "synthetic"', 'name = "[/x] a[ \\u001b[2J"')
    rep = compare("(sense 1)", text)
    from rich.console import Console

    buf = io.StringIO()
    Console(file=buf, width=200).print(rep.summary_table())
    shown = buf.getvalue()
    assert "[/x] a[" in shown and "\x1b[2J" not in shown and "\\x1b[2J" in shown
    assert "[/x] a[" in rep.summary()


def test_a_nested_tuple_or_symbol_output_is_a_located_refusal(tmp_path):
    import pytest

    from proto_ref.language.errors import ScenarioError

    sc = """\
rounds = 2
[manifold]
kind = "box"
lo = [0.0, 0.0]
hi = [10.0, 10.0]
[devices]
count = 20
neighbours = 6
[sensors.sense1]
region = { shape = "disk", center = [1.0, 1.0], radius = 2.0 }
[reference]
points_per_neighbourhood = 8
refine = false
"""
    with pytest.raises(ScenarioError, match="symbol 'a'"):
        compare("(tup 1 (tup 2 3) 'a)", sc)          # the case: no traceback
    with pytest.raises(ScenarioError, match="'value_1' is a nested tuple"):
        compare("(tup 1 (tup 2 (tup 3 4)))", sc)
