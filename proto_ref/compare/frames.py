"""A comparison round by round: every device's value beside the reference's.

``frames(runs)`` turns the two traces of a ``compare`` (kept on the
report as ``report.runs``) into plain arrays per round — device positions,
liveness, each output's and each probe channel's value at every device,
the reference read at the device's position, and the reference over its
mesh points — for the player and for anyone re-plotting a run. Rows are
device ids; devices added by a perturbation get rows that are not alive
before they exist.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .outputs import _alive, _device_positions, _Reader, output_value

# the per-round error curve each kind of output is best read by (the same
# curves the error-over-time figure draws)
ERROR_CURVE = {"scalar": ("mean_relative_error", "mean relative error"),
               "boolean": ("disagreement", "fraction of devices that disagree"),
               "vector": ("mean_angle_error", "mean angle error (rad)"),
               "motion": ("wasserstein", "sliced Wasserstein distance")}


@dataclass
class Runs:
    """What a comparison ran, kept for round-by-round views."""

    setup: object
    plan: list
    swarm: object
    reference: object
    mesh: object
    initial_positions: np.ndarray


@dataclass
class FrameLayer:
    name: str
    label: str
    kind: str                       # scalar | boolean | vector
    swarm: np.ndarray               # (R, N) or (R, N, w)
    ref_at: np.ndarray | None       # (R, N) or (R, N, w)
    mesh: np.ndarray | None         # (R, M) or (R, M, w)


@dataclass
class Frames:
    rounds: np.ndarray              # the round numbers shown, (R,)
    t: np.ndarray                   # (R,)
    positions: np.ndarray           # (R, N, d)
    alive: np.ndarray               # (R, N)
    mesh_positions: np.ndarray      # (R, M, d)
    layers: list
    perturbations: list = field(default_factory=list)    # [(round, kind)]
    error: dict = field(default_factory=dict)            # name -> (label, (R,))


def pick_rounds(n_rounds: int, keep=(), limit: int | None = None) -> np.ndarray:
    """All rounds, or an even sample of ``limit`` holding ``keep`` and the last."""
    if limit is None or n_rounds <= limit:
        return np.arange(n_rounds)
    must = {int(k) for k in keep if 0 <= k < n_rounds} | {0, n_rounds - 1}
    even = np.linspace(0, n_rounds - 1, max(limit - len(must), 2)).round().astype(int)
    return np.array(sorted(must | set(even.tolist())))


def _as_columns(value, n: int) -> np.ndarray:
    """A runtime value over n rows as (n,) or (n, w) floats (tuples: the
    elements as columns, shorter ones padded with 0 as vector arithmetic
    pads)."""
    if isinstance(value, tuple):
        cols = [_as_columns(v, n) for v in value]
        cols = [c if c.ndim == 2 else c[:, None] for c in cols]
        return np.concatenate(cols, axis=1) if cols else np.zeros((n, 0))
    a = np.asarray(value, float)
    return np.broadcast_to(a, (n,)).copy() if a.ndim == 0 else a


def _put(out, r, value):
    n = value.shape[0]
    if out.ndim == 3 and value.ndim == 2:
        w = min(out.shape[2], value.shape[1])
        out[r, :n, :w] = value[:, :w]
    elif out.ndim == 2 and value.ndim == 1:
        out[r, :n] = value


def _probe_names(trace) -> list[str]:
    names = set()
    for rec in trace.rounds:
        names |= {a for a in rec.actuators if a.startswith("probe:")}
    return sorted(names, key=lambda a: (len(a), a))


def _out(rec, which):
    """``output_value`` for an actuator name, or (actuator, element) for one
    element of a tuple output compared element by element."""
    return output_value(rec, *which) if isinstance(which, tuple) else output_value(rec, which)


def _width(trace, rounds, actuator) -> int:
    w = 1
    for r in rounds:
        rec = trace.rounds[r]
        v = _as_columns(_out(rec, actuator), rec.positions.shape[0])
        if v.ndim == 2:
            w = max(w, v.shape[1])
    return w


def frames(runs: Runs, *, max_rounds: int | None = None, max_mesh_points: int = 3000,
           series: dict | None = None, seed: int = 0) -> Frames:
    """Every shown round of a comparison as arrays (see the module doc)."""
    sc, swarm, ref = runs.setup.scenario, runs.swarm, runs.reference
    R = min(len(swarm.rounds), len(ref.rounds))
    perts = [(int(p.round), p.kind) for p in sc.perturbations]
    ks = pick_rounds(R, [k for k, _ in perts], max_rounds)
    moving = sc.motion or any(q.kind == "drive" for q in sc.perturbations)
    reader = _Reader(ref, runs.mesh, sc.k_interpolate, sc.motion)
    N = max(np.asarray(swarm.rounds[r].positions).shape[0] for r in ks)
    d = np.asarray(runs.initial_positions).shape[1]
    M = int(runs.mesh.n)
    mesh_idx = np.arange(M) if M <= max_mesh_points else np.sort(
        np.random.default_rng(seed).choice(M, size=max_mesh_points, replace=False))
    pos = np.full((len(ks), N, d), np.nan)
    alive = np.zeros((len(ks), N), bool)
    mesh_pos = np.empty((len(ks), len(mesh_idx), d))
    for j, r in enumerate(ks):
        p = _device_positions(swarm, r, runs.initial_positions, moving)
        pos[j, :p.shape[0]] = p
        a = _alive(swarm.rounds[r])
        alive[j, :a.shape[0]] = a
        mesh_pos[j] = reader.mesh_positions(r)[mesh_idx]
    wanted = [(pl.name, pl.name, pl.kind, pl.actuator if pl.element is None
               else (pl.actuator, pl.element)) for pl in runs.plan]
    wanted += [(a, f"probe channel {a.split(':', 1)[1]}", None, a) for a in _probe_names(swarm)]
    layers = []
    for name, label, kind, actuator in wanted:
        layers.append(_layer(name, label, kind, actuator, swarm, ref, reader, ks, pos,
                             mesh_idx, N))
    errors = {}
    for pl in runs.plan:
        key, label = ERROR_CURVE[pl.kind]
        vals = ((series or {}).get("outputs", {}).get(pl.name, {}) or {}).get(key)
        if vals is not None:
            errors[pl.name] = (label, np.asarray(
                [np.nan if v is None else v for v in vals], float)[ks])
    return Frames(rounds=ks, t=np.array([float(swarm.rounds[r].t) for r in ks]),
                  positions=pos, alive=alive, mesh_positions=mesh_pos, layers=layers,
                  perturbations=perts, error=errors)


def _layer(name, label, kind, actuator, swarm, ref, reader, ks, pos, mesh_idx, N):
    w = max(_width(swarm, ks, actuator), _width(ref, ks, actuator))
    if kind is None:
        kind = "vector" if w >= 2 else "scalar"
    shape = (len(ks), N) if w == 1 else (len(ks), N, w)
    sw = np.full(shape, np.nan)
    at = np.full(shape, np.nan)
    me = np.full((len(ks), len(mesh_idx)) + (() if w == 1 else (w,)), np.nan)
    for j, r in enumerate(ks):
        rec = swarm.rounds[r]
        _put(sw, j, _as_columns(_out(rec, actuator), rec.positions.shape[0]))
        rv = _out(ref.rounds[r], actuator)
        mv = _as_columns(rv, ref.rounds[r].positions.shape[0])
        me[j] = _fit(mv[mesh_idx], w)
        p = pos[j]
        ok = np.all(np.isfinite(p), axis=1)
        if ok.any():
            got = _as_columns(reader.read(rv, r, p[ok]), int(ok.sum()))
            full = np.full((N,) + (() if w == 1 else (w,)), np.nan)
            full[ok] = _fit(got, w)
            at[j] = full
    return FrameLayer(name, label, kind, sw, at, me)


def _fit(a: np.ndarray, w: int) -> np.ndarray:
    """(n,) or (n, k) to the layer's width (pad with 0, as tuples pad)."""
    if w == 1:
        return a if a.ndim == 1 else a[:, 0]
    a = a if a.ndim == 2 else a[:, None]
    out = np.zeros((a.shape[0], w))
    out[:, :min(w, a.shape[1])] = a[:, :w]
    return out


def swarm_frames(trace, setup, *, max_rounds: int | None = None) -> Frames:
    """The frames of a swarm-only run (``proto-ref run``): no reference."""
    sc = setup.scenario
    R = len(trace.rounds)
    perts = [(int(p.round), p.kind) for p in sc.perturbations]
    ks = pick_rounds(R, [k for k, _ in perts], max_rounds)
    N = max(np.asarray(trace.rounds[r].positions).shape[0] for r in ks)
    d = np.asarray(trace.rounds[0].positions).shape[1]
    pos = np.full((len(ks), N, d), np.nan)
    alive = np.zeros((len(ks), N), bool)
    for j, r in enumerate(ks):
        p = np.asarray(trace.rounds[r].positions, float)
        pos[j, :p.shape[0]] = p
        a = _alive(trace.rounds[r])
        alive[j, :a.shape[0]] = a
    layers = []
    for name, label, actuator in [("value", "value", None)] + [
            (a, f"probe channel {a.split(':', 1)[1]}", a) for a in _probe_names(trace)] + [
            (a, a, a) for a in _actuator_names(trace)]:
        w = _width(trace, ks, actuator)
        shape = (len(ks), N) if w == 1 else (len(ks), N, w)
        sw = np.full(shape, np.nan)
        for j, r in enumerate(ks):
            rec = trace.rounds[r]
            _put(sw, j, _as_columns(output_value(rec, actuator), rec.positions.shape[0]))
        layers.append(FrameLayer(name, label, "vector" if w >= 2 else "scalar", sw, None, None))
    return Frames(rounds=ks, t=np.array([float(trace.rounds[r].t) for r in ks]),
                  positions=pos, alive=alive, mesh_positions=None, layers=layers,
                  perturbations=perts)


def _actuator_names(trace) -> list[str]:
    """Driven actuators other than probes (mov, leds, ...), in a fixed order."""
    names = set()
    for rec in trace.rounds:
        names |= {a for a in rec.actuators if not a.startswith("probe:")}
    return sorted(names)
