"""``proto-ref eval --engine vm --trace DEVICES``: the VM prints its
disassembly as it executes, for the chosen devices only, naming global
device ids (the kernel runs batches of firing devices, whose rows are not
device ids)."""

import io
import re

import numpy as np
import pytest

pytest.importorskip("proto_ref.kernel.engine")

from proto_ref.api import evaluate  # noqa: E402
from proto_ref.cli import main  # noqa: E402
from proto_ref.language.errors import ProtoError  # noqa: E402

# (mid) is the device id: the value at HALT names the device it was computed on
PROGRAM = "(+ 10 (min-hood (nbr (mid))))"
HEADER = re.compile(r"^-- t = (\S+): (.*)$")
TOPS = re.compile(r"\[(\d+)\] (.*?)(?=, \[\d+\] |$)")


def _parse(text):
    """[(t, {device: round})], [(opcode, {device: top})] from a trace."""
    headers, lines = [], []
    for ln in text.splitlines():
        m = HEADER.match(ln)
        if m:
            who = dict((int(d), int(k)) for d, k in
                       re.findall(r"device (\d+) round (\d+)", m.group(2)))
            headers.append((float(m.group(1)), who))
        elif re.match(r"^\d{4}  [A-Z]", ln):
            top = ln.split("top:", 1)[1] if "top:" in ln else ""
            lines.append((ln.split()[1], {int(d): v for d, v in TOPS.findall(top)}))
    return headers, lines


@pytest.mark.parametrize("platform", ["ideal", "sim"])
def test_cli_trace_shows_only_the_chosen_devices(platform, capsys):
    args = ["eval", PROGRAM, "-n", "8", "--rounds", "3", "--engine", "vm",
            "--platform", platform, "--seed", "2", "--radius", "200"]
    assert main(args) == 0
    plain = capsys.readouterr()
    assert plain.err == ""
    assert main(args + ["--trace", "0,3"]) == 0
    traced = capsys.readouterr()
    assert traced.out == plain.out          # the values are unchanged
    headers, lines = _parse(traced.err)
    # every traced device's every round is announced, and no other device
    seen = [(d, k) for _, who in headers for d, k in who.items()]
    assert sorted(seen) == sorted((d, k) for d in (0, 3) for k in range(3))
    # one disassembled execution per header, ending at HALT
    ops = [op for op, _ in lines]
    assert ops.count("HALT") == len(headers) > 0
    assert {"SENSE", "NBR", "HALT"} <= set(ops)
    tops = [d for _, t in lines for d in t]
    assert tops and set(tops) <= {0, 3}
    # the top of the stack at HALT is that device's own value, 10 + the least
    # id it has heard of (itself included); the last one is what eval prints
    finals = [t for op, t in lines if op == "HALT"]
    assert all(10.0 <= float(v) <= 10.0 + d for t in finals for d, v in t.items())
    printed = dict(ln.split(": ") for ln in plain.out.splitlines())
    for d in (0, 3):
        assert [t[d] for t in finals if d in t][-1] == printed[str(d)]


def test_sim_batches_name_global_ids_not_rows():
    """On ``sim`` devices fire one by one (batch row 0): the trace still says 3."""
    out = io.StringIO()
    evaluate("(+ 1 (mid))", devices=6, rounds=2, engine="vm", platform="sim",
             trace=[3], trace_out=out)
    headers, lines = _parse(out.getvalue())
    assert [list(who) for _, who in headers] == [[3], [3]]
    finals = [t for op, t in lines if op == "HALT"]
    assert finals == [{3: "4"}, {3: "4"}]


def test_trace_of_nothing_prints_nothing_and_values_agree():
    out = io.StringIO()
    a = evaluate(PROGRAM, devices=5, rounds=2, engine="vm", platform="sim", seed=4,
                 trace=[], trace_out=out)
    b = evaluate(PROGRAM, devices=5, rounds=2, engine="vm", platform="sim", seed=4)
    assert out.getvalue() == "" and a == b


@pytest.mark.parametrize("value", ["0,x", "-1", "", "1.5", "0,,3"])
def test_malformed_trace_is_a_usage_error(value, capsys):
    with pytest.raises(SystemExit) as exc:      # argparse's usage errors exit directly
        main(["eval", "(mid)", "-n", "4", "--engine", "vm", "--trace", value])
    assert exc.value.code == 64
    assert "--trace: expected comma-separated device ids" in capsys.readouterr().err


def test_missing_device_is_a_data_error(capsys):
    assert main(["eval", "(mid)", "-n", "4", "--engine", "vm", "--trace", "1,4"]) == 65
    err = capsys.readouterr().err
    assert "trace device 4 does not exist" in err and "0..3" in err
    assert "Traceback" not in err


def test_reference_engine_cannot_trace(capsys):
    assert main(["eval", "(mid)", "-n", "4", "--trace", "1"]) == 65
    assert "tracing needs --engine vm" in capsys.readouterr().err
    with pytest.raises(ProtoError, match="tracing needs --engine vm"):
        evaluate("(mid)", devices=2, trace=[0])


def test_kernel_checks_ids_itself():
    from proto_ref.kernel import engine
    from proto_ref.language.loader import parse
    from proto_ref.semantics.medium import Medium

    medium = Medium.from_points(np.array([[0.0, 0.0], [1.0, 0.0]]), 2.0)
    for bad, msg in [([2], "does not exist"), ([0.5], "integer device ids"),
                     ([True], "integer device ids")]:
        with pytest.raises(ProtoError, match=msg):
            engine.run(parse("(mid)"), medium, rounds=1, platform="ideal", trace=bad)
