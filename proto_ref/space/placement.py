"""Placements: where a scenario puts its devices inside a manifold.

Every placement returns an (n, d) float64 array of points inside the
manifold; every random choice comes from the ``numpy.random.Generator`` the
caller passes, so a seed reproduces a placement bit for bit. Requests a
manifold cannot hold raise ``ScenarioError`` naming the parameter.
"""

from __future__ import annotations

import csv
import io
import math
import os

import numpy as np

from proto_ref.language.errors import ScenarioError, Span
from proto_ref.space.manifold import Box, Manifold, _check_count

#: MIT Proto's default communication range (m) in its default arena.
DEFAULT_RANGE = 15.0
DEFAULT_RADIUS = DEFAULT_RANGE

# Shrinking steps of the lattice spacing while searching for n lattice points.
_SHRINK = 0.985
_MAX_SEARCH = 2000


def default_arena() -> Box:
    """MIT Proto's default arena: 132 × 100 centred on the origin (range 15)."""
    return Box([-66.0, -50.0], [66.0, 50.0])


def uniform(manifold: Manifold, n: int, rng: np.random.Generator) -> np.ndarray:
    """n points independently uniform in the manifold."""
    n = _check_count(n, "n")
    _check_rng(rng)
    return manifold.sample(n, rng)


def _cubic_lattice(manifold: Manifold, h: float) -> np.ndarray:
    """Cell-centred lattice of spacing about h, stretched to fill the bounds."""
    lo, hi = manifold.bounds()
    width = hi - lo
    counts = np.maximum(1, np.floor(width / h + 1e-9)).astype(int)
    axes = [lo[k] + (np.arange(counts[k]) + 0.5) * width[k] / counts[k]
            for k in range(manifold.dim)]
    # Row-major with x fastest, so a truncated lattice drops whole top rows.
    mesh = np.meshgrid(*axes, indexing="xy" if manifold.dim >= 2 else "ij")
    pts = np.stack([m.ravel(order="C") for m in mesh], axis=1)
    if manifold.dim >= 2:
        order = np.lexsort(tuple(pts[:, k] for k in range(manifold.dim)))
        pts = pts[order]
    return pts


def _hex_lattice(manifold: Manifold, h: float) -> np.ndarray:
    """Triangular lattice (2D), face-centred cubic (3D), regular (1D), spacing h."""
    if manifold.dim == 1:
        return _cubic_lattice(manifold, h)
    lo, hi = manifold.bounds()
    if manifold.dim == 2:
        dy = h * math.sqrt(3.0) / 2.0
        rows = max(1, int(math.floor((hi[1] - lo[1]) / dy + 1e-9)))
        cols = max(1, int(math.floor((hi[0] - lo[0]) / h + 1e-9)))
        j, i = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
        x0 = lo[0] + (hi[0] - lo[0] - (cols - 0.5) * h) / 2.0
        y0 = lo[1] + (hi[1] - lo[1] - (rows - 1) * dy) / 2.0
        x = x0 + (i + 0.5 * (j % 2)) * h
        y = y0 + j * dy
        return np.stack([x.ravel(), y.ravel()], axis=1)
    a = h * math.sqrt(2.0)           # FCC cube edge for nearest spacing h
    counts = np.maximum(1, np.floor((hi - lo) / a + 1e-9)).astype(int)
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    grid = np.stack(np.meshgrid(*[np.arange(c) for c in counts], indexing="ij"),
                    axis=-1).reshape(-1, 3)
    pts = (grid[:, None, :] + base[None, :, :] + 0.25).reshape(-1, 3) * a
    offset = lo + (hi - lo - counts * a) / 2.0
    pts = pts + offset
    order = np.lexsort((pts[:, 0], pts[:, 1], pts[:, 2]))
    return pts[order]


def _lattice_points(manifold: Manifold, n: int, lattice) -> tuple[np.ndarray, float]:
    """The first n lattice points inside the manifold, for the coarsest spacing."""
    if n == 0:
        return np.empty((0, manifold.dim)), 0.0
    m = manifold.measure()
    if m <= 0:
        raise ScenarioError("cannot place points in a manifold of zero measure", key="manifold")
    h = (m / n) ** (1.0 / manifold.dim) * (1.0 + 1e-9)
    for _ in range(_MAX_SEARCH):
        pts = lattice(manifold, h)
        pts = pts[manifold.contains(pts)]
        if pts.shape[0] >= n:
            return pts[:n], h
        h *= _SHRINK
    raise ScenarioError(f"the manifold cannot hold a lattice of {n} points", key="n")


def grid(manifold: Manifold, n: int, rng=None) -> np.ndarray:
    """n points of a regular (cell-centred) lattice inside the manifold.

    The spacing is the coarsest for which at least n lattice points fall
    inside; extra points of the last rows are dropped.
    """
    n = _check_count(n, "n")
    return _lattice_points(manifold, n, _cubic_lattice)[0]


def hex_grid(manifold: Manifold, n: int, rng=None) -> np.ndarray:
    """n points of a triangular (2D) / FCC (3D) lattice inside the manifold."""
    n = _check_count(n, "n")
    return _lattice_points(manifold, n, _hex_lattice)[0]


def jittered_grid(manifold: Manifold, n: int, rng: np.random.Generator,
                  jitter: float = 0.5) -> np.ndarray:
    """A grid with each point displaced uniformly by up to ±jitter·spacing/2 per axis.

    A displacement that would leave the manifold is redrawn (a few times),
    then dropped (the point stays on its lattice site).
    """
    n = _check_count(n, "n")
    _check_rng(rng)
    jitter = float(jitter)
    if not (0.0 <= jitter <= 1.0):
        raise ScenarioError(f"jitter must be in [0, 1], got {jitter}", key="jitter")
    pts, h = _lattice_points(manifold, n, _cubic_lattice)
    out = pts.copy()
    todo = np.ones(n, dtype=bool)
    for _ in range(8):
        k = int(todo.sum())
        if k == 0:
            break
        cand = pts[todo] + (rng.random((k, manifold.dim)) - 0.5) * jitter * h
        ok = manifold.contains(cand)
        idx = np.flatnonzero(todo)
        out[idx[ok]] = cand[ok]
        todo[idx[ok]] = False
    return out


def fixed(points, manifold: Manifold | None = None, key: str = "positions") -> np.ndarray:
    """Given points, checked: an (n, d) array of finite numbers inside the manifold."""
    try:
        p = np.array(points, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError("positions must be an (n, d) array of numbers", key=key) from None
    if p.ndim == 1 and manifold is not None and manifold.dim == 1:
        p = p[:, None]
    if p.ndim != 2 or p.shape[1] not in (1, 2, 3):
        raise ScenarioError(f"positions must be an (n, d) array with d = 1, 2 or 3, "
                            f"got shape {p.shape}", key=key)
    if not np.all(np.isfinite(p)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(p), axis=1))[0])
        raise ScenarioError(f"position {bad} is not finite: {p[bad].tolist()}", key=key)
    if manifold is not None:
        if p.shape[1] != manifold.dim:
            raise ScenarioError(f"positions have {p.shape[1]} coordinates, the manifold "
                                f"is {manifold.dim}-dimensional", key=key)
        inside = manifold.contains(p)
        if not inside.all():
            bad = int(np.flatnonzero(~inside)[0])
            raise ScenarioError(f"position {bad} {p[bad].tolist()} lies outside the manifold",
                                key=key)
    return p


def from_file(path, manifold: Manifold | None = None) -> np.ndarray:
    """Points from a CSV file with columns x, y[, z]; a header line is optional.

    Errors name the file and line.
    """
    from ..io.read import NotRegular, TooLarge, read_bytes

    path = os.fspath(path)
    try:
        # bounded (PROTO_REF_MAX_POSITIONS_BYTES): /dev/zero or a huge file is
        # refused before it is read, not after it fills the memory
        text = read_bytes(path, "positions").decode("utf-8-sig")   # a BOM is no data
    except OSError as exc:
        raise ScenarioError(f"cannot read positions file '{path}': {exc.strerror}",
                            span=Span(file=path), key="path") from None
    except (NotRegular, TooLarge) as exc:
        raise ScenarioError(f"cannot read positions file '{path}': {exc}", span=Span(file=path),
                            key="path", hint=getattr(exc, "hint", None)) from None
    except UnicodeDecodeError:
        raise ScenarioError(f"positions file '{path}' is not UTF-8 text", span=Span(file=path),
                            key="path") from None
    rows = list(csv.reader(io.StringIO(text, newline="")))
    data, width = [], None
    for lineno, row in enumerate(rows, start=1):
        cells = [c.strip() for c in row]
        if not cells or all(c == "" for c in cells) or cells[0].startswith("#"):
            continue
        try:
            values = [float(c) for c in cells]
        except ValueError:
            if not data and width is None and _is_header(cells):
                width = len(cells)
                continue
            raise ScenarioError(f"expected numbers x,y[,z], got {','.join(cells)!r}",
                                span=Span(file=path, line=lineno, column=1),
                                key="path") from None
        if width is None:
            width = len(values)
        if len(values) != width or width not in (1, 2, 3):
            raise ScenarioError(f"expected {width if width in (1, 2, 3) else '1 to 3'} "
                                f"columns, got {len(values)}",
                                span=Span(file=path, line=lineno, column=1), key="path")
        if not all(math.isfinite(v) for v in values):
            raise ScenarioError("coordinates must be finite",
                                span=Span(file=path, line=lineno, column=1), key="path")
        data.append((lineno, values))
    if not data:
        raise ScenarioError(f"positions file '{path}' holds no points", span=Span(file=path),
                            key="path")
    pts = np.array([v for _, v in data], dtype=float)
    if manifold is not None:
        if pts.shape[1] != manifold.dim:
            raise ScenarioError(f"positions have {pts.shape[1]} columns, the manifold is "
                                f"{manifold.dim}-dimensional",
                                span=Span(file=path, line=data[0][0], column=1), key="path")
        inside = manifold.contains(pts)
        if not inside.all():
            bad = int(np.flatnonzero(~inside)[0])
            raise ScenarioError(f"point {pts[bad].tolist()} lies outside the manifold",
                                span=Span(file=path, line=data[bad][0], column=1),
                                key="path")
    return pts


def _is_header(cells) -> bool:
    return all(c.lower() in ("x", "y", "z", "") for c in cells) or all(
        not _numeric(c) for c in cells)


def _numeric(c: str) -> bool:
    try:
        float(c)
        return True
    except ValueError:
        return False


def _check_rng(rng):
    if not isinstance(rng, np.random.Generator):
        raise ScenarioError("placement needs a numpy.random.Generator (pass "
                            "numpy.random.default_rng(seed))", key="seed")


_PLACEMENTS = {
    "uniform": uniform, "random": uniform,
    "grid": grid,
    "jittered": jittered_grid, "jittered_grid": jittered_grid, "jittered-grid": jittered_grid,
    "hex": hex_grid, "hex_grid": hex_grid, "hex-grid": hex_grid,
}


def place(kind: str, manifold: Manifold, n: int | None, rng: np.random.Generator,
          **opts) -> np.ndarray:
    """Dispatch a placement by name.

    Kinds: ``uniform`` (alias ``random``), ``grid``, ``jittered`` (options
    ``jitter``), ``hex``, ``fixed`` (option ``points``), ``file`` (option
    ``path``). For ``fixed`` and ``file``, n (if given) must match.
    """
    if kind in ("fixed", "file"):
        if kind == "fixed":
            if "points" not in opts:
                raise ScenarioError("placement 'fixed' needs 'points'", key="placement.points")
            pts = fixed(opts["points"], manifold)
        else:
            if "path" not in opts:
                raise ScenarioError("placement 'file' needs 'path'", key="placement.path")
            pts = from_file(opts["path"], manifold)
        if n is not None and int(n) != pts.shape[0]:
            raise ScenarioError(f"n = {n} but the placement holds {pts.shape[0]} points",
                                key="n")
        return pts
    fn = _PLACEMENTS.get(kind)
    if fn is None:
        names = sorted(set(_PLACEMENTS) | {"fixed", "file"})
        raise ScenarioError(f"unknown placement {kind!r}; expected one of {', '.join(names)}",
                            key="placement.kind")
    allowed = {"jitter"} if fn is jittered_grid else set()
    unknown = set(opts) - allowed
    if unknown:
        raise ScenarioError(f"placement {kind!r} takes no option {sorted(unknown)[0]!r}",
                            key=f"placement.{sorted(unknown)[0]}")
    return fn(manifold, n, rng, **opts)
