"""Sensor readings kept between rounds while nothing they depend on changed.

A sensor is a field over space and time (``space.sensors.Environment``):
its reading on a batch depends on the devices' positions, their ids, the
measure weights, the environment's sources and the time. Most scenarios
read sources that do not depend on time — a region that contains the
source, a constant — on devices that do not move, so every round reads
the same values again (with a region test, a ``np.unique`` of the channel
and a signature inspection of the region's callable each time).

``SensorCache`` keeps a reading per (sensor, channel, batch rows) while
the positions (``Kernel.pos_version``), the weights array and the
environment's sources for that sensor are the same objects, and only
when every source is static: a constant value over everywhere, a
manifold, or a callable region of the positions alone. Readings that
draw random numbers (GPS fixes), read the body (speed, bearing) or
depend on time are never kept. Pokes are applied after the cache, as
before. A kept reading is handed out as a copy, so no reader can change
it.

Batches that do not recur (free-running clocks drift, so each instant
fires a new set of devices) would miss every round. A sensor is a field:
its reading at a device depends on that device alone (its position, id,
weight), never on the batch it is read with (space/sensors.py). So when
a sensor misses twice under the same positions and weights, it is read
once over every device slot and each later batch takes its rows from
that reading: the same values, one gather instead of a reading.
"""

from __future__ import annotations

import inspect

import numpy as np

# sensors whose default reading depends on positions, ids, weights or nothing
STATIC_DEFAULTS = ("coord", "mid", "hood-radius", "area", "density", "sense", "is-light",
                   "button")
WEIGHTED = ("area", "density")
MAX_KEPT = 256


def _static_region(region) -> bool:
    if region is None or hasattr(region, "contains"):
        return True
    if getattr(region, "by_index", False) or not callable(region):
        return False
    try:
        return len(inspect.signature(region).parameters) == 1
    except (TypeError, ValueError):
        return False


def _static_layers(layers) -> bool:
    return all(not callable(layer.value) and _static_region(layer.region) for layer in layers)


def _copy(v):
    if isinstance(v, tuple):
        return tuple(_copy(x) for x in v)
    return np.array(v, copy=True)


class SensorCache:
    """Static sensor readings of recurring batches (see the module docstring)."""

    def __init__(self, environment):
        from ..space.sensors import Environment

        self.environment = environment
        # a user's own environment class may read time in any way: never kept
        self.enabled = type(environment) is Environment
        self.kept: dict = {}
        self._static: dict = {}   # (name, index) -> (layers tuple, static?)
        # (name, index) -> (layers, version, reading over every device slot)
        self.swarm: dict = {}
        self._missed: dict = {}   # (name, index) -> (layers, version) of its last miss

    def read(self, name: str, args: tuple, rows: np.ndarray, version, compute,
             compute_all=None):
        """The reading ``compute()`` of sensor ``name`` on ``rows``, kept while
        ``version`` (positions, weights: compared by identity or equality) and
        the sensor's sources are the same. ``compute_all()``: the reading
        over every device slot, rows ``0 .. n-1`` (None: not offered)."""
        found = self._key(name, args, rows)
        if found is None:
            return compute()
        return self._read(found, rows, version, compute, compute_all)

    def read_kept(self, name: str, args: tuple, rows: np.ndarray, version, compute,
                  compute_all=None):
        """``read`` when the reading may be kept; None (nothing read) otherwise."""
        found = self._key(name, args, rows)
        if found is None:
            return None
        return self._read(found, rows, version, compute, compute_all)

    def _read(self, found, rows, version, compute, compute_all=None):
        key, layers = found
        sensor = key[:2]
        whole = self.swarm.get(sensor)
        if whole is not None and _same_objects(whole[0], layers) and _same(whole[1], version):
            return _take(whole[2], rows)
        hit = self.kept.get(key)
        if hit is not None:
            kept_rows, kept_layers, kept_version, value = hit
            if (_same_objects(kept_layers, layers) and _same(kept_version, version)
                    and (kept_rows is rows or np.array_equal(kept_rows, rows))):
                return _copy(value)
        missed = self._missed.get(sensor)
        if (compute_all is not None and missed is not None
                and _same_objects(missed[0], layers) and _same(missed[1], version)):
            # another batch missed under the same positions and weights: the
            # batches do not recur, so the whole swarm is read once
            value = compute_all()
            if _over(value, _length(value)):
                self.swarm[sensor] = (layers, version, value)
                return _take(value, rows)
        self._missed[sensor] = (layers, version)
        value = compute()
        if len(self.kept) >= MAX_KEPT:
            self.kept = {}
        self.kept[key] = (np.array(rows, copy=True), layers, version, _copy(value))
        return value

    def never_kept(self, name: str, args: tuple, rows: np.ndarray) -> bool:
        """Whether no reading of ``name`` with ``args`` on ``rows``, nor on any
        part of the rows with the matching part of ``args``, is one ``read``
        keeps: the sensor is not one of static defaults, or the one channel
        every row names has a source that is not static (of time, say).
        False where it depends on the part (several channels on the rows)."""
        if not self.enabled or name not in STATIC_DEFAULTS:
            return True
        canon, alias_index = self.environment._canonical(name, None)
        index = None
        if args:
            if canon != "sense" or len(args) != 1 or isinstance(args[0], tuple):
                return True   # (``_key`` of any part says None on these alone)
            a = np.asarray(args[0], dtype=float)
            if a.ndim != 1 or a.shape[0] != rows.shape[0] or not a.size:
                return False
            lo = float(a.min())
            if lo != float(a.max()) or lo not in (1.0, 2.0, 3.0):
                return False
            index = int(lo)
        elif canon == "sense":
            index = int(alias_index or 1)
        layers = tuple(self.environment.layers.get((canon, index), ()))
        hit = self._static.get((canon, index))
        if hit is None or not _same_objects(hit[0], layers):
            hit = self._static[(canon, index)] = (layers, _static_layers(layers))
        return not hit[1]

    def _key(self, name: str, args: tuple, rows: np.ndarray):
        """(cache key, the sensor's sources) of a reading, or None when it may
        not be kept."""
        if not self.enabled or name not in STATIC_DEFAULTS:
            return None
        env = self.environment
        canon, alias_index = env._canonical(name, None)
        index = None
        if args:
            if canon != "sense" or len(args) != 1 or isinstance(args[0], tuple):
                return None
            a = np.asarray(args[0], dtype=float)
            if a.ndim != 1 or a.shape[0] != rows.shape[0] or not a.size:
                return None
            lo = float(a.min())
            if lo != float(a.max()) or lo not in (1.0, 2.0, 3.0):
                return None   # several channels, or a bad one (its error comes from the read)
            index = int(lo)
        elif canon == "sense":
            index = int(alias_index or 1)
        layers = tuple(env.layers.get((canon, index), ()))
        hit = self._static.get((canon, index))
        if hit is None or not _same_objects(hit[0], layers):
            hit = self._static[(canon, index)] = (layers, _static_layers(layers))
        if not hit[1]:
            return None
        m = rows.shape[0]
        head = (int(rows[0]), int(rows[-1])) if m else (0, 0)
        return (name, index, m) + head, layers


def _length(value) -> int:
    """The rows of a reading (its first column's), -1 if it has no column."""
    while isinstance(value, tuple):
        if not value:
            return -1
        value = value[0]
    return value.shape[0] if isinstance(value, np.ndarray) and value.ndim == 1 else -1


def _over(value, n: int) -> bool:
    """Whether every column of a reading is a 1-D float array of ``n`` rows."""
    if isinstance(value, tuple):
        return all(_over(v, n) for v in value)
    return (n >= 0 and isinstance(value, np.ndarray) and value.ndim == 1
            and value.shape[0] == n and value.dtype == np.float64)


def _take(value, rows):
    """A whole-swarm reading's values at ``rows`` (new arrays)."""
    if isinstance(value, tuple):
        return tuple(_take(v, rows) for v in value)
    return np.take(value, rows)


def _same_objects(a: tuple, b: tuple) -> bool:
    return len(a) == len(b) and all(x is y for x, y in zip(a, b))


def _same(a: tuple, b: tuple) -> bool:
    """Tuples of the same objects (arrays by identity, the rest by equality)."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if x is y:
            continue
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray) or x != y:
            return False
    return True
