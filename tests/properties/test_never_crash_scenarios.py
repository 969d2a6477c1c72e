"""Never crash on scenario files: bad scenarios fail politely, never with a traceback.

Claim: a scenario file with arbitrary mutations — keys removed, unknown keys
added, values of the wrong type or out of range, text corrupted — is either
accepted or refused with a ScenarioError that names the file and the key
(or line); `proto-ref compare` exits 0 or 65 and prints no traceback.
"""

import contextlib
import copy
import io

from hypothesis import given
from hypothesis import strategies as st

from proto_ref.cli import main
from proto_ref.compare.runner import resolve
from proto_ref.compare.scenario import parse_scenario
from proto_ref.compare.tomlout import dump_toml
from proto_ref.language.errors import ProtoError

from .strategies import budget

BASE = {
    "name": "tiny", "seed": 1, "platform": "sim", "rounds": 3, "motion": False,
    "manifold": {"kind": "box", "lo": [0.0, 0.0], "hi": [40.0, 40.0]},
    "devices": {"count": 25, "range": 12.0},
    "placement": {"kind": "uniform"},
    "sensors": {"sense1": {"region": {"shape": "disk", "center": [8.0, 8.0], "radius": 5.0}}},
    "reference": {"points_per_neighbourhood": 20, "refine": False},
}
PATHS = [("name",), ("seed",), ("platform",), ("rounds",), ("motion",), ("manifold", "kind"),
         ("manifold", "lo"), ("manifold", "hi"), ("devices", "count"), ("devices", "range"),
         ("placement", "kind"), ("sensors", "sense1", "region"),
         ("sensors", "sense1", "region", "radius"), ("sensors", "sense1", "region", "center"),
         ("reference", "points_per_neighbourhood"), ("reference", "refine"), ("devices",)]
values = st.one_of(st.integers(-5, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                   st.text(max_size=8), st.booleans(), st.lists(st.floats(-100, 100), max_size=4),
                   st.just({"kind": "disk", "center": [1, 2], "r": -1}),
                   st.just({"shape": "polygon", "points": [[0, 0]]}))


@st.composite
def mutated_scenarios(draw):
    d = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        parent = d
        for k in path[:-1]:
            parent = parent.setdefault(k, {}) if isinstance(parent, dict) else {}
        if not isinstance(parent, dict):
            continue
        action = draw(st.sampled_from(["set", "delete", "unknown"]))
        # deepcopy: st.just hands out the same dict every time; mutating it
        # in place made it contain itself (a RecursionError in dump_toml)
        # and leaked one example's changes into the next (flaky)
        if action == "set":
            parent[path[-1]] = copy.deepcopy(draw(values))
        elif action == "delete":
            parent.pop(path[-1], None)
        else:
            parent[draw(st.sampled_from(["colour", "count2", "periodd", "x"]))] = \
                copy.deepcopy(draw(values))
    text = dump_toml(d)
    if draw(st.integers(0, 4)) == 0:    # corrupt the text itself
        i = draw(st.integers(0, len(text)))
        text = text[:i] + draw(st.sampled_from(["[", "]]", "=", '"', "\n[x", "= ="])) + text[i:]
    return text


@budget(120)
@given(mutated_scenarios())
def test_scenario_validation_raises_only_located_errors(text):
    """Claim: validating a mutated scenario raises nothing but a located ScenarioError."""
    try:
        resolve(parse_scenario(text, "s.toml"))
    except ProtoError as e:
        assert e.span.file == "s.toml" or e.key, e.format()


@budget(12)
@given(mutated_scenarios())
def test_compare_on_mutated_scenarios_exits_0_or_65(tmp_path_factory, text):
    """Claim: `proto-ref compare` on a mutated scenario exits 0 or 65, no traceback."""
    d = tmp_path_factory.mktemp("sc")
    (d / "s.toml").write_text(text)
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(["compare", "examples/distance-to.proto", "--scenario", str(d / "s.toml"),
                     "--no-plots", "-o", str(d / "out")])
    assert code in (0, 65), err.getvalue()
    assert "Traceback" not in err.getvalue() + out.getvalue()
