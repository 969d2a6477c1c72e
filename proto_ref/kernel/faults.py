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
                the new region and 0 elsewhere (through the Environment).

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
