"""Viral program distribution: a new script spreads through the swarm.

As MIT Proto's kernel did (seed paper Sect. 3.3.1): every message carries
the sender's script version and digest; a device that hears an older
version in its neighbourhood becomes a *helper* for a while and appends one
packet of its script to each message, cycling through the packets; a
device that hears a newer version collects that version's packets from
whoever sends them and, once it holds them all, installs the script —
with empty state, as a newly loaded program — and starts running it at its
next execution. Loading a program by hand on some devices (``Inject``) is
how a new version enters the swarm.

Vectorised over devices: the installed and target versions are arrays, the
packets held are a boolean matrix (device, packet) for the target version.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


class VKey(NamedTuple):
    """A state or export key of one program version (versions never share slots)."""

    version: int
    key: object


@dataclass(frozen=True)
class Version:
    """One program version: what runs it and how big its script is."""

    executor: object
    script_bytes: int


class Distribution:
    """Script versions held by ``n`` device slots and their spreading state.

    Args:
        n: device slots.
        versions: ``Version`` records, version number = index.
        payload_bytes: script bytes per packet (the platform's packet size
            less a header; inf: a whole script fits one packet).
        helper_time: how long a device keeps helping after hearing an older
            version (s).
    """

    def __init__(self, n: int, versions, payload_bytes: float = 24.0, helper_time: float = 3.0):
        self.versions = list(versions)
        payload = max(float(payload_bytes), 1.0)
        self.packets = np.array([1 if math.isinf(payload) else
                                 max(1, math.ceil(v.script_bytes / payload))
                                 for v in self.versions], dtype=np.int64)
        self.helper_time = float(helper_time)
        self.installed = np.full(n, -1, dtype=np.int64)
        self.target = np.full(n, -1, dtype=np.int64)
        self.have = np.zeros((n, int(self.packets.max(initial=1))), dtype=bool)
        self.cursor = np.zeros(n, dtype=np.int64)
        self.helping_until = np.full(n, -np.inf)
        self.packets_sent = 0

    def install(self, idx, version: int) -> None:
        """Load ``version`` on devices ``idx`` (by hand, or once fully received)."""
        idx = np.asarray(idx, dtype=np.int64)
        self.installed[idx] = version
        self.target[idx] = np.maximum(self.target[idx], version)
        self.have[idx] = False

    def outgoing(self, senders: np.ndarray, t: float) -> np.ndarray:
        """The script packet each sender appends to its message (-1: none)."""
        v = self.installed[senders]
        helping = (self.helping_until[senders] >= t) & (v >= 0)
        p = self.packets[np.maximum(v, 0)]
        pkt = np.where(helping, self.cursor[senders] % p, -1)
        self.cursor[senders] += helping
        self.packets_sent += int(helping.sum())
        return pkt

    def heard(self, receiver: np.ndarray, sender: np.ndarray, pkt: np.ndarray,
              t: float) -> np.ndarray:
        """Messages that arrived; returns the devices that completed a newer script."""
        vs, vr = self.installed[sender], self.installed[receiver]
        # a receiver ahead of its sender will help it; one behind aims higher
        ahead = vr > vs
        self.helping_until[receiver[ahead]] = t + self.helper_time
        behind = vs > vr
        if behind.any():
            r = receiver[behind]
            old = self.target[r].copy()
            np.maximum.at(self.target, r, vs[behind])
            raised = r[self.target[r] > old]
            self.have[raised] = False
            # the sender learns too: someone near it lacks its script
            self.helping_until[sender[behind]] = t + self.helper_time
        got = (pkt >= 0) & (vs == self.target[receiver]) & (vs > vr)
        self.have[receiver[got], pkt[got]] = True
        cand = np.unique(receiver[got])
        if cand.size == 0:
            return cand
        need = self.packets[self.target[cand]]
        cols = np.arange(self.have.shape[1])
        complete = np.all(self.have[cand] | (cols[None, :] >= need[:, None]), axis=1)
        done = cand[complete]
        for v in np.unique(self.target[done]):   # a handful of versions, not devices
            self.install(done[self.target[done] == v], int(v))
        return done


@dataclass(frozen=True)
class Inject:
    """A fault event: load program ``version`` on some devices at time ``t``."""

    t: float
    version: int = 1
    devices: tuple = (0,)

    def apply(self, kernel) -> None:
        idx = np.asarray(self.devices, dtype=np.int64)
        kernel.distribution.install(idx, self.version)
        kernel.fresh_program(idx)


class VersionView:
    """A batch seen by one version's executor: its own state and export keys."""

    def __init__(self, batch, version: int):
        self._b, self.v = batch, version
        for name in ("n", "rows", "t", "dt", "first", "hood", "kernel"):
            setattr(self, name, getattr(batch, name))

    def sensors(self, name, args=()):
        return self._b.sensors(name, args)

    def received(self, key):
        return self._b.received(VKey(self.v, key))

    def read_state(self, key):
        return self._b.read_state(VKey(self.v, key))

    def write_state(self, key, value, mask=None):
        self._b.write_state(VKey(self.v, key), value, mask)

    def state_keys(self):
        return [k.key for k in self._b.state_keys() if isinstance(k, VKey) and k.version == self.v]

    def drop_state(self, key):
        self._b.drop_state(VKey(self.v, key))

    def step_with(self, executor):
        """Run ``executor`` on this view; its exports come back under version keys."""
        out = executor.step(self)
        out.exports = {VKey(self.v, k): v for k, v in out.exports.items()}
        return out
