"""Watching devices round by round: what each chosen device computed and heard.

Both engines call ``snapshot`` once per round for the watched devices, so
``proto-ref eval --watch`` prints the same thing whichever engine ran:
the device's value, its probe channels, its neighbours and, per export
(an ``nbr`` place of the program: an alignment path on the reference, an
export slot on the VM), the value it holds from each neighbour.
"""

from __future__ import annotations

import numpy as np

from .runtime import to_python


def _row(value, i: int):
    return to_python(value, i)


def received_from(exports: dict, neighbours, key_name=str) -> dict:
    """``{export: {neighbour: value}}`` for the neighbours whose export arrived.

    ``exports[key] = (values over devices, mask over devices)``, indexed by
    the same ids as ``neighbours``.
    """
    out = {}
    for key, (values, mask) in exports.items():
        mask = np.asarray(mask, bool)
        got = {int(j): _row(values, int(j)) for j in neighbours
               if int(j) < mask.shape[0] and mask[int(j)]}
        if got:
            out[key_name(key)] = got
    return out


def snapshot(i: int, *, value, actuators: dict, neighbours, received: dict) -> dict:
    """One watched device in one round, as plain Python."""
    probes = {}
    for name, (v, mask) in actuators.items():
        if name.startswith("probe") and bool(np.asarray(mask, bool)[i]):
            probes[name.split(":", 1)[1] if ":" in name else name] = _row(v, i)
    return {"value": _row(value, i), "probes": probes,
            "neighbours": sorted(int(j) for j in neighbours if int(j) != i),
            "received": received}


def probes_of(record, i: int) -> dict:
    """The probe channels device ``i`` wrote in a round record."""
    return snapshot(i, value=record.value, actuators=record.actuators, neighbours=(),
                    received={})["probes"]
