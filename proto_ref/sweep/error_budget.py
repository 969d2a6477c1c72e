"""The error budget: how much of a platform's error each error source causes.

The scenario runs on a ladder of platforms between the ``ideal`` one (the
reference's assumptions: synchronous, lossless, exact, unlimited) and the
scenario's own. Every stage keeps the target's communication range, round
period, sensors and resources, so the first is discretisation alone: the
ideal platform on the swarm's own positions against the continuum. The
sources are then switched on in a fixed order (``SOURCES``): measure
weights, asynchronous clocks, ranging and localisation noise, message loss
and packets, neighbour-table capacity and timeouts, motion (the body).

Each source's *share* is its effect alone, on top of discretisation: the
error with that source only, minus the error of discretisation. The
cumulative ladder ends at the full platform, whose error is the *total*;
what the shares leave of it is the *interaction* (sources that compound or
mask each other), so ``sum(shares) + interaction == total`` exactly. Every
stage runs for several seeds (the scenario's seed and the next ones) and a
share's *spread* is its standard deviation over them. The cells run on the
sweep executors; a source the platform lacks makes a stage identical to
the one before, and identical cells run once.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..language.errors import ScenarioError
from .cells import Task, program_text
from .engine import run_tasks
from .executors import Executor
from .spec import merge, scenario_dict
from .store import Store

# (source, {platform section: fields the source takes from the target})
SOURCES = (
    ("discretisation", {}),
    ("measure weights", {"localisation": ("weights",)}),
    ("asynchronous clocks", {"clock": ("period_variance", "rate_variance", "synchronous",
                                       "tick")}),
    ("ranging and localisation noise", {"localisation": (
        "coordinates", "measure_at", "range_error", "bearing_error_deg", "error_at_range",
        "gps_error")}),
    ("message loss and packets", {"comm": ("model", "links", "falloff", "packet_bytes",
                                           "bit_rate", "tx_loss", "rx_loss", "backoff",
                                           "backoff_cap")}),
    ("neighbour-table capacity and timeouts", {"neighbours": (
        "discovery", "capacity", "timeout", "prune_out_of_range")}),
    ("motion", {"body": ("radius", "max_speed", "walls", "actuation_error", "bump",
                         "floor")}),
)
NAMES = tuple(name for name, _ in SOURCES)

# the headline error of each output kind (lower is better)
DEFAULT_METRIC = {"scalar": "rms", "boolean": "disagreement", "vector": "mean_angle_error",
                  "motion": "wasserstein"}


# ---------------------------------------------------------------------------
# The ladder of platforms

def _sources():
    """``SOURCES`` with any platform section they do not name yet: a round
    timing section (how exports are read each round) belongs to the clocks."""
    from ..platforms.platform import SECTIONS

    out = [(name, dict(secs)) for name, secs in SOURCES]
    if "timing" in SECTIONS:
        out[2][1]["timing"] = tuple(f.name for f in dataclasses.fields(SECTIONS["timing"]))
    return out


def base_platform(target):
    """The ideal platform for every figure a source claims; the target's for
    the rest (range, period, sensors, resources), so the ladder ends at the
    target whatever sections a platform has."""
    from ..platforms import load_platform
    from ..platforms.platform import SECTIONS

    ideal = load_platform("ideal")
    claimed = {(sec, f) for _, secs in _sources() for sec, fs in secs.items() for f in fs}
    keep = {}
    for sec, cls in SECTIONS.items():
        vals = {f.name: getattr(getattr(target, sec), f.name) for f in dataclasses.fields(cls)
                if (sec, f.name) not in claimed}
        if vals:
            keep[sec] = vals
    return dataclasses.replace(ideal.with_(**keep), name=f"{target.name} (discretisation)",
                               source=target.source)


def stage_platform(target, sources):
    """The base platform with the named sources switched on (in ``SOURCES`` order)."""
    p = base_platform(target)
    on = [s for s in NAMES if s in sources]
    for name, sections in _sources():
        if name not in on:
            continue
        if name == "message loss and packets" and target.neighbours.discovery == "table":
            # a lossy link needs the table (a blackboard hears everyone): an
            # unlimited one, dropping entries as the ideal platform's timeout
            # does, until the table's own figures are switched on
            ideal_timeout = 1.5 * target.clock.period
            if "neighbour-table capacity and timeouts" not in on:
                p = p.with_(neighbours={"discovery": "table", "capacity": math.inf,
                                        "timeout": ideal_timeout, "prune_out_of_range": True})
        p = p.with_(**{sec: {f: getattr(getattr(target, sec), f) for f in fields}
                       for sec, fields in sections.items()})
    label = " + ".join(on[1:]) if len(on) > 1 else "discretisation"
    return dataclasses.replace(p, name=f"{target.name} ({label})")


def _same_model(a, b) -> bool:
    from ..platforms.platform import SECTIONS

    return all(getattr(a, s) == getattr(b, s) for s in SECTIONS)


def stages() -> list[tuple[str, tuple]]:
    """(label, sources) for the cumulative ladder, then each source alone."""
    out = [(f"cumulative: {name}", NAMES[: i + 1]) for i, name in enumerate(NAMES)]
    out += [(f"alone: {name}", (NAMES[0], name)) for name in NAMES[2:]]
    return out


# ---------------------------------------------------------------------------
# The result

@dataclass
class Budget:
    """Shares of the total error, per source, with their spread over seeds."""

    metric: str
    output: str
    platform: str
    seeds: list
    total: float
    shares: list              # [{source, share, spread}] in SOURCES order
    interaction: float
    interaction_spread: float
    cumulative: list          # [{source, error, spread}]: the error once it is on
    totals: list              # the full platform's error per seed
    stage_errors: dict = field(default_factory=dict)   # stage label -> [error per seed]

    def to_json(self) -> dict:
        from ..compare.report import json_safe

        return json_safe({"metric": self.metric, "output": self.output,
                          "platform": self.platform, "seeds": self.seeds,
                          "total": self.total, "shares": self.shares,
                          "interaction": self.interaction,
                          "interaction_spread": self.interaction_spread,
                          "cumulative": self.cumulative, "totals": self.totals})

    def rows(self) -> list[tuple]:
        """(source, share, spread, % of total, error once on) for a table."""
        out = []
        for s, c in zip(self.shares, self.cumulative):
            pct = 100 * s["share"] / self.total if self.total else math.nan
            out.append((s["source"], s["share"], s["spread"], pct, c["error"]))
        pct = 100 * self.interaction / self.total if self.total else math.nan
        out.append(("interaction", self.interaction, self.interaction_spread, pct, None))
        out.append(("total", self.total, float(np.std(self.totals, ddof=_ddof(self.totals))),
                    100.0, self.total))
        return out

    def waterfall(self, ax=None):
        """Bars from zero to the total: each share, then the interaction."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(9.5, 4.4))
        labels = [s["source"] for s in self.shares] + ["interaction", "total"]
        values = [s["share"] for s in self.shares] + [self.interaction]
        spreads = [s["spread"] for s in self.shares] + [self.interaction_spread]
        start, x = 0.0, np.arange(len(labels))
        for i, (v, sd) in enumerate(zip(values, spreads)):
            colour = "tab:grey" if i == len(values) - 1 else ("tab:red" if v >= 0
                                                             else "tab:green")
            ax.bar(i, v, bottom=start, color=colour, yerr=sd if sd else None, capsize=3)
            # the label above the bar and its error bar, so neither hides it
            ax.text(i, start + max(v, 0) + (sd or 0), f"{v:.3g}", ha="center", va="bottom",
                    fontsize="x-small")
            start += v
        ax.bar(len(values), self.total, color="tab:blue")
        ax.text(len(values), self.total, f"{self.total:.3g}", ha="center", va="bottom",
                fontsize="x-small")
        ax.set_xticks(x, [_wrap(lab) for lab in labels], fontsize="x-small")
        ax.set_ylabel(self.metric.replace("_", " "))
        ax.set_title(f"error budget of '{self.output}' on {self.platform} "
                     f"({len(self.seeds)} seeds; bars ± s.d.)", fontsize="medium")
        ax.axhline(0, color="k", lw=0.6)
        ax.figure.tight_layout()
        return ax


def _wrap(label: str) -> str:
    words, lines, cur = label.split(), [], ""
    for w in words:
        if cur and len(cur) + len(w) > 11:
            lines.append(cur)
            cur = w
        else:
            cur = f"{cur} {w}".strip()
    return "\n".join(lines + [cur])


def _ddof(xs) -> int:
    return 1 if len(xs) > 1 else 0


def _exact_rest(total: float, parts: list[float]) -> float | None:
    """``rest`` with ``sum(parts) + rest == total`` in floating point, or
    None when no float closes it (the sum's rounding can skip ``total``)."""
    s = sum(parts)
    rest = total - s
    for _ in range(8):
        got = s + rest
        if got == total:
            return rest
        rest = math.nextafter(rest, math.inf if got < total else -math.inf)
    return None


def close_sum(total: float, parts: list[float]) -> tuple[list[float], float]:
    """(parts, rest) with ``sum(parts) + rest == total`` exactly.

    When a tie in the rounding of the last addition skips ``total``, the
    largest part moves by a unit in the last place at a time (far below any
    figure's precision) until a rest closes the sum.
    """
    parts = [float(p) for p in parts]
    big = max(range(len(parts)), key=lambda i: abs(parts[i])) if parts else None
    for _ in range(64):
        rest = _exact_rest(total, parts)
        if rest is not None or big is None:
            return parts, rest if rest is not None else total
        parts[big] = math.nextafter(parts[big], math.inf)
    raise ArithmeticError(f"cannot close {parts} to {total}")


# ---------------------------------------------------------------------------
# Running it

def budget(program, scenario=None, *, seeds=3, metric=None, output=None, path=(),
           executor=None, workers=None, scheduler=None, dask_local=None, out=None,
           force=False, redo=False, progress=None, sets=(), **overrides) -> Budget:
    """Split the scenario's error into its sources (see the module doc).

    Args:
        program: a .proto file or Proto text.
        scenario: a scenario path, TOML text, dict, or None (the default).
        seeds: how many seeds (the scenario's seed and the next ones), or a
            list of seeds.
        metric: the error figure (default by kind: rms, disagreement, mean
            angle error, Wasserstein).
        output: which output (default: the first).
        out: a directory for the cells (a rerun reads them back; ``force``
            recomputes them all, ``redo`` the failed ones).
        executor, workers, scheduler, dask_local: as for ``sweep``.
        sets: ``"key=value"`` overrides of single scenario keys (``--set``).
        **overrides: ``compare``'s overrides (count, neighbours, platform ...).

    Returns:
        A ``Budget``.
    """
    from ..compare.scenario import apply_overrides, load_scenario
    from ..compare.sweep import KEYS
    from .spec import set_key, split

    base = scenario_dict(scenario, str(program), path)
    sets = tuple(sets)
    # --set and the flags are checked as compare checks them: an error names
    # the flag, not a line of the dict the cells carry
    sc = load_scenario(copy.deepcopy(base), sets=sets)
    if sets:
        from ..compare.derive import apply_sets

        base = apply_sets(base, sets)
    given = {k: v for k, v in overrides.items() if v is not None}
    for k in given:
        if k not in KEYS:
            raise ScenarioError(f"unknown scenario override '{k}'", key=k,
                                hint="expected one of: " + ", ".join(sorted(KEYS)))
    if given:
        apply_overrides(sc, **given)
        for k, v in given.items():
            set_key(base, split(KEYS[k]), v)
        sc = load_scenario(copy.deepcopy(base))
    target = _target(sc, scenario, sets, given)
    seeds = list(range(sc.seed, sc.seed + int(seeds))) if isinstance(seeds, int) \
        else [int(s) for s in seeds]
    if not seeds:
        raise ScenarioError("the budget needs at least one seed", key="seeds")
    text, file = program_text(str(program))
    ladder = stages()
    if not _same_model(stage_platform(target, NAMES), target):
        raise AssertionError("the ladder does not end at the target platform")
    tasks = []
    for label, sources in ladder:
        plat = stage_platform(target, sources)
        for s in seeds:
            sc_s = merge(base, {"seed": s})
            tasks.append(Task(len(tasks), {"stage": label, "seed": s}, text, file, sc_s,
                              "compare", (), tuple(path), plat))
    store = Store(out)
    ex = Executor.make(executor, workers=workers, scheduler=scheduler, dask_local=dask_local)
    # the full platform first: if its error is undefined there is nothing to split
    full = [t for t in tasks if t.values["stage"] == ladder[len(NAMES) - 1][0]]
    run_tasks(full, store, ex, force=force, redo=redo, progress=progress)
    _, output, metric = _errors(full, store, output, metric)
    done = {t.id for t in full}
    run_tasks([t for t in tasks if t.id not in done], store, ex, force=force, redo=redo,
              progress=progress)
    errors, output, metric = _errors(tasks, store, output, metric)
    return _shares(errors, seeds, metric, output, target.name)


def _target(sc, scenario, sets, given):
    """The scenario's platform; one that does not load is an error at the
    flag, the --set or the scenario file's line that named it."""
    from ..compare.scenario import load_scenario
    from ..language.errors import ProtoError
    from ..platforms import load_platform

    try:
        return load_platform(sc.platform)
    except ProtoError as e:
        if "platform" in given:
            raise ScenarioError(f"--platform: {e.message}", key="--platform",
                                hint=e.hint) from None
        # the file (or the default) as the user gave it, for the line
        where = sc if isinstance(scenario, dict) else load_scenario(scenario, sets=sets)
        raise where.error(f"platform: {e.message}", ("platform",), hint=e.hint) from None


def _errors(tasks, store, output, metric):
    """stage label -> [metric per seed], checking every cell gave a number."""
    errors: dict = {}
    for t in tasks:
        rec = store.get(t.id)
        if rec["status"] != "ok":
            raise ScenarioError(f"the budget's {t.values['stage']} run (seed "
                                f"{t.values['seed']}) failed: {rec['error']}")
        rows = rec["rows"]
        row = rows[0] if output is None else next((r for r in rows if r["output"] == output),
                                                   None)
        if row is None:
            raise ScenarioError(f"no output '{output}'", key="outputs",
                                hint="outputs: " + ", ".join(r["output"] for r in rows))
        output = row["output"]
        metric = metric or DEFAULT_METRIC.get(row["kind"], "rms")
        value = 1.0 - row["agreement"] if metric == "disagreement" and "agreement" in row \
            else row.get(metric)
        if value is None or not math.isfinite(value):
            stage = t.values["stage"]
            if stage == f"cumulative: {NAMES[-1]}":
                stage = "full platform"   # the ladder's last rung is the platform itself
            raise ScenarioError(
                f"output '{output}' has no finite {metric} on the {stage} run "
                f"(seed {t.values['seed']}); infinite agreement "
                f"{row.get('infinite_agreement')}", key="outputs",
                hint="an estimate that is infinite where the truth is finite (or the "
                     "reverse) has no error to split: does the scenario define the sensors "
                     "the program reads?")
        errors.setdefault(t.values["stage"], []).append(float(value))
    return errors, output, metric


def _shares(errors: dict, seeds, metric, output, platform) -> Budget:
    cum = np.array([errors[f"cumulative: {n}"] for n in NAMES])       # (sources, seeds)
    alone = np.array([cum[0], cum[1], *(errors[f"alone: {n}"] for n in NAMES[2:])])
    per_seed = np.vstack([cum[0], alone[1:] - cum[0]])                 # shares per seed
    totals = cum[-1]
    inter_seed = totals - per_seed.sum(axis=0)
    d = _ddof(seeds)
    shares = [{"source": n, "share": float(per_seed[i].mean()),
               "spread": float(per_seed[i].std(ddof=d))} for i, n in enumerate(NAMES)]
    total = float(totals.mean())
    closed, interaction = close_sum(total, [s["share"] for s in shares])
    for s, v in zip(shares, closed):
        s["share"] = v
    cumulative = [{"source": n, "error": float(cum[i].mean()),
                   "spread": float(cum[i].std(ddof=d))} for i, n in enumerate(NAMES)]
    return Budget(metric, output, platform, list(seeds), total, shares, interaction,
                  float(inter_seed.std(ddof=d)), cumulative, [float(x) for x in totals],
                  {k: list(v) for k, v in errors.items()})


def write_budget(b: Budget, out_dir, *, stem="budget", json_path=None, plots=True,
                 html_page=False) -> list[Path]:
    """DIR/<stem>-budget.json (or ``json_path``), the waterfall PNG, an HTML page."""
    import json

    import matplotlib.pyplot as plt

    from ..compare.report import _png_bytes
    from .store import write_file

    out_dir = Path(out_dir)
    written = []
    jp = Path(json_path) if json_path else out_dir / f"{stem}-budget.json"
    written.append(write_file(jp, json.dumps(b.to_json(), indent=2, allow_nan=False) + "\n"))
    if plots or html_page:
        fig = b.waterfall().figure
        png = _png_bytes(fig)
        plt.close(fig)
        if plots:
            written.append(write_file(out_dir / f"{stem}-budget-waterfall.png", png))
        if html_page:
            written.append(write_file(out_dir / f"{stem}-budget.html", html(b, png)))
    return written


def html(b: Budget, png: bytes) -> str:
    import base64
    import html as H

    from ..compare.report import _fmt

    rows = "\n".join("<tr>" + "".join(f"<td>{H.escape(str(c) if isinstance(c, str) else _fmt(c))}"
                                      "</td>" for c in r) + "</tr>" for r in b.rows())
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>proto-ref budget: {H.escape(b.output)}</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:2em auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:3px 8px}}
td:nth-child(n+2){{text-align:right}}img{{max-width:100%}}</style></head><body>
<h1>Error budget of '{H.escape(b.output)}' on {H.escape(b.platform)}</h1>
<p>{H.escape(b.metric)} over seeds {H.escape(str(b.seeds))}: each source's share is its
effect alone on top of discretisation; the interaction is what the shares leave of the
total.</p>
<table><tr><th>source</th><th>share</th><th>± s.d.</th><th>% of total</th>
<th>error once on (cumulative)</th></tr>
{rows}</table>
<figure><img alt="waterfall" src="data:image/png;base64,{base64.b64encode(png).decode()}">
</figure></body></html>
"""
