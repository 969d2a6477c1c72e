"""Measures of what the paper's figures show, over the arrays a run gives.

Each measure takes plain arrays (positions ``(n, d)``, velocities ``(n, d)``
or a runtime tuple of columns, tracks ``(rounds, n, d)``) and returns a
number, an array over devices, or a small dict, so the paper table, the
notebooks and the tests share one definition of each:

* flocks (Figs. 11, 15): ``polarisation`` (1: all aligned, ~1/sqrt(n):
  random) and ``cohesion`` (the fraction of robots in the largest group
  connected within the communication range);
* dispersal (Figs. 13, 14): ``nearest_spacing``, ``recovery_rounds`` and
  ``magnitude_summary`` of the force field;
* vector fields (Fig. 10): ``angle_errors`` against the reference's field;
* navigation (Figs. 18, 24): ``track`` of a trace, ``path_lengths``,
  ``first_arrival`` and ``path_efficiency`` (actual / shortest);
* search and rescue (Figs. 19, 20): ``visited``, ``returned`` and
  ``return_rounds``;
* repeated trials: ``success_rate`` (with a Wilson interval) and
  ``spread`` (mean, sd, range);
* theory: ``greedy_progress`` (Kleinrock and Silvester's expected progress
  per hop) and ``hop_counts``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, shortest_path
from scipy.spatial import cKDTree


def as_rows(value, dim: int | None = None) -> np.ndarray:
    """An ``(n, d)`` float array from a runtime tuple of columns or an array
    (``dim`` drops trailing columns: a 2D swarm's mov has a zero z)."""
    if isinstance(value, tuple):
        m = np.column_stack([np.asarray(c, float) for c in value])
    else:
        m = np.asarray(value, float)
        m = m[:, None] if m.ndim == 1 else m
    return m[:, :dim] if dim is not None else m


def _norms(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", v, v))


# ---------------------------------------------------------------- flocks

def polarisation(velocities, eps: float = 1e-9) -> float:
    """Length of the mean unit heading over robots that move (Vicsek's order
    parameter): 1 when all head the same way, about 1/sqrt(n) when random."""
    v = as_rows(velocities)
    n = _norms(v)
    moving = np.isfinite(n) & (n > eps)
    if not moving.any():
        return float("nan")
    return float(np.linalg.norm((v[moving] / n[moving, None]).mean(axis=0)))


def _pairs(positions, radius: float) -> np.ndarray:
    return cKDTree(positions).query_pairs(radius, output_type="ndarray")


def _graph(positions, radius: float):
    p = np.asarray(positions, float)
    e = _pairs(p, radius)
    n = p.shape[0]
    return coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr() \
        if len(e) else coo_matrix((n, n)).tocsr()


def cohesion(positions, radius: float) -> float:
    """Fraction of robots in the largest group connected within ``radius``
    (1: one flock; a flock that splits or strands robots falls below)."""
    p = np.asarray(positions, float)
    if p.shape[0] == 0:
        return float("nan")
    _, label = connected_components(_graph(p, radius), directed=False)
    return float(np.bincount(label).max() / p.shape[0])


# ---------------------------------------------------------------- spacing

def nearest_spacing(positions) -> float:
    """Mean distance from each robot to its nearest other robot."""
    p = np.asarray(positions, float)
    d, _ = cKDTree(p).query(p, k=2)
    return float(d[:, 1].mean())


def recovery_rounds(series, start: int, tolerance: float = 0.05,
                    baseline: float | None = None) -> int | None:
    """Rounds after ``start`` until ``series`` is back within ``tolerance``
    (a fraction) of ``baseline`` (default: its value just before ``start``)
    and stays there to the end; None if it never recovers."""
    s = np.asarray(series, float)
    base = float(s[start - 1]) if baseline is None else float(baseline)
    ok = np.abs(s - base) <= tolerance * abs(base)
    bad = np.flatnonzero(~ok[start:])
    if bad.size == 0:
        return 0
    last = int(bad[-1]) + 1
    return last if start + last < s.size else None


def magnitude_summary(vectors) -> dict:
    """Median, quartiles and mean of the vector lengths (finite rows)."""
    m = _norms(as_rows(vectors))
    m = m[np.isfinite(m)]
    q25, q50, q75 = np.percentile(m, [25, 50, 75]) if m.size else (np.nan,) * 3
    return {"median": float(q50), "q25": float(q25), "q75": float(q75),
            "mean": float(m.mean()) if m.size else float("nan"), "n": int(m.size)}


# ---------------------------------------------------------------- fields

def angle_errors(a, b, eps: float = 1e-9) -> np.ndarray:
    """Angle in degrees between the rows of two vector fields, over rows
    where both are non-zero and finite."""
    u, v = as_rows(a), as_rows(b)
    d = max(u.shape[1], v.shape[1])
    u = np.pad(u, ((0, 0), (0, d - u.shape[1])))
    v = np.pad(v, ((0, 0), (0, d - v.shape[1])))
    nu, nv = _norms(u), _norms(v)
    both = np.isfinite(nu) & np.isfinite(nv) & (nu > eps) & (nv > eps)
    cos = np.einsum("ij,ij->i", u[both], v[both]) / (nu[both] * nv[both])
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


# ---------------------------------------------------------------- tracks

def track(trace, initial=None) -> np.ndarray:
    """``(rounds + 1, n, d)`` true positions: the start, then after each
    round; a device is NaN while it is not alive (added later, removed)."""
    recs = trace.rounds
    n = max(r.positions.shape[0] for r in recs)
    d = recs[0].positions.shape[1]
    out = np.full((len(recs) + 1, n, d), np.nan)

    def put(k, pos, alive):
        pos = np.asarray(pos, float)
        # a record's liveness covers devices added later too; the start has only
        # those placed before round 1
        live = np.ones(pos.shape[0], bool) if alive is None else \
            np.asarray(alive, bool)[: pos.shape[0]]
        out[k, : pos.shape[0]][live] = pos[live]

    put(0, recs[0].positions if initial is None else initial, recs[0].alive)
    for k, r in enumerate(recs, start=1):
        put(k, r.positions, r.alive)
    return out


def path_lengths(tr: np.ndarray, stop=None) -> np.ndarray:
    """Distance travelled by each device along a track; ``stop`` (an array of
    round indices, -1 for never) ends each device's path there."""
    steps = np.sqrt(np.nansum(np.diff(tr, axis=0) ** 2, axis=2))
    if stop is not None:
        stop = np.asarray(stop)
        upto = np.where(stop < 0, tr.shape[0] - 1, stop)
        steps = np.where(np.arange(steps.shape[0])[:, None] < upto[None, :], steps, 0.0)
    return steps.sum(axis=0)


def first_arrival(tr: np.ndarray, inside) -> np.ndarray:
    """First round index at which each device is ``inside`` (a callable of
    (n, d) positions -> bool, such as a region's ``contains``); -1 never."""
    flat = tr.reshape(-1, tr.shape[2])
    ok = np.isfinite(flat).all(axis=1)
    hit = np.zeros(flat.shape[0], bool)
    hit[ok] = np.asarray(inside(flat[ok]), bool)
    hit = hit.reshape(tr.shape[:2])
    return np.where(hit.any(axis=0), hit.argmax(axis=0), -1)


def path_efficiency(tr: np.ndarray, region) -> np.ndarray:
    """Actual / shortest path for each device that reaches ``region``: the
    length travelled until its first arrival over the straight-line
    distance from its start to the region (NaN if it never arrives or
    starts inside)."""
    arrive = first_arrival(tr, region.contains)
    shortest = np.asarray(region.distance(tr[0]), float)
    actual = path_lengths(tr, arrive)
    ok = (arrive > 0) & (shortest > 0)
    return np.where(ok, actual / np.where(ok, shortest, 1.0), np.nan)


def visited(tr: np.ndarray, inside, after: int = 0) -> np.ndarray:
    """Whether each device was ``inside`` at some round index >= ``after``."""
    return first_arrival(tr[after:], inside) >= 0


def returned(tr: np.ndarray, visit, home, after: int = 0) -> np.ndarray:
    """Devices that were ``visit``-inside and later ``home``-inside, looking
    from round index ``after`` (a rescuer that reached the victims and came
    back to the base)."""
    sub = tr[after:]
    got = first_arrival(sub, visit)
    out = np.zeros(tr.shape[1], bool)
    for i in np.flatnonzero(got >= 0):      # few rescuers: a loop over them only
        out[i] = first_arrival(sub[got[i]:, i:i + 1], home)[0] >= 0
    return out


def return_rounds(tr: np.ndarray, visit, home) -> tuple[np.ndarray, np.ndarray]:
    """``(reached, back)``: each device's first round index ``visit``-inside,
    and its first round index ``home``-inside at or after that (-1: never);
    a rescuer's trip out to the victims and back to the base."""
    reached = first_arrival(tr, visit)
    back = np.full(tr.shape[1], -1)
    for i in np.flatnonzero(reached >= 0):   # few rescuers: a loop over them only
        b = first_arrival(tr[reached[i]:, i:i + 1], home)[0]
        back[i] = reached[i] + b if b >= 0 else -1
    return reached, back


# ---------------------------------------------------------------- trials

def success_rate(successes) -> dict:
    """Successes over trials with a 95 % Wilson score interval."""
    s = np.asarray(successes, bool)
    n, k = int(s.size), int(s.sum())
    if n == 0:
        return {"successes": 0, "trials": 0, "rate": float("nan"), "lo": float("nan"),
                "hi": float("nan")}
    z, p = 1.959964, k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return {"successes": k, "trials": n, "rate": p, "lo": max(0.0, centre - half),
            "hi": min(1.0, centre + half)}


def spread(values) -> dict:
    """Mean, sample standard deviation, min and max of the finite values."""
    x = np.asarray([v for v in values if v is not None], float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"mean": float("nan"), "sd": float("nan"), "min": float("nan"),
                "max": float("nan"), "n": 0}
    return {"mean": float(x.mean()), "sd": float(x.std(ddof=1)) if x.size > 1 else 0.0,
            "min": float(x.min()), "max": float(x.max()), "n": int(x.size)}


def format_spread(s: dict, digits: int = 3) -> str:
    """``mean ± sd (min–max, n)`` for a table cell."""
    if not s["n"]:
        return "n/a"
    f = f"{{:.{digits}g}}"
    return (f"{f.format(s['mean'])} ± {f.format(s['sd'])} "
            f"({f.format(s['min'])}–{f.format(s['max'])}, n={s['n']})")


# ---------------------------------------------------------------- theory

def greedy_progress(positions, radius: float, target, far: float | None = None) -> np.ndarray:
    """Progress toward ``target`` of each device's best neighbour, in units of
    ``radius`` (Kleinrock and Silvester's expected progress per hop of
    greedy forwarding): max over neighbours of the offset's projection on
    the direction to the target, for devices farther than ``far`` (default
    2 radii) from it."""
    p = np.asarray(positions, float)
    t = np.asarray(target, float)
    to = t - p
    dist = _norms(to)
    keep = dist > (2 * radius if far is None else far)
    u = to / np.where(dist > 0, dist, 1.0)[:, None]
    e = _pairs(p, radius)
    i = np.concatenate([e[:, 0], e[:, 1]])
    j = np.concatenate([e[:, 1], e[:, 0]])
    proj = np.einsum("ij,ij->i", p[j] - p[i], u[i])
    best = np.full(p.shape[0], -np.inf)
    np.maximum.at(best, i, proj)
    return best[keep] / radius


def hop_counts(positions, radius: float, sources) -> np.ndarray:
    """Hops from the nearest source over the unit-disk graph (inf where cut off)."""
    g = _graph(positions, radius)
    n = g.shape[0]
    src = np.flatnonzero(np.asarray(sources, bool))
    hops = np.full(n, np.inf)
    if src.size == 0:
        return hops
    # one super-source joined to every source: a single breadth-first pass
    e = np.vstack([np.column_stack(g.nonzero()),
                   np.column_stack([np.full(src.size, n), src])])
    full = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n + 1, n + 1)).tocsr()
    full = full + full.T
    dist = shortest_path(full, indices=n, unweighted=True, directed=False)
    hops[:] = dist[:n] - 1
    return hops
