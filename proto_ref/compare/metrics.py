"""Approximation-error metrics, as SEMANTICS-MODEL.md defines them.

For an output ``o`` at round ``t`` and device ``i`` at position ``p_i(t)``:
``e_i(t) = o_i(t) - ref_o(p_i(t), t)``, where ``ref_o`` is the reference
field read at that position (``Interpolator``: inverse-distance weighting
over the k nearest mesh points). All functions here are pure numpy over
one round; the runner applies them round by round and to the refined
reference, whose difference from the reference is the reference's own
uncertainty.

Relative figures are normalised by the *range* of the reference over the
manifold (max - min of its finite values over the whole mesh): pointwise
ratios are meaningless near zeros. Binned figures (by a covariate such as
the true distance to the source) give the ratio to the true value.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

# ---------------------------------------------------------------------------
# Reading the reference at device positions


class Interpolator:
    """Reads fields on mesh points at arbitrary positions.

    Inverse-distance weighting over the ``k`` nearest mesh points (weights
    ``1/d^2``; a position on a mesh point takes its value). Infinite and
    undefined values are not averaged: where the nearest mesh point is not
    finite, its value is taken as is (a device there is, for the reference,
    in the region where the value is infinite); elsewhere only the finite
    values among the k nearest are weighted.
    """

    def __init__(self, mesh_positions: np.ndarray, k: int = 4):
        pts = np.asarray(mesh_positions, float)
        self.n = pts.shape[0]
        self.k = max(1, min(int(k), self.n))
        self.tree = cKDTree(pts)

    def weights_for(self, positions):
        dist, idx = self.tree.query(np.asarray(positions, float), k=self.k)
        if self.k == 1:
            dist, idx = dist[:, None], idx[:, None]
        exact = dist[:, 0] <= 1e-12
        w = 1.0 / np.maximum(dist, 1e-12) ** 2
        w[exact] = 0.0
        w[exact, 0] = 1.0           # on a mesh point: its value, exactly
        return idx, w

    def __call__(self, values, positions, weights=None):
        idx, w = weights if weights is not None else self.weights_for(positions)
        return _read(values, idx, w)


def _read(values, idx, w):
    if isinstance(values, tuple):
        return tuple(_read(v, idx, w) for v in values)
    v = np.asarray(values, float)
    if v.ndim == 0:
        return np.full(idx.shape[0], float(v))
    near = v[idx]                                   # (m, k)
    finite = np.isfinite(near)
    wf = np.where(finite, w, 0.0)
    total = wf.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        avg = (np.where(finite, near, 0.0) * wf).sum(axis=1) / total
    first = near[:, 0]
    return np.where(np.isfinite(first) & (total > 0), avg, first)


def as_matrix(value) -> np.ndarray:
    """A vector value (tuple of arrays) as an (n, d) matrix."""
    if isinstance(value, tuple):
        cols = [np.asarray(v, float) for v in value]
        return np.stack(cols, axis=1) if cols else np.zeros((0, 0))
    v = np.asarray(value, float)
    return v[:, None] if v.ndim == 1 else v


def value_range(values) -> float:
    """max - min of the finite values (the reference over the manifold)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan")
    return float(v.max() - v.min())


# ---------------------------------------------------------------------------
# Scalars

def scalar_errors(o, ref, ref_range: float) -> dict:
    """Pointwise error figures of one round.

    ``rms``, ``max_abs_error`` and ``mean_error`` are over the devices where
    both values are finite; relative figures divide |e| by ``ref_range``;
    ``infinite_agreement`` is the fraction of devices where the output and
    the reference agree on being finite or not (counted apart from the
    finite error).
    """
    o = np.asarray(o, float)
    ref = np.asarray(ref, float)
    fin = np.isfinite(o) & np.isfinite(ref)
    e = o[fin] - ref[fin]
    scale = ref_range if ref_range and np.isfinite(ref_range) and ref_range > 0 else np.nan
    out = {"n": int(o.size), "n_finite": int(fin.sum()),
           "infinite_agreement": _mean(np.isfinite(o) == np.isfinite(ref))}
    if e.size == 0:
        out.update(rms=np.nan, max_abs_error=np.nan, mean_error=np.nan,
                   mean_relative_error=np.nan, p95_relative_error=np.nan,
                   mean_relative_signed_error=np.nan)
        return out
    rel = np.abs(e) / scale
    out.update(
        rms=float(np.sqrt(np.mean(e * e))),
        max_abs_error=float(np.max(np.abs(e))),
        mean_error=float(np.mean(e)),
        mean_relative_error=float(np.mean(rel)),
        p95_relative_error=float(np.percentile(rel, 95)),
        mean_relative_signed_error=float(np.mean(e) / scale),
    )
    return out


def relative_difference(a, b, ref_range: float) -> float:
    """Mean |a - b| / range over the points where both are finite, plus the
    fraction that disagree on finiteness (so a reference that is infinite
    on one mesh and finite on the other is not silently ignored)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    fin = np.isfinite(a) & np.isfinite(b)
    if not fin.any() or not (ref_range and ref_range > 0):
        return float("nan")
    return float(np.mean(np.abs(a[fin] - b[fin])) / ref_range)


def settle_error(o, ref, ref_range: float) -> float:
    """The per-round error that rounds-to-settle watches: the mean over all
    devices of |e| / range (capped at 1), where a device that disagrees
    with the reference on being finite counts 1 and one that agrees on an
    infinite value counts 0 — so a swarm still at its initial infinity is
    not "settled" just because its few finite values are right."""
    o = np.asarray(o, float)
    ref = np.asarray(ref, float)
    if o.size == 0 or not (ref_range and ref_range > 0):
        return float("nan")
    fo, fr = np.isfinite(o), np.isfinite(ref)
    both = fo & fr
    err = np.where(fo != fr, 1.0, 0.0)
    with np.errstate(invalid="ignore"):
        err[both] = np.minimum(np.abs(o[both] - ref[both]) / ref_range, 1.0)
    return float(err.mean())


def _mean(x) -> float:
    x = np.asarray(x, float)
    return float(x.mean()) if x.size else float("nan")


# ---------------------------------------------------------------------------
# Binning by a covariate

# The most bins a covariate is cut into (a tiny bin_width over a wide span
# would otherwise allocate without bound).
MAX_BINS = 10_000


class TooManyBins(ValueError):
    """``bin_width`` cuts the covariate's span into more than MAX_BINS bins."""


def bin_edges(covariate, bins: int = 10, bin_width: float | None = None) -> np.ndarray:
    c = np.asarray(covariate, float)
    c = c[np.isfinite(c)]
    if c.size == 0:
        return np.array([0.0, 1.0])
    lo = min(0.0, float(c.min()))
    hi = float(c.max())
    if hi <= lo:
        hi = lo + (bin_width or 1.0)
    if bin_width:
        n = float(np.ceil((hi - lo) / bin_width - 1e-9)) or 1.0
        if not n <= MAX_BINS:
            raise TooManyBins(f"bin_width {bin_width:g} cuts the covariate's span "
                              f"[{lo:g}, {hi:g}] into {n:.3g} bins, over the limit of "
                              f"{MAX_BINS}")
        return lo + bin_width * np.arange(int(n) + 1)
    return np.linspace(lo, hi, int(bins) + 1)


def _bin_index(covariate, edges) -> np.ndarray:
    c = np.asarray(covariate, float)
    idx = np.searchsorted(edges, c, side="right") - 1
    idx[c == edges[-1]] = len(edges) - 2      # the top edge belongs to the last bin
    idx[~np.isfinite(c) | (c < edges[0]) | (c > edges[-1])] = -1
    return idx


def scalar_bins(covariate, o, ref, edges) -> list[dict]:
    """Per band of the covariate: count, mean error, RMS and the mean ratio
    of output to true value (where the true value is finite and non-zero)."""
    o = np.asarray(o, float)
    ref = np.asarray(ref, float)
    idx = _bin_index(covariate, edges)
    out = []
    for b in range(len(edges) - 1):
        m = idx == b
        fin = m & np.isfinite(o) & np.isfinite(ref)
        e = o[fin] - ref[fin]
        nz = fin & (np.abs(ref) > 1e-12)
        out.append({
            "lo": float(edges[b]), "hi": float(edges[b + 1]), "count": int(m.sum()),
            "mean_error": float(e.mean()) if e.size else None,
            "rms": float(np.sqrt(np.mean(e * e))) if e.size else None,
            "mean_ratio": float(np.mean(o[nz] / ref[nz])) if nz.any() else None,
            "mean_output": float(o[fin].mean()) if fin.any() else None,
            "mean_true": float(ref[fin].mean()) if fin.any() else None,
        })
    return out


# ---------------------------------------------------------------------------
# Booleans

def truthy(v) -> np.ndarray:
    """Proto truth: non-zero. (An interpolated reference is true above 1/2.)"""
    return np.asarray(v, float) != 0.0


def ref_truthy(v) -> np.ndarray:
    return np.asarray(v, float) > 0.5


def boolean_agreement(o, ref) -> float:
    return _mean(truthy(o) == ref_truthy(ref))


def boolean_bins(covariate, o, ref, edges) -> list[dict]:
    agree = truthy(o) == ref_truthy(ref)
    idx = _bin_index(covariate, edges)
    out = []
    for b in range(len(edges) - 1):
        m = idx == b
        out.append({"lo": float(edges[b]), "hi": float(edges[b + 1]), "count": int(m.sum()),
                    "agreement": float(agree[m].mean()) if m.any() else None,
                    "true_fraction": float(ref_truthy(ref)[m].mean()) if m.any() else None})
    return out


# ---------------------------------------------------------------------------
# Vectors

def vector_errors(o, ref, eps: float = 1e-9) -> dict:
    """Angle error (radians, over devices where both vectors are non-zero)
    and magnitude ratio (mean |o| over mean |ref|)."""
    a = as_matrix(o)
    b = as_matrix(ref)
    d = max(a.shape[1], b.shape[1])
    a = _pad_cols(a, d)
    b = _pad_cols(b, d)
    na = np.linalg.norm(a, axis=1)
    nb = np.linalg.norm(b, axis=1)
    both = (na > eps) & (nb > eps) & np.isfinite(na) & np.isfinite(nb)
    cos = np.einsum("ij,ij->i", a[both], b[both]) / (na[both] * nb[both])
    ang = np.arccos(np.clip(cos, -1.0, 1.0))
    fin = np.isfinite(na) & np.isfinite(nb)
    mean_ref = nb[fin].mean() if fin.any() else np.nan
    return {
        "mean_angle_error": float(ang.mean()) if ang.size else float("nan"),
        "magnitude_ratio": float(na[fin].mean() / mean_ref) if mean_ref and mean_ref > eps
        else float("nan"),
        "n_angle": int(both.sum()),
        "rms": float(np.sqrt(np.mean(np.sum((a[fin] - b[fin]) ** 2, axis=1))))
        if fin.any() else float("nan"),
    }


def _pad_cols(m: np.ndarray, d: int) -> np.ndarray:
    if m.shape[1] == d:
        return m
    out = np.zeros((m.shape[0], d))
    out[:, : m.shape[1]] = m
    return out


# ---------------------------------------------------------------------------
# Time: settling after each perturbation
#
# A run has settled when it stops changing, whatever it settles to: each
# run (the swarm, the reference) is measured against its OWN settled value,
# its value at the epoch's last round (the end of the run for the last
# epoch). How right that value is, is a separate figure (final_error).
# Measuring both runs the same way is what makes their counts comparable;
# measuring against the other run's value, or against a threshold taken
# from a previous epoch that had not converged, is not.

def settle_distance(o, settled, scale: float, *, boolean: bool = False,
                    reference: bool = False) -> float:
    """How far one round is from the settled value, per device on average.

    Scalars: mean over devices of |o - settled| / ``scale`` (capped at 1);
    a device that is finite in one and not in the other counts 1, one that
    is infinite in both counts 0. Booleans: the fraction of devices whose
    decision differs from the settled one (``reference``: the interpolated
    reference, true above 1/2). nan when there are no devices.
    """
    if boolean:
        truth = ref_truthy if reference else truthy
        a, b = truth(o), truth(settled)
        return float(np.mean(a != b)) if a.size else float("nan")
    if not (scale and np.isfinite(scale) and scale > 0):
        scale = 1.0     # a constant settled field: the change in its own units
    return settle_error(o, settled, scale)


def hold_rounds(epoch_rounds: int, diameter_hops: int) -> int:
    """Rounds an epoch must end still for, to count as converged: the
    diameter in hops (a change anywhere has had time to cross the manifold
    at one hop a round), at most half the epoch, at least one."""
    return max(1, min(int(diameter_hops), int(epoch_rounds) // 2))


def settle_epoch(distances, tolerance: float, hold: int) -> dict:
    """The settle count of one epoch from its per-round ``settle_distance``.

    ``stable_rounds``: how many rounds at the epoch's end stay within
    ``tolerance`` of the settled value; ``converged``: at least ``hold``
    of them; ``rounds``: rounds from the epoch's start until it stays
    within tolerance to the end — None when it never converged.
    """
    n = settle_round(distances, 0, len(distances), tolerance)
    stable = 0 if n is None else len(distances) - n
    converged = n is not None and stable >= hold
    return {"rounds": n if converged else None, "converged": bool(converged),
            "stable_rounds": int(stable)}


def settle_round(errors, start: int, stop: int, tolerance: float) -> int | None:
    """Rounds after ``start`` until ``errors`` stays at or below
    ``tolerance`` through round ``stop - 1``; None if it never does."""
    e = np.asarray(errors, float)[start:stop]
    if e.size == 0:
        return None
    bad = ~(e <= tolerance)           # nan counts as not settled
    if bad[-1]:
        return None
    last_bad = np.flatnonzero(bad)
    return int(last_bad[-1] + 1) if last_bad.size else 0


def epochs(rounds: int, perturbations) -> list[tuple[int, int]]:
    """The (start, stop) rounds between the start and each perturbation."""
    starts = sorted({0, *[int(p) for p in perturbations if 0 < int(p) < rounds]})
    return list(zip(starts, [*starts[1:], rounds]))


# ---------------------------------------------------------------------------
# Motion: distance between mass distributions

def sliced_wasserstein(a, b, rng: np.random.Generator, n_projections: int = 64,
                       wa=None, wb=None) -> float:
    """Sliced 1-Wasserstein distance between two weighted point clouds.

    The mean over random unit directions (drawn from ``rng``, so a seed
    fixes it) of the 1D Wasserstein distance between the projections.
    """
    a = np.atleast_2d(np.asarray(a, float))
    b = np.atleast_2d(np.asarray(b, float))
    if a.shape[0] == 0 or b.shape[0] == 0:
        return float("nan")
    d = max(a.shape[1], b.shape[1])
    a, b = _pad_cols(a, d), _pad_cols(b, d)
    dirs = rng.normal(size=(n_projections, d))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    pa, pb = a @ dirs.T, b @ dirs.T
    # scipy.stats costs about half a second to import: only motion outputs
    # need it, so a compare without one never pays for it
    from scipy.stats import wasserstein_distance

    return float(np.mean([wasserstein_distance(pa[:, j], pb[:, j], wa, wb)
                          for j in range(n_projections)]))
