"""Per-platform resource figures the compiler sizes memory sections with.

The RAM, flash and neighbour-table capacity are the seed paper's
(Sect. 3.3.2, ../shared/design/PAPER-EXPERIMENTS.md) and are read from the
platform's TOML file (``[resources]``, ``[neighbours]``) when it exists, so
there is one source for them; the value sizes are the VM's data layout on
each processor class. ``kernel_bytes`` is the RAM the OS and discrete
kernel keep for themselves: the paper fits the VM into "approximately two
kilobytes" of a Mica2's 4 KB, which fixes half the RAM for 8-bit motes.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..language.errors import PlatformError

_8BIT = {"scalar_bytes": 4, "tag_bytes": 1, "tuple_header_bytes": 2, "id_bytes": 2,
         "timeout_bytes": 1, "timestamp_bytes": 2, "coordinate_bytes": 4}
_32BIT = {"scalar_bytes": 4, "tag_bytes": 1, "tuple_header_bytes": 4, "id_bytes": 4,
          "timeout_bytes": 2, "timestamp_bytes": 4, "coordinate_bytes": 4}
_HOST = {"scalar_bytes": 8, "tag_bytes": 1, "tuple_header_bytes": 8, "id_bytes": 4,
         "timeout_bytes": 4, "timestamp_bytes": 8, "coordinate_bytes": 8}

# name -> figures (TOML values override ram/flash/capacity when present)
_TABLE = {
    "ideal": {**_HOST, "ram_bytes": math.inf, "flash_bytes": math.inf, "kernel_bytes": 0,
              "capacity": math.inf, "position_dims": 3, "processor": "unbounded"},
    "sim": {**_HOST, "ram_bytes": math.inf, "flash_bytes": math.inf, "kernel_bytes": 0,
            "capacity": math.inf, "position_dims": 3,
            "processor": "general-purpose CPU (time-shared)"},
    "mica2": {**_8BIT, "ram_bytes": 4096, "flash_bytes": 131072, "kernel_bytes": 2048,
              "capacity": 16, "position_dims": 3, "processor": "8-bit 16 MHz"},
    "topobo": {**_8BIT, "ram_bytes": 2048, "flash_bytes": 32768, "kernel_bytes": 1024,
               "capacity": 4, "position_dims": 0, "processor": "8-bit 16 MHz"},
    "mit2010": {**_HOST, "ram_bytes": math.inf, "flash_bytes": math.inf, "kernel_bytes": 0,
                "capacity": math.inf, "position_dims": 3,
                "processor": "general-purpose CPU (time-shared)"},
    "swarmbot": {**_32BIT, "ram_bytes": 663552, "flash_bytes": 3145728,
                 "kernel_bytes": 65536, "capacity": 32, "position_dims": 3,
                 "processor": "32-bit 40 MHz ARM Thumb"},
    "icreate": {**_32BIT, "ram_bytes": 33554432, "flash_bytes": 8388608,
                "kernel_bytes": 1048576, "capacity": 64, "position_dims": 3,
                "processor": "32-bit 180 MHz MIPS"},
}


def names() -> list[str]:
    return sorted(_TABLE)


def _toml(name: str) -> dict:
    path = Path(__file__).with_name(f"{name}.toml")
    if not path.exists():
        return {}
    import tomllib

    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError):
        return {}


def resources(platform_name: str) -> dict:
    """The resource figures of a platform (a fresh dict).

    Keys: ``ram_bytes``, ``flash_bytes``, ``kernel_bytes`` (RAM not
    available to the VM), ``capacity`` (neighbour-table entries; ``inf``:
    unbounded), ``scalar_bytes``, ``tag_bytes``, ``tuple_header_bytes``,
    ``id_bytes``, ``timeout_bytes``, ``timestamp_bytes``,
    ``coordinate_bytes``, ``position_dims`` (coordinates kept per neighbour;
    0 for connectivity-only platforms), ``processor``, ``name``.
    """
    if platform_name not in _TABLE:
        raise PlatformError(f"unknown platform '{platform_name}'; known: "
                            f"{', '.join(names())}", key="platform")
    out = dict(_TABLE[platform_name])
    data = _toml(platform_name)
    res, nb = data.get("resources", {}), data.get("neighbours", {})
    for key, src in (("ram_bytes", res), ("flash_bytes", res), ("capacity", nb)):
        if key in src:
            out[key] = float(src[key]) if src[key] == math.inf else src[key]
    if "processor" in res:
        out["processor"] = res["processor"]
    out["name"] = platform_name
    return out
