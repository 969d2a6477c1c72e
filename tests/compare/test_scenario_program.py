"""A scenario that names its program (``program = "x.proto"``) runs as
``proto-ref compare SCENARIO.toml``: the path is relative to the file that
wrote it (a base it extends included); a scenario without one, or a bad
value, is a located refusal."""

from pathlib import Path

import pytest

from proto_ref.cli import main
from proto_ref.compare.scenario import load_scenario, scenario_program

ROOT = Path(__file__).resolve().parents[2]
SMALL = """\
name = "small"
{program}
rounds = 3
[manifold]
kind = "box"
lo = [0.0, 0.0]
hi = [20.0, 20.0]
[devices]
count = 30
range = 6.0
[sensors.sense1]
region = {{ shape = "disk", center = [2.0, 2.0], radius = 3.0 }}
[reference]
points_per_neighbourhood = 20
refine = false
"""


def _dirs(tmp_path):
    (tmp_path / "progs").mkdir()
    (tmp_path / "progs" / "d.proto").write_text("(distance-to (sense 1))\n")
    (tmp_path / "scen").mkdir()
    return tmp_path / "scen"


def test_the_program_is_the_writing_files_own_path(tmp_path):
    scen = _dirs(tmp_path)
    base = scen / "base.toml"
    base.write_text(SMALL.format(program='program = "../progs/d.proto"'))
    assert Path(scenario_program(base)) == scen / ".." / "progs" / "d.proto"
    (scen / "sub").mkdir()
    child = scen / "sub" / "child.toml"
    child.write_text('extends = "../base.toml"\nname = "child"\n')
    # inherited: still relative to base.toml, not to the child
    assert Path(scenario_program(child)).resolve() == (tmp_path / "progs" / "d.proto")
    load_scenario(child)                   # the key is a valid scenario key
    assert scenario_program(ROOT / "examples" / "distance.toml").endswith("distance.proto")


def test_compare_of_a_scenario_alone_runs_its_program(tmp_path, monkeypatch, capsys):
    scen = _dirs(tmp_path)
    f = scen / "s.toml"
    f.write_text(SMALL.format(program='program = "../progs/d.proto"'))
    monkeypatch.chdir(tmp_path)
    assert main(["compare", str(f), "--json", "out.json", "--no-plots"]) == 0
    assert (tmp_path / "out.json").is_file()
    assert "d-s" in capsys.readouterr().err          # the run folder <program>-<scenario>


@pytest.mark.parametrize("program,code,says", [
    ("", 64, "a scenario (TOML) that names no program"),
    ('program = 3', 65, "expected the path of a .proto file, got 3 (key 'program')"),
])
def test_a_scenario_without_a_usable_program_is_refused(tmp_path, capsys, program, code, says):
    f = _dirs(tmp_path) / "s.toml"
    f.write_text(SMALL.format(program=program))
    assert main(["compare", str(f)]) == code
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and err.startswith(str(f))


def test_set_program_is_refused(tmp_path, capsys):
    f = _dirs(tmp_path) / "s.toml"
    f.write_text(SMALL.format(program=""))
    prog = tmp_path / "progs" / "d.proto"
    assert main(["compare", str(prog), "--scenario", str(f), "--set", "program=x.proto"]) == 64
    assert "--set program" in capsys.readouterr().err
