"""The Proto library of the seed paper's programs, and the example programs.

Every library file must read and load clean through the one front end; every
program the paper prints must have its library counterpart; every example
program must load, and compile when the compiler's checker exists.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LIBRARY = ROOT / "proto_ref" / "language" / "library"
EXAMPLES = ROOT / "examples"

LIBRARY_FILES = sorted(LIBRARY.glob("*.proto"))
EXAMPLE_FILES = sorted(EXAMPLES.glob("*.proto"))

# Every program the seed paper prints (or shows as a figure), by the name its
# library counterpart has, with where it is printed.
PAPER_PROGRAMS = {
    "simple-distance-to": "Sect. 3.2.4, distance-to by the triangle inequality",
    "timer": "Sect. 3.2.3, (rep t 0 (+ t (dt)))",
    "stoplight": "Sect. 3.2.3, the stoplight state machine",
    "channel": "Fig. 6, a channel between two regions",
    "rand-vec": "Sect. 4.1, a random vector field",
    "flock": "Sect. 4.1, flocking",
    "distance-to": "Sect. 4.2, the self-healing CRF-Gradient",
    "disperse": "Sect. 4.2, spring-force dispersal",
    "dilate": "Sect. 4.3.1, region dilation",
    "broadcast": "Sect. 4.3.1, broadcast along distance-to",
    "distance": "Sect. 4.3.1, distance between two regions",
    "grad": "Sect. 4.3.1, empirical gradient",
    "cluster-to": "Sect. 4.3.1, clustering toward a source",
    "contour-field": "Sect. 4.3.1, following a contour line",
    "share-distance-to": "Sect. 4.3.2, distance shared with non-calculating robots",
    "nav-grad": "Sect. 4.3.2, movers guided by guides",
    "flock-nav-grad": "Sect. 4.3.2, movers flocking guided by scouts",
    "falling-edge": "Sect. 4.3.2, true-to-false transitions",
    "search-and-rescue": "Sect. 4.3.2, the composite search and rescue",
    "elect-leader": "Sect. 5, gossip of the least identifier",
}

# The top-level expressions the paper runs (Fig. 16, Sect. 4.1, Sect. 5).
PAPER_EXPRESSIONS = [
    "(green (dilate (is-light) 0.5))",
    "(mov (rand-vec))",
    "(distance-to (elect-leader (id)))",
    "(dilate (elect-leader (id)) 0.8)",
    "(mov (mux (elect-leader (- (id))) (cluster-to (elect-leader (id))) (tup 0 0)))",
]

# One well-typed call of every library name, so that each file is loaded and
# expanded in a context where its main def is used.
SAMPLE_CALLS = {
    "broadcast": "(broadcast (sense 1) (coord))",
    "channel": "(channel (sense 1) (sense 2) 0.5)",
    "cluster-to": "(mov (cluster-to (sense 1)))",
    "contour-field": "(mov (contour-field (distance-to (sense 1)) 2))",
    "contour-field-stable": "(mov (contour-field-stable (distance-to (sense 1)) 2))",
    "dilate": "(dilate (sense 1) 0.5)",
    "disperse": "(mov (disperse))",
    "distance": "(distance (sense 1) (sense 2))",
    "distance-to": "(distance-to (sense 1))",
    "dither": "(mov (dither))",
    "elect": "(elect)",
    "elect-leader": "(elect-leader (id))",
    "falling-edge": "(falling-edge (sense 1))",
    "flip": "(flip 0.5)",
    "flock": "(mov (flock (tup 1 0)))",
    "flock-nav-grad": "(mov (flock-nav-grad (sense 1) (sense 2)))",
    "flock-nav-grad-finite": "(mov (flock-nav-grad-finite (sense 1) (sense 2)))",
    "grad": "(grad (distance-to (sense 1)))",
    "grad-finite": "(grad-finite (distance-to (sense 1)))",
    "grad-value": "(grad-value (sense 1) (mid))",
    "gradcast": "(gradcast (sense 1) (mid))",
    "gradient": "(gradient (sense 1))",
    "nav-grad": "(mov (nav-grad (sense 1) (sense 2)))",
    "nav-grad-finite": "(mov (nav-grad-finite (sense 1) (sense 2)))",
    "rand-vec": "(mov (rand-vec))",
    "search-and-rescue": "(mov (search-and-rescue (sense 1) (sense 2) (sense 3)))",
    "search-and-rescue-finite": "(mov (search-and-rescue-finite (sense 1) (sense 2) (sense 3)))",
    "share-distance-to": "(share-distance-to (sense 1) (sense 2))",
    "simple-distance-to": "(simple-distance-to (sense 1))",
    "stoplight": "(stoplight)",
    "timer": "(timer)",
    "yellow": "(yellow (sense 1))",
    # MIT Proto library names
    "hop-distance-to": "(hop-distance-to (sense 1))",
    "hop-broadcast": "(hop-broadcast (sense 1) (mid))",
    "once-every": "(green (once-every 3))",
    "random-subset": "(random-subset 0.3)",
    "norm": "(norm 2 (tup 3 4))",
    "brownian": "(mov (brownian))",
    "toDegrees": "(toDegrees pi)",
    "toRadians": "(toRadians 90)",
    "position-first": "(position-first 2 (tup 1 2 2))",
    "position-last": "(position-last 2 (tup 1 2 2))",
    "hsv2rgb": "(rgb (hsv2rgb (tup 120 1 1)))",
    "waypoint-wander": "(mov (waypoint-wander 100 100 2))",
    "reactive-levy-walk": "(mov (reactive-levy-walk (sense 1)))",
}

_DEF = re.compile(r"^\(def\s+([^\s()]+)", re.MULTILINE)


def _loader():
    try:
        return importlib.import_module("proto_ref.language.loader")
    except ImportError:
        pytest.skip("the front end's loader is not importable yet")


def _check_program():
    try:
        api = importlib.import_module("proto_ref.compiler.api")
    except ImportError:
        pytest.skip("proto_ref.compiler.api is not importable yet")
    fn = getattr(api, "check_program", None)
    if fn is None:
        pytest.skip("proto_ref.compiler.api.check_program does not exist yet")
    return fn


def _defined_names(path: Path) -> list[str]:
    return _DEF.findall(path.read_text(encoding="utf-8"))


def test_library_is_not_empty():
    assert len(LIBRARY_FILES) >= len(PAPER_PROGRAMS)


@pytest.mark.parametrize("path", LIBRARY_FILES, ids=lambda p: p.stem)
def test_library_file_reads_as_definitions(path):
    from proto_ref.language.reader import ListForm, read

    forms = read(path.read_text(encoding="utf-8"), str(path))
    assert forms, f"{path.name} is empty"
    names = []
    for f in forms:
        assert isinstance(f, ListForm) and f.head_name() == "def", (
            f"{path.name}: a library file holds only definitions, found {f}")
        assert len(f.items) == 4, f"{path.name}: (def name (params) body) expected, got {f}"
        names.append(f.items[1].value)
    assert path.stem in names, f"{path.name} does not define {path.stem}"


@pytest.mark.parametrize("path", LIBRARY_FILES, ids=lambda p: p.stem)
def test_library_file_says_where_it_comes_from(path):
    head = path.read_text(encoding="utf-8").lstrip().splitlines()[0]
    assert head.startswith(";"), f"{path.name} must open with a comment"
    text = path.read_text(encoding="utf-8")
    assert re.search(r"seed[\s;]+paper|MIT[\s;]+Proto", text), (
        f"{path.name} must name the paper section/figure or the MIT library it follows")


@pytest.mark.parametrize("name", sorted(PAPER_PROGRAMS))
def test_every_paper_program_has_a_library_counterpart(name):
    path = LIBRARY / f"{name}.proto"
    assert path.is_file(), f"no library file for {name} ({PAPER_PROGRAMS[name]})"
    assert name in _defined_names(path)


def test_every_library_file_has_a_sample_call():
    missing = sorted({p.stem for p in LIBRARY_FILES} - set(SAMPLE_CALLS))
    assert not missing, f"add a SAMPLE_CALLS entry for {missing}"


@pytest.mark.parametrize("name", sorted(SAMPLE_CALLS))
def test_library_def_loads_through_the_front_end(name):
    loader = _loader()
    program = loader.parse(SAMPLE_CALLS[name], filename=f"<{name}>")
    assert program.lookup(name) is not None, f"{name} was not resolved to its library def"


def test_gradient_is_the_crf_distance_to():
    loader = _loader()
    a = loader.parse("(gradient (sense 1))")
    b = loader.parse("(distance-to (sense 1))")
    # gradient reaches the very def distance-to resolves to
    assert a.lookup("distance-to") is not None
    assert a.lookup("distance-to") == b.lookup("distance-to")


def test_simple_and_crf_distance_to_differ():
    loader = _loader()
    crf = loader.parse("(distance-to (sense 1))").lookup("distance-to")
    simple = loader.parse("(simple-distance-to (sense 1))").lookup("simple-distance-to")
    assert crf.body != simple.body


@pytest.mark.parametrize("text", PAPER_EXPRESSIONS)
def test_paper_expression_loads(text):
    loader = _loader()
    program = loader.parse(text)
    assert program.main is not None


def test_every_paper_scenario_has_an_example_program():
    expected = {
        "distance-to", "simple-distance-to", "dilate", "broadcast", "disperse",
        "flock", "cluster-to", "distance", "search-and-rescue",
        "elect-leader-distance", "elect-leader-dilate", "cluster-to-leader",
        "nav-grad", "channel", "stoplight",
    }
    have = {p.stem for p in EXAMPLE_FILES}
    assert expected <= have, f"missing examples: {sorted(expected - have)}"


@pytest.mark.parametrize("path", EXAMPLE_FILES, ids=lambda p: p.stem)
def test_example_names_its_figure(path):
    text = path.read_text(encoding="utf-8")
    assert text.lstrip().startswith(";")
    assert re.search(r"(Fig\.|Sect\.) \d", text), f"{path.name} must name its figure"


@pytest.mark.parametrize("path", EXAMPLE_FILES, ids=lambda p: p.stem)
def test_example_loads(path):
    loader = _loader()
    program = loader.load(path)
    assert program.main is not None
    assert not _defined_names(path), "examples use the library; they define nothing"


@pytest.mark.parametrize("path", EXAMPLE_FILES, ids=lambda p: p.stem)
def test_example_compiles(path):
    loader = _loader()
    check = _check_program()
    check(loader.load(path))


@pytest.mark.parametrize("name", sorted(SAMPLE_CALLS))
def test_library_def_compiles(name):
    loader = _loader()
    check = _check_program()
    check(loader.parse(SAMPLE_CALLS[name], filename=f"<{name}>"))
