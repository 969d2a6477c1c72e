"""The sensor environment: named sensor fields over space and time.

Both paths read sensors through an ``Environment``: the reference driver
for the points of a fine mesh, the discrete kernel for devices. A sensor
is a field over space and time, so its reading depends only on where and
when it is read (and, for ``mid``, on who reads it) — never on which path
asks. Defaults (MIT Proto's simulator, ideal geometry):

===============  ==========================================================
``coord``        the position, as a tuple of coordinate columns
``mid``          the point's index
``hood-radius``  the communication range of the medium
``area``         the point's measure weight
``density``      (half-range ball measure) / weight: 1 for an isolated point
``sense i``      user sensors 1–3 (``is-orange`` = 1, ``is-purple`` = 2): 0
``is-light``, ``speed``, ``bearing``, ``button``, ``radius`` (body radius),
``wall-bump``    0
===============  ==========================================================

A sensor nobody sets reads 0. Settable sources are constants, callables of
``(positions, t)``, or regions (``set_region``): a region is anything with
``contains(points) -> bool array`` (a manifold) or a callable of positions
(or of positions and time) returning a boolean mask. This module knows
numpy and ``space`` only: the kernel imports it.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..runtime import ChannelError, check_sense_channels

ALIASES = {"is-orange": ("sense", 1), "is-purple": ("sense", 2),
           "radio-range": ("hood-radius", None), "comm-range": ("hood-radius", None)}
INDEXED = ("sense",)
ZERO_DEFAULTS = ("is-light", "speed", "bearing", "button", "radius", "wall-bump")


def half_range_ball(radius: float, dim: int) -> float:
    """Measure of the ball of radius r/2 in R^dim (the density's numerator)."""
    h = radius / 2.0
    return {1: 2.0 * h, 2: math.pi * h * h, 3: 4.0 / 3.0 * math.pi * h ** 3}[dim]


@dataclass
class _Layer:
    """One source of a sensor: where it applies and what it reads there."""

    value: Any                       # float, tuple, or callable(positions, t)
    region: Callable | None = None   # positions, t -> bool mask (None: everywhere)


def _check_channels(which) -> None:
    """``check_sense_channels``: where every row names one channel 1, 2 or 3
    (a batch's ``sense 1``) the two reductions say so, without np.isin's
    Python (~20 us a reading, a swarm's batch reading at every instant)."""
    if type(which) is np.ndarray and which.ndim == 1 and which.size:
        lo = which.min()
        if lo == which.max() and lo in (1.0, 2.0, 3.0):
            return
    check_sense_channels(which)


def _call_space_time(fn, positions, t):
    try:
        n_params = len(inspect.signature(fn).parameters)
    except (TypeError, ValueError):
        n_params = 2
    return fn(positions, t) if n_params >= 2 else fn(positions)


def _region_mask(region, positions, t, index=None) -> np.ndarray:
    if hasattr(region, "contains"):
        return np.asarray(region.contains(positions), dtype=bool)
    if getattr(region, "by_index", False):   # a region carried by its points
        return np.asarray(region(positions, t, index), dtype=bool)
    return np.asarray(_call_space_time(region, positions, t), dtype=bool)


def _as_rows(value, n: int):
    """A constant, an array or a tuple of them as a runtime value over n rows."""
    if isinstance(value, (tuple, list)):
        return tuple(_as_rows(v, n) for v in value)
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.ndim == 2:   # an (n, d) array of vectors: a tuple of columns
        return tuple(np.array(a[:, j]) for j in range(a.shape[1]))
    return np.array(a, dtype=float)


def _one_number(v) -> bool:
    """Whether a source's value is one number (``_as_rows`` fills a column with it)."""
    return not isinstance(v, (tuple, list)) and np.ndim(v) == 0


def _column(value, n: int) -> bool:
    return (type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 1
            and value.shape[0] == n)


def _zeros_shaped(value):
    if isinstance(value, tuple):
        return tuple(_zeros_shaped(v) for v in value)
    return np.zeros_like(value)


def _overwrite(base, mask, value):
    """``value`` inside ``mask``, ``base`` elsewhere (base reshaped if needed)."""
    if isinstance(value, tuple):
        if not isinstance(base, tuple) or len(base) != len(value):
            base = _zeros_shaped(value)
        return tuple(_overwrite(b, mask, v) for b, v in zip(base, value))
    if isinstance(base, tuple):
        base = np.zeros_like(value)
    return np.where(mask, value, base)


@dataclass
class Environment:
    """Named sensor fields over space and time.

    ``layers[(name, index)]`` is a list of sources applied in order (later
    ones win where their regions overlap).
    """

    layers: dict = field(default_factory=dict)

    # ----------------------------------------------------------- setting
    def set(self, name: str, value, index: int | None = None) -> "Environment":
        """Make a sensor read ``value`` everywhere (replacing earlier sources).

        ``value`` is a number, a tuple, or a callable of ``(positions, t)``.
        """
        name, index = self._canonical(name, index)
        self.layers[(name, index)] = [_Layer(value)]
        return self

    def set_region(self, name: str, index: int | None, region, value=1.0) -> "Environment":
        """Make a sensor read ``value`` inside ``region`` (added on top).

        Example: ``env.set_region("sense", 1, Disk((0, 0), 5))``.
        """
        name, index = self._canonical(name, index)
        self.layers.setdefault((name, index), []).append(_Layer(value, region))
        return self

    @staticmethod
    def _canonical(name, index):
        if name in ALIASES:
            name, alias_index = ALIASES[name]
            index = alias_index if index is None else index
        if name in INDEXED and index is not None:
            index = int(index)
        return name, index

    def sourced(self, name: str) -> bool:
        """Whether any source is set for sensor ``name`` (any channel): else a
        reading is the default's, which never writes the arrays it is given."""
        canon, _index = self._canonical(name, None)
        return any(key[0] == canon and layers for key, layers in self.layers.items())

    # ----------------------------------------------------------- reading
    def values(self, name: str, args: tuple, positions, t: float, index, medium_info):
        """The reading of sensor ``name`` at every point of a batch.

        Args:
            name: canonical sensor name (``sense``, ``coord``, ...).
            args: the evaluated arguments (``sense i`` passes i over rows).
            positions: (n, d) true positions of the batch.
            t: the time of the reading.
            index: (n,) point/device indices of the batch (for ``mid``).
            medium_info: anything with ``radius``, ``weights`` and ``dim``.

        Returns:
            A runtime value over the batch's n rows.
        """
        positions = np.asarray(positions, dtype=float)
        n = positions.shape[0]
        name, alias_index = self._canonical(name, None)
        if name in INDEXED:
            which = args[0] if args else np.full(n, float(alias_index or 1))
            if isinstance(which, tuple):
                raise ChannelError("sense reads user sensor 1, 2 or 3, not a tuple")
            _check_channels(which)
            return self._indexed(name, np.asarray(which), positions, t, index, medium_info)
        return self._read(name, None, positions, t, index, medium_info)

    def _indexed(self, name, which, positions, t, index, info):
        n = positions.shape[0]
        # (one channel on every row, the common case: np.unique's one key
        # without its sort; the channels are checked, so no nan)
        keys = (which.ravel()[:1] if n and which.min() == which.max() else np.unique(which)
                if n else np.array([]))
        if keys.size == 1:
            return self._read(name, int(keys[0]), positions, t, index, info)
        out = np.zeros(n)
        for k in keys:  # a handful of channels, not a loop over points
            sel = which == k
            out = np.where(sel, self._read(name, int(k), positions, t, index, info), out)
        return out

    def _read(self, name, idx, positions, t, index, info):
        n = positions.shape[0]
        value = self._default(name, positions, index, info)
        for layer in self.layers.get((name, idx), ()):
            v = layer.value
            v = _call_space_time(v, positions, t) if callable(v) else v
            if layer.region is not None and _one_number(v) and _column(value, n):
                # (a number inside a region over a column: np.where of the
                # number itself, the bits of its np.full column's)
                number = float(np.asarray(v, dtype=float))
                value = np.where(_region_mask(layer.region, positions, t, index), number, value)
                continue
            v = _as_rows(v, n)
            if layer.region is None:
                value = v
            else:
                value = _overwrite(value, _region_mask(layer.region, positions, t, index), v)
        return value

    @staticmethod
    def _default(name, positions, index, info):
        n, dim = positions.shape
        if name == "coord":
            return tuple(np.array(positions[:, j]) for j in range(dim))
        if name == "mid":
            return np.asarray(index, dtype=float).copy()
        if name == "hood-radius":
            return np.full(n, float(info.radius))
        if name == "area":
            return np.asarray(info.weights, dtype=float).copy()
        if name == "density":
            return half_range_ball(float(info.radius), dim) / np.asarray(info.weights, float)
        return np.zeros(n)
