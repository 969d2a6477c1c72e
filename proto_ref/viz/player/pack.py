"""Packing a run for the player: compact, self-describing arrays.

Values are quantised to uint16 over each array's finite range (three codes
keep +inf, -inf and nan apart, because an infinite distance is an answer,
not missing data); the player shows values, it does not recompute them, so
a step of range / 65532 is far below what a colour or a tooltip's four
digits can show. Positions are quantised over the manifold's bounds the
same way. 1,000 devices x 200 rounds of one scalar output is then 0.4 MB of
values before base64.

Rounds past ``max_rounds`` are sampled evenly (perturbation rounds and the
last round always kept), mesh points past ``max_mesh_points`` by a fixed
seeded subset, so the page size is bounded whatever the run; both limits
are the caller's to raise.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass, field

import numpy as np

Q_TOP, Q_NAN, Q_NINF, Q_PINF = 65532, 65533, 65534, 65535

MAX_ROUNDS = 200
MAX_MESH_POINTS = 3000


def quantise(values, lo=None, hi=None) -> dict:
    """A float array as uint16 codes over [lo, hi] with inf/nan kept."""
    a = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(a)
    if lo is None or hi is None:
        lo = float(a[finite].min()) if finite.any() else 0.0
        hi = float(a[finite].max()) if finite.any() else 1.0
    span = (hi - lo) or 1.0
    q = np.empty(a.shape, dtype="<u2")
    q[finite] = np.clip(np.rint((a[finite] - lo) / span * Q_TOP), 0, Q_TOP)
    q[np.isnan(a)] = Q_NAN
    q[np.isposinf(a)] = Q_PINF
    q[np.isneginf(a)] = Q_NINF
    return {"dtype": "u2", "shape": list(a.shape), "lo": lo, "hi": lo + span,
            "b64": base64.b64encode(q.tobytes()).decode("ascii")}


def dequantise(packed: dict) -> np.ndarray:
    """The inverse of ``quantise`` (what the page decodes), for tests and tools."""
    q = np.frombuffer(base64.b64decode(packed["b64"]), dtype="<u2").reshape(packed["shape"])
    step = (packed["hi"] - packed["lo"]) / Q_TOP
    out = packed["lo"] + q.astype(np.float64) * step
    out[q == Q_NAN] = np.nan
    out[q == Q_PINF] = np.inf
    out[q == Q_NINF] = -np.inf
    return out


def sample_rounds(n_rounds: int, keep=(), limit: int = MAX_ROUNDS) -> np.ndarray:
    """Indices of the rounds to show: all of them up to ``limit``, else an
    even sample that still holds every round in ``keep`` and the last."""
    if limit < 2:
        raise ValueError(f"the player needs at least 2 rounds to show, got a limit of {limit}")
    if n_rounds <= limit:
        return np.arange(n_rounds)
    must = {int(k) for k in keep if 0 <= k < n_rounds} | {0, n_rounds - 1}
    even = np.linspace(0, n_rounds - 1, max(limit - len(must), 2)).round().astype(int)
    return np.array(sorted(must | set(even.tolist())))


def sample_points(n: int, limit: int = MAX_MESH_POINTS, seed: int = 0) -> np.ndarray:
    """A fixed subset of at most ``limit`` point indices (sorted)."""
    if n <= limit:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, size=limit, replace=False))


@dataclass
class Layer:
    """One selectable thing to colour the points by.

    ``swarm``: (R, N) or (R, N, 2) values at the devices; ``mesh``: the same
    over the reference's mesh points (or None); ``ref_at``: the reference
    read at each device's position (or None). ``kind``: scalar, boolean
    or vector.
    """

    name: str
    label: str
    kind: str
    swarm: np.ndarray
    mesh: np.ndarray | None = None
    ref_at: np.ndarray | None = None


@dataclass
class Run:
    """What the player shows, already per round (R rounds)."""

    title: str
    platform: str
    range: float
    bounds: tuple
    rounds: np.ndarray                      # round numbers, (R,)
    t: np.ndarray                           # (R,)
    swarm_positions: np.ndarray             # (N, d) or (R, N, d)
    layers: list
    mesh_positions: np.ndarray | None = None   # (M, d) or (R, M, d)
    alive: np.ndarray | None = None         # (R, N) bool
    perturbations: list = field(default_factory=list)   # [(round, kind)]
    error: dict = field(default_factory=dict)           # name -> (label, (R,) values)


def _still(P: np.ndarray) -> np.ndarray:
    """(R, n, d) positions that never change as (n, d): a static swarm or
    mesh is stored once, not once per round."""
    if P.ndim == 3 and P.shape[0] > 0 and np.array_equal(
            np.broadcast_to(P[:1], P.shape), P, equal_nan=True):
        return P[0]
    return P


def _pos(P, lo, hi, d_show):
    P = _still(np.asarray(P, float)[..., :d_show])
    return quantise(P, float(np.min(lo[:d_show])), float(np.max(hi[:d_show])))


def pack(run: Run, *, max_rounds: int = MAX_ROUNDS,
         max_mesh_points: int = MAX_MESH_POINTS) -> dict:
    """The JSON document the player reads (see player.js)."""
    R = len(run.rounds)
    keep_rounds = [int(np.searchsorted(run.rounds, k)) for k, _ in run.perturbations]
    ks = sample_rounds(R, keep_rounds, max_rounds)
    lo = np.asarray(run.bounds[0], float)
    hi = np.asarray(run.bounds[1], float)
    dim = int(lo.size)
    d_show = min(dim, 2)   # a 3D run is drawn from above (x, y)

    def per_round(a):
        a = np.asarray(a)
        return a[ks] if a.ndim >= 2 and a.shape[0] == R else a

    mesh_idx = None
    if run.mesh_positions is not None:
        mesh_idx = sample_points(np.asarray(run.mesh_positions).shape[-2], max_mesh_points)
    layers = []
    for L in run.layers:
        entry = {"name": L.name, "label": L.label, "kind": L.kind,
                 "swarm": quantise(per_round(L.swarm)),
                 "mesh": None, "ref_at": None}
        if L.mesh is not None and mesh_idx is not None:
            entry["mesh"] = quantise(np.asarray(L.mesh)[ks][:, mesh_idx])
        if L.ref_at is not None:
            entry["ref_at"] = quantise(per_round(L.ref_at))
        layers.append(entry)
        if L.ref_at is not None and L.kind != "vector":
            layers.append({"name": f"|error| of {L.name}", "label": f"|error| of {L.label}",
                           "kind": "scalar", "derived": "abs-error", "derived_of": L.name,
                           "swarm": None, "mesh": None, "ref_at": None})
    mesh = None
    if mesh_idx is not None:
        mp = np.asarray(run.mesh_positions, float)
        mp = mp[ks][:, mesh_idx] if mp.ndim == 3 else mp[mesh_idx]
        mesh = {"n": int(len(mesh_idx)), "pos": _pos(mp, lo, hi, d_show)}
    sp = np.asarray(run.swarm_positions, float)
    alive = None if run.alive is None else quantise(np.asarray(run.alive, float)[ks], 0.0, 1.0)
    return {
        "meta": {"title": run.title, "platform": run.platform, "range": float(run.range),
                 "dim": d_show, "bounds": [lo[:d_show].tolist(), hi[:d_show].tolist()],
                 "last_round": int(run.rounds[-1]) if R else 0,
                 "sampled": bool(len(ks) < R), "rounds_total": R},
        "rounds": [int(k) for k in np.asarray(run.rounds)[ks]],
        "t": [float(x) for x in np.asarray(run.t)[ks]],
        "perturbations": [{"round": int(k), "kind": str(kind)} for k, kind in run.perturbations],
        "swarm": {"n": int(sp.shape[-2]), "pos": _pos(sp[ks] if sp.ndim == 3 else sp, lo, hi,
                                                       d_show),
                  "alive": alive},
        "mesh": mesh,
        "layers": layers,
        "error": {name: {"label": label, "values": [_num(v) for v in np.asarray(vals)[ks]]}
                  for name, (label, vals) in run.error.items()},
    }


def _num(v):
    v = float(v)
    return v if np.isfinite(v) else None
