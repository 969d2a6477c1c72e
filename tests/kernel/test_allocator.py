"""The allocator tuning (kernel/allocator.py) is applied once and can be refused."""

import subprocess
import sys


def _probe(env_value):
    import os

    env = dict(os.environ)
    if env_value is None:
        env.pop("PROTO_REF_MALLOC", None)
    else:
        env["PROTO_REF_MALLOC"] = env_value
    code = ("from proto_ref.kernel.allocator import keep_freed_memory as k;"
            "a = k(); b = k(); print(a, b)")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    return out.stdout.split()


def test_tuned_once_and_refused_by_the_environment():
    a, b = _probe(None)
    assert a == b   # the second call reports the first's outcome
    if sys.platform.startswith("linux"):
        import ctypes.util

        if ctypes.util.find_library("c") and "musl" not in (ctypes.util.find_library("c") or ""):
            assert a == "True"
    assert _probe("system") == ["False", "False"]
