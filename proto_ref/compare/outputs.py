"""From two traces to the report's outputs: which values to compare, how.

``output_plan`` decides what each output is (the program's value or an
actuator) and its kind (scalar, boolean, vector, motion);
``compare_outputs`` reads the reference at the devices round by round and
applies ``metrics``. Summary figures are the last round's (the mean over
the last quarter of the run for motion); ``series`` holds them per round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..language.primitives import lookup
from . import metrics as M
from .cone import abstraction_violations, driven, returns_boolean
from .scenario import OutputSpec, Scenario

SCALAR_KEYS = ("rms", "max_abs_error", "mean_error", "mean_relative_error",
               "p95_relative_error", "mean_relative_signed_error", "infinite_agreement")


@dataclass
class Planned:
    spec: OutputSpec
    name: str
    kind: str
    actuator: str | None
    violations: list = field(default_factory=list)
    element: int | None = None     # one element of a tuple output, compared alone
    sensor: str | None = None      # the sensor region the output depends on
    expression: str | None = None  # an element's source text (for titles)

    @property
    def truth(self) -> str:
        return self.spec.truth


# ---------------------------------------------------------------------------
# Planning

def output_value(record, actuator: str | None, element: int | None = None):
    """The compared value of one round: the program's value or an actuator
    (its null value, zero, where it was not driven); ``element`` picks one
    element of a tuple."""
    if actuator is None:
        value = record.value
    else:
        got = record.actuators.get(actuator)
        n = record.positions.shape[0]
        if got is None:
            return np.zeros(n)
        value, mask = got
        value = _masked(value, np.asarray(mask, bool))
    if element is not None and isinstance(value, tuple):
        return value[element]
    return value


def _masked(value, mask):
    if isinstance(value, tuple):
        return tuple(_masked(v, mask) for v in value)
    return np.where(mask, np.asarray(value, float), 0.0)


def output_plan(program, sc: Scenario, swarm, ref) -> list[Planned]:
    specs = list(sc.outputs) or [OutputSpec()]
    if not sc.outputs and sc.motion and "mov" in driven(program):
        specs.append(OutputSpec(name="mov", actuator="mov", kind="motion"))
    plan = []
    for i, s in enumerate(specs):
        key = ("outputs", i) if sc.outputs else ("outputs",)
        kind = s.kind
        if kind == "auto":
            kind = _auto_kind(program, s, sc, swarm)
        sample = output_value(swarm.rounds[-1], s.actuator)
        _comparable(sc, s, sample, key, kind)
        if kind in ("scalar", "boolean") and isinstance(sample, tuple):
            raise sc.error(f"output '{s.name}' is a tuple, not a {kind}", (*key, "kind"),
                           hint="use kind = 'vector' (or 'motion' for mov)")
        if kind in ("vector", "motion") and not isinstance(sample, tuple):
            raise sc.error(f"output '{s.name}' is a single number, not a {kind}",
                           (*key, "kind"), hint="use kind = 'scalar' or 'boolean'")
        if kind == "motion" and not sc.motion:
            raise sc.error("a motion output needs motion = true", (*key, "kind"))
        sensor = s.sensor or _sensor_of(program, s, sc)
        if kind == "elements":
            plan += _elements(program, s, sample, sensor)
            continue
        plan.append(Planned(s, s.name, kind, s.actuator,
                            abstraction_violations(program, s.actuator), sensor=sensor))
    return plan


def _sensor_of(program, s: OutputSpec, sc: Scenario) -> str | None:
    """The defined sensor the output reads (sense1 first), else None."""
    from .cone import sensors_read
    from .scenario import SENSOR_NAMES

    roots = None if s.actuator is None else _actuator_roots(program, s.actuator)
    read = sensors_read(program, roots)
    return next((n for n in SENSOR_NAMES if n in read and n in sc.sensors), None)


def _actuator_roots(program, actuator: str) -> list:
    from ..language import core

    return [n for r in [program.main, *(d.body for d in program.defs)]
            for n in core.walk(r) if isinstance(n, core.Prim) and n.op == actuator]


def _elements(program, s: OutputSpec, sample, sensor) -> list:
    """A tuple that is not a vector (not mov, not kind = 'vector'): each
    element is its own output, named ``<name>_<i>``."""
    from ..language import core

    parts = program.main.args if (s.actuator is None and isinstance(program.main, core.Prim)
                                  and program.main.op == "tup") else ()
    from .cone import violations_in

    out = []
    bad = abstraction_violations(program, s.actuator)
    for i, v in enumerate(sample):
        if i < len(parts):
            bad = violations_in(program, [parts[i]])
        kind = "vector" if isinstance(v, tuple) else (
            "boolean" if i < len(parts) and returns_boolean(program, parts[i]) else "scalar")
        text = core.to_proto(parts[i]) if i < len(parts) else None
        out.append(Planned(s, f"{s.name}_{i}", kind, s.actuator, bad, element=i,
                           sensor=sensor, expression=text))
    return out


def _comparable(sc: Scenario, s: OutputSpec, sample, key, kind: str) -> None:
    """A compared value is a number, a boolean or a flat vector of numbers
    (per element, for a tuple compared element by element): a deeper tuple
    or a symbol has no error metric (refused, not a crash)."""
    from ..runtime import symbol_name

    parts = sample if isinstance(sample, tuple) else (sample,)
    for i, c in enumerate(parts):
        name = f"{s.name}_{i}" if kind == "elements" else s.name
        if isinstance(c, tuple) and (kind != "elements" or
                                     any(isinstance(x, tuple) for x in c)):
            raise sc.error(f"output '{name}' is a nested tuple; compare measures numbers, "
                           "booleans and flat vectors", key,
                           hint="compare one element, e.g. (elt v 0), or a flat tuple")
        for x in (c if isinstance(c, tuple) else (c,)):
            x = np.asarray(x, float)
            if x.size and np.isfinite(x.flat[0]) and symbol_name(x.flat[0]) is not None:
                raise sc.error(f"output '{name}' holds the symbol "
                               f"'{symbol_name(x.flat[0])}'; a symbol has no error metric",
                               key, hint="compare a number computed from it, e.g. with mux")




def check_actuators(program, sc: Scenario) -> None:
    """Before any run: every output actuator exists and the program drives it."""
    for i, s in enumerate(sc.outputs):
        if s.actuator is not None:
            _check_actuator(program, sc, s, ("outputs", i))


def _check_actuator(program, sc: Scenario, s: OutputSpec, key) -> None:
    p = lookup(s.actuator)
    if p is None or p.kind != "actuator":
        raise sc.error(f"'{s.actuator}' is not an actuator", (*key, "actuator"),
                       hint="actuators: mov, red, green, blue, leds, rgb, flex, ...")
    if p.name not in driven(program):
        raise sc.error(f"the program never drives the actuator '{s.actuator}'",
                       (*key, "actuator"))
    s.actuator = p.name


def _drives_mov(program, e, depth: int = 0) -> bool:
    """Whether the expression's result is the velocity given to ``mov``."""
    from ..language import core

    if depth > 50:
        return False
    if isinstance(e, core.Prim):
        return e.op == "mov"
    if isinstance(e, (core.Let, core.Restrict)):
        return _drives_mov(program, e.body, depth + 1)
    if isinstance(e, core.Call):
        if isinstance(e.fn, core.Lambda):
            return _drives_mov(program, e.fn.body, depth + 1)
        if isinstance(e.fn, core.Var) and program.lookup(e.fn.name) is not None:
            return _drives_mov(program, program.lookup(e.fn.name).body, depth + 1)
    return False


def _auto_kind(program, s: OutputSpec, sc: Scenario, swarm) -> str:
    if s.actuator == "mov":
        return "motion" if sc.motion else "vector"
    sample = output_value(swarm.rounds[-1], s.actuator)
    if isinstance(sample, tuple):
        # a geometric vector only where the program says so (a value that
        # drives mov, or kind = 'vector' in the scenario); otherwise a tuple
        # of results, compared element by element
        if s.actuator is None and _drives_mov(program, program.main):
            return "vector"
        return "elements"
    if s.actuator is None and returns_boolean(program, program.main):
        return "boolean"
    if s.actuator is not None:
        p = lookup(s.actuator)
        if p is not None and p.signature.replace(" ", "").endswith("->bool"):
            return "boolean"
    return "scalar"


# ---------------------------------------------------------------------------
# Reading the reference at the devices

class _Reader:
    """Reads a reference trace at device positions, caching the weights
    while neither the mesh nor the devices move."""

    def __init__(self, trace, mesh, k: int, motion: bool):
        self.trace, self.k, self.motion = trace, k, motion
        self.initial = np.asarray(mesh.positions, float)
        self._interp = M.Interpolator(self.initial, k)
        w = getattr(mesh, "weights", None)
        self.mass = None if w is None else np.asarray(w, float) / np.sum(w)
        self._key = None
        self._weights = None

    def mesh_positions(self, r: int) -> np.ndarray:
        """Mesh positions at which round r's values were computed."""
        moved = self.trace.info.get("moved_before", {})   # an outside force (displace)
        if r in moved:
            return np.asarray(moved[r], float)
        if not self.motion or r == 0:
            return self.initial
        return np.asarray(self.trace.rounds[r - 1].positions, float)

    def read(self, values, r: int, positions):
        if self.motion:
            interp = M.Interpolator(self.mesh_positions(r), self.k)
            return interp(values, positions)
        key = (positions.shape, positions.tobytes()[:64], float(positions.sum()))
        if key != self._key:
            self._key, self._weights = key, self._interp.weights_for(positions)
        return self._interp(values, positions, self._weights)

    def at(self, r: int, positions, actuator, element=None):
        return self.read(output_value(self.trace.rounds[r], actuator, element), r, positions)


def _device_positions(swarm, r: int, initial, motion: bool) -> np.ndarray:
    """Where the devices were when they computed round r's values."""
    rec = swarm.rounds[r]
    if motion:
        prev = initial if r == 0 else swarm.rounds[r - 1].positions
        if np.asarray(prev).shape == np.asarray(rec.positions).shape:
            return np.asarray(prev, float)
    return np.asarray(rec.positions, float)


def _alive(rec) -> np.ndarray:
    n = np.asarray(rec.positions).shape[0]
    return np.ones(n, bool) if rec.alive is None else np.asarray(rec.alive, bool)


def _rows(value, mask):
    if isinstance(value, tuple):
        return tuple(_rows(v, mask) for v in value)
    return np.asarray(value, float)[mask]


# ---------------------------------------------------------------------------
# Covariates and truths

def sensor_words(name: str) -> str:
    """``sense1`` -> ``(sense 1)``: the sensor as the program reads it."""
    return f"(sense {name[-1]})" if name.startswith("sense") else f"({name})"


def distance_like(p, cov, truth, label) -> bool:
    """Whether y = x means agreement on the estimate-vs-covariate plot: the
    truth is the covariate, the covariate is the reference value, or the
    reference tracks the covariate (a distance estimate) within a tenth of
    its span."""
    if p.truth == "covariate" or label == "reference value":
        return True
    if cov is None or truth is None:
        return False
    c, t = np.asarray(cov, float), np.asarray(truth, float)
    ok = np.isfinite(c) & np.isfinite(t)
    if ok.sum() < 3 or np.ptp(c[ok]) <= 0:
        return False
    return bool(np.median(np.abs(t[ok] - c[ok])) <= 0.1 * np.ptp(c[ok]))

def _covariate(p: Planned, sc: Scenario, r: int, positions, o):
    """(values at positions, label, function of any positions or None)."""
    cov = p.spec.covariate
    if cov == "source":
        # the region the output depends on; an output reading no sensor has
        # no source, and is set against the reference value instead
        sensor = sc.source_sensor(p.sensor) if (p.sensor or p.spec.sensor) else None
        if sensor is not None:
            region = sensor.region_at(r)
            return region.distance(positions), \
                f"true distance to the {sensor_words(sensor.name)} region", region.distance
        cov = "reference"
    if cov == "leader":
        # elect-leader (id) elects the least identifier: the first live row
        from scipy.spatial import cKDTree

        if len(positions) == 0:
            return np.zeros(0), "true distance to the leader (least id)", None
        tree = cKDTree(positions[:1])
        fn = lambda q: tree.query(np.asarray(q, float))[0]   # noqa: E731
        return fn(positions), "true distance to the leader (least id)", fn
    if cov == "zero" and not isinstance(o, tuple):
        zero = np.isfinite(o) & (np.abs(np.asarray(o, float)) <= 1e-9)
        if zero.any():
            from scipy.spatial import cKDTree

            tree = cKDTree(positions[zero])
            fn = lambda q: tree.query(np.asarray(q, float))[0]   # noqa: E731
            return fn(positions), "true distance to the device(s) with value 0", fn
        return np.full(len(positions), np.nan), "true distance to the device(s) with value 0", \
            None
    if cov == "reference":
        return None, "reference value", None
    return None, None, None


# ---------------------------------------------------------------------------
# The comparison

def compare_outputs(plan, *, setup, swarm, swarm_positions, ref, mesh, ref2, refined,
                    settled, program):
    sc = setup.scenario
    R = min(len(swarm.rounds), len(ref.rounds))
    k = sc.k_interpolate
    reader = _Reader(ref, mesh, k, sc.motion)
    reader2 = _Reader(ref2, refined, k, sc.motion) if ref2 is not None else None
    series = {"rounds": list(range(R)), "t": [float(swarm.rounds[r].t) for r in range(R)],
              "perturbations": sc.perturbation_rounds(), "outputs": {}}
    outputs, arrays = [], {}
    for p in plan:
        fn = {"scalar": _scalar, "boolean": _boolean, "vector": _vector,
              "motion": _motion}[p.kind]
        out, ser, arr = fn(p, sc, setup, swarm, swarm_positions, reader, reader2, settled, R)
        out = {"name": p.name, "kind": p.kind,
               "source": f"actuator {p.actuator}" if p.actuator else "value",
               **({"expression": p.expression} if p.expression else {}),
               **out, "abstraction_violations": p.violations}
        outputs.append(out)
        series["outputs"][p.name] = ser
        arrays[p.name] = arr
    return outputs, series, arrays


def _where_and_alive(sc, swarm, initial, r):
    """Round r's device positions (where each computed it) and liveness."""
    # driven devices move with motion off too: read each device where it
    # computed the round (the record's positions are those before the next)
    moving = sc.motion or any(q.kind == "drive" for q in sc.perturbations)
    pos = _device_positions(swarm, r, initial, moving)
    alive = _alive(swarm.rounds[r])
    if alive.shape[0] != pos.shape[0]:
        alive = np.ones(pos.shape[0], bool)
    return pos, alive


def _round_inputs(p, sc, swarm, initial, r):
    rec = swarm.rounds[r]
    pos, alive = _where_and_alive(sc, swarm, initial, r)
    o = _rows(output_value(rec, p.actuator, p.element), alive)
    return pos[alive], o


def _truth(p, sc, reader, r, pos, o, frozen=None):
    """(true values at pos, range of the truth over the manifold, covariate, label)."""
    cov, label, cov_fn = _covariate(p, sc, r, pos, o)
    if p.truth == "covariate":
        c = cov if cov is not None else np.full(len(pos), np.nan)
        if p.kind == "boolean":
            thr = p.spec.threshold if p.spec.threshold is not None else 0.0
            return (c < thr).astype(float), 1.0, cov, label
        mesh_cov = cov_fn(reader.mesh_positions(r)) if cov_fn is not None else c
        return c, M.value_range(mesh_cov), cov, label
    values = output_value(frozen if frozen is not None else reader.trace.rounds[r], p.actuator,
                          p.element)
    truth = reader.read(values, r, pos)
    if cov is None and label == "reference value":
        cov = truth
    return truth, (M.value_range(values) if not isinstance(values, tuple) else np.nan), cov, label


def _edges(p, cov, sc=None):
    if cov is None:
        return None
    try:
        return M.bin_edges(cov, p.spec.bins, p.spec.bin_width)
    except M.TooManyBins as e:
        raise _bin_error(p, sc, e) from None


def _bin_error(p, sc, e):
    from ..language.errors import ScenarioError

    if sc is None:
        return ScenarioError(str(e), key="bin_width")
    idx = next((i for i, o in enumerate(sc.outputs) if o is p.spec), None)
    key = ("outputs",) if idx is None else ("outputs", idx, "bin_width")
    return sc.error(str(e), key, hint="use a wider bin_width, or bins = N")


def _scalar(p, sc, setup, swarm, initial, reader, reader2, settled, R):
    per, self_per = [], []
    for r in range(R):
        pos, o = _round_inputs(p, sc, swarm, initial, r)
        truth, rng_, cov, label = _truth(p, sc, reader, r, pos, o)
        per.append(M.scalar_errors(o, truth, rng_))
        if reader2 is not None and p.truth == "reference":
            self_per.append(M.scalar_errors(reader2.at(r, pos, p.actuator, p.element), truth, rng_))
    last = per[-1]
    unc = dict(self_per[-1]) if self_per else ({k: 0.0 for k in SCALAR_KEYS}
                                                if p.truth == "covariate" else {})
    if self_per:
        # beside an agreement, the uncertainty is the reference's disagreement
        unc["infinite_agreement"] = 1.0 - unc["infinite_agreement"]
    edges = _edges(p, cov, sc)
    bins = M.scalar_bins(cov, o, truth, edges) if edges is not None else []
    settle, s_err, s_ref = _settle(p, sc, setup, swarm, initial, reader, settled, R,
                                   _scalar_err)
    out = {k: last[k] for k in SCALAR_KEYS}
    out.update(
        reference_self_error=unc.get("mean_relative_error") if unc else None,
        reference_uncertainty={k: unc.get(k) for k in SCALAR_KEYS} if unc else {},
        reference_range=rng_, settle_rounds=settle, tolerance=p.spec.tolerance,
        truth=p.truth, covariate=p.spec.covariate if cov is not None else None,
        covariate_label=label, bins=bins, devices=int(len(o)),
        distance_like=distance_like(p, cov, truth, label))
    ser = {k: [d[k] for d in per] for k in SCALAR_KEYS}
    for k in SCALAR_KEYS:
        if self_per:
            ser["reference_" + k] = [d[k] for d in self_per]
    if s_err:
        ser["settle_error"], ser["reference_settle_error"] = s_err, s_ref
    arr = _arrays(p, reader, R, pos, o, truth, cov, sc)
    return out, ser, arr


def _scalar_err(o, target, rng_) -> float:
    return M.settle_error(o, target, rng_)


def _boolean_err(o, target, _rng) -> float:
    return 1.0 - M.boolean_agreement(o, target)


def _settle(p, sc, setup, swarm, initial, reader, settled, R, err_fn):
    """Rounds to settle after the start and after each perturbation
    (``metrics.settle_epoch``; criterion in docs/report-schema.md).

    The swarm and the reference (read at the same device positions) are
    each measured against their *own* settled value, their value at the
    epoch's last round: the count is the rounds until the distance from it
    (``metrics.settle_distance``) stays within ``tolerance`` to the epoch's
    end, and an epoch that did not then hold still for ``hold`` rounds never
    converged (rounds null). Both distances are relative to the same scale,
    the range of the epoch's settled truth. ``final_error`` says how far
    the settled swarm is from that truth (after a source move, the
    reference re-run from scratch with the source where it ends).
    """
    # With motion, or a device driven along a path, the answer itself keeps
    # moving: there is no settled state to reach, so no settle time is given.
    if sc.motion or any(q.kind == "drive" for q in sc.perturbations):
        return [], [], []
    pert = {q.round: q.kind for q in sc.perturbations}
    lo, hi = setup.manifold.bounds()
    # the O(diameter / c) scale: rounds to cross the manifold at one hop a round
    bound = int(math.ceil(float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)))
                          / setup.radius))
    boolean = p.kind == "boolean"
    out, all_errs, all_ref = [], [], []
    for start, stop in M.epochs(R, sc.perturbation_rounds()):
        frozen = settled[start].rounds[-1] if start in settled else reader.trace.rounds[stop - 1]
        alive_end, o_end, ref_end, pos_end = _device_round(p, sc, swarm, initial, reader, stop - 1)
        if p.truth == "covariate":
            target, scale, _, _ = _truth(p, sc, reader, stop - 1, pos_end, o_end[alive_end])
        else:
            target, scale, _, _ = _truth(p, sc, reader, stop - 1, pos_end, o_end[alive_end],
                                         frozen=frozen)
        if boolean:
            scale = 1.0
        errs, ref_errs = [], []
        for r in range(start, stop):
            alive, o, ref_now, _ = _device_round(p, sc, swarm, initial, reader, r)
            m = alive & alive_end
            errs.append(M.settle_distance(o[m], o_end[m], scale, boolean=boolean))
            ref_errs.append(M.settle_distance(ref_now[m], ref_end[m], scale, boolean=boolean,
                                              reference=True))
        hold = M.hold_rounds(stop - start, bound)
        sw = M.settle_epoch(errs, p.spec.tolerance, hold)
        rf = M.settle_epoch(ref_errs, p.spec.tolerance, hold)
        out.append({"after_round": start, "perturbation": pert.get(start) if start else None,
                    "rounds": sw["rounds"], "reference_rounds": rf["rounds"],
                    "converged": sw["converged"], "reference_converged": rf["converged"],
                    "stable_rounds": sw["stable_rounds"],
                    "reference_stable_rounds": rf["stable_rounds"], "hold_rounds": hold,
                    "epoch_rounds": stop - start, "diameter_hops": bound,
                    "final_error": err_fn(o_end[alive_end], target, scale)})
        all_errs += errs
        all_ref += ref_errs
    return out, all_errs, all_ref


def _device_round(p, sc, swarm, initial, reader, r):
    """(alive mask, output, reference at the devices, positions of the live
    ones) of round r over every device row, so that two rounds of one epoch
    line up device by device."""
    rec = swarm.rounds[r]
    pos, alive = _where_and_alive(sc, swarm, initial, r)
    o = np.asarray(output_value(rec, p.actuator, p.element), float)
    ref = np.full(pos.shape[0], np.nan)
    ref[alive] = reader.at(r, pos[alive], p.actuator, p.element)
    return alive, o, ref, pos[alive]


def _boolean(p, sc, setup, swarm, initial, reader, reader2, settled, R):
    ag, self_ag, pooled = [], [], []
    window = _window(R, last_only=False)
    for r in range(R):
        pos, o = _round_inputs(p, sc, swarm, initial, r)
        truth, _, cov, label = _truth(p, sc, reader, r, pos, o)
        ag.append(M.boolean_agreement(o, truth))
        if r in window and cov is not None:
            pooled.append((cov, o, truth))
        if reader2 is not None and p.truth == "reference":
            r2 = reader2.at(r, pos, p.actuator, p.element)
            self_ag.append(M.boolean_agreement(M.ref_truthy(r2), truth))
    edges = _edges(p, cov, sc)
    bins = M.boolean_bins(cov, o, truth, edges) if edges is not None else []
    pooled_bins = []
    if edges is not None and pooled:
        # Fig. 23c pools every measurement over time: the last quarter here
        c, oo, tt = (np.concatenate([x[i] for x in pooled]) for i in range(3))
        pooled_bins = M.boolean_bins(c, oo, tt, _edges(p, c, sc))
    self_err = (1.0 - self_ag[-1]) if self_ag else (0.0 if p.truth == "covariate" else None)
    settle, s_err, s_ref = _settle(p, sc, setup, swarm, initial, reader, settled, R,
                                   _boolean_err)
    out = {"agreement": ag[-1], "reference_self_error": self_err,
           "reference_uncertainty": {"agreement": self_err},
           "settle_rounds": settle,
           "tolerance": p.spec.tolerance, "truth": p.truth,
           "covariate": p.spec.covariate if cov is not None else None,
           "covariate_label": label, "bins": bins, "pooled_bins": pooled_bins,
           "pooled_rounds": [window.start, window.stop - 1], "devices": int(len(o))}
    ser = {"agreement": ag, "disagreement": [1 - a for a in ag]}
    if s_err:
        ser["settle_error"], ser["reference_settle_error"] = s_err, s_ref
    if self_ag:
        ser["reference_disagreement"] = [1 - a for a in self_ag]
    return out, ser, _arrays(p, reader, R, pos, o, truth, cov, sc)


def _vector(p, sc, setup, swarm, initial, reader, reader2, settled, R):
    per, self_per = [], []
    for r in range(R):
        pos, o = _round_inputs(p, sc, swarm, initial, r)
        truth = reader.at(r, pos, p.actuator, p.element)
        per.append(M.vector_errors(o, truth))
        if reader2 is not None:
            self_per.append(M.vector_errors(reader2.at(r, pos, p.actuator, p.element), truth))
    out = _vector_summary(per, self_per, R, last_only=not sc.motion)
    out["devices"] = int(pos.shape[0])
    ser = {k: [d[k] for d in per] for k in ("mean_angle_error", "magnitude_ratio", "rms")}
    if self_per:
        ser["reference_mean_angle_error"] = [d["mean_angle_error"] for d in self_per]
    return out, ser, _arrays(p, reader, R, pos, M.as_matrix(o), M.as_matrix(truth), None)


def _window(R: int, last_only: bool) -> range:
    return range(R - 1, R) if last_only else range(R - max(1, math.ceil(R / 4)), R)


def _nanmean(xs) -> float:
    a = np.array([np.nan if x is None else x for x in xs], float)
    return float(np.nanmean(a)) if np.isfinite(a).any() else float("nan")


def _vector_summary(per, self_per, R, last_only):
    w = _window(R, last_only)
    out = {k: _nanmean([per[r][k] for r in w])
           for k in ("mean_angle_error", "magnitude_ratio", "rms")}
    unc = {k: _nanmean([self_per[r][k] for r in w]) for k in ("mean_angle_error", "rms")} \
        if self_per else {}
    if self_per:
        unc["magnitude_ratio"] = abs(_nanmean([self_per[r]["magnitude_ratio"] for r in w]) - 1)
    out["reference_self_error"] = unc.get("mean_angle_error")
    out["reference_uncertainty"] = unc
    return out


def _motion(p, sc, setup, swarm, initial, reader, reader2, settled, R):
    rng = setup.rngs["projections"]
    seed = int(rng.integers(2 ** 32))
    mass = _mesh_mass(reader)
    mass2 = _mesh_mass(reader2) if reader2 is not None else None
    w, w_self, per, self_per = [], [], [], []
    for r in range(R):
        rec = swarm.rounds[r]
        alive = _alive(rec)
        robots = np.asarray(rec.positions, float)[alive]
        matter = _matter_after(reader, r)
        # the same projections every round, so the curve's wiggle is the matter's
        w.append(M.sliced_wasserstein(robots, matter, np.random.default_rng(seed), 32,
                                      None, mass))
        pos, o = _round_inputs(p, sc, swarm, initial, r)
        truth = reader.at(r, pos, p.actuator, p.element)
        per.append(M.vector_errors(o, truth))
        if reader2 is not None:
            matter2 = _matter_after(reader2, r)
            w_self.append(M.sliced_wasserstein(matter2, matter, np.random.default_rng(seed),
                                               32, mass2, mass))
            self_per.append(M.vector_errors(reader2.at(r, pos, p.actuator, p.element), truth))
    win = _window(R, last_only=False)
    out = _vector_summary(per, self_per, R, last_only=False)
    lo, hi = setup.manifold.bounds()
    diameter = float(np.linalg.norm(np.asarray(hi) - np.asarray(lo)))
    out["wasserstein"] = _nanmean([w[r] for r in win])
    out["wasserstein_relative"] = out["wasserstein"] / diameter
    out["reference_self_error"] = _nanmean([w_self[r] for r in win]) if w_self else None
    out["reference_uncertainty"] = {**out["reference_uncertainty"],
                                    "wasserstein": out["reference_self_error"]}
    out["summary_rounds"] = [win.start, win.stop - 1]
    out["devices"] = int(pos.shape[0])
    ser = {"wasserstein": w, "mean_angle_error": [d["mean_angle_error"] for d in per],
           "magnitude_ratio": [d["magnitude_ratio"] for d in per]}
    if w_self:
        ser["reference_wasserstein"] = w_self
    rec = swarm.rounds[R - 1]
    arr = {"positions": np.asarray(rec.positions, float)[_alive(rec)],
           "output": M.as_matrix(o), "truth": M.as_matrix(truth), "covariate": None,
           "mesh_positions": np.asarray(reader.trace.rounds[R - 1].positions, float),
           "mesh_values": M.as_matrix(output_value(reader.trace.rounds[R - 1], p.actuator, p.element))}
    return out, ser, arr


def _matter_after(reader, r: int) -> np.ndarray:
    """Where the matter stands after round r, just before round r + 1 — as
    the swarm's records place the robots (after any displace due then)."""
    moved = reader.trace.info.get("moved_before", {})
    if r + 1 in moved:
        return np.asarray(moved[r + 1], float)
    return np.asarray(reader.trace.rounds[r].positions, float)


def _mesh_mass(reader) -> np.ndarray | None:
    """The matter each mesh point carries: its initial measure weight."""
    return None if reader is None else reader.mass


def _arrays(p, reader, R, pos, o, truth, cov, sc=None):
    """The last round's arrays for the pictures. With a covariate truth the
    left panel shows that truth over the mesh points (the reference's own
    value, e.g. of an id-elected leader, would mislead)."""
    mesh_pos = reader.mesh_positions(R - 1) if not reader.motion else \
        np.asarray(reader.trace.rounds[R - 1].positions, float)
    values = output_value(reader.trace.rounds[R - 1], p.actuator, p.element)
    label = "reference"
    if sc is not None and p.truth == "covariate" and not isinstance(o, tuple):
        _, _, fn = _covariate(p, sc, R - 1, pos, o)
        if fn is not None:
            c = fn(mesh_pos)
            values = (c < (p.spec.threshold or 0.0)).astype(float) if p.kind == "boolean" \
                else c
            label = "true value"
    return {"positions": pos, "output": o, "truth": truth, "covariate": cov,
            "mesh_positions": mesh_pos, "mesh_label": label,
            "mesh_values": M.as_matrix(values) if isinstance(values, tuple) else values}
