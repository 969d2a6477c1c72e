"""The discrete kernel: rounds, neighbour tables, radio, clocks, faults.

Entry points:

* ``engine.run(program, medium, *, rounds, environment, rng, platform="sim",
  faults=(), record="all") -> runtime.Trace`` — engine ``"vm"``;
* ``engine.build_kernel(...) -> Kernel`` — the same, ready to run by hand;
* ``kernel.Kernel(executor, positions, *, platform, ...)`` — the event loop
  for any executor with ``step(DeviceBatch) -> RoundOutput``;
* ``faults.Kill / Add / Displace / Poke / MoveSource`` — perturbations.
"""
