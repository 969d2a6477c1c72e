"""Faults and perturbations, scheduled in time.

A run may carry a list of events, each applied at its time ``t`` before
anything else happening at that instant:

* ``Kill``      devices stop: no execution, no broadcast, forgotten by the
                neighbour tables (given by ids or by a region);
* ``Add``       new devices join at given positions with empty state (no
                feedback values, no neighbours, their own clock phase);
* ``Displace``  the devices of a region jump by a vector (e.g. the paper's
                Fig. 14: 30 robots displaced);
* ``Poke``      a sensor reads a given value on some devices from then on
                (the kernel's peek/poke debugging interface);
* ``MoveSource`` a sensor source moves: the sensor reads ``value`` inside
                the new region and 0 elsewhere (through the Environment);
* ``Drive``     devices are carried along a polyline at a given speed from
                ``t`` (e.g. the paper's Fig. 23: the leader driven through
                the swarm): their true position is the path's, whatever
                their own ``mov`` says, until the path ends (or ``t1``).

A region is anything with ``contains(points) -> bool array`` (a manifold)
or a callable of positions returning a boolean mask.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def region_mask(region, positions: np.ndarray) -> np.ndarray:
    if region is None:
        return np.ones(len(positions), dtype=bool)
    if hasattr(region, "contains"):
        return np.asarray(region.contains(positions), dtype=bool)
    return np.asarray(region(positions), dtype=bool)


def _select(devices, region, positions, alive) -> np.ndarray:
    mask = np.zeros(len(positions), dtype=bool)
    if devices is not None:
        mask[np.asarray(devices, dtype=np.int64)] = True
        if region is not None:
            mask &= region_mask(region, positions)
    else:
        mask = region_mask(region, positions)
    return np.flatnonzero(mask & alive)


@dataclass(frozen=True)
class Kill:
    t: float
    devices: tuple | None = None
    region: object = None

    def apply(self, kernel) -> None:
        kernel.kill(_select(self.devices, self.region, kernel.positions, kernel.alive))


@dataclass(frozen=True)
class Add:
    t: float
    positions: np.ndarray = field(default=None)

    @property
    def count(self) -> int:
        return len(np.atleast_2d(self.positions))

    def apply(self, kernel) -> None:
        kernel.add(np.atleast_2d(np.asarray(self.positions, dtype=float)))


@dataclass(frozen=True)
class Displace:
    t: float
    vector: tuple = ()
    region: object = None
    devices: tuple | None = None

    def apply(self, kernel) -> None:
        idx = _select(self.devices, self.region, kernel.positions, kernel.alive)
        kernel.displace(idx, np.asarray(self.vector, dtype=float))


@dataclass(frozen=True)
class Poke:
    t: float
    sensor: str = ""
    value: object = 1.0
    devices: tuple | None = None
    region: object = None
    index: int | None = None

    def apply(self, kernel) -> None:
        idx = _select(self.devices, self.region, kernel.positions, kernel.alive)
        kernel.poke(self.sensor, self.index, idx, self.value)


@dataclass(frozen=True)
class MoveSource:
    t: float
    sensor: str = ""
    region: object = None
    value: object = 1.0
    index: int | None = None

    def apply(self, kernel) -> None:
        env = kernel.environment
        env.set(self.sensor, 0.0, self.index)
        env.set_region(self.sensor, self.index, self.region, self.value)


def path_point(path: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points at arc lengths ``s`` along the polyline ``path`` (clamped to its ends)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.clip(np.asarray(s, dtype=float), 0.0, cum[-1])
    return np.stack([np.interp(s, cum, path[:, j]) for j in range(path.shape[1])], axis=-1)


@dataclass(frozen=True, eq=False)   # eq: the path is an array
class Drive:
    """Devices carried along ``path`` at ``speed`` from time ``t``.

    At ``t`` the devices jump to the path's first point (``relative``: each
    keeps its offset from it, so a group moves rigidly) and from then on
    their position at time ``τ`` is the point at arc length
    ``speed·(τ − t)``, held at the end of the path; from ``t1`` (default:
    when the path ends) they are released where they stand and their own
    ``mov`` moves them again. The drive is an outside force (a hand, a
    tether): it is not capped by the platform's speed.
    """

    t: float
    devices: tuple = ()
    path: np.ndarray = field(default=None)
    speed: float = 0.0
    t1: float | None = None
    relative: bool = False

    def __post_init__(self):
        path = np.atleast_2d(np.asarray(self.path, dtype=float))
        if path.shape[0] < 2:
            raise ValueError("a drive path needs at least two points")
        if not self.speed > 0:
            raise ValueError(f"a drive needs a positive speed, got {self.speed}")
        object.__setattr__(self, "path", path)

    @property
    def length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.path, axis=0), axis=1)))

    @property
    def end(self) -> float:
        """When the devices are released."""
        end = self.t + self.length / self.speed
        return end if self.t1 is None else min(end, float(self.t1))

    def position(self, tau) -> np.ndarray:
        """The path's point at time(s) ``tau`` (the first point before ``t``)."""
        tau = np.minimum(np.asarray(tau, dtype=float), self.end)
        return path_point(self.path, self.speed * np.maximum(tau - self.t, 0.0))

    def apply(self, kernel) -> None:
        idx = np.asarray(self.devices, dtype=np.int64)
        dim = kernel.dim
        offset = np.zeros((len(idx), dim))
        if self.relative:
            offset = kernel.positions[idx] - self._point(self.t, dim)
        _Driven(self, idx, offset).install(kernel)

    def _point(self, tau: float, dim: int) -> np.ndarray:
        p = np.zeros(dim)
        q = self.position(tau)
        p[: min(dim, q.shape[-1])] = q[:dim]
        return p


class _Driven:
    """A kernel position constraint. The kernel moves bodies only in
    ``advance`` (before anything looks at them: a broadcast, an execution, a
    fault) and places its constraints right after, so every neighbourhood,
    sensor reading and record sees the path, not the device's own motion."""

    def __init__(self, drive: Drive, idx: np.ndarray, offset: np.ndarray):
        self.drive, self.idx, self.offset = drive, idx, offset

    def install(self, kernel) -> None:
        kernel.constraints.append(self)
        self.place(kernel, kernel.t)

    def place(self, kernel, t: float) -> None:
        live = self.idx[kernel.alive[self.idx]]
        if not len(live):
            return
        new = self.drive._point(t, kernel.dim) + self.offset[kernel.alive[self.idx]]
        if not np.array_equal(kernel.positions[live], new):
            kernel.positions[live] = new
            kernel.pos_version += 1


class Schedule:
    """Events in time order; ``due(t)`` pops those at or before ``t``."""

    def __init__(self, events=()):
        self.events = sorted(events, key=lambda e: e.t)
        self.pos = 0

    @property
    def added(self) -> int:
        """Device slots the schedule will need for its ``Add`` events."""
        return sum(e.count for e in self.events if isinstance(e, Add))

    def next_time(self) -> float:
        return self.events[self.pos].t if self.pos < len(self.events) else np.inf

    def due(self, t: float):
        out = []
        while self.pos < len(self.events) and self.events[self.pos].t <= t:
            out.append(self.events[self.pos])
            self.pos += 1
        return out
