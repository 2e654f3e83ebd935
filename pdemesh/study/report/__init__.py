"""Study reports from the log alone: ``report.md`` and a self-contained ``report.html``.

:func:`write_report` assembles the sections; :mod:`.document` builds Markdown and HTML,
:mod:`.tables` the tables (display units and names from the model's schema), :mod:`.plots`
the matplotlib figures, :mod:`.renders` the re-analysis of start and optimum (pyvista renders,
quality histogram, VTU files), :mod:`.testmachine` the optimum's force against travel.
"""

from __future__ import annotations

import datetime as _dt
import sqlite3
from pathlib import Path

import pandas as pd

from pdemesh.study.log import corrupt
from pdemesh.study.progress import DEFAULT_FEAS_TOL
from pdemesh.study.reader import StudyResults
from pdemesh.study.report import plots, tables, testmachine
from pdemesh.study.report.document import Document
from pdemesh.study.report.inputs import model_inputs
from pdemesh.study.report.renders import profiles
from pdemesh.study.report.renders import renders as render_designs
from pdemesh.study.summary import best_run, feasible
from solvers import Status

__all__ = ["write_report"]


def _study_tol(meta: dict) -> float:
    opt = (meta.get("config") or {}).get("optimize") or {}
    tol = opt.get("tol") if isinstance(opt, dict) else None
    return float(tol) if isinstance(tol, int | float) and tol > 0 else DEFAULT_FEAS_TOL


def _summary(doc: Document, meta: dict, runs: list[dict], ev: pd.DataFrame) -> None:
    created = meta.get("created")
    when = _dt.datetime.fromtimestamp(created).isoformat(timespec="seconds") if created else "-"
    doc.heading("Summary")
    doc.table(pd.DataFrame([
        {"item": "study file", "value": meta.get("source")},
        {"item": "kind", "value": meta.get("kind")},
        {"item": "model", "value": meta.get("model_type")},
        {"item": "created", "value": when},
        {"item": "git revision", "value": meta.get("git_revision") or "-"},
        {"item": "evaluations logged", "value": len(ev)},
        {"item": "failed evaluations", "value": int((ev["status"] != Status.OK).sum()) if len(ev)
         else 0},
        {"item": "runs", "value": ", ".join(r["run"] for r in runs)},
        *_verdicts(meta, runs),
    ]), "summary")


def _verdicts(meta: dict, runs: list[dict]) -> list[dict]:
    """One summary row per optimisation run: its status, the optimiser's success, feasibility
    and, for the certified run, the certificate's verdict beside them."""
    cert = meta.get("certificate") or {}
    out = []
    for r in runs:
        if r["kind"] != "optimize":
            continue
        res = r.get("result") or {}
        if not res or "error" in res:
            text = r["status"] + (f": {res['error']}" if "error" in res else "")
        else:
            tol = tables.run_tolerance(r, DEFAULT_FEAS_TOL)
            text = (f"{r['status']}; success {'yes' if res.get('success') else 'no'}; "
                    f"{'feasible' if feasible(res, tol) else 'infeasible'} (max violation "
                    f"{res.get('max_violation', float('nan')):.3g}, tol {tol:g})")
        if cert.get("run") == r["run"]:
            text += f"; certificate {'passed' if cert.get('passed') else 'FAILED'}"
        out.append({"item": f"run {r['run']}", "value": text})
    return out


def _so_far(doc, st, runs, ev, study_tol) -> None:
    """For a run without a result (interrupted, running, error): its best feasible design so
    far, from the log."""
    for r in runs:
        if r["kind"] != "optimize" or (r.get("result") and "error" not in r["result"]):
            continue
        e = ev[ev["run"] == r["run"]] if len(ev) else ev
        if not len(e):
            continue
        tol = tables.run_tolerance(r, study_tol)
        ok = e[(e["status"] == Status.OK) & (e["max_violation"] <= tol)]
        doc.heading(f"Best feasible design so far ({r['run']}, {r['status']})", 3)
        if not len(ok):
            doc.para(f"None of its {len(e)} logged evaluations is feasible (max violation <= "
                     f"{tol:g}).", note=True)
            continue
        row = ok.loc[ok["f"].astype(float).idxmin()]
        x = [float(row[f"x.{n}"]) for n in st.names]
        meta = {**st.meta, "x0": x}
        table = tables.variables_table(meta, [], [])[["variable", "unit", "start"]]
        doc.para(f"Evaluation {int(row['index'])} of {len(e)} logged: "
                 f"{st.schema.objective_label or 'objective'} {float(row['f']):.6g}, max "
                 f"violation {float(row['max_violation']):.3g}.")
        doc.table(table.rename(columns={"start": "value"}), f"so-far-{r['run']}")


def _optimisation(doc, st, runs, ev, iters, opt_runs, study_tol, renders):
    schema = st.schema
    counts = ev["run"].value_counts().to_dict() if len(ev) else {}
    doc.heading("Optimisation runs" if len(opt_runs) != 1 else "Optimisation")
    doc.table(tables.runs_table(runs, schema, counts), "runs")
    for r in runs:
        if r["run"] in opt_runs:
            doc.para(f"{r['run']}: {r['result'].get('message', '')}")
    best = None
    if opt_runs:
        res_of = {r["run"]: r["result"] for r in runs if r["run"] in opt_runs}
        chosen = best_run([r for r in runs if r["run"] in opt_runs], study_tol)
        best, res = chosen["run"], chosen["result"]
        tol = tables.run_tolerance(chosen, study_tol)
        if feasible(res, tol):
            what = "optimum"
            doc.heading(f"Constraints at the optimum ({best})", 3)
            if len(opt_runs) > 1:
                doc.para(f"{best}: the feasible run (max violation <= its tol) with the lowest "
                         "objective; runs rank by feasibility first, then objective.")
        else:
            what = "least-violating design"
            doc.heading(f"No feasible run: constraints at the least-violating design ({best})",
                        3)
            doc.para(f"No run ended at a feasible design (max violation <= its tol). Shown: "
                     f"the one with the smallest max violation, {res.get('max_violation'):.3g}"
                     f" ({best}). It is not an optimum.", note=True)
        doc.table(tables.constraints_table(schema, res.get("constraints", [])), "constraints")
        doc.heading(f"Outputs at start and {what}", 3)
        doc.table(tables.outputs_table(schema, res.get("outputs_start", {}),
                                       res.get("outputs", {}), f"{what} ({best})"), "outputs")
        _final_cases_note(doc, res, st.meta.get("certificate"))
        for label, key in (("start", "warnings_start"), (what, "warnings")):
            for w in res.get(key) or []:
                doc.para(f"Warning ({label}): {w}.", note=True)
    logged = set(ev["run"]) if len(ev) else set()
    conv_runs = [r["run"] for r in runs if r["kind"] == "optimize" and r["run"] in logged]
    if conv_runs:  # unfinished runs too: their evaluations are in the log
        tols = {r["run"]: tables.run_tolerance(r, study_tol) for r in runs}
        plots.convergence(doc, ev, iters, conv_runs, tols, schema)
        plots.constraints(doc, ev, iters, conv_runs, schema)
    cert = st.meta.get("certificate")
    if cert:
        doc.heading(f"Convergence certificate of the {cert.get('run', '')} optimum", 3)
        verdict = "passed" if cert["passed"] else "FAILED"
        doc.para(f"The optimum re-analysed on refined meshes and with a second code: {verdict}. "
                 "Values are the constrained quantities (true maxima, not their KS bounds) and "
                 "the final load cases' required values, which the checks judge. "
                 "Analyses: linear (small displacements, the study's material, with the linear "
                 "buckling factor), nonlinear (large rotations with J2 plasticity, the paper's "
                 "analysis) and imperfect (the nonlinear analysis with the first buckling mode "
                 "added as a geometric imperfection, with both signs, loaded beyond the design "
                 "load; "
                 "'load carried' is the largest load factor it reached). '-': not computed "
                 "by that analysis.",
                 note=not cert["passed"])
        analyses, checks = tables.certificate_tables(schema, cert)
        doc.table(analyses, "certificate")
        _certificate_cases(doc, schema, cert)
        doc.table(checks, "certificate-checks")
        if cert.get("paths"):
            plots.load_paths(doc, cert["paths"])
    if best is not None:
        designs = [("start", st.meta.get("x0")),
                   ("optimum" if what == "optimum" else "least-violating", res_of[best]["x"])]
        profiles(doc, st.meta, designs)
        analyses = None
        if renders:
            doc.heading("Renders and VTU files")
            analyses = render_designs(doc, st.meta, designs)
        testmachine.section(doc, st.meta, designs[-1], analyses)


def _final_cases_note(doc, res: dict, cert: dict | None) -> None:
    """Why a load case's outputs show '-' at the optimum: a final case (``when = "final"``)
    runs in no optimiser evaluation; the certificate has its values."""
    unrun = [k for k, v in (res.get("outputs") or {}).items() if "." in k and v is None]
    if unrun:  # <case>.<output> names (the schema's only dotted names)
        doc.para("'-' for a load case: one evaluated only at the end (when = \"final\"), "
                 "which the optimiser's evaluations leave out; " + (
                     "the certificate below gives its values on every mesh." if cert else
                     "pdemesh verify (the convergence certificate) gives its values."))


def _certificate_cases(doc, schema, cert: dict) -> None:
    """The certificate's load cases, one small table each: every output of the case on every
    mesh, code and analysis that computed it (shown for the reader; the checks judge only
    the values in the table above)."""
    cases = tables.certificate_case_tables(schema, cert)
    if cases:
        doc.para("Every output of each load case, one table per case, in the analyses that "
                 "computed it: an in-loop case in every linear and nonlinear analysis, a "
                 "final case (when = \"final\") in the native linear ones, no case in the "
                 "imperfect runs. The checks judge only the constrained and required values "
                 "of the table above; the others are shown for the reader.")
    for case, table in cases:
        doc.para(f"Load case {case}:")
        doc.table(table, f"certificate-{case}")


def _sweep(doc, st, runs, ev, study_tol, renders, has_opt):
    schema, names = st.schema, st.names
    sw = ev[ev["run"] == "sweep"].sort_values("index")
    sweep_run = next((r for r in runs if r["run"] == "sweep"), {})
    variables = (sweep_run.get("options") or {}).get("variables", names)
    cols = [f"x.{v}" for v in variables]
    doc.heading("Sweep")
    res = sweep_run.get("result") or {}
    ok = sw["status"] == Status.OK
    doc.para(f"{len(sw)} points, {int((~ok).sum())} failed; executor: "
             f"{res.get('executor', '-')}. Feasible means max violation <= {study_tol:g}.")
    shown = [schema.objective] + [c.shows or c.output for c in schema.constraints]
    outs = tables.display_columns(schema, sw, list(dict.fromkeys(shown)))
    table = pd.concat([sw[["index", *cols]].rename(columns=lambda c: c.removeprefix("x.")),
                       outs, sw[["max_violation"]]], axis=1)
    feas = ok & (sw["max_violation"] <= study_tol)
    if feas.any():
        doc.heading("Best feasible points", 3)
        best_pts = table[feas].sort_values(outs.columns[0])
    else:
        doc.heading("Nearest-feasible points (no point meets every constraint within "
                    f"{study_tol:g})", 3)
        doc.para("Sorted by max violation: a sampled design meets an equality constraint only "
                 "by chance, so the table shows how far the best points are from it.")
        best_pts = table[ok].sort_values("max_violation")
    doc.table(best_pts.head(10), "sweep-best")
    failed = sw[~ok]
    if len(failed):
        doc.heading("Failed points", 3)
        doc.table(failed[["index", *cols, "reason"]], "sweep-failed")
    if ok.sum() >= 2:
        data = pd.concat([table[[c.removeprefix("x.") for c in cols]], outs], axis=1)
        colour = outs.iloc[:, 0]
        plots.sweep_matrix(doc, data, colour, outs.columns[0], ok)
        plots.parallel(doc, data, colour, outs.columns[0], ok, len(cols))
    if renders and not has_opt and len(best_pts):
        bx = sw.loc[best_pts.index[0], [f"x.{n}" for n in names]].astype(float)
        doc.heading("Renders and VTU files")
        render_designs(doc, st.meta, [("start", st.meta.get("x0")),
                                      ("best-sweep-point", list(bx))])


def write_report(folder: str | Path, *, renders: bool = True) -> dict:
    """Write ``report.md``, ``report.html`` (and figures) into a study folder; return paths."""
    folder = Path(folder)
    with StudyResults(folder) as st:
        try:
            runs = st.log.runs()
            ev, iters = st.evaluations(), st.iterations()
        except sqlite3.DatabaseError as exc:  # a log damaged past its first pages
            raise corrupt(st.log.path, exc) from None
    meta = st.meta
    study_tol = _study_tol(meta)
    doc = Document(folder)
    _summary(doc, meta, runs, ev)
    opt_runs = [r["run"] for r in runs if r["kind"] == "optimize" and r.get("result")
                and "error" not in r["result"]]
    model_inputs(doc, meta)
    doc.heading("Design variables")
    doc.table(tables.variables_table(meta, runs, opt_runs), "variables")
    if any(r["kind"] == "optimize" for r in runs):
        _optimisation(doc, st, runs, ev, iters, opt_runs, study_tol, renders)
        _so_far(doc, st, runs, ev, study_tol)
    if len(ev) and (ev["run"] == "sweep").any():
        _sweep(doc, st, runs, ev, study_tol, renders, bool(opt_runs))
    doc.heading("Package versions")
    doc.table(pd.DataFrame([{"package": k, "version": v}
                            for k, v in (meta.get("versions") or {}).items()]), "versions")
    return doc.write(f"Study report: {meta.get('name', folder.name)}")
