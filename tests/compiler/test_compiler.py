"""The compiler: graph checks after every pass, types and their errors,
optimisation, memory sections and the platform fit check."""

from __future__ import annotations

import json

import pytest

from proto_ref.cli import main
from proto_ref.compiler import graph as G
from proto_ref.compiler import types as T
from proto_ref.compiler.api import check_program, compile_program, lower
from proto_ref.compiler.memory import table
from proto_ref.language.errors import ProtoError, ProtoFitError, ProtoTypeError
from proto_ref.language.loader import parse
from proto_ref.platforms.resources import resources
from proto_ref.vm import isa

from vm.library_calls import CALLS  # tests/ is on sys.path (rootdir of the packages)

BIG_EXPORT = "(min-hood (vlen (nbr (tup " + " ".join(str(i) for i in range(40)) + "))))"


def _checked(src, optimise=True):
    def hook(name, g):
        G.check(g, inlined=name != "build", typed=name in ("types", "fold", "prune"))
    return lower(parse(src, filename="t.proto"), optimise=optimise, on_pass=hook)


@pytest.mark.parametrize("name", sorted(CALLS))
def test_library_programs_pass_every_check(name):
    for optimise in (True, False):
        g = _checked(CALLS[name], optimise)
        assert g.main.type is not None
    report = check_program(parse(CALLS[name], filename=f"{name}.proto"), "sim")
    assert "output type" in report.text()


def test_checker_catches_broken_graphs():
    with pytest.raises(Exception, match="unbound"):
        G.check(G.Graph({}, G.Ref("x")))
    bad = G.Graph({}, G.Nbr(G.Nbr(G.Const(1.0))))
    with pytest.raises(Exception, match="nested"):
        G.check(bad)


def test_pretty_printer_shows_types():
    text = G.pretty(_checked("(+ 1 (min-hood (nbr (sense 1))))", optimise=False))
    assert "op min-hood : scalar" in text and "(field scalar)" in text


def test_type_error_names_operator_argument_and_types():
    with pytest.raises(ProtoTypeError) as e:
        check_program(parse("\n\n    (red (tup (tup 1 (tup 2)) 3))", filename="e.proto"))
    assert e.value.format().startswith(
        "e.proto:3:10: error: red expects a scalar as argument 1, got "
        "(tuple (tuple scalar (vector 1)) scalar)")


@pytest.mark.parametrize("src, words", [
    ("(min-hood (+ 1 (nbr-range)))", None),  # lifting is fine
    ("(green (nbr 1))", "green expects a scalar as argument 1, got (field scalar)"),
    ("(rep x 0 (tup x 1))", "must have the same shape"),
    ("(if (tup 1 2) 1 2)", "expects"),
    ("(vlen 3)", "vlen expects a vector as argument 1, got scalar"),
])
def test_type_errors(src, words):
    if words is None:
        main = lower(parse(src), optimise=False).main
        assert isinstance(main.args[0].type, T.FieldT) and main.type == T.SCALAR
        return
    with pytest.raises(ProtoTypeError, match=words.replace("(", r"\(").replace(")", r"\)")):
        compile_program(parse(src))


def test_inference_refines_lengths_and_elements():
    g = _checked("(let ((v (tup 1 2 3))) (tup (+ v (tup 1 1)) (elt (tup 1 (tup 2 3)) 1)))")
    assert str(g.main.type) == "(tuple (vector 3) (vector 2))"


def test_folding_and_pruning_shrink_the_script():
    src = "(let ((a (+ 1 2)) (unused (sense 1))) (* a (mux (> 2 1) (sense 2) (sense 3))))"
    opt, raw = compile_program(parse(src)), compile_program(parse(src), optimise=False)
    assert len(opt.code) < len(raw.code)
    assert 3.0 in opt.constants
    assert "+" not in opt.prims and "+" in raw.prims


def test_folding_keeps_random_draws():
    src = "(let ((unused (rnd 0 1))) (mux 1 2 (rnd 0 1)))"
    assert compile_program(parse(src)).prims.count("rnd") == 1
    ops = [op for _, op, _ in isa.instructions(compile_program(parse(src)).code)]
    assert ops.count(isa.Op.RANDOM) == 2


def test_restrict_becomes_branch_code():
    script = compile_program(parse("(if (< (sense 1) 1) (rep x 0 (+ x 1)) 0)"))
    ops = [op for _, op, _ in isa.instructions(script.code)]
    assert isa.Op.RESTRICT in ops and isa.Op.UNRESTRICT in ops
    jumps = [o for _, op, o in isa.instructions(script.code) if op is isa.Op.RESTRICT]
    assert all(j[0] > 0 for j in jumps)


def test_every_call_site_gets_its_own_state_and_exports():
    src = "(def f (x) (rep s 0 (+ s (min-hood (nbr x))))) (+ (f 1) (f 2))"
    script = compile_program(parse(src))
    assert script.header["state"] == 2 and script.header["exports"] == 2


def test_recursion_is_a_clear_error():
    with pytest.raises(ProtoError, match="recurs"):
        compile_program(parse("(def f (x) (f x)) (f 1)"))


def test_memory_table_for_crf_distance_to_on_mica2():
    report = check_program(parse(CALLS["distance-to"], filename="d.proto"), "mica2")
    t = report.memory
    names = [s.name for s in t.sections]
    assert names == ["script", "constants", "stack", "environment", "state", "exports",
                     "neighbourhood"]
    r = resources("mica2")
    hood = t.sections[-1]
    export = t.sections[-2].bytes
    entry = (r["id_bytes"] + r["timeout_bytes"] + r["position_dims"] * r["coordinate_bytes"]
             + r["timestamp_bytes"] + export)
    assert hood.bytes == r["capacity"] * entry == 16 * entry
    assert hood.bytes == max(s.bytes for s in t.sections)   # the neighbourhood dominates
    assert t.total <= t.budget == 2048
    text = report.text()
    assert "neighbourhood" in text and "mica2" in text
    assert json.loads(json.dumps(report.to_json()))["memory"]["platform"] == "mica2"


def test_program_that_does_not_fit_topobo_names_the_section():
    with pytest.raises(ProtoFitError) as e:
        check_program(parse(BIG_EXPORT, filename="big.proto"), "topobo")
    msg = e.value.message
    assert "topobo" in msg and "neighbourhood section" in msg and "by " in msg
    over = int(msg.split("by ")[-1].split()[0])
    t = table(compile_program(parse(BIG_EXPORT)), "topobo")
    assert over == t.total - t.budget
    check_program(parse(BIG_EXPORT), "swarmbot")  # fits a robot with more RAM


def test_unbounded_platforms_always_fit():
    t = check_program(parse(BIG_EXPORT), "ideal").memory
    assert "unbounded" in t.text()


def test_cli_errors_exit_65(tmp_path, capsys):
    bad = tmp_path / "bad.proto"
    bad.write_text("(red (tup 1 2))\n")
    assert main(["compile", str(bad), "-o", str(tmp_path / "x.script")]) == 65
    big = tmp_path / "big.proto"
    big.write_text(BIG_EXPORT + "\n")
    assert main(["compile", str(big), "-o", str(tmp_path / "y.script"),
                 "--platform", "topobo"]) == 65
    err = capsys.readouterr().err
    assert "bad.proto:1:6: error: red expects a scalar" in err
    assert "neighbourhood section" in err
