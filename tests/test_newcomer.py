"""What a newcomer types gets a meaningful answer: the derived default
scenario, warnings, file-kind errors, flags, symbols, platforms."""

import glob
import tomllib
from pathlib import Path

import numpy as np
import pytest

from proto_ref import load, parse
from proto_ref.cli import main
from proto_ref.compare import scenario as S
from proto_ref.compare.cone import moves, sensors_read
from proto_ref.compare.derive import apply_sets, default_toml, parse_set, warnings

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


# --------------------------------------------------------------- what a program needs

def test_sensors_read_follow_the_cone_and_constant_indices():
    p = parse("(def f (i) (sense i)) (tup (f 2) (is-orange) (button))")
    assert sensors_read(p) == {"sense1", "sense2", "button"}
    assert sensors_read(parse("(+ 1 2)")) == set()
    assert moves(parse("(mov (tup 1 0))")) and not moves(parse("(sense 1)"))


def test_default_is_completed_for_the_program():
    p = parse("(mov (tup (sense 2) (sense 3)))")
    sc = S.load_scenario(None, program=p)
    assert {"sense1", "sense2", "sense3", "is-light"} <= set(sc.sensors)
    assert sc.motion is True
    # without a program the default is the plain one
    assert S.load_scenario(None).motion is False and "sense2" not in S.load_scenario(None).sensors


def test_every_example_runs_on_a_scenario_that_defines_what_it_reads():
    """Each example program, on its own scenario or the derived default,
    defines every sensor it reads and moves when it drives mov."""
    for f in sorted(glob.glob(str(EXAMPLES / "*.proto"))):
        prog = load(f)
        own = Path(f).with_suffix(".toml")
        sc = S.load_scenario(str(own) if own.exists() else None, program=prog)
        assert warnings(prog, sc) == [], f


def test_warnings_name_an_undefined_sensor_and_mov_without_motion():
    p = parse("(mov (tup (sense 2) 0))")
    sc = S.load_scenario(S.DEFAULT_TOML)     # a complete file: nothing is added
    lines = warnings(p, sc)
    assert any("(sense 2)" in w and "[sensors.sense2]" in w for w in lines)
    assert any(w.startswith("note: motion = false") for w in lines)   # set on purpose
    assert all("\n" not in w for w in lines)
    text = S.DEFAULT_TOML.replace("motion = false\n", "")
    lines = warnings(p, S.load_scenario(text))
    assert any(w.startswith("warning:") and "motion off" in w for w in lines)


# --------------------------------------------------------------- partial scenarios, --set

def test_a_partial_scenario_completes_the_default():
    sc = S.load_scenario("rounds = 20\n[reference]\nrefine = false\n")
    assert sc.rounds == 20 and sc.manifold["kind"] == "box" and sc.count == 400
    assert sc.refine is False and sc.points_per_neighbourhood == 100
    sc = S.load_scenario("duration = 5.0\n")
    assert sc.rounds is None and sc.duration == 5.0


def test_set_overrides_single_keys():
    assert parse_set("devices.count=50") == (("devices", "count"), 50)
    assert parse_set("platform=swarmbot") == (("platform",), "swarmbot")
    data = apply_sets({"rounds": 3, "devices": {"count": 1}},
                      ["devices.count=7", "duration=2.5"])
    assert data == {"devices": {"count": 7}, "duration": 2.5}
    sc = S.load_scenario(None, sets=["rounds=12", "sensors.sense1.region.radius=3.0"])
    assert sc.rounds == 12 and sc.sensors["sense1"].region.radius == 3.0


def test_scenario_verb_prints_a_default_that_parses(capsys):
    code, out, _ = run(capsys, "scenario", "--default", "--program",
                       EXAMPLES / "channel.proto")
    assert code == 0
    data = tomllib.loads(out)
    assert "sense2" in data["sensors"] and data["manifold"]["kind"] == "box"
    assert S.parse_scenario(out).sensors.keys() >= {"sense1", "sense2"}
    assert run(capsys, "scenario")[0] == 64


# --------------------------------------------------------------- files of the wrong kind

@pytest.mark.parametrize("argv,words", [
    (["compare", EXAMPLES / "density-sweep.toml"], "a sweep file"),
    (["compare", EXAMPLES], "a directory, not a program"),
    (["compare", EXAMPLES / "distance-to.proto", "--scenario", EXAMPLES / "dilate.proto"],
     "a program, not a scenario"),
    (["eval", EXAMPLES / "distance-to.toml"], "a scenario (TOML), not a program"),
])
def test_a_file_of_the_wrong_kind_says_so(capsys, argv, words):
    code, _, err = run(capsys, *argv)
    assert code == 64 and words in err and "Traceback" not in err


# --------------------------------------------------------------- flags

def test_version_and_choices(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and "proto-ref 0." in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    out = capsys.readouterr().out
    assert "{reference,vm}" in out and "swarmbot" in out


def test_a_mistyped_flag_gets_a_suggestion(capsys):
    with pytest.raises(SystemExit) as e:
        main(["compare", "--senario", "x.toml", "p.proto"])
    assert e.value.code == 64
    assert "did you mean --scenario?" in capsys.readouterr().err


def test_a_bad_flag_value_is_a_usage_error(capsys, tmp_path, monkeypatch):
    # in a fresh folder: an earlier run in ./proto-ref-out (the README's
    # first command makes one) is refused first, by design
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, "compare", EXAMPLES / "distance-to.proto", "--rounds", "0")
    assert code == 64 and "--rounds" in err


# --------------------------------------------------------------- eval

def test_eval_prints_symbols_by_name(capsys):
    assert run(capsys, "eval", "'stop")[1].strip() == "'stop"
    assert run(capsys, "eval", "(tup 'go 1)")[1].strip() == "('go 1)"


def test_eval_defines_the_sensors_a_program_reads(capsys):
    """README tour line: distance-to on 200 devices is finite, not all inf."""
    code, out, _ = run(capsys, "eval", "-n", "60", "--rounds", "15",
                       EXAMPLES / "distance-to.proto")
    assert code == 0
    assert "min 0" in out and "max" in out


def test_eval_on_a_scenario(capsys):
    code, out, err = run(capsys, "eval", "--scenario", EXAMPLES / "flock.toml", "-n", "20",
                         "--rounds", "2", "(sense 2)")
    assert code == 0 and "[sensors.sense2]" in err and "(20 devices)" in out


# --------------------------------------------------------------- platforms

def test_platform_sensors_exist_in_the_language():
    from proto_ref.language.primitives import all_names
    from proto_ref.platforms import BUNDLED, load_platform

    names = set(all_names()) | {"*"}
    for b in BUNDLED:
        p = load_platform(b)
        assert set(p.devices.sensors) <= names, b
        assert set(p.devices.actuators) <= names, b


def test_platforms_wrap_between_words(monkeypatch, capsys):
    import re

    from proto_ref.cli.platforms import rows
    from proto_ref.platforms import BUNDLED, load_platform

    monkeypatch.setenv("COLUMNS", "80")
    code, out, _ = run(capsys, "platforms")
    assert code == 0 and max(len(line) for line in out.splitlines()) <= 80
    words = {w for b in BUNDLED for k, v in rows(load_platform(b)).items()
             for w in f"{k} {v}".split()}
    words |= set("figure proto-ref platforms (seed paper Sect. 3.3.2)".split())
    cells = {c.strip() for line in out.splitlines() for c in re.split("[│┃]", line)}
    for cell in cells:
        for w in cell.split():
            assert w in words or not any(ch.isalnum() for ch in w), w   # no cut word


# --------------------------------------------------------------- memory and progress

def test_memory_estimate_counts_the_refined_mesh_and_the_limit_works():
    from proto_ref.compare.runner import check_mesh_memory, mesh_estimate, resolve
    from proto_ref.language.errors import ScenarioError

    setup = resolve(S.load_scenario(None, sets=["devices.count=50000"]))
    n, n2, need = mesh_estimate(setup)
    assert n2 is not None and n2 > 1.9 * n
    with pytest.raises(ScenarioError) as e:
        check_mesh_memory(setup)
    assert e.value.key == "reference.memory_limit"
    assert "--no-refine" in e.value.hint and "memory_limit" in e.value.hint
    big = resolve(S.load_scenario(None, sets=["devices.count=50000",
                                              'reference.memory_limit="64 GiB"']))
    check_mesh_memory(big)                       # no error: the key is honoured
    alone = resolve(S.load_scenario(None, sets=["devices.count=50000",
                                                "reference.refine=false"]))
    assert mesh_estimate(alone)[1] is None and mesh_estimate(alone)[2] < need / 2


def test_mesh_flags_override_the_scenario():
    from proto_ref.cli import build_parser
    from proto_ref.cli.compare import overrides

    args = build_parser().parse_args(["compare", "p.proto", "--points-per-neighbourhood",
                                      "40", "--no-refine"])
    sc = S.apply_overrides(S.load_scenario(None), **overrides(args))
    assert sc.points_per_neighbourhood == 40 and sc.refine is False


def test_the_swarm_reports_rounds_as_they_complete():
    from proto_ref.kernel import engine
    from proto_ref.semantics.medium import Medium

    seen = []
    pts = np.random.default_rng(0).uniform(0, 10, (30, 2))
    engine.run(parse("(min-hood (nbr-range))"), Medium.from_points(pts, 3.0), rounds=6,
               progress=lambda done, total: seen.append((done, total)))
    assert seen[0] == (0, 6) and seen[-1] == (6, 6)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen)


def test_progress_bar_counts_rounds():
    from proto_ref.cli.compare import Progress

    with Progress() as p:
        feed = p.rounds("swarm (3 devices)", 10)
        feed(4, 10)
        task = p._p.tasks[-1]
        assert (task.completed, task.total) == (4, 10) and task.description.endswith("rounds")
        p.step("next")
        assert len(p._p.tasks) == 1


# --------------------------------------------------------------- the README tour

def _tour_lines():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text.split("## A short tour", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    return [ln.split("#")[0].strip() for ln in block.splitlines() if ln.strip()]


def test_every_tour_line_parses_and_names_files_of_the_right_kind():
    """Each tour command is accepted by the parser, its programs are .proto
    files that exist and its --scenario files are TOML files that exist."""
    import shlex

    from proto_ref.cli import build_parser

    lines = _tour_lines()
    assert len(lines) >= 9
    for line in lines:
        for part in line.split("&&"):
            argv = shlex.split(part)[1:]
            args = build_parser().parse_args(argv)
            for w in argv:
                if w.startswith("examples/"):
                    assert (ROOT / w).is_file(), (line, w)
            if getattr(args, "scenario", None):
                assert args.scenario.endswith(".toml"), line
            prog = getattr(args, "program", None)
            if prog is not None:
                assert prog.endswith(".proto"), line


def test_the_readme_test_command_shows_the_summary():
    """pytest's summary line needs no -q in addopts beside the command's -q,
    and CI runs the README's command exactly."""
    import tomllib as t

    cfg = t.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "-q" not in cfg.get("addopts", "")
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "python -m pytest -q tests" in readme and "python -m pytest -q tests" in ci


def test_a_program_beside_its_own_scenario_gets_a_note():
    from proto_ref.cli import build_parser
    from proto_ref.cli.compare import sibling_note

    args = build_parser().parse_args(["compare", str(EXAMPLES / "dilate.proto")])
    note = sibling_note(args)
    assert note and "dilate.toml" in note and "\n" not in note
    args = build_parser().parse_args(["compare", str(EXAMPLES / "dilate.proto"),
                                      "--scenario", str(EXAMPLES / "dilate.toml")])
    assert sibling_note(args) is None


def test_a_mesh_too_large_fails_before_any_run(capsys, tmp_path):
    """5e4 devices: the two meshes' estimate is refused at once (the issue
    saw 18 s of work first), naming the key that raises the limit."""
    import time

    t = time.perf_counter()
    code, _, err = run(capsys, "compare", EXAMPLES / "distance-to.proto", "-n", "50000",
                       "--no-plots", "-o", tmp_path / "out")
    assert code == 65 and "memory_limit" in err and "--no-refine" in err
    assert time.perf_counter() - t < 10
