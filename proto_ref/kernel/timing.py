"""Round timing: when a neighbour's value is read, dt and nbr-lag.

Which value of a neighbour's export a device reads, and what ``dt`` and
``nbr-lag`` say, is a choice of the kernel, not of the language: the
continuous semantics only asks that the lag tend to 0 with the period.
MIT Proto made three different choices over its history; a platform's
``[timing]`` section (or a scenario's ``exports`` key) picks one, so a
run can reproduce each (docs/semantics.md, "Relation to MIT Proto"):

* ``exports = "broadcast"`` (default): a device broadcasts the exports of
  its last execution at fire + period/2; a neighbour reads the last one
  it heard. ``nbr d`` of a ``rep`` variable exports the value *before*
  this round's update, so a gradient front moves one hop per two rounds
  on synchronous clocks. This is MIT Proto HEAD run with
  ``--no-double-delay-kludge``.
* ``exports = "live"``: the receiver reads the sender's export array
  itself, as left by the sender's latest execution, even one earlier at
  the same instant — the 2010 simulator the paper used, whose exports
  were never serialised. About 1.3 rounds per hop with random phases.
  Needs a blackboard (there is no message to lose).
* ``exports = "triple"``: the VM runs three times per round, the two extra
  runs with dt = 0 on the same neighbour values, so the export broadcast
  is the *updated* value and a front moves one hop per round — MIT Proto
  HEAD's default "double-delay kludge". State, rnd draws and actuators
  advance with every run; the round's record is the last run's.

``first_dt = "period"`` makes dt the device's period at its first
execution (2010: ``dt`` = desired period when time is 0) instead of 0;
``nbr_lag = "period"`` gives every edge the receiver's own dt as
``nbr-lag`` (2010: receiver's time now minus its time when the export
arrived) instead of the age of the value.

Everything here is array work over a batch; the kernel calls ``step``,
``exports_board``, ``first_dt`` and ``lag`` at its four hook points.
"""

from __future__ import annotations

import numpy as np


class RoundTiming:
    """The timing policy of one platform (its ``[timing]`` section)."""

    def __init__(self, spec):
        self.exports = spec.exports
        self.first_dt_mode = spec.first_dt
        self.nbr_lag_mode = spec.nbr_lag
        # MIT HEAD: "three iterations in the kludge to prevent stale exports"
        self.runs = 3 if spec.exports == "triple" else 1

    def board(self, kernel):
        """(store, stamp per device) a blackboard reader sees: what was last
        broadcast, or — live — each sender's latest exports and when it ran."""
        if self.exports == "live":
            return kernel.pending, kernel.clocks.last_fire
        return kernel.outbox, kernel.outbox_stamp

    def first_dt(self, dt: np.ndarray, first: np.ndarray, period: np.ndarray) -> np.ndarray:
        if self.first_dt_mode == "period" and first.any():
            return np.where(first, period, dt)
        return dt

    def lag(self, hood, dt: np.ndarray) -> None:
        """Set the hood's lags where the policy says so."""
        if self.nbr_lag_mode == "period":
            # a new array: the hood's lags may be a view shared with other blocks
            hood.lag = np.repeat(np.asarray(dt, float), np.diff(hood.indptr))

    def step(self, run, dt: np.ndarray, first: np.ndarray):
        """Execute a batch: ``run(dt, first) -> RoundOutput``, once or three
        times (the extra runs at dt = 0, no longer first); the last output
        is the round's."""
        out = run(dt, first)
        for _ in range(self.runs - 1):
            out = run(np.zeros_like(dt), np.zeros_like(first))
        return out
