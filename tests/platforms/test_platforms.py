"""Platform files: bundled figures, validation with key + file + line, CLI."""

import math

import pytest

from proto_ref.cli import main
from proto_ref.language.errors import PlatformError
from proto_ref.platforms import BUNDLED, Platform, load_platform, parse_platform


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_platforms_load(name):
    p = load_platform(name)
    assert isinstance(p, Platform) and p.name == name


def test_paper_figures():
    mica2, topobo, swarm, icreate = (load_platform(n) for n in ("mica2", "topobo", "swarmbot", "icreate"))
    assert mica2.resources.ram_bytes == 4096 and mica2.resources.flash_bytes == 128 * 1024
    assert mica2.comm.packet_bytes == 32 and mica2.comm.bit_rate == 19200
    assert mica2.localisation.coordinates == "global"
    assert topobo.resources.ram_bytes == 2048 and topobo.comm.model == "wired"
    assert topobo.comm.links == 4 and topobo.comm.bit_rate == 9600
    assert topobo.localisation.coordinates == "connectivity"
    assert swarm.resources.ram_bytes == 648 * 1024 and swarm.comm.bit_rate == 125000
    assert swarm.comm.model == "line-of-sight" and swarm.comm.range == 1.0
    assert swarm.localisation.range_error == 0.02 and swarm.localisation.bearing_error_deg == 2.0
    assert swarm.localisation.error_at_range == 0.5 and swarm.body.max_speed == 0.08
    assert swarm.body.bump
    assert icreate.resources.ram_bytes == 32 * 2 ** 20 and icreate.clock.period == 0.05


def test_ideal_is_exact_and_sim_is_not_synchronous():
    ideal, sim = load_platform("ideal"), load_platform("sim")
    assert ideal.exact and ideal.clock.synchronous and math.isinf(ideal.neighbours.capacity)
    assert not sim.clock.synchronous and sim.clock.period == 1.0
    assert sim.comm.tx_loss == 0 == sim.comm.rx_loss and sim.comm.model == "unit-disk"


def test_resources_agree_with_the_compilers_table():
    resources = pytest.importorskip("proto_ref.platforms.resources")
    for name in BUNDLED:
        r = resources.resources(name)
        p = load_platform(name)
        assert float(r["ram_bytes"]) == p.resources.ram_bytes, name
        assert float(r["flash_bytes"]) == p.resources.flash_bytes, name
        assert float(r["capacity"]) == p.neighbours.capacity, name
        assert (r["position_dims"] == 0) == (p.localisation.coordinates == "connectivity"), name


def _err(text):
    with pytest.raises(PlatformError) as e:
        parse_platform(text, "mine.toml")
    return e.value


def test_unknown_key_names_key_file_line():
    e = _err('name = "x"\n\n[comm]\nrange = 2.0\nrnage = 3\n')
    assert e.key == "comm.rnage" and e.span.file == "mine.toml" and e.span.line == 5
    assert "mine.toml:5" in e.format() and "unknown key" in e.message


def test_wrong_type_and_range():
    e = _err('[clock]\nperiod = "fast"\n')
    assert e.key == "clock.period" and e.span.line == 2 and "number" in e.message
    e = _err('[comm]\n\n\ntx_loss = 1.5\n')
    assert e.key == "comm.tx_loss" and e.span.line == 4 and "range" in e.message
    e = _err('[comm]\nmodel = "smoke-signals"\n')
    assert e.key == "comm.model" and "unit-disk" in e.message
    e = _err('[comm]\nlinks = 2.5\n')
    assert "whole number" in e.message
    e = _err('[body]\nbump = 1\n')
    assert "true or false" in e.message


def test_unknown_section_and_bad_toml():
    e = _err('name = "x"\n[radar]\nrange = 1\n')
    assert e.key == "radar" and e.span.line == 2
    e = _err('name = "x"\n[comm\n')
    assert e.span.line == 2


def test_blackboard_must_be_lossless():
    e = _err('[neighbours]\ndiscovery = "blackboard"\n[comm]\nrx_loss = 0.1\n')
    assert e.key == "comm.rx_loss" and e.span.line == 4


def test_user_file_and_defaults(tmp_path):
    f = tmp_path / "mybot.toml"
    f.write_text('name = "mybot"\n[comm]\nrange = 2.5\n[neighbours]\ncapacity = 8\n')
    p = load_platform(str(f))
    assert p.name == "mybot" and p.comm.range == 2.5 and p.neighbours.capacity == 8
    assert p.clock.period == 1.0  # defaults fill the rest
    with pytest.raises(PlatformError):
        load_platform("no-such-platform")


def test_cli_lists_every_platform(capsys):
    assert main(["platforms"]) == 0
    out = capsys.readouterr().out
    for name in BUNDLED:
        assert name in out
    assert "19.2 kbps" in out and "648 KB" in out


def test_cli_reports_a_bad_file(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text('[clock]\nsynchronous = "yes"\n')
    assert main(["platforms", str(f)]) == 65
    err = capsys.readouterr().err
    assert f"{f}:2" in err and "clock.synchronous" in err
