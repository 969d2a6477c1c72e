"""Scenario validation (issue 16): every number finite and in its documented
range, unknown keys anywhere refused with a suggestion, BOMs accepted, and
device/round counts refused before anything is allocated."""

import pytest

from proto_ref.compare import scenario as S
from proto_ref.language.errors import ScenarioError

BASE = """\
name = "t"
rounds = 3
[manifold]
kind = "box"
lo = [0.0, 0.0]
hi = [10.0, 10.0]
[devices]
count = 30
neighbours = 8
[sensors.sense1]
region = { shape = "disk", center = [1.0, 1.0], radius = 1.0 }
"""

DISPLACE = ('[[perturbations]]\nround = 1\nkind = "displace"\n'
            'region = { shape = "disk", center = [1.0, 1.0], radius = 2.0 }\nby = [X, 0.0]\n')
DRIVE = '[[perturbations]]\nround = 1\nkind = "drive"\npath = [[0.0, 0.0], [5.0, 5.0]]\nspeed = X\n'
BINS = '[[outputs]]\nname = "value"\nbin_width = X\n'


def _with(where: str, value: str) -> str:
    if where == "duration":
        return BASE.replace("rounds = 3", f"duration = {value}")
    if where == "range":
        return BASE.replace("neighbours = 8", f"range = {value}")
    if where == "neighbours":
        return BASE.replace("neighbours = 8", f"neighbours = {value}")
    if where == "round_period":
        return BASE.replace("rounds = 3", f"rounds = 3\nround_period = {value}")
    if where == "time":
        return BASE + f'[[perturbations]]\ntime = {value}\nkind = "remove"\ncount = 3\n'
    return BASE + {"by": DISPLACE, "speed": DRIVE, "bin_width": BINS}[where].replace("X", value)


KEYS = {"duration": "duration", "range": "devices.range", "neighbours": "devices.neighbours",
        "round_period": "round_period", "time": "perturbations.0.time",
        "by": "perturbations.0.by.0", "speed": "perturbations.0.speed",
        "bin_width": "outputs.0.bin_width"}


@pytest.mark.parametrize("where", sorted(KEYS))
@pytest.mark.parametrize("value", ["inf", "-inf", "1e300"])
def test_huge_and_infinite_values_are_located_errors(where, value):
    with pytest.raises(ScenarioError) as e:
        S.parse_scenario(_with(where, value), "s.toml")
    assert e.value.key == KEYS[where] and e.value.span.line > 0


@pytest.mark.parametrize("where", ["range", "neighbours", "round_period", "bin_width"])
def test_vanishing_values_are_located_errors(where):
    with pytest.raises(ScenarioError, match="at least") as e:
        S.parse_scenario(_with(where, "1e-300"), "s.toml")
    assert e.value.key == KEYS[where]


def test_tiny_durations_and_speeds_stay_valid():
    assert S.parse_scenario(_with("duration", "1e-300")).duration == 1e-300
    assert S.parse_scenario(_with("speed", "1e-300")).perturbations[0].speed == 1e-300


@pytest.mark.parametrize("text,key", [
    (BASE.replace("count = 30", "count = 100000000000"), "devices.count"),
    (BASE.replace("rounds = 3", "rounds = 9000000000000000000"), "rounds"),
])
def test_counts_over_the_limits_are_refused_with_the_knob(text, key):
    with pytest.raises(ScenarioError, match="over the limit") as e:
        S.parse_scenario(text, "s.toml")
    assert e.value.key == key and "PROTO_REF_MAX_" in e.value.hint


def test_the_knob_raises_the_limit(monkeypatch):
    text = BASE.replace("count = 30", "count = 2000000")
    with pytest.raises(ScenarioError):
        S.parse_scenario(text)
    monkeypatch.setenv("PROTO_REF_MAX_DEVICES", "3000000")
    assert S.parse_scenario(text).count == 2000000


def test_a_derived_device_count_over_the_limit_is_refused_before_allocation():
    from proto_ref.compare.runner import resolve

    text = BASE.replace("count = 30", "range = 0.000001")       # 8 neighbours at 1 um
    with pytest.raises(ScenarioError, match="device count .* over the limit"):
        resolve(S.parse_scenario(text, "s.toml"))


@pytest.mark.parametrize("flag,value", [("count", 10**11), ("rounds", 9 * 10**18),
                                        ("neighbours", float("inf")),
                                        ("range", 1e-300), ("duration", float("nan"))])
def test_overrides_are_checked_too(flag, value):
    from proto_ref.compare.runner import resolve

    with pytest.raises(ScenarioError) as e:
        resolve(S.apply_overrides(S.parse_scenario(BASE), **{flag: value}))
    assert e.value.key.startswith("-")


def test_unknown_manifold_keys_are_refused_with_a_close_match():
    with pytest.raises(ScenarioError) as e:
        S.parse_scenario(BASE.replace("hi = [10.0, 10.0]", "hi = [10.0, 10.0]\nobstacle = []"),
                         "s.toml")
    assert e.value.key == "manifold.obstacle" and "did you mean 'obstacles'" in e.value.hint
    with pytest.raises(ScenarioError, match="unknown key 'bogus'"):
        S.parse_scenario(BASE.replace("hi = [10.0, 10.0]", "hi = [10.0, 10.0]\nbogus = 3"))
    nested = BASE.replace("hi = [10.0, 10.0]", 'hi = [10.0, 10.0]\nobstacles = [{ kind = "disk"'
                          ', center = [5.0, 5.0], r = 1.0, radiu = 2.0 }]')
    with pytest.raises(ScenarioError) as e:
        S.parse_scenario(nested)
    assert e.value.key == "manifold.obstacles.0.radiu" and "'radius'" in e.value.hint


def test_unknown_keys_elsewhere_get_a_close_match_too():
    with pytest.raises(ScenarioError) as e:
        S.parse_scenario(BASE.replace("count = 30", "cout = 30"))
    assert "did you mean 'count'" in e.value.hint


def test_a_byte_order_mark_is_accepted(tmp_path):
    f = tmp_path / "s.toml"
    f.write_bytes(b"\xef\xbb\xbf" + BASE.encode())
    assert S.load_scenario(f).count == 30


def test_a_bom_in_a_positions_csv_keeps_device_zero(tmp_path):
    from proto_ref.space.placement import from_file

    f = tmp_path / "p.csv"
    f.write_bytes(b"\xef\xbb\xbfx,y\n1,2\n3,4\n")
    assert from_file(f).tolist() == [[1.0, 2.0], [3.0, 4.0]]
    g = tmp_path / "q.csv"
    g.write_bytes(b"\xef\xbb\xbf1,2\n3,4\n")                    # no header: row 0 is data
    assert from_file(g).tolist() == [[1.0, 2.0], [3.0, 4.0]]


def test_a_scenario_that_is_a_fifo_is_refused_without_hanging(tmp_path):
    import os

    f = tmp_path / "s.toml"
    os.mkfifo(f)
    with pytest.raises(ScenarioError, match="not a regular file"):
        S.load_scenario(f)


@pytest.mark.parametrize("item, key", [
    ("devices.count=-3", "devices.count"),
    ("sensors.sense1.region.radius=-1", "sensors.sense1.region.radius"),
    ("nosuch=1", "nosuch"),
    ('outputs.0.kind="x"', "outputs.0.kind"),
])
def test_a_bad_set_value_names_the_flag_not_a_file_line(tmp_path, item, key):
    f = tmp_path / "s.toml"
    f.write_text(BASE + '[[outputs]]\nname = "value"\n')
    with pytest.raises(ScenarioError) as e:
        S.load_scenario(f, sets=[item])
    assert (e.value.span.file, e.value.span.line, e.value.key) == ("--set", 0, key)
    assert e.value.format().startswith(f"--set: key '{key}': error:")


def test_set_indexes_arrays_and_a_bad_index_is_a_located_usage_error(tmp_path):
    from proto_ref.language.errors import UsageError

    f = tmp_path / "s.toml"
    f.write_text(BASE + '[[perturbations]]\nround = 1\nkind = "remove"\ncount = 3\n')
    sc = S.load_scenario(f, sets=["perturbations.0.round=2"])
    assert sc.perturbations[0].round == 2 and len(sc.perturbations) == 1
    with pytest.raises(UsageError, match="an array of 1") as e:
        S.load_scenario(f, sets=["perturbations.3.round=2"])
    assert e.value.key == "--set"
    from proto_ref.compare.runner import resolve

    with pytest.raises(ScenarioError, match="after the last round") as e:
        resolve(S.load_scenario(f, sets=["perturbations.0.round=99"]))
    assert e.value.span.file == "--set" and "from --set perturbations.0.round" in e.value.message
    # the file's own mistakes keep their lines
    f.write_text(BASE.replace("count = 30", "count = -1"))
    with pytest.raises(ScenarioError) as e:
        S.load_scenario(f, sets=["seed=4"])
    assert e.value.span.file == str(f) and e.value.span.line > 0


def test_a_positions_csv_over_the_limit_is_refused_at_its_scenario_key(tmp_path, monkeypatch):
    from proto_ref.compare.runner import _place, resolve

    pos = tmp_path / "p.csv"
    pos.write_text("x,y\n" + "".join(f"{i % 10}.5,{i // 10}.5\n" for i in range(30)))
    f = tmp_path / "s.toml"
    f.write_text(BASE +
                 f'[placement]\nkind = "file"\npath = "{pos}"\n')
    assert _place(resolve(S.load_scenario(f))).shape == (30, 2)
    monkeypatch.setenv("PROTO_REF_MAX_POSITIONS_BYTES", "64")
    with pytest.raises(ScenarioError, match="larger than 64 bytes") as e:
        _place(resolve(S.load_scenario(f)))
    assert e.value.key == "placement.path" and e.value.span.file == str(f)
    assert e.value.span.line == f.read_text().splitlines().index(f'path = "{pos}"') + 1
    assert "PROTO_REF_MAX_POSITIONS_BYTES" in e.value.hint
    monkeypatch.delenv("PROTO_REF_MAX_POSITIONS_BYTES")
    pos.write_text("x,y\n1,2\n3,oops\n")           # a bad row: the CSV's own line
    with pytest.raises(ScenarioError) as e:
        _place(resolve(S.load_scenario(f)))
    assert (e.value.span.file, e.value.span.line, e.value.key) == (str(pos), 3, "placement.path")


def test_a_relative_positions_path_is_taken_from_the_scenario_files_directory(tmp_path,
                                                                             monkeypatch):
    from proto_ref.compare.runner import _place, resolve

    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "p.csv").write_text("x,y\n" + "".join(
        f"{i % 10}.5,{i // 10}.5\n" for i in range(30)))
    (tmp_path / "runs" / "base.toml").write_text(
        BASE + '[placement]\nkind = "file"\npath = "p.csv"\n')
    # a file in another directory inherits the placement: the path stays the base's
    (tmp_path / "more.toml").write_text('extends = "runs/base.toml"\nseed = 3\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)                  # not where the CSV is
    for f in (tmp_path / "runs" / "base.toml", tmp_path / "more.toml"):
        sc = S.load_scenario(f)
        assert sc.placement["path"] == str(tmp_path / "runs" / "p.csv")
        assert _place(resolve(sc)).shape == (30, 2)
    # from the command line a relative path is the current directory's, as any flag's
    (elsewhere / "q.csv").write_text("x,y\n1,2\n3,4\n")
    sc = S.load_scenario(tmp_path / "more.toml", sets=["placement.path=q.csv"])
    assert sc.placement["path"] == "q.csv"


def test_a_sweep_cell_carries_the_positions_path_of_the_file_that_wrote_it(tmp_path):
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "base.toml").write_text(
        BASE + '[placement]\nkind = "file"\npath = "p.csv"\n')
    (tmp_path / "more.toml").write_text('extends = "runs/base.toml"\n')
    data = S.scenario_data(tmp_path / "more.toml")
    assert data["placement"]["path"] == str(tmp_path / "runs" / "p.csv")
