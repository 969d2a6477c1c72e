"""The seed paper's experiments, one function per figure, run on the bundled
scenarios (``examples/paper/``).

Each ``figNN(small)`` returns ``Experiment(rows, data)``: ``rows`` for the
paper table (``figure``, ``quantity``, ``paper``, ``ours``, ``reference``,
``setting``, ``wall_s``, ``note``) and ``data``, the arrays its picture is
drawn from (``proto_ref.viz.paper``). ``small=True`` runs fewer robots,
rounds or trials so the tests and notebooks finish in seconds; the
``setting`` column says what ran. Every ``ours`` is measured
(``proto_ref.analysis.measures``); a ``note`` says, from a measurement,
why ours differs from the paper where it does.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import measures as M

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
SCENARIOS = EXAMPLES / "paper"


@dataclass
class Experiment:
    rows: list = field(default_factory=list)
    data: dict = field(default_factory=dict)


def _program(name: str) -> str:
    return str(EXAMPLES / f"{name}.proto")


def _scenario(name: str) -> str:
    return str(SCENARIOS / f"{name}.toml")


def compare_run(program: str, scenario: str, **over):
    from ..compare.runner import compare

    t0 = time.perf_counter()
    rep = compare(_program(program), _scenario(scenario), **over)
    return rep, time.perf_counter() - t0


def swarm_run(program: str, scenario: str, **over):
    from ..compare.runner import swarm_only

    t0 = time.perf_counter()
    trace, setup = swarm_only(_program(program), _scenario(scenario), **over)
    return trace, setup, time.perf_counter() - t0


def _setting(count, radius, neighbours, platform="sim", extra="") -> str:
    s = f"{count} devices, r={radius:.3g}, k≈{neighbours:.1f}, {platform}"
    return f"{s}, {extra}" if extra else s


def _rep_setting(rep, extra="") -> str:
    d = rep.data["scenario"]["devices"]
    return _setting(d["count"], d["range"], d["neighbours"], rep.data["scenario"]["platform"],
                    extra)


def _setup_setting(setup, extra="") -> str:
    return _setting(setup.count, setup.radius, setup.neighbours, setup.platform.name, extra)


def _row(figure, quantity, paper, ours, setting, wall, reference=None, note=None) -> dict:
    return {"figure": figure, "quantity": quantity, "paper": paper, "ours": ours,
            "reference": reference, "setting": setting, "wall_s": wall, "note": note}


def _mov(rec, dim) -> np.ndarray:
    return M.as_rows(rec.actuators["mov"][0], dim)


def _values(rec) -> np.ndarray:
    return np.asarray(rec.value, float)


# ---------------------------------------------------------------- Fig. 10

FIELDS = (("10a", "rand-vec", "fig10a-rand-vec", "random motion"),
          ("10b", "flock", "fig10b-flock", "flocking"),
          ("10c", "cluster-to", "fig10c-cluster-to", "clustering to a source"),
          ("10d", "contour-field", "fig10d-orbit", "orbiting a source"),
          ("10e", "search-and-rescue", "fig10e-search-and-rescue", "search and rescue"))


def fig10(small: bool = False) -> Experiment:
    """The five vector fields on 500 robots, against the continuum's field."""
    ex = Experiment()
    for tag, program, scenario, what in FIELDS:
        over = {"count": 80, "rounds": 2 if tag == "10a" else 12,
                "points_per_neighbourhood": 15} if small else {}
        rep, wall = compare_run(program, scenario, **over)
        arr, out = rep.arrays["value"], rep.outputs[0]
        ang = M.angle_errors(arr["output"], arr["truth"])
        ex.data[tag] = {"what": what, "positions": arr["positions"], "swarm": arr["output"],
                        "reference": arr["truth"], "angle_errors": ang}
        note = None
        if tag == "10a":
            note = (f"rnd draws independent vectors in the swarm and in the reference: "
                    f"an angle error near 90° is what two random fields give; the swarm's "
                    f"polarisation is {M.polarisation(arr['output']):.3f} (random: "
                    f"~{1 / math.sqrt(len(ang) or 1):.3f})")
        ex.rows.append(_row(f"Fig. {tag[:2]}", f"{tag} {what}: mean angle error vs reference (°)",
                            "field picture (no number)", float(np.mean(ang)) if ang.size else None,
                            _rep_setting(rep, f"{rep.data['scenario']['rounds']} rounds"), wall,
                            reference=math.degrees(out["reference_self_error"])
                            if tag != "10a" else None, note=note))
    return ex


# ---------------------------------------------------------------- Fig. 11

def fig11(small: bool = False) -> Experiment:
    """Polarisation and cohesion of a flock of 500 from a random start."""
    ex = Experiment()
    seeds = (11, 12) if small else (11, 12, 13)
    over = {"count": 80, "rounds": 20} if small else {}
    finals, cohesions, walls, setting = [], [], 0.0, ""
    for seed in seeds:
        trace, setup, wall = swarm_run("flock", "fig11-flock", seed=seed, **over)
        walls += wall
        pol = [M.polarisation(_mov(r, 2)) for r in trace.rounds]
        finals.append(pol[-1])
        cohesions.append(M.cohesion(trace.final.positions, setup.radius))
        if not ex.data:
            tr = M.track(trace)
            ex.data = {"polarisation": pol, "track": tr, "radius": setup.radius,
                       "velocities": [_mov(trace.rounds[k], 2) for k in
                                      (0, len(trace.rounds) // 2, len(trace.rounds) - 1)],
                       "snap_rounds": (0, len(trace.rounds) // 2, len(trace.rounds) - 1),
                       "start_polarisation": pol[1]}
        setting = _setup_setting(setup, f"{setup.rounds} rounds, seeds {seeds[0]}–{seeds[-1]}")
    p, c = M.spread(finals), M.spread(cohesions)
    ex.data["final_polarisation"] = finals
    ex.rows += [
        _row("Fig. 11", "polarisation after the run (1 = aligned)",
             "moves all in the same direction", p["mean"], setting, walls,
             note=f"over seeds: {M.format_spread(p)}; at round 1: "
                  f"{ex.data['start_polarisation']:.3f} (random start)"),
        _row("Fig. 11", "cohesion: fraction in the largest connected group",
             "even distribution (one flock)", c["mean"], setting, 0.0,
             note=f"over seeds: {M.format_spread(c)}"),
    ]
    return ex


# ---------------------------------------------------------------- Fig. 12

def fig12(small: bool = False) -> Experiment:
    """Rounds to re-settle after the source jumps (paper: 74 on ~19 hops)."""
    over = {"count": 250, "neighbours": 1000 * math.pi * 7.5 ** 2 / 100 ** 2} if small else {}
    rep, wall = compare_run("distance-to", "fig12-source-move", **over)
    moved = [s for s in rep.outputs[0]["settle_rounds"] if s["perturbation"]][0]
    arr = rep.arrays["value"]
    hops = moved["diameter_hops"]
    note = None
    if moved["rounds"] is not None and hops:
        note = (f"{moved['rounds'] / hops:.2f} rounds per hop across {hops} hops "
                f"(paper: 74 / 19 = {74 / 19:.2f}); small runs have fewer hops"
                if small else f"{moved['rounds'] / hops:.2f} rounds per hop across {hops} hops "
                f"(paper: 74 / 19 = {74 / 19:.2f})")
    return Experiment(
        rows=[_row("Fig. 12", "rounds to settle after the source moves", 74, moved["rounds"],
                   _rep_setting(rep, f"{hops} hops across"), wall,
                   reference=moved["reference_rounds"], note=note)],
        data={"positions": arr["positions"], "estimate": arr["output"], "truth": arr["truth"]})


# ---------------------------------------------------------------- Fig. 13

def fig13(small: bool = False) -> Experiment:
    """The disperse force magnitude at 100 and at 1,000 robots, one range."""
    ex = Experiment()
    mags, ks, wall_all = {}, {}, 0.0
    for n in (100, 1000):
        # small: 60 and 600 in the same box, still a tenfold density
        trace, setup, wall = swarm_run("disperse", f"fig13-disperse-{n}",
                                       **({"rounds": 3, "count": 6 * n // 10} if small else {}))
        wall_all += wall
        # round 2: every device has fired and heard its neighbours at least once
        mags[n] = np.linalg.norm(_mov(trace.rounds[2], 2), axis=1)
        ks[n] = setup.neighbours
        ex.data[n] = {"magnitudes": mags[n], "count": setup.count,
                      "positions": trace.rounds[2].positions,
                      "mov": _mov(trace.rounds[2], 2)}
    med = {n: float(np.median(mags[n])) for n in mags}
    setting = f"100 and 1000 devices, one range ({setup.radius:g}), k≈{ks[100]:.0f} and " \
              f"{ks[1000]:.0f}, round 2"
    ex.rows += [
        _row("Fig. 13", "median |force|, 100 robots", "changes little", med[100], setting,
             wall_all),
        _row("Fig. 13", "median |force|, 1000 robots", "changes little", med[1000], setting, 0.0),
        _row("Fig. 13", "median |force| ratio 1000 / 100 (a sum over neighbours: ×"
             f"{ks[1000] / ks[100]:.0f})", "≈ 1 (changes little)", med[1000] / med[100],
             setting, 0.0,
             note=f"sqrt(k_100 / k_1000) = {math.sqrt(ks[100] / ks[1000]):.3f}: on a random "
                  "start the springs point every way and their normalised integral (a mean) "
                  "shrinks as 1/sqrt(k); far from the ×10 a sum gives"),
    ]
    return ex


# ---------------------------------------------------------------- Fig. 14

def fig14(small: bool = False) -> Experiment:
    """Mean spacing before and after 30 of 500 robots are displaced."""
    over = {"count": 120, "rounds": 80} if small else {}
    trace, setup, wall = swarm_run("disperse", "fig14-disperse-displace", **over)
    tr = M.track(trace)
    spacing = [M.nearest_spacing(p) for p in tr]
    at = 60                                   # the file's displacement round
    # the jump lands between the records around round 60 (devices fire at
    # random phases): look two records either side; a robot's own motion
    # there is well under a metre, the jump is 12 m
    before, after = at - 2, at + 2
    jumped = np.linalg.norm(tr[after] - tr[before], axis=1) > 6.0
    rec = M.recovery_rounds(spacing, after, tolerance=0.05, baseline=spacing[before])
    setting = _setup_setting(setup, f"{int(jumped.sum())} displaced 12 m at round {at}, "
                                    f"{setup.rounds} rounds")
    drift = (spacing[before] - spacing[before - 20]) / spacing[before]
    note = (f"spacing before {spacing[before]:.3g}, just after {spacing[after]:.3g}, "
            f"final {spacing[-1]:.3g}; still changing {100 * drift:+.1f} % over the 20 rounds "
            f"before the displacement")
    if rec is None:
        note += (f"; it settles {100 * (spacing[-1] / spacing[before] - 1):+.1f} % from before "
                 "instead of returning (a new equilibrium, not the old one)")
    rows = [_row("Fig. 14", "robots displaced by the perturbation", 30, int(jumped.sum()),
                 setting, wall),
            _row("Fig. 14", "rounds to recover mean spacing within 5 % of before",
                 "rapidly recovered", rec, setting, 0.0, note=note)]
    return Experiment(rows, {"spacing": spacing, "track": tr, "displaced": jumped, "at": at,
                             "radius": setup.radius})


# ---------------------------------------------------------------- Fig. 15

def fig15(small: bool = False) -> Experiment:
    """Flock and disperse, unchanged, in three dimensions."""
    ex = Experiment()
    over = {"count": 80, "rounds": 10} if small else {}
    trace, setup, wall = swarm_run("flock", "fig15-flock-3d", **over)
    v = _mov(trace.final, 3)
    pol = M.polarisation(v)
    coh = M.cohesion(trace.final.positions, setup.radius)
    ex.data["flock"] = {"positions": trace.final.positions, "mov": v}
    ex.rows += [
        _row("Fig. 15", "3D flock: polarisation after the run", "flocks in 3D as in 2D", pol,
             _setup_setting(setup, f"60 m cube, {setup.rounds} rounds"), wall,
             note=f"cohesion {coh:.3f}; heading z-component spread "
                  f"{float(np.std(v[:, 2] / np.maximum(np.linalg.norm(v, axis=1), 1e-12))):.2f}"
                  " (a 2D-only program would give 0)"),
    ]
    trace, setup, wall = swarm_run("disperse", "fig15-disperse-3d", **over)
    first, last = M.nearest_spacing(trace.rounds[0].positions), M.nearest_spacing(
        trace.final.positions)
    ex.data["disperse"] = {"positions": trace.final.positions, "mov": _mov(trace.final, 3)}
    ex.rows.append(_row("Fig. 15", "3D disperse: mean nearest spacing, final / start",
                        "disperses in 3D as in 2D (> 1)", last / first,
                        _setup_setting(setup, f"60 m cube, {setup.rounds} rounds"), wall,
                        note=f"spacing {first:.3g} → {last:.3g} m; range {setup.radius:.3g} m"))
    return ex


# ---------------------------------------------------------------- Fig. 16

def fig16(small: bool = False) -> Experiment:
    """Dilate agreement with the 0.5 m disk at 100 and 1,000 robots."""
    ex = Experiment()
    for scenario, over in (("fig16-dilate-100", {}),
                           ("fig16-dilate-1000", {"count": 300} if small else {})):
        rep, wall = compare_run("dilate", scenario, **over)
        out = rep.outputs[0]
        n = rep.data["scenario"]["devices"]["count"]
        arr = rep.arrays[out["name"]]
        ex.data[n] = {"positions": arr["positions"],
                      "green": np.asarray(arr["output"], float), "bins": out["bins"]}
        ex.rows.append(_row("Fig. 16", f"in/out agreement with the reference, {n} robots",
                            "agrees at both densities", out["agreement"], _rep_setting(rep),
                            wall, reference=1.0 - out["reference_self_error"]))
    return ex


# ---------------------------------------------------------------- Fig. 17

GAPS = (156.79, 65.78)


def fig17(small: bool = False) -> Experiment:
    """The distance between two regions before and after one moves closer."""
    over = {"count": 150, "rounds": 110} if small else {}
    trace, setup, wall = swarm_run("distance", "fig17-distance", **over)
    at = 80
    series = [float(np.median(_values(r)[np.isfinite(_values(r))])) if np.isfinite(
        _values(r)).any() else float("nan") for r in trace.rounds]
    values = np.array([_values(r) for r in trace.rounds])
    final = values[-1]
    tol = 0.05 * GAPS[1]
    off = np.any(~np.isfinite(values) | (np.abs(values - final) > tol), axis=1)
    bad = np.flatnonzero(off[at:])
    settle = int(bad[-1]) + 1 if bad.size else 0
    setting = _setup_setting(setup, f"region moves at round {at}, tolerance 5 % of the gap")
    rows = [
        _row("Fig. 17", "distance between the regions, before the move (m)", GAPS[0],
             series[at - 1], setting, wall, reference=GAPS[0],
             note="reference: the continuum's value, the straight-line gap"),
        _row("Fig. 17", "distance between the regions, after (m)", GAPS[1], series[-1],
             setting, 0.0, reference=GAPS[1]),
        _row("Fig. 17", "rounds until every robot holds the new value", 24, settle, setting,
             0.0, note=_fig17_note(setup, settle)),
    ]
    return Experiment(rows, {"series": series, "at": at, "gaps": GAPS})


def _fig17_note(setup, settle) -> str:
    """Why the settle time exceeds the paper's 24 rounds: here the whole
    second region jumps, so the broadcast's gradient toward it must rise
    over the jump at the CRF rate r/12 per round."""
    spec = setup.scenario.sensors["sense2"]
    jump = float(np.linalg.norm(np.subtract(spec.center_at(10 ** 6), spec.center_at(0))))
    rise = 12 * jump / setup.radius
    return (f"the whole region jumps {jump:.0f} m, so the broadcast's distance-to toward it "
            f"must rise by up to {jump:.0f} m at the CRF rate r/12 a round: at most "
            f"12·{jump:.0f}/{setup.radius:.3g} = {rise:.0f} rounds (measured {settle}); in the "
            "paper one device moves and the rest of the region stays, so estimates only "
            "fall, at a hop a round")


# ---------------------------------------------------------------- Fig. 18

def _start(setup) -> np.ndarray:
    """The devices' positions before the first round: the scenario's own
    placement drawn again from its seed (a track's first record is after
    round 1, by when a mover may have left its start region)."""
    from ..compare.runner import _place, resolve

    return _place(resolve(setup.scenario))


def _movers(setup, start):
    spec = setup.scenario.sensors["sense1"]
    return np.asarray(spec.region.contains(start), bool)


def _nan_rounds(trace, who) -> np.ndarray:
    """Per round, how many of the devices ``who`` asked ``mov`` for a
    non-finite velocity (the kernel moves them at zero velocity)."""
    return np.array([int((~np.isfinite(_mov(r, 2)[who])).any(axis=1).sum())
                     for r in trace.rounds])


FIG18 = (("18a", "nav-grad", "fig18a-nav-grad", "as printed"),
         ("18b", "flock-nav-grad", "fig18b-flock-nav-grad", "as printed"),
         ("18b", "flock-nav-grad-finite", "fig18b-flock-nav-grad",
          "variant: finite gradient, flock on the movers only"))


def fig18(small: bool = False) -> Experiment:
    """Movers guided to a destination: arrival and path efficiency, the
    printed programs and the variant that lets the flock arrive."""
    ex = Experiment()
    over = {"count": 80, "rounds": 50} if small else {}
    for tag, program, scenario, how in FIG18:
        trace, setup, wall = swarm_run(program, scenario, **over)
        start = _start(setup)
        tr = M.track(trace, initial=start)
        movers = _movers(setup, start)
        dest = setup.scenario.sensors["sense2"].region
        arrived = M.first_arrival(tr[:, movers], dest.contains) >= 0
        eff = M.path_efficiency(tr[:, movers], dest)
        s = M.spread(eff)
        nans = _nan_rounds(trace, movers)
        setting = _setup_setting(setup, f"{int(movers.sum())} movers, {setup.rounds} rounds")
        key = tag if how == "as printed" else f"{tag}-finite"
        ex.data[key] = {"track": tr, "movers": movers, "destination": dest.to_dict(),
                        "efficiency": eff, "program": program, "how": how}
        note = (f"{int(arrived.sum())} of {int(movers.sum())}; movers' mean distance to the "
                f"destination {np.mean(dest.distance(tr[0, movers])):.1f} m at the start, "
                f"{np.nanmean(dest.distance(tr[-1, movers])):.1f} m at the end")
        if nans.any():
            first = int(np.flatnonzero(nans)[0])
            note += (f"; from round {first} on up to {int(nans[first:].max())} movers ask mov "
                     f"for a NaN velocity ({int(nans[-1])} at the end; the kernel moves them at "
                     "zero): the printed grad is infinite where the distance front crosses "
                     "the movers and normalize makes that NaN; ")
            note += ("flock's rep keeps the NaN and passes it on through nbr" if "flock" in program
                     else "nav-grad holds no state, so a mover recovers the next round")
        ex.rows += [
            _row("Fig. 18", f"{tag} {program} ({how}): movers that reach the destination",
                 "movers reach it", float(arrived.mean()), setting, wall, note=note),
            _row("Fig. 18", f"{tag} {program} ({how}): path efficiency (actual / shortest)",
                 "not given", s["mean"], setting, 0.0, note=f"over movers: {M.format_spread(s)}"),
        ]
    return ex


# ---------------------------------------------------------------- Figs. 19, 20

RETURN = 8.0       # m from the base: a rescuer is back (the files' return radius)
NO_PICKUP = ((("perturbations",), []),)   # small runs end before the pick-up round


def _trip(setup, tr, resc, victims):
    """Rescuers' first round in ``victims`` and their first round back near
    the base after it (-1: never), and whether each left the victims'
    region after reaching it (leaving is the falling edge that turns the
    flock home)."""
    base = setup.scenario.sensors["sense3"].region
    sub = tr[:, resc]
    reached, back = M.return_rounds(sub, victims.contains, lambda p: base.distance(p) <= RETURN)
    left = np.zeros(sub.shape[1], bool)
    for i in np.flatnonzero(reached >= 0):
        later = sub[reached[i]:, i]
        ok = np.isfinite(later).all(axis=1)
        left[i] = bool((~np.asarray(victims.contains(later[ok]), bool)).any())
    return reached, back, left


def _median(x):
    x = np.asarray(x)
    return float(np.median(x[x >= 0])) if (x >= 0).any() else None


def _fig19_printed(small):
    """The printed program at one count: where its rescuers stop."""
    n, name = (60, "fig19-search-and-rescue-100") if small else (300,
                                                                  "fig19-search-and-rescue-300")
    # the printed rescuers stop within the first rounds: no pick-up needed
    trace, setup, wall = swarm_run("search-and-rescue", name, count=n,
                                   rounds=40 if small else 150, sets=NO_PICKUP)
    start = _start(setup)
    tr = M.track(trace, initial=start)
    resc = _movers(setup, start)
    victims = setup.scenario.sensors["sense2"].region_at(0)
    reached = M.first_arrival(tr[:, resc], victims.contains)
    nans = _nan_rounds(trace, resc)
    note = f"{int((reached >= 0).sum())} of {int(resc.sum())}"
    if nans.any():
        first = int(np.flatnonzero(nans)[0])
        note += (f"; from round {first} on {int(nans[first:].max())} rescuers ask mov for a NaN "
                 f"velocity ({int(nans[-1])} at the end): the printed grad's infinite slope, "
                 "normalised, kept by flock's rep (Fig. 18b's cause)")
    return _row("Fig. 19", "search-and-rescue as printed: fraction of rescuers that reach the "
                "victims", "rescuers flock to collect victims", float((reached >= 0).mean()),
                _setup_setting(setup, f"{setup.rounds} rounds"), wall, note=note)


def fig19(small: bool = False) -> Experiment:
    """Search and rescue at 100, 300 and 1,000 robots (the variant of the
    library, search-and-rescue-finite; the printed program in one row)."""
    ex = Experiment()
    counts = (40, 60) if small else (100, 300, 1000)
    per, wall_all = {}, 0.0
    for n in counts:
        name = f"fig19-search-and-rescue-{n if n in (100, 300, 1000) else 100}"
        trace, setup, wall = swarm_run("search-and-rescue-finite", name, count=n,
                                       **({"rounds": 90, "sets": NO_PICKUP} if small else {}))
        wall_all += wall
        start = _start(setup)
        tr = M.track(trace, initial=start)
        resc = _movers(setup, start)
        victims = setup.scenario.sensors["sense2"].region_at(0)
        reached, back, left = _trip(setup, tr, resc, victims)
        per[n] = {"rescuers": int(resc.sum()), "reached": float((reached >= 0).mean()),
                  "reach_round": _median(reached), "back": float((back >= 0).mean()),
                  "back_round": _median(back), "left": int(left.sum()),
                  "radius": setup.radius}
        ex.data[n] = {"track": tr, "rescuers": resc, "radius": setup.radius,
                      "victims": victims.to_dict(),
                      "base": setup.scenario.sensors["sense3"].region.to_dict()}
    rounds = setup.rounds
    setting = (f"{', '.join(map(str, counts))} devices, k≈15, {rounds} rounds, "
               "search-and-rescue-finite")

    def each(key, fmt="{:.2f}"):
        return "; ".join(f"{n}: " + ("n/a" if per[n][key] is None else fmt.format(per[n][key]))
                         for n in counts)

    r = M.spread([per[n]["reached"] for n in counts])
    a = M.spread([per[n]["reach_round"] for n in counts])
    b = M.spread([per[n]["back"] for n in counts])
    c = M.spread([per[n]["back_round"] for n in counts])
    note_back = f"per count: {each('back')}"
    stuck = [] if small else [n for n in counts if per[n]["back"] == 0 and per[n]["left"] == 0
                              and per[n]["reached"] > 0]
    for n in stuck:
        note_back += (f"; at {n} robots no rescuer leaves the victims' disk after reaching "
                      "it, and leaving (or the pick-up, the falling edge of sense 2) is what "
                      "turns the flock home")
    if small:
        note_back += ("; small runs stop before the pick-up and the way back (about 200 rounds "
                      "at 100 robots)")
    ex.rows += [
        _row("Fig. 19", "fraction of rescuers that reach the victims", "equivalent at all counts",
             r["mean"], setting, wall_all,
             note=f"per count: {each('reached')} (rescuers: {each('rescuers', '{}')})"),
        _row("Fig. 19", "median round the rescuers reach the victims", "equivalent at all counts",
             a["mean"], setting, 0.0, note=f"per count: {each('reach_round', '{:.0f}')}; "
                                          f"{M.format_spread(a)}"),
        _row("Fig. 19", f"fraction of rescuers back within {RETURN:g} m of the base after the "
             "victims", "return them to the base", b["mean"], setting, 0.0, note=note_back),
        _row("Fig. 19", "median round the rescuers are back at the base",
             "return them to the base", c["mean"], setting, 0.0,
             note=f"per count: {each('back_round', '{:.0f}')}; the way back waits for the "
                  "distance field to rise from the victims' ~0 to the base's distance at the "
                  "CRF rate r/12 a round"),
        _fig19_printed(small),
    ]
    return ex


def fig20(small: bool = False) -> Experiment:
    """Search and rescue re-converging after new victims, rescuers and
    displaced scouts (500 robots)."""
    over = {"count": 100, "rounds": 125} if small else {}
    trace, setup, wall = swarm_run("search-and-rescue-finite",
                                   "fig20-search-and-rescue-perturbed", **over)
    at = min(p.round for p in setup.scenario.perturbations)
    start = _start(setup)
    tr = M.track(trace, initial=start)
    victims = setup.scenario.sensors["sense2"]
    first, new = victims.region_at(0), victims.region_at(at + 1)
    # rescuers: the first ones (carried from the start) and the added ones,
    # which appear inside the rescuer disk at the perturbation
    sense1 = setup.scenario.sensors["sense1"].region
    seen = np.isfinite(tr).all(axis=2)                    # (rounds + 1, n) alive
    added = ~seen[0] & seen.any(axis=0)
    first_seen = tr[seen.argmax(axis=0), np.arange(tr.shape[1])]   # where each appeared
    resc = np.asarray(sense1.contains(np.nan_to_num(first_seen, nan=-1e9)), bool)
    old = resc & ~added
    reached_first = M.first_arrival(tr[: at + 1, old], first.contains) >= 0
    after = M.first_arrival(tr[at + 1:, resc], new.contains)
    heal = int(after[after >= 0].min()) if (after >= 0).any() else None
    base = setup.scenario.sensors["sense3"].region
    home = M.first_arrival(tr[at + 1:, old], lambda p: base.distance(p) <= RETURN)
    new_of_added = M.first_arrival(tr[at + 1:, added & resc], new.contains)
    setting = _setup_setting(setup, f"{int(added.sum())} rescuers added, new victims at "
                                    f"round {at}, {setup.rounds} rounds, "
                                    "search-and-rescue-finite")
    rows = [
        _row("Fig. 20", "fraction of the first rescuers reaching the first victims",
             "stable behaviour before", float(reached_first.mean()), setting, wall,
             note=f"{int(reached_first.sum())} of {int(old.sum())} by round {at}"),
        _row("Fig. 20", "rounds after the perturbation until a rescuer reaches the new victims",
             "within a few seconds begins to adapt", heal, setting, 0.0,
             note=None if heal is None else
             f"median over those that reach them: {_median(after):.0f} rounds"),
        _row("Fig. 20", "fraction of all rescuers reaching the new victims",
             "converges to handle the new victims", float((after >= 0).mean()), setting, 0.0,
             note=f"{int((after >= 0).sum())} of {int(resc.sum())}; of the "
                  f"{int((added & resc).sum())} added ones {int((new_of_added >= 0).sum())}"),
        _row("Fig. 20", f"fraction of the first rescuers back within {RETURN:g} m of the base "
             "after the perturbation", "no evidence of the perturbation",
             float((home >= 0).mean()), setting, 0.0,
             note=None if not (home >= 0).any() else
             f"median {_median(home):.0f} rounds after it"),
    ]
    return Experiment(rows, {"track": tr, "rescuers": resc, "added": added, "at": at,
                             "first": first.to_dict(), "new": new.to_dict(),
                             "base": base.to_dict(), "radius": setup.radius})


# ---------------------------------------------------------------- Fig. 22

def fig22(small: bool = False) -> Experiment:
    """SwarmBot distance estimates against the true distance to the leader."""
    from .fits import least_squares_line

    rep, wall = compare_run("elect-leader-distance", "fig22-swarmbot-pen")
    out = rep.outputs[0]
    arr = rep.arrays["value"]
    bins = [b for b in out["bins"] if b["count"] and b["mean_ratio"] is not None]
    growth = least_squares_line([b["mean_true"] for b in bins], [b["mean_error"] for b in bins])
    worst = max(bins, key=lambda b: b["mean_error"])
    est = np.asarray(arr["output"], float)
    leaders = int(np.sum(est == 0.0))
    setting = _rep_setting(rep)

    def band(b):
        return f"{b['lo']:.2f}-{b['hi']:.2f} m, {b['count']} robots"

    rows = [
        _row("Fig. 22", "robots with estimate 0 (leaders elected)", 1, leaders, setting, wall),
        _row("Fig. 22", "mean error of the estimate (m; > 0: overestimate)", "overestimates",
             out["mean_error"], setting, 0.0),
        _row("Fig. 22", f"mean estimate / true distance, nearest band ({band(bins[0])})",
             "close to 1", bins[0]["mean_ratio"], setting, 0.0),
        _row("Fig. 22", f"mean estimate / true distance, farthest band ({band(bins[-1])})",
             "overestimate (> 1)", bins[-1]["mean_ratio"], setting, 0.0),
        _row("Fig. 22", "slope of band mean error over true distance (m/m)",
             "grows over 4 hops (> 0)", growth["slope"], setting, 0.0,
             note=None if growth["slope"] > 0 else
             "band mean errors (m) from near to far: " + ", ".join(
                 f"{b['mean_error']:.2f}" for b in bins) + "; the error does not grow with "
             f"distance: it is largest in the {band(worst)} band"),
    ]
    return Experiment(rows, {"truth": arr["truth"], "estimate": est})


# ---------------------------------------------------------------- Fig. 23

def fig23(small: bool = False) -> Experiment:
    """Probability of a correct in/out decision per 0.1 m band while the
    leader is driven through the swarm."""
    rep, wall = compare_run("elect-leader-dilate", "fig23-swarmbot-dilate",
                            **({"rounds": 40} if small else {}))
    out = rep.outputs[0]
    bins = [b for b in out["bins"] if b.get("count")]
    near = [b for b in bins if b["hi"] <= 0.5]
    edge = [b for b in bins if b["lo"] < 0.8 < b["hi"] or b["hi"] == 0.8 or b["lo"] == 0.8]
    weighted = lambda bs: (sum(b["agreement"] * b["count"] for b in bs)  # noqa: E731
                           / sum(b["count"] for b in bs)) if bs else None
    setting = _rep_setting(rep, f"{rep.data['scenario']['rounds']} rounds, leader at 0.08 m/s")
    rows = [
        _row("Fig. 23", "P(correct in/out decision), all bands", "high", out["agreement"],
             setting, wall),
        _row("Fig. 23", "P(correct), bands within 0.5 m of the leader", "high",
             weighted(near), setting, 0.0),
        _row("Fig. 23", "P(correct), bands at the 0.8 m edge", "significant error near the edge",
             weighted(edge), setting, 0.0),
    ]
    return Experiment(rows, {"bins": out["bins"]})


# ---------------------------------------------------------------- Fig. 24

ARRIVE = 0.25      # the file's success radius (m)


def fig24(small: bool = False) -> Experiment:
    """20 trials of the greatest id navigating to the least id."""
    seeds = range(2) if small else range(20)
    over = {"rounds": 50} if small else {}
    ok, ratios, shortest, paths, wall_all = [], [], [], [], 0.0
    for seed in seeds:
        trace, setup, wall = swarm_run("cluster-to-leader", "fig24-swarmbot-cluster-to",
                                       seed=seed, **over)
        wall_all += wall
        tr = M.track(trace)
        mover, leader = tr[:, -1], tr[:, 0]
        gap = np.linalg.norm(mover - leader, axis=1)
        hit = np.flatnonzero(gap <= ARRIVE)
        ok.append(hit.size > 0)
        straight = gap[0] - ARRIVE
        if hit.size and straight > 0:
            actual = M.path_lengths(mover[: hit[0] + 1, None, :])[0]
            ratios.append(actual / straight)
            shortest.append(straight)
        paths.append(mover[: (hit[0] + 1 if hit.size else None)])
    sr = M.success_rate(ok)
    rs = M.spread(ratios)
    setting = _setup_setting(setup, f"{sr['trials']} trials (seeds), {setup.rounds} rounds, "
                                    f"success within {ARRIVE} m")
    rows = [
        _row("Fig. 24", "successful trials", "20 of 20", f"{sr['successes']} of {sr['trials']}",
             setting, wall_all, note=f"rate {sr['rate']:.2f}, 95 % interval "
                                     f"{sr['lo']:.2f}–{sr['hi']:.2f}"),
        _row("Fig. 24", "actual / shortest path", "reasonable and consistent", rs["mean"],
             setting, 0.0, note=f"over successful trials starting outside {ARRIVE} m: "
                                f"{M.format_spread(rs)}"),
    ]
    return Experiment(rows, {"paths": paths, "ratios": ratios, "shortest": shortest,
                             "success": ok})


EXPERIMENTS = {"Fig. 10": fig10, "Fig. 11": fig11, "Fig. 12": fig12, "Fig. 13": fig13,
               "Fig. 14": fig14, "Fig. 15": fig15, "Fig. 16": fig16, "Fig. 17": fig17,
               "Fig. 18": fig18, "Fig. 19": fig19, "Fig. 20": fig20, "Fig. 22": fig22,
               "Fig. 23": fig23, "Fig. 24": fig24}
