"""The comparison report: terminal table, JSON, PNG figures, one HTML page.

``Report.data`` is the JSON document (schema 1, ``docs/report-schema.md``);
``Report.arrays`` keeps the last round's arrays the pictures need (device
and mesh positions and values), which the JSON leaves out. Every file is
written through ``proto_ref.io`` (atomic per file, or as one set into a
folder of its own), so an interrupted run never leaves half a report.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

SCHEMA = 1

VIOLATION_SENTENCE = (
    "depends on the number or identity of devices, so it has no continuum "
    "meaning: a comparison of this output with the reference measures the "
    "discretisation choice (how many devices, which ids), not an approximation "
    "error.")

# (metric key, label) shown in the summary table, per output kind
TABLE_ROWS = {
    "scalar": (("rms", "RMS error"), ("max_abs_error", "max |e|"),
               ("mean_error", "mean signed error"),
               ("mean_relative_error", "mean |e| / range"),
               ("p95_relative_error", "95th pct |e| / range"),
               ("infinite_agreement", "agree on infinite")),
    "boolean": (("agreement", "agreement"),),
    "vector": (("mean_angle_error", "mean angle error (rad)"),
               ("magnitude_ratio", "magnitude ratio"),
               ("rms", "RMS of |o - ref|")),
    "motion": (("wasserstein", "sliced Wasserstein (m)"),
               ("mean_angle_error", "velocity angle error (rad)"),
               ("magnitude_ratio", "speed ratio")),
}


def json_safe(x):
    """numpy scalars/arrays to Python; inf/nan (not JSON) to None."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        f = float(x)
        return f if math.isfinite(f) else None
    return x


def atomic_write(path, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` atomically (``proto_ref.io.write_file``)."""
    from ..io import write_file

    return write_file(path, data)


# what each figure shows, in words (file names keep the short keys)
FIGURE_CAPTIONS = {
    "error_over_time": "error over time, perturbations marked",
    "vs_distance": "swarm estimate against the covariate",
    "agreement_bands": "agreement of the Boolean decision per band",
    "side_by_side": "the reference and the swarm on the manifold at the last round",
}

# per-round curve key -> words for the legend
CURVE_WORDS = {
    "mean_relative_error": "mean |error| / range",
    "disagreement": "fraction of devices disagreeing",
    "mean_angle_error": "mean angle error (rad)",
    "wasserstein": "distance between swarm and matter (sliced Wasserstein, m)",
}


def output_label(o: dict, width: int = 48) -> str:
    """An output's name for a figure title: an element of a tuple output
    (``value_0``) also shows the expression it is, shortened to ``width``."""
    expr = o.get("expression")
    if not expr:
        return o["name"]
    if len(expr) > width:
        expr = expr[:width - 1] + "…"
    return f"{o['name']} = {expr}"


def caption(figure: str) -> str:
    """The figure's caption in words: '<output>: <what it shows>'."""
    for key, words in FIGURE_CAPTIONS.items():
        if figure == key:
            return words
        if figure.endswith("_" + key):
            return f"{figure[: -len(key) - 1]}: {words}"
    return figure.replace("_", " ")


def _unc(o: dict, key: str) -> str:
    """The uncertainty cell: ± the reference's mesh-to-refined difference,
    n/a where there is none (an exact truth, or no refined run)."""
    if o.get("truth") == "covariate":
        return "n/a"
    v = (o.get("reference_uncertainty") or {}).get(key)
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return "±" + _fmt(abs(v))


def _settle_rows(o: dict):
    """(label, value, uncertainty) rows for rounds to settle: the reference's
    own settle time is a row of its own, not an uncertainty."""
    for s in o.get("settle_rounds") or ():
        when = "start" if s["perturbation"] is None else \
            f"{s['perturbation']} @ round {s['after_round']}"
        yield f"rounds to settle ({when})", _settled(s, ""), "n/a"
        if o.get("truth") != "covariate":
            yield f"  the reference's own ({when})", _settled(s, "reference_"), "n/a"


def _settled(s: dict, who: str) -> str:
    """A settle row's cell: rounds, or why there are none."""
    if s.get(who + "rounds") is not None:
        return str(s[who + "rounds"])
    return "not settled" if s.get(who + "stable_rounds", 0) == 0 else "not converged"


def _fmt(v) -> str:
    if v is None:
        return "—"
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(v)
    f = float(v)
    if not math.isfinite(f):
        return "—" if math.isnan(f) else ("inf" if f > 0 else "-inf")
    if f != 0 and (abs(f) < 1e-3 or abs(f) >= 1e5):
        return f"{f:.3g}"
    return f"{f:.4f}" if abs(f) < 10 else f"{f:.2f}"


@dataclass
class Report:
    """What ``compare`` returns.

    Attributes:
        data: the JSON document (see ``docs/report-schema.md``).
        arrays: per output name, the last round's arrays for the pictures.
        figures: figure name → written PNG path (after ``write``), else the
            matplotlib Figure (built on first access).
    """

    data: dict
    arrays: dict = field(default_factory=dict)
    _figures: dict = field(default_factory=dict, repr=False)
    runs: object = field(default=None, repr=False)   # frames.Runs, when run here
    _worker: object = field(default=None, repr=False)  # viz.worker.FigureWorker drawing them
    player_rounds: int = 200       # rounds the HTML player shows at most (sampled past it)

    def frames(self, max_rounds: int | None = None):
        """The run round by round (``frames.Frames``); needs ``runs``."""
        from .frames import frames

        if self.runs is None:
            raise ValueError("this report holds no runs (it was read back from JSON); "
                             "re-run compare for round-by-round frames")
        return frames(self.runs, max_rounds=max_rounds, series=self.data.get("series"))

    def player_html(self) -> str:
        """The run player as an HTML fragment ('' without runs)."""
        if self.runs is None:
            return ""
        from ..viz import player

        sc = self.data["scenario"]
        run = player.from_frames(self.frames(self.player_rounds),
                                 title=str(self.data["program"].get("file")),
                                 platform=str(sc["platform"]),
                                 range=float(sc["devices"]["range"]),
                                 bounds=self.data["manifold_bounds"])
        return player.section(run, max_rounds=self.player_rounds,
                              sampled_of=len(self.data["series"]["rounds"]))

    _devices: dict | None = field(default=None, repr=False)

    def devices(self) -> dict | None:
        """The per-device series as a tidy table (column -> array; see
        ``compare/devices.py``), or None for a report built without runs."""
        if self._devices is None and self.runs is not None:
            from .devices import device_table

            r = self.runs
            self._devices = device_table(r.plan, r.setup, r.swarm, r.initial_positions,
                                         r.reference, r.mesh)
        return self._devices

    @property
    def stem(self) -> str:
        """The program's file name without ``.proto`` (``program`` for text):
        every file of the report is named after it."""
        f = self.data.get("program", {}).get("file") or ""
        name = Path(f).stem if f and not f.startswith("<") else ""
        return name or "program"

    @property
    def run_name(self) -> str:
        """``<program>-<scenario>``: the folder a run is written to."""
        sc = self.data.get("scenario", {})
        f = sc.get("file") or ""
        scen = Path(f).stem if f and not f.startswith("<") else (sc.get("name") or "default")
        return f"{self.stem}-{scen}"

    @property
    def figures(self) -> dict:
        if not self._figures:
            self._figures = self.make_figures()
        return self._figures

    # ------------------------------------------------------------ reading
    @property
    def outputs(self) -> list:
        return self.data["outputs"]

    def output(self, name: str) -> dict:
        for o in self.outputs:
            if o["name"] == name:
                return o
        raise KeyError(name)

    def to_json(self) -> dict:
        """The report as a JSON-ready dict (inf/nan become null)."""
        return json_safe(self.data)

    def json_text(self) -> str:
        return json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n"

    # ------------------------------------------------------------ summary
    def summary_table(self):
        from rich.table import Table

        from ..io.text import markup as esc

        prog = self.data["program"].get("file", "program")
        scen = self.data["scenario"].get("name") or self.data["scenario"].get("file")
        t = Table(title=f"proto-ref compare: {esc(prog)} — scenario {esc(scen)}")
        for col in ("output", "metric", "value", "reference uncertainty"):
            t.add_column(col, justify="left" if col in ("output", "metric") else "right")
        for o in self.outputs:
            first = True
            for key, label in TABLE_ROWS.get(o["kind"], ()):
                t.add_row(esc(o["name"]) if first else "", label, _fmt(o.get(key)), _unc(o, key))
                first = False
            for label, value, unc in _settle_rows(o):
                t.add_row("", label, value, unc)
        return t

    def summary(self) -> str:
        """The summary table as text (output, metric, value, reference uncertainty)."""
        from rich.console import Console

        console = Console(record=True, width=110, file=io.StringIO())
        console.print(self.summary_table())
        for line in self.settle_lines() + self.violation_lines():
            console.print(line, markup=False)
        return console.export_text()

    def settle_lines(self) -> list[str]:
        """The settle criterion, under the table when a settle row is in it."""
        tol = [o.get("tolerance") for o in self.outputs if o.get("settle_rounds")]
        if not tol:
            return []
        tols = ", ".join(sorted({f"{100 * x:g} %" for x in tol if x is not None}))
        return [f"settle criterion: the rounds after the start or a perturbation until the "
                f"output stays within {tols} of the range (mean over devices of |o - o_end|,"
                f" a change of finiteness counting 1) of its own value at the epoch's end, "
                f"the same for the swarm and the reference (its own row); 'not converged': it did "
                f"not then hold for min(diameter in hops, half the epoch) rounds"]

    def violation_lines(self) -> list[str]:
        out = []
        for o in self.outputs:
            bad = o.get("abstraction_violations") or ()
            if bad:
                names = ", ".join(f"'{v}'" for v in bad)
                verb = "depends" if len(bad) == 1 else "depend"
                out.append(f"note: output '{o['name']}' is reached by {names}, which "
                           + VIOLATION_SENTENCE.replace("depends", verb, 1)
                           .replace("so it has", "so it has" if len(bad) == 1 else "so they have"))
        return out

    # ------------------------------------------------------------ figures
    def make_figures(self) -> dict:
        """Build every picture as a matplotlib Figure (not yet written)."""
        from ..viz import figures as F

        figs = {}
        series = self.data["series"]
        perts = [p["round"] for p in self.data["scenario"].get("perturbations", [])]
        curves = {}
        for o in self.outputs:
            s = series["outputs"].get(o["name"], {})
            key = {"scalar": "mean_relative_error", "boolean": "disagreement",
                   "vector": "mean_angle_error", "motion": "wasserstein"}[o["kind"]]
            if key in s:
                curves[f"{o['name']}: {CURVE_WORDS[key]}"] = s[key]
            if "reference_" + key in s:
                curves[f"{o['name']}: reference, mesh against refined mesh"] = \
                    s["reference_" + key]
            if "settle_error" in s:
                curves[f"{o['name']}: change from its settled value"] = s["settle_error"]
        if curves:
            figs["error_over_time"] = F.error_over_time(series["rounds"], curves, perts)
        bounds = self.data.get("manifold_bounds")
        for o in self.outputs:
            a = self.arrays.get(o["name"])
            if a is None:
                continue
            name, label = o["name"], output_label(o)
            if o["kind"] == "scalar" and a.get("covariate") is not None:
                figs[f"{name}_vs_distance"] = F.error_vs_distance(
                    a["covariate"], a["output"], a["truth"], title=f"{label}: estimate vs "
                    f"{o.get('covariate_label', 'covariate')}",
                    xlabel=o.get("covariate_label", "covariate"),
                    reference_label="reference" if o.get("truth") == "reference"
                    else "true value", diagonal=o.get("distance_like", True),
                    ylabel=f"{name} (swarm and reference)")
            if o["kind"] == "boolean" and (o.get("pooled_bins") or o.get("bins")):
                pooled = bool(o.get("pooled_bins"))
                a0, a1 = o.get("pooled_rounds", (None, None))
                figs[f"{name}_agreement_bands"] = F.agreement_bands(
                    o["pooled_bins"] if pooled else o["bins"],
                    title=f"{label}: agreement per band" +
                    (f" (rounds {a0}–{a1} pooled)" if pooled else ""),
                    xlabel=o.get("covariate_label", "covariate"))
            if a.get("mesh_positions") is not None:
                figs[f"{name}_side_by_side"] = F.side_by_side(
                    a["mesh_positions"], a["mesh_values"], a["positions"], a["output"],
                    title=f"{label} at the last round", bounds=bounds,
                    vectors=o["kind"] in ("vector", "motion"),
                    left_label=a.get("mesh_label", "reference"))
        return figs

    def png_figures(self) -> dict:
        """Every picture as PNG bytes (name -> bytes), drawn in this process."""
        return {name: _png_bytes(fig) for name, fig in self.make_figures().items()}

    def draw_in(self, worker) -> None:
        """Have ``worker`` (a ``viz.worker.FigureWorker``, or None) draw the
        figures while the rest of the report is made; ``write`` takes its
        PNGs, or draws them itself if there are none or figures were made
        or added here since."""
        if worker is not None and not self._figures and self._worker is None \
                and worker.submit(self.data, self.arrays):
            self._worker = worker

    def _drawn_elsewhere(self) -> dict | None:
        """The worker's PNGs, if it drew this report's figures as they are."""
        worker, self._worker = self._worker, None
        if worker is None or self._figures:
            return None
        return worker.result()

    # ------------------------------------------------------------ writing
    def write(self, out_dir, *, json_path=None, plots: bool = True, html_page: bool = False,
              stem: str | None = None, devices: bool = True,
              as_set: bool | None = None) -> list[Path]:
        """Write the JSON (and PNGs, the per-device table, and the HTML page)
        under ``out_dir``, each named after ``stem`` (default: the program's).

        The JSON comes first (on a nearly full disk it is the part that
        matters). As a set, the folder ``out_dir`` is the report's own:
        everything is written into a temporary folder beside it and moved into
        place as a whole (``proto_ref.io.write_set``), so a reader never sees
        new figures beside an old JSON; otherwise ``out_dir`` is shared and
        each file is replaced atomically on its own. ``as_set=None`` writes a
        set when the folder is new, empty, or this stem's set from before
        (never when it holds anything else). A ``json_path`` outside the
        folder is written first, on its own.
        """
        from ..io import replaceable, set_members, write_file, write_many, write_set

        stem = stem or self.stem
        out_dir = Path(out_dir)
        if as_set is None:
            mine = set_members(out_dir) or []
            as_set = replaceable(out_dir) and all(
                n.startswith((f"{stem}.", f"{stem}-")) for n in mine)
        files: dict = {}
        written = []
        if json_path:
            written.append(write_file(json_path, self.json_text()))
        else:
            files[f"{stem}.json"] = self.json_text()
        # the table before the figures: a worker drawing them meanwhile
        table = self.device_files(stem) if devices else {}
        pngs = {}
        if plots or html_page:
            pngs = self._drawn_elsewhere()
            if pngs is None:
                figs = {n: f for n, f in self.figures.items() if not isinstance(f, Path)} \
                    or self.make_figures()
                pngs = {name: _png_bytes(fig) for name, fig in figs.items()}
            if plots:
                files.update({f"{stem}-{name}.png": png for name, png in pngs.items()})
        if html_page:
            files[f"{stem}.html"] = self.html(pngs)
        files.update(table)
        written += (write_set if as_set else write_many)(out_dir, files)
        if plots and pngs:
            self._figures = {name: out_dir / f"{stem}-{name}.png" for name in pngs}
        return written

    def device_files(self, stem: str | None = None) -> dict:
        """``<stem>-devices.csv`` (and ``.parquet`` with pyarrow): name -> bytes."""
        from .devices import to_csv, to_parquet

        table = self.devices()
        if table is None:
            return {}
        stem = stem or self.stem
        out = {f"{stem}-devices.csv": to_csv(table)}
        pq = to_parquet(table)
        if pq is not None:
            out[f"{stem}-devices.parquet"] = pq
        return out

    def html(self, pngs: dict | None = None) -> str:
        """One self-contained page: summary table, notes, embedded PNGs."""
        if pngs is None:
            pngs = {n: _png_bytes(f) for n, f in self.make_figures().items()}
        d = self.data
        rows = []
        for o in self.outputs:
            for key, label in TABLE_ROWS.get(o["kind"], ()):
                rows.append((o["name"], label, _fmt(o.get(key)), _unc(o, key)))
            for label, value, unc in _settle_rows(o):
                rows.append((o["name"], label.strip(), value, unc))
        table = "\n".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
                          for r in rows)
        notes = "".join(f"<p class=note>{html.escape(n)}</p>" for n in self.violation_lines())
        imgs = "".join(
            f"<figure><img alt='{html.escape(caption(n))}' src='data:image/png;base64,"
            f"{base64.b64encode(b).decode()}'><figcaption>{html.escape(caption(n))}"
            "</figcaption></figure>"
            for n, b in pngs.items())
        sc = d["scenario"]
        ref = d["reference"]
        return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>proto-ref compare: {html.escape(str(d['program'].get('file')))}</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:3px 8px}}
td:nth-child(n+3){{text-align:right}}.note{{background:#fff4d6;padding:6px}}
img{{max-width:100%}}</style></head><body>
<h1>proto-ref compare: {html.escape(str(d['program'].get('file')))}</h1>
<p>Scenario <b>{html.escape(str(sc.get('name') or sc.get('file')))}</b>: {html.escape(str(sc.get('description', '')))}<br>
{sc['devices']['count']} devices, range {_fmt(sc['devices']['range'])}, about {_fmt(sc['devices']['neighbours'])}
expected neighbours, platform {html.escape(str(sc['platform']))}, {sc['rounds']} rounds, seed {sc['seed']}.<br>
Reference: {ref['mesh_points']} mesh points ({ref['points_per_neighbourhood']} per neighbourhood);
refined mesh {ref.get('refined_mesh_points') or 'not run'}.</p>
<table><tr><th>output</th><th>metric</th><th>value</th><th>reference uncertainty</th></tr>
{table}</table>{notes}
{self.player_html()}
{imgs}
</body></html>
"""

    def _repr_html_(self) -> str:
        return self.html()


def _png_bytes(fig) -> bytes:
    """The figure as PNG bytes (``viz.figures.png_bytes``)."""
    from ..viz.figures import png_bytes

    return png_bytes(fig)
