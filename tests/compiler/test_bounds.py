"""The compiler's resources are bounded by the program's size (issue 16):
memory linear in the number of let bindings, a limit on the inlined size
with a located error, and recursion room for every nesting the reader and
expander accept (the passes run on a thread with a deep stack)."""

from __future__ import annotations

import time
import tracemalloc

import pytest

import proto_ref
from proto_ref.cli import main
from proto_ref.compiler import api
from proto_ref.compiler.passes.inline import MAX_INLINED_NODES
from proto_ref.language import loader
from proto_ref.language.errors import ProtoFormError


def lets(n: int) -> str:
    return "(let* (" + " ".join(f"(x{i} (+ {f'x{i - 1}' if i else 1} 1))" for i in range(n)) \
        + f") x{n - 1})"


def _peak(n: int) -> int:
    prog = loader.parse(lets(n))
    tracemalloc.start()
    try:
        assert api.check_program(prog).output_type == "scalar"
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_let_bindings_take_linear_memory():
    # four times the bindings: ~4x the memory (a scope copied per binding
    # made it ~16x: 4,000 bindings took 327 MB in check)
    small, large = _peak(200), _peak(800)
    assert large < 7 * small, (small, large)


def test_doubling_definitions_stop_at_the_inline_limit():
    defs = "\n".join(f"(def f{i + 1} (x) (+ (f{i} x) (f{i} x)))" for i in range(24))
    src = f"(def f0 (x) x)\n{defs}\n(f24 1)\n"
    assert len(src) < 1024
    t = time.process_time()
    with pytest.raises(ProtoFormError, match="too large once every call is inlined") as e:
        api.compile_program(loader.parse(src))
    assert time.process_time() - t < 20
    assert e.value.span.line >= 2 and f"{MAX_INLINED_NODES:,}" in e.value.message


def test_deep_ifs_compile_and_agree():
    src = "(if (sense 1) " * 199 + "1" + " 2)" * 199
    api.check_program(loader.parse(src))
    assert proto_ref.evaluate(src, engine="vm") == proto_ref.evaluate(src) == [2.0]


def test_deep_ifs_run_on_every_backend():
    # 199 nested ifs translate past Python's ~100 indented blocks: the fused
    # and numba backends then run the script on the interpreter
    from proto_ref.vm.backends import available

    src = "(if (sense 1) " * 199 + "1" + " 2)" * 199
    for backend in available():
        assert proto_ref.evaluate(src, engine="vm", devices=3, backend=backend) == [2.0] * 3


def test_deeper_than_the_graph_bound_is_a_located_error(monkeypatch):
    monkeypatch.setattr(api, "MAX_GRAPH_DEPTH", 300)
    with pytest.raises(ProtoFormError, match="more than 300 levels deep") as e:
        api.compile_program(loader.parse(lets(400)))
    assert e.value.span.line == 1


def test_cli_reports_the_inline_limit_without_a_traceback(tmp_path, capsys):
    defs = "\n".join(f"(def f{i + 1} (x) (+ (f{i} x) (f{i} x)))" for i in range(20))
    p = tmp_path / "dbl.proto"
    p.write_text(f"(def f0 (x) x)\n{defs}\n(f20 1)\n")
    assert main(["compile", str(p), "-o", str(tmp_path / "x.script")]) == 65
    err = capsys.readouterr().err
    assert "dbl.proto:" in err and "Traceback" not in err
