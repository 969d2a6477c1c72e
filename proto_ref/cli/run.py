"""``proto-ref run``: run only the swarm on a scenario and draw it."""

from __future__ import annotations

import sys
from pathlib import Path

from .compare import (Progress, add_player_arguments, add_scenario_arguments, overrides,
                      print_warnings, run_folder, sibling_note)

HELP = "run a program on the discrete swarm only; write PNG snapshots, a GIF, a player"


def add_arguments(p) -> None:
    add_scenario_arguments(p)
    p.add_argument("--snapshots", type=_count(0, 1000), default=4, metavar="K",
                   help="number of PNG snapshots, evenly spread (default 4)")
    p.add_argument("--no-gif", action="store_true", help="write no animation")
    p.add_argument("--fps", type=_count(1, 100), default=8,
                   help="animation frames per second, 1 to 100 (default 8)")
    p.add_argument("--html", action="store_true",
                   help="also write a self-contained HTML page that plays the run")
    add_player_arguments(p)


def _count(least: int, most: int | None):
    """An argparse type: a whole number in [least, most] (no upper bound when
    ``most`` is None), else a usage error (exit 64)."""
    import argparse

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
        if most is None and v < least:
            raise argparse.ArgumentTypeError(f"expected at least {least}, got {v}")
        if most is not None and not least <= v <= most:
            raise argparse.ArgumentTypeError(f"expected {least} to {most}, got {v}")
        return v
    return parse


def run(args) -> int:
    from ..compare.report import _png_bytes
    from ..compare.runner import swarm_only
    from ..io import preflight, write_folder
    from ..io.text import printable
    from ..viz import animate as A

    out = run_folder(args)
    preflight(dirs=[out])                 # before the run, not after it
    print_warnings([n for n in (sibling_note(args),) if n])
    with Progress(total=3) as progress:
        trace, setup = swarm_only(args.program, args.scenario, progress=progress,
                                  path=tuple(args.path), sets=tuple(args.sets),
                                  **overrides(args))
        print_warnings(setup.warnings)
        progress.step("drawing")
        frames = A.frames_from_trace(trace)
        lo, hi = setup.manifold.bounds()
        bounds = (lo, hi)
        vmin, vmax = A._limits(frames)
        stem = Path(args.program).stem or "run"
        files = {}
        k = max(1, min(args.snapshots, len(frames)))
        picks = sorted({round(i * (len(frames) - 1) / max(k - 1, 1)) for i in range(k)})
        for i in picks:
            fig = A.snapshot(frames[i], vmin=vmin, vmax=vmax, bounds=bounds,
                             title=f"{stem}: round {i} (t = {frames[i]['t']:g} s)")
            files[f"{stem}-round{i:04d}.png"] = _png_bytes(fig)
        if not args.no_gif:
            files[f"{stem}.gif"] = lambda tmp: A.animate(frames, tmp, bounds=bounds,
                                                         fps=args.fps, title=stem)
        if args.html:
            files[f"{stem}.html"] = _player_page(trace, setup, args, stem)
        written = write_folder(out, files)      # the run's folder, swapped in whole
        progress.done("done")
    print(f"ran {setup.count} devices for {setup.rounds} rounds on {setup.scenario.platform}",
          file=sys.stderr)
    print("wrote:", file=sys.stderr)
    for p in written:
        print(f"  {printable(p)}", file=sys.stderr)
    return 0


def _player_page(trace, setup, args, stem: str) -> str:
    """The run player over the swarm alone (no reference panel)."""
    from ..compare.frames import swarm_frames
    from ..viz import player

    lo, hi = setup.manifold.bounds()
    fr = swarm_frames(trace, setup, max_rounds=args.player_rounds)
    run = player.from_frames(fr, title=f"proto-ref run: {stem}",
                             platform=str(setup.scenario.platform), range=float(setup.radius),
                             bounds=(list(map(float, lo)), list(map(float, hi))))
    return player.page(run, max_rounds=args.player_rounds, sampled_of=len(trace.rounds))
