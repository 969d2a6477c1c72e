"""The script verifier (vm/verify.py): every compiled script passes; every
hostile one is refused with ProtoScriptError naming the byte offset; and a
fuzz of mutated scripts whose checksum is recomputed finds only clean
rejections (before the verifier, ~8% crashed the VM with IndexError,
AttributeError, MemoryError or an internal error)."""

from __future__ import annotations

import glob
import struct
import zlib

import numpy as np
import pytest

from proto_ref.compiler.api import compile_program
from proto_ref.language import loader
from proto_ref.language.errors import InternalError, ProtoError, ProtoScriptError
from proto_ref.semantics.medium import Medium
from proto_ref.vm import ideal, isa
from proto_ref.vm.isa import Op, encode
from proto_ref.vm.machine import Machine
from proto_ref.vm.verify import verify

PROGRAMS = sorted(glob.glob("examples/*.proto")) + sorted(
    glob.glob("proto_ref/language/library/*.proto"))


def _compiled():
    out = []
    for f in PROGRAMS:
        try:
            prog = loader.load(f)
            out += [compile_program(prog, optimise=o) for o in (True, False)]
        except ProtoError:
            pass
    return out


def test_every_compiled_script_verifies():
    scripts = _compiled()
    assert len(scripts) > 20
    for s in scripts:
        verify(s)
        verify(s, platform="swarmbot")


def script(*ins, consts=(1.0,), prims=(), **header):
    code = b"".join(encode(op, *o) for op, *o in ins)
    h = {"stack": 4, "env": 2, "state": 1, "exports": 1, **header}
    return isa.Script(code, list(consts), list(prims), [None] * len(code), h)


@pytest.mark.parametrize("s, where, what", [
    (script((Op.POP,), (Op.HALT,)), 0, "needs 1 value"),                      # underflow
    (script((Op.LIT, 0), (Op.STORE, 7), (Op.LOAD, 7), (Op.HALT,)), 2, "slot 7"),
    (script((Op.LOAD, 0), (Op.HALT,)), 0, "before any STORE"),
    (script((Op.LIT, 3), (Op.HALT,)), 0, "constant 3"),
    (script((Op.LIT, 0), (Op.NBR, 1), (Op.HALT,)), 2, "export slot 1"),
    (script((Op.LIT, 0), (Op.FEEDBACK, 5), (Op.HALT,)), 2, "state slot 5"),
    (script((Op.LIT, 0), (Op.PRIM, 0, 1), (Op.HALT,), prims=("nbr-range",)), 2,
     "'nbr-range' is measure"),                                                # kind
    (script((Op.LIT, 0), (Op.PRIM, 0, 1), (Op.HALT,), prims=("mux",)), 2, "takes 3"),
    (script((Op.LIT, 0), (Op.JUMP, 0), (Op.HALT,)), 2, "JUMP"),
    (script((Op.LIT, 0), (Op.RESTRICT, 1), (Op.LIT, 0), (Op.UNRESTRICT, 0), (Op.HALT,)),
     2, "jumps to byte 5"),                                                    # mid-body
    (script((Op.LIT, 0), (Op.RESTRICT, 4), (Op.LIT, 0), (Op.LIT, 0), (Op.PRIM, 0, 2),
            (Op.UNRESTRICT, 0), (Op.HALT,), prims=("+",)), 2, "jumps to byte 8"),
    (script((Op.LIT, 0), (Op.RESTRICT, 2), (Op.LIT, 0), (Op.UNRESTRICT, 255), (Op.HALT,)),
     6, "may be skipped"),
    (script((Op.LIT, 0), (Op.LIT, 0), (Op.RESTRICT, 0), (Op.POP,), (Op.LIT, 0), (Op.LIT, 0),
            (Op.UNRESTRICT, 0), (Op.HALT,)), 6, "of its body"),               # below floor
    (script((Op.UNRESTRICT, 0), (Op.HALT,)), 0, "without an open RESTRICT"),
    (script((Op.FUNC, 2, 1), (Op.RET,), (Op.HALT,)), 3, "exactly one"),
    (script((Op.FUNC, 1, 1), (Op.RET,), (Op.HALT,)), 4, "is a function"),
    (script((Op.FUNC, 0, 2), (Op.LIT, 0), (Op.STORE, 0), (Op.HALT,)), 5, "past its end"),
    (script((Op.FUNC, 0, 3), (Op.LIT, 0), (Op.RET,), (Op.STORE, 0), (Op.LIT, 0),
            (Op.HALT,)), 6, "not a function"),
    (script((Op.LIT, 0), (Op.HALT,), (Op.LIT, 0)), 3, "after the final HALT"),
    (script((Op.LIT, 0), (Op.LIT, 0), (Op.LIT, 0), (Op.PRIM, 0, 3), (Op.HALT,),
            prims=("mux",), stack=2), 4, "depth 3"),
])
def test_hostile_scripts_are_refused_at_their_offset(s, where, what):
    with pytest.raises(ProtoScriptError) as e:
        verify(s, "evil.script")
    assert e.value.message.startswith(f"evil.script: byte {where}:")
    assert what in e.value.message


def test_header_limits():
    with pytest.raises(ProtoScriptError, match="at most 65536"):
        verify(script((Op.LIT, 0), (Op.HALT,), env=4294967295))
    with pytest.raises(ProtoScriptError, match="mica2 gives the VM"):
        verify(script((Op.LIT, 0), (Op.HALT,), env=60000), platform="mica2")
    with pytest.raises(ProtoScriptError, match="lacks 'stack'"):
        s = script((Op.LIT, 0), (Op.HALT,))
        del s.header["stack"]
        verify(s)


def test_machine_refuses_an_unverified_script():
    with pytest.raises(ProtoScriptError):
        Machine(script((Op.POP,), (Op.HALT,)))


def _code_range(data: bytes):
    pos = len(isa.MAGIC) + 2
    (nh,) = struct.unpack(">H", data[pos:pos + 2])
    pos += 2
    for _ in range(nh):
        pos += 1 + data[pos] + 4
    (nc,) = struct.unpack(">I", data[pos:pos + 4])
    return pos + 4, pos + 4 + nc


def _mutate(data: bytes, rng) -> bytes:
    b = bytearray(data[:-4])
    c0, c1 = _code_range(data)
    for _ in range(int(rng.integers(1, 4))):
        where = rng.random()
        i = int(rng.integers(c0, c1) if where < 0.7 else rng.integers(12, c0)
                if where < 0.85 else rng.integers(12, len(b)))
        kind = int(rng.integers(0, 3))
        b[i] = (int(rng.integers(0, 256)) if kind == 0 else b[i] ^ (1 << int(rng.integers(0, 8)))
                if kind == 1 else (0, 255)[int(rng.integers(0, 2))])
    b = bytes(b)
    return b + struct.pack(">I", zlib.crc32(b))


def test_fuzzed_scripts_with_valid_checksums_are_cleanly_rejected_or_run():
    rng = np.random.default_rng(16)
    base = [isa.to_bytes(s) for s in _compiled()[:16]]
    medium = Medium.from_points(np.random.default_rng(0).uniform(0, 30, (5, 2)), 15.0,
                                period=1.0)
    outcomes = {"ran": 0, "refused": 0, "runtime": 0}
    for k in range(300):
        data = _mutate(base[k % len(base)], rng)
        try:
            s = isa.from_bytes(data)
        except ProtoScriptError:
            outcomes["refused"] += 1
            continue
        try:
            ideal.run(None, medium, rounds=2, script=s, rng=np.random.default_rng(0))
            outcomes["ran"] += 1
        except InternalError as e:                       # an exit-70 bug, not clean
            pytest.fail(f"mutant {k}: internal error {e}")
        except ProtoError:
            outcomes["runtime"] += 1                     # a located, clean fault
    assert outcomes["refused"] > 150 and outcomes["ran"] > 10


def test_kernel_refuses_a_header_its_platform_cannot_hold():
    from proto_ref.kernel import engine

    s = compile_program(loader.parse("(+ 1 2)"))
    s.header["env"] = 60000
    medium = Medium.from_points(np.zeros((1, 2)), 15.0, period=1.0)
    with pytest.raises(ProtoScriptError, match="mica2"):
        engine.run(None, medium, rounds=1, script=s, platform="mica2")
    engine.run(None, medium, rounds=1, script=s, platform="sim")
