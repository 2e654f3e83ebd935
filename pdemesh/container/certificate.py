"""The convergence certificate of a container design (docs/theory.md, "The convergence
certificate").

A design found on the study mesh is re-analysed on meshes with ``factors`` times the triangles
(every element size, the boundary grading's included, shrinks by sqrt(factor)):

- "linear": geometrically linear, the study's material (the analysis the constraints of an
  elastic or elasto-plastic study come from, with the linear buckling factor), native on
  every mesh, CalculiX on the meshes of ``calculix_factors``;
- "nonlinear": corotational large rotations with J2 plasticity (the paper's analysis), native
  on every mesh, CalculiX (NLGEOM) on ``calculix_nonlinear_factors``;
- "imperfect +/-": the nonlinear elasto-plastic analysis of the wall with its first linear
  buckling mode added as a geometric imperfection of plus and minus ``imperfection`` times
  the wall thickness (the knock-down of a shell depends on the sign: inward and outward
  dimples), loaded up to ``reserve`` times the design load (native; CalculiX has no
  imperfection input here). Its ``load carried`` is the largest load factor reached.

One row per (mesh, backend, analysis) holds the values the constraints bound (the checked
outputs, ``Certificate.checked``: what each inequality constraint bounds, the mass and the
final cases' required values) and every output of every load case, ``<case>.<output>``
(``Certificate.cases``, by case): the in-loop cases in every row that analyses the wall
(linear and nonlinear, both codes), the final cases in the native linear rows, where they run.
A value a row did not compute (a final case elsewhere, any case in the imperfect rows, a
failed analysis) is missing (NaN), never 0. The verdict judges the checked outputs alone; the
other case outputs are shown for the reader. The verdict, with the tolerances of the
acceptance rules:

- mesh convergence: every constrained value changes by less than ``mesh_tol`` (3 %) between
  the two finest meshes, native solver, linear and nonlinear;
- a second code: native and CalculiX agree within ``backend_tol`` (5 %) on the finest mesh
  both ran (nonlinear: on the nonlinear-to-linear ratio, see below);
- the imperfect wall carries the full design load (load carried >= 1) on every mesh, with
  either sign of the imperfection;
- every inequality constraint holds on the finest mesh (native, linear): the value it bounds
  (the true maximum stress, the lowest buckling factor) against its limit. An active
  constraint met on the study mesh can miss its limit once the mesh converges, although the
  2x -> 4x change stays well inside ``mesh_tol``: that change says the value has settled, not
  that the design meets its requirement;
- every analysis converged and no design check failed;
- every requirement of a final load case (``when = "final"``: the crush test's least peak
  over its imperfections, say) holds on every mesh (:mod:`pdemesh.container.requirements`);
  those cases run in each mesh's native linear row.

CalculiX's rows run beside the native ones: one after the other on a thread of their own, each
on a model of its own, while the native rows go on (ccx is a separate process, so the two use
both cores; the values do not depend on it). CalculiX runs its linear analysis on the study
mesh and the 2x mesh, its buckling and NLGEOM analyses on the study mesh (``calculix_factors``,
``calculix_buckling_factors``, ``calculix_nonlinear_factors``). Native and CalculiX values are
compared on the finest mesh both ran; for the nonlinear analysis the compared quantity is its
effect, the ratio of the nonlinear to the linear value of each code on one mesh, because the
codes' static discretisation gap (the same in both analyses) is what the linear rows on the
finer mesh check. On the default study (16k triangles) ccx takes 76 s for linear plus buckling
and 73 s for NLGEOM on the study mesh, about 70 s for the linear analysis on 2x, but more than
15 min for *BUCKLE and 5 min for NLGEOM on 2x (ccx 2.20, SPOOLES, one thread; native: seconds).
"""

from __future__ import annotations

import contextlib
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from pdemesh.container.loadcases import output_names
from pdemesh.container.requirements import (
    final_requirements,
    requirement_checks,
    requirement_outputs,
)
from pdemesh.errors import DesignError

MESH_TOL = 0.03  # relative change between the two finest meshes (the acceptance rule)
BACKEND_TOL = 0.05  # native against CalculiX on the finest common mesh (the acceptance rule)
IMPERFECTION = 0.5  # amplitude of the first-mode imperfection, in wall thicknesses
RESERVE = 1.5  # the imperfect wall is loaded to this multiple of the design load
# CalculiX's linear analyses run on the study mesh and the 2x mesh, its buckling and NLGEOM
# analyses on the study mesh: ccx's peak stresses need the finer mesh (S6 expanded into solids,
# 5.1 % above native on the default study mesh, 3.8 % on 2x, 1.8 % on 4x), and on 2x its
# *BUCKLE takes > 15 min and its NLGEOM 5 min (native: 11 s and 12 s)
CALCULIX_FACTORS = (1, 2)
HEARTBEAT = 30.0  # s: a case still running is reported at least this often (on and off a TTY)


@dataclass
class Certificate:
    """The certificate's table (one row per analysis) and its verdict."""

    table: pd.DataFrame
    checks: list[dict] = field(default_factory=list)
    # load paths of the nonlinear analyses that have one: "mesh, analysis" ->
    # {"load_factor": [...], "max_displacement": [...] (m)}
    paths: dict = field(default_factory=dict)
    checked: list[str] = field(default_factory=list)  # the outputs the verdict judges
    cases: dict = field(default_factory=dict)  # load case -> its outputs, <case>.<output>

    @property
    def passed(self) -> bool:
        return all(c["passed"] for c in self.checks)

    def to_dict(self) -> dict:
        return {"table": self.table.to_dict("records"), "checks": self.checks,
                "passed": self.passed, "paths": self.paths, "checked": self.checked,
                "cases": self.cases}


def checked_outputs(schema) -> list[str]:
    """The outputs a certificate follows: what each inequality constraint bounds (its true
    value, e.g. the maximum stress and not its KS bound) and the mass."""
    out = [c.shows or c.output for c in schema.inequalities]
    return list(dict.fromkeys(out + [schema.objective]))


def case_outputs(model) -> dict[str, list[str]]:
    """Every output of each load case of the model, ``<case>.<output>`` by case name (the
    schema's names, without the limits): every row shows them, the verdict judges none that
    :func:`checked_outputs` and the requirements do not name."""
    return {c.name: output_names([c]) for c in model.spec.load_cases}


def refined_config(cfg, factor: float):
    """The study's mesh with ``factor`` times the triangles, all element sizes / sqrt(factor)."""
    m = cfg.mesh
    k = float(np.sqrt(factor))
    changes = {"n_triangles": int(round(m.n_triangles * factor)),
               "boundary_fraction": m.boundary_fraction / k}
    if m.rows is not None:
        changes["rows"] = int(round((m.rows - 1) * k)) + 1
    if m.columns is not None:
        changes["columns"] = int(round(m.columns * k))
    return cfg.with_mesh(**changes)


def _label(f: float) -> str:
    return "study" if f == 1 else f"{f:g}x"


def _row(model, x, label, backend, analysis, outputs, estimate=None,
         buckling: bool = True) -> dict:
    """One (mesh, backend, analysis) row; the final load cases run in the native linear row
    alone (their crushes are the slow part, and CalculiX has no perturbation load)."""
    t0 = time.perf_counter()
    row = {"mesh": label, "backend": backend, "analysis": analysis}
    study = model.spec.analysis
    kind = "nonlinear" if analysis == "nonlinear" else (
        "elastoplastic" if study == "nonlinear" else study)
    final = analysis == "linear" and backend == "native"
    try:
        info = model.analyse(x, backend=backend, analysis=kind,
                             with_buckling=analysis == "linear" and buckling,
                             buckling_estimate=estimate, final=final).info
        row["triangles"] = info["n_triangles"]
        row.update({k: info.get(k) for k in outputs})
        row["_limits"] = {c.limit: info.get(c.limit) for c in model.schema.inequalities}
        row["_limits"].update({lim: info.get(lim) for _, _, lim in final_requirements(model)})
        row["status"] = "ok"
    except DesignError as exc:
        row.update(triangles=model.base_mesh.n_triangles, status=f"failed: {exc}")
    row["analysis seconds"] = time.perf_counter() - t0
    return row


SIGNS = (1, -1)  # both signs of the mode: the knock-down of a shell depends on the sign


def imperfect_label(amplitude: float, sign: int) -> str:
    """The certificate's analysis name of one imperfect run, e.g. ``imperfect +0.5 t``."""
    return f"imperfect {'+' if sign > 0 else '-'}{amplitude:g} t, nonlinear"


def _imperfect_rows(model, x, label, outputs, amplitude: float, reserve: float,
                    signs=SIGNS) -> list[dict]:
    """The nonlinear elasto-plastic analyses of the wall with its first buckling mode (native,
    linear) added at +-``amplitude`` wall thicknesses, loaded to ``reserve`` times the load.

    The mode is computed once and its sign fixed by :func:`~pdemesh.shell.model.normalise_modes`
    (largest translation positive), so ``+`` and ``-`` name the same shapes run to run."""
    from dataclasses import replace

    from pdemesh.shell import buckle, imperfect, solve

    def row_for(sign):
        return {"mesh": label, "backend": "native", "analysis": imperfect_label(amplitude, sign)}

    t0 = time.perf_counter()
    try:
        a = model.analyse(x, backend="native", analysis="nonlinear", fe=False)
        d, wall = a.design, a.mesh
        base = model.shell_model(wall, model.wall_thickness(d, wall),
                                 "nonlinear")
        mode = buckle(base, n_modes=1, membrane=model.spec.membrane,
                      count_negative=False).modes[0]
    except (DesignError, np.linalg.LinAlgError, ValueError) as exc:
        seconds = time.perf_counter() - t0
        return [{**row_for(s), "triangles": model.base_mesh.n_triangles,
                 "status": f"failed: {exc}", "analysis seconds": seconds} for s in signs]
    t = float(np.min(base.thickness))  # the thinnest wall sets the imperfection
    shared = (time.perf_counter() - t0) / len(signs)  # the mode's cost, split between the rows
    rows = []
    for sign in signs:
        t0 = time.perf_counter()
        row = row_for(sign)
        try:
            shell = imperfect(replace(base, loads=reserve * base.loads), mode,
                              sign * amplitude * t)
            res = solve(shell, geometry="nonlinear", layers=model.spec.layers,
                        load_steps=max(model.spec.load_steps, 4), membrane=model.spec.membrane)
            row["triangles"] = wall.n_triangles
            # only the mass: the stresses here belong to the reserve load, not the design load
            row.update({k: a.info.get(k) for k in outputs})
            row["load carried"] = float(res.load_factor * reserve)
            if res.path is not None and len(res.path):
                row["_path"] = {"load_factor": (res.path["load_factor"] * reserve).tolist(),
                                "max_displacement": res.path["max_displacement"].tolist()}
            carried = row["load carried"] >= 1.0
            row["status"] = "ok" if carried else f"failed: {res.message}"
        except (DesignError, np.linalg.LinAlgError, ValueError) as exc:
            row.update(triangles=wall.n_triangles, status=f"failed: {exc}")
        row["analysis seconds"] = shared + time.perf_counter() - t0
        rows.append(row)
    return rows


@contextlib.contextmanager
def heartbeat(tell, case: str, every: float | None = None):
    """While the block runs, tell ``"<case>: running, <elapsed> s"`` every ``every`` seconds
    (default ``HEARTBEAT``) from a daemon thread, so that a long CalculiX or native analysis
    never leaves the terminal or a log file silent."""
    every = HEARTBEAT if every is None else every
    done = threading.Event()
    t0 = time.perf_counter()

    def beat():
        while not done.wait(every):
            tell(f"{case}: running, {time.perf_counter() - t0:.0f} s")

    thread = threading.Thread(target=beat, name="certificate-heartbeat", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()


@dataclass(frozen=True)
class _Case:
    """One (mesh, backend, analysis) row of the certificate: ``run`` analyses it (on ``model``,
    or on a model of its own built from the configuration) and tells its progress."""

    cfg: object
    model_type: type
    factor: float
    backend: str
    analysis: str
    outputs: list
    estimate: float | None
    buckling: bool

    def run(self, x, tell, model=None) -> dict:
        if model is None:
            cfg = self.cfg if self.factor == 1 else refined_config(self.cfg, self.factor)
            model = self.model_type(cfg)
        label = _label(self.factor)
        case = f"{label} mesh, {self.backend}, {self.analysis}"
        tell(f"{case} ...")
        with heartbeat(tell, case):
            row = _row(model, x, label, self.backend, self.analysis, self.outputs,
                       self.estimate, self.buckling)
        tell(f"{case}: {row['status'].partition(':')[0]} ({row['analysis seconds']:.0f} s)")
        return row


def certify(model, x, *, factors=(1, 2, 4), backends=("native", "calculix"),
            calculix_factors=CALCULIX_FACTORS, calculix_buckling_factors=(1,),
            calculix_nonlinear_factors=(1,), analyses=("linear", "nonlinear"),
            imperfection: float | None = IMPERFECTION, reserve: float = RESERVE,
            mesh_tol: float = MESH_TOL, backend_tol: float = BACKEND_TOL,
            progress=None) -> Certificate:
    """Re-analyse design x of a ContainerModel on refined meshes, with each backend and
    analysis (see the module docstring); ``imperfection`` None leaves the imperfect rows out;
    ``calculix_factors`` the meshes CalculiX's linear analyses run on,
    ``calculix_buckling_factors`` and ``calculix_nonlinear_factors`` those its buckling and
    NLGEOM analyses run on (subsets of ``factors``; factors outside it are ignored);
    ``progress(text)`` is told of each case as it starts and as it ends."""
    checked = checked_outputs(model.schema) + requirement_outputs(model)
    cases = case_outputs(model)
    outputs = list(dict.fromkeys(checked + [o for names in cases.values() for o in names]))
    tell = progress or (lambda text: None)
    ccx_at = {f for f in factors if f in set(calculix_factors) | set(calculix_buckling_factors)}
    ccx_buckle_at = set(calculix_buckling_factors)
    ccx_nonlinear_at = set(calculix_nonlinear_factors)
    rows: list = []  # rows, and futures of the CalculiX rows, in the table's order
    # CalculiX runs beside the native analyses: its rows go, one after the other, to a
    # thread that waits on the ccx process (the second core) while this thread computes the
    # native ones; each runs on a model of its own, as soon as its native estimate is known
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="certificate-ccx") as ccx:
        for f in factors:
            m = model if f == 1 else type(model)(refined_config(model.cfg, f))
            for analysis in analyses:
                native = None
                for backend in backends:
                    if backend == "calculix" and (
                            f not in ccx_nonlinear_at if analysis == "nonlinear"
                            else f not in ccx_at):
                        continue
                    estimate = native.get("buckling_factor") if native else None
                    buckling = not (backend == "calculix" and f not in ccx_buckle_at)
                    case = _Case(model.cfg, type(model), f, backend, analysis, outputs, estimate,
                                 buckling)
                    if backend == "calculix":
                        rows.append(ccx.submit(case.run, x, tell))
                        continue
                    native = case.run(x, tell, m)
                    rows.append(native)
            if imperfection is not None and "native" in backends:
                case = f"{_label(f)} mesh, native, imperfect +-{imperfection:g} t"
                tell(f"{case} ...")
                with heartbeat(tell, case):
                    more = _imperfect_rows(m, x, _label(f), outputs, imperfection, reserve)
                for row in more:
                    tell(f"{_label(f)} mesh, native, {row['analysis']}: "
                         f"{row['status'].partition(':')[0]} ({row['analysis seconds']:.0f} s)")
                rows += more
        rows = [r.result() if isinstance(r, Future) else r for r in rows]
    paths = {f"{r['mesh']}, {r['analysis']}": r.pop("_path") for r in rows if "_path" in r}
    limits = [r.pop("_limits") for r in rows if "_limits" in r]
    table = pd.DataFrame(rows)
    checks = _checks(table, checked, factors, backends, mesh_tol, backend_tol)
    checks += limit_checks(table, model.schema, limits[0] if limits else {},
                           _label(max(factors)))
    checks += requirement_checks(table, model, limits[0] if limits else {})
    return Certificate(table, checks, paths, checked, cases)


def limit_checks(table, schema, limits: dict, finest: str) -> list[dict]:
    """Each inequality constraint against its limit on the ``finest`` mesh (native, linear):
    the value the constraint bounds (``Constraint.shows``, else its output) and the limit
    value in ``limits`` (output name -> value, as the analyses report them)."""
    sel = table[(table["mesh"] == finest) & (table["backend"] == "native")
                & (table["analysis"] == "linear") & (table["status"] == "ok")]
    out = []
    for c in schema.inequalities:
        shown, lim = c.shows or c.output, limits.get(c.limit)
        if not len(sel) or shown not in sel or lim is None or pd.isna(sel[shown].iloc[0]):
            continue
        v = float(sel[shown].iloc[0])
        held = v >= lim if c.sense == ">=" else v <= lim
        margin = (v - lim) / abs(lim) if c.sense == ">=" else (lim - v) / abs(lim)
        out.append({"check": f"{shown} holds its limit on the finest mesh ({finest}, native, "
                             f"linear): {v:.6g} {c.sense} {lim:.6g}; margin",
                    "value": float(margin), "limit": 0.0, "passed": bool(held)})
    return out


def _rel(a, b) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def _value(ok, mesh, backend, analysis, k):
    sel = ok[(ok["mesh"] == mesh) & (ok["backend"] == backend) & (ok["analysis"] == analysis)]
    return float(sel[k].iloc[0]) if len(sel) and pd.notna(sel[k].iloc[0]) else None


def _backend_checks(ok, analysis, outputs, labels, backend_tol) -> list[dict]:
    """Native against CalculiX for one analysis, each output on the finest mesh where both
    have it. Linear: the values. Nonlinear: the effect of the nonlinearity, the ratio of the
    nonlinear to the linear value of each code on one mesh (the codes' static discretisation
    gap, the same in both analyses, is checked by the linear rows on the finer mesh)."""
    out = []
    for k in outputs:
        if analysis != "linear" and k == "mass":
            continue  # the same mass in every analysis
        pairs = []
        for m in labels:
            vals = {b: _value(ok, m, b, analysis, k) for b in ("native", "calculix")}
            if analysis != "linear":
                lin = {b: _value(ok, m, b, "linear", k) for b in ("native", "calculix")}
                vals = {b: (v / lin[b] if v is not None and lin[b] else None)
                        for b, v in vals.items()}
            if None not in vals.values():
                pairs.append((m, vals))
        if not pairs:
            continue
        m, vals = pairs[-1]
        diff = _rel(vals["calculix"], vals["native"])
        what = "" if analysis == "linear" else " / linear"
        out.append({"check": f"{k}{what}: CalculiX against native ({m}, {analysis})",
                    "value": float(diff), "limit": backend_tol,
                    "passed": bool(diff < backend_tol)})
    return out


def _checks(table, outputs, factors, backends, mesh_tol, backend_tol) -> list[dict]:
    checks = [{"check": "every analysis converged", "passed": bool((table["status"] == "ok")
                                                                    .all()),
               "detail": "; ".join(f"{r.mesh} {r.backend} {r.analysis}: {r.status}"
                                   for r in table.itertuples() if r.status != "ok")}]
    labels = [_label(f) for f in factors]
    ok = table[table["status"] == "ok"]
    for analysis in ("linear", "nonlinear"):
        native = ok[(ok["backend"] == "native") & (ok["analysis"] == analysis)].set_index("mesh")
        if len(labels) >= 2 and set(labels[-2:]) <= set(native.index):
            fine, coarse = native.loc[labels[-1]], native.loc[labels[-2]]
            for k in outputs:
                if pd.isna(fine[k]) or pd.isna(coarse[k]):
                    continue  # e.g. no buckling factor in a nonlinear row
                change = _rel(coarse[k], fine[k])
                checks.append({"check": f"{k}: change {labels[-2]} -> {labels[-1]} (native, "
                                        f"{analysis})",
                               "value": float(change), "limit": mesh_tol,
                               "passed": bool(change < mesh_tol)})
        if "calculix" in backends and "native" in backends:
            checks += _backend_checks(ok, analysis, outputs, labels, backend_tol)
    if "load carried" in table:
        imp = table[table["load carried"].notna()]
        if len(imp):
            low = float(imp["load carried"].min())
            kinds = " and ".join(dict.fromkeys(imp["analysis"]))
            checks.append({"check": f"the imperfect wall ({kinds}) carries "
                                    f"the design load: lowest load factor reached {low:.3g} "
                                    f"(loaded to {RESERVE:g})",
                           "passed": low >= 1.0})
    return checks
