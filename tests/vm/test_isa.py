"""The instruction set: encodings, assembler/disassembler round trip, the
script file format and its rejection of corrupt or truncated files."""

from __future__ import annotations

import pytest

from proto_ref.cli import main
from proto_ref.compiler.api import compile_program
from proto_ref.language.errors import ProtoScriptError
from proto_ref.language.loader import parse
from proto_ref.vm import isa
from proto_ref.vm.isa import OPERANDS, Op, assemble, disassemble, from_bytes, to_bytes

from .library_calls import CALLS


def test_every_opcode_encodes_and_decodes():
    for op, layout in OPERANDS.items():
        operands = tuple(200 if c == "b" else 60000 for c in layout)
        code = isa.encode(op, *operands)
        assert len(code) == isa.width(op)
        got, ops, nxt = isa.decode_at(code, 0)
        assert (got, ops, nxt) == (op, operands, len(code))


def test_operand_limits_are_enforced():
    with pytest.raises(ValueError):
        isa.encode(Op.LIT, 256)
    with pytest.raises(ValueError):
        isa.encode(Op.LIT_W, 65536)
    isa.encode(Op.LIT_W, 65535)


def test_wide_forms_for_many_constants_and_long_jumps():
    consts = " ".join(str(i + 0.5) for i in range(300))
    prog = parse(f"(vlen (tup {consts}))")
    script = compile_program(prog, optimise=False)
    ops = {op for _, op, _ in isa.instructions(script.code)}
    assert Op.LIT_W in ops
    body = " ".join(f"(sense {i % 3 + 1})" for i in range(200))
    prog = parse(f"(if (< (sense 1) 1) (rep x 0 (+ x {body})) 0)")
    script = compile_program(prog)
    ops = {op for _, op, _ in isa.instructions(script.code)}
    assert Op.RESTRICT_W in ops
    assert assemble(disassemble(script)).code == script.code


@pytest.mark.parametrize("name", sorted(CALLS))
def test_library_disassembly_assembles_to_the_same_bytes(name):
    prog = parse(CALLS[name], filename=f"{name}.proto")
    for optimise in (True, False):
        script = compile_program(prog, optimise=optimise)
        again = assemble(disassemble(script))
        assert again.code == script.code
        assert again == script
        assert [s.line for s in again.spans] == [s.line for s in script.spans]
        read = from_bytes(to_bytes(script))
        assert read == script and read.spans == [type(s)(s.file, s.line, s.column)
                                                 for s in script.spans]


def _script_bytes():
    return to_bytes(compile_program(parse(CALLS["distance-to"], filename="d.proto")))


def test_truncated_scripts_are_rejected():
    data = _script_bytes()
    for cut in range(0, len(data), 7):
        with pytest.raises(ProtoScriptError):
            from_bytes(data[:cut])


def test_corrupt_scripts_are_rejected():
    data = bytearray(_script_bytes())
    for i in range(0, len(data), 5):
        bad = bytearray(data)
        bad[i] ^= 0x5A
        with pytest.raises(ProtoScriptError):
            from_bytes(bytes(bad))
    with pytest.raises(ProtoScriptError, match="magic"):
        from_bytes(b"NOTPROTO" + bytes(data[8:]))


def test_script_that_jumps_past_the_end_is_rejected():
    script = isa.Script(isa.encode(Op.JUMP, 9) + isa.encode(Op.HALT), [], [], [],
                        {"stack": 0, "env": 0, "state": 0, "exports": 0})
    with pytest.raises(ProtoScriptError, match="past the end"):
        isa.validate(script)


def test_cli_compile_and_disasm(tmp_path, capsys):
    src = tmp_path / "d.proto"
    src.write_text(CALLS["distance-to"] + "\n")
    out = tmp_path / "d.script"
    assert main(["compile", str(src), "-o", str(out)]) == 0
    assert main(["disasm", str(out)]) == 0
    text = capsys.readouterr().out
    assert "FEEDBACK" in text and "NBR" in text and "HALT" in text
    assert main(["compile", str(src), "-o", str(out), "--no-opt"]) == 0
    assert main(["disasm", str(src)]) == 0


def test_cli_rejects_bad_scripts_with_exit_65(tmp_path, capsys):
    data = _script_bytes()
    (tmp_path / "t.script").write_bytes(data[: len(data) // 2])
    (tmp_path / "c.script").write_bytes(data[:40] + bytes([data[40] ^ 1]) + data[41:])
    assert main(["disasm", str(tmp_path / "t.script")]) == 65
    assert main(["disasm", str(tmp_path / "c.script")]) == 65
    err = capsys.readouterr().err
    assert "truncated" in err and "corrupt" in err
