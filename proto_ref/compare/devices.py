"""The per-device series of a comparison as one tidy table.

One row per (round, device): the round, its time, the device id, the
device's position (``x``, ``y``[, ``z``]) where it computed the round, and
for each output the swarm's value and the reference's value read at that
position (``<output>`` and ``<output>_reference``; a tuple output gives one
column per element, ``<output>_0``, ``<output>_1``, ...). Dead devices have
no row. It is what ``-o`` writes as ``<name>-devices.csv`` (and Parquet
where pyarrow is installed) and what a player or pandas reads:
``pandas.DataFrame(report.devices())``.
"""

from __future__ import annotations

import io

import numpy as np

from .outputs import _alive, _device_positions, _Reader, output_value

AXES = ("x", "y", "z")


def device_table(plan, setup, swarm, initial, ref, mesh) -> dict:
    """Columns (name -> 1-D array, all the same length) of the table."""
    sc = setup.scenario
    R = min(len(swarm.rounds), len(ref.rounds))
    reader = _Reader(ref, mesh, sc.k_interpolate, sc.motion)
    moving = sc.motion or any(q.kind == "drive" for q in sc.perturbations)
    cols: dict[str, list] = {"round": [], "t": [], "device": []}
    for r in range(R):
        rec = swarm.rounds[r]
        pos = _device_positions(swarm, r, initial, moving)
        alive = _alive(rec)
        if alive.shape[0] != pos.shape[0]:
            alive = np.ones(pos.shape[0], bool)
        ids = np.flatnonzero(alive)
        pos = pos[alive]
        cols["round"].append(np.full(ids.size, r))
        cols["t"].append(np.full(ids.size, float(rec.t)))
        cols["device"].append(ids)
        for j in range(pos.shape[1]):
            cols.setdefault(AXES[j], []).append(pos[:, j])
        for p in plan:
            swarm_v = _columns(p.name, output_value(rec, p.actuator, p.element), alive)
            ref_v = _columns(f"{p.name}_reference", reader.at(r, pos, p.actuator, p.element), None)
            for name, v in (*swarm_v, *ref_v):
                cols.setdefault(name, []).append(v)
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in cols.items()}


def _columns(name: str, value, mask) -> list[tuple[str, np.ndarray]]:
    if isinstance(value, tuple):
        out = []
        for i, v in enumerate(value):
            out += _columns(f"{name}_{i}", v, mask)
        return out
    v = np.asarray(value, float)
    return [(name, v[mask] if mask is not None else v)]


def to_csv(table: dict) -> str:
    """The table as CSV text (a header row; inf and nan as written by numpy).

    Each column's distinct values (by their bits, so -0 stays -0) are
    formatted once: positions, rounds and ids repeat every round, and the
    text is what ``np.savetxt`` writes with the same formats, at about half
    its cost.
    """
    names = list(table)
    head = ",".join(names) + "\n"
    if not names or len(table[names[0]]) == 0:
        return head
    ints = {"round", "device"}
    cols = []
    for name in names:
        a = np.ascontiguousarray(table[name], dtype=float)
        fmt = "%d" if name in ints else "%.10g"
        bits, where = np.unique(a.view(np.uint64), return_inverse=True)
        text = np.array([fmt % x for x in bits.view(np.float64).tolist()], dtype=object)
        cols.append(text[where.reshape(-1)].tolist())
    return head + "\n".join(map(",".join, zip(*cols))) + "\n"


def have_parquet() -> bool:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def to_parquet(table: dict) -> bytes | None:
    """The table as Parquet bytes, or None without pyarrow (an optional extra)."""
    if not have_parquet():
        return None
    import pyarrow as pa
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    pq.write_table(pa.table({k: np.asarray(v) for k, v in table.items()}), buf)
    return buf.getvalue()
