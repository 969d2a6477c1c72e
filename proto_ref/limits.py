"""Resource limits checked before any allocation, each with its knob.

A small input must not start unbounded work: a scenario with
``count = 100000000000``, ``rounds = 9e18`` or ``disasm /dev/zero`` is
refused at once, and the refusal names the environment variable that
raises the limit (``PROTO_REF_MAX_<NAME>``). The defaults are far above
anything the paper's experiments need and far below what exhausts a
workstation.
"""

from __future__ import annotations

import os

DEFAULTS = {
    "devices": 1_000_000,           # devices in one swarm (or mesh points)
    "rounds": 1_000_000,            # rounds of one run
    "device_rounds": 20_000_000,    # devices x rounds a run keeps (~50 bytes each per round)
    "program_bytes": 4 << 20,       # a .proto file
    "script_bytes": 16 << 20,       # a compiled script file
    "scenario_bytes": 4 << 20,      # a scenario or platform TOML file
    "positions_bytes": 256 << 20,   # a positions CSV file
}


# what each limit counts, for the refusal sentence
WHAT = {"devices": "the device count", "rounds": "the number of rounds",
        "device_rounds": "devices x rounds"}


def knob(name: str) -> str:
    """The environment variable that sets limit ``name``."""
    return f"PROTO_REF_MAX_{name.upper()}"


def limit(name: str) -> int:
    """Limit ``name``: the environment's value if it is a whole number, else the default."""
    env = os.environ.get(knob(name), "").strip().replace("_", "")
    if env.isdigit():
        return int(env)
    return DEFAULTS[name]


def exceeded(name: str, value, what: str | None = None) -> str | None:
    """None when ``value`` is within limit ``name``, else the refusal sentence."""
    what = what or WHAT.get(name, name.replace("_", " "))
    cap = limit(name)
    if value <= cap:
        return None
    shown = f"{value:.3g}" if isinstance(value, float) else str(value)
    return f"{what} {shown} is over the limit of {cap}"


def hint(name: str) -> str:
    return f"set {knob(name)} to raise the limit"
