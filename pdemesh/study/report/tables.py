"""The report's tables, in display units, with names and labels from the model's schema.

One feasibility rule everywhere: an evaluation is feasible when its max violation is at most
the run's own feasibility tolerance (the optimiser's ``tol``, [optimize] tol for sweeps).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pdemesh.models.schema import Schema
from pdemesh.study.summary import feasible
from pdemesh.units import engineering
from solvers import Status


def run_tolerance(run: dict | None, default: float) -> float:
    """The feasibility tolerance of a run: its ``tol`` option, else ``default``."""
    opts = (run or {}).get("options") or {}
    tol = opts.get("tol")
    return float(tol) if isinstance(tol, int | float) else float(default)


def best_feasible_curve(ev: pd.DataFrame, feas_tol: float) -> np.ndarray:
    """Best feasible objective after each evaluation (inf until the first feasible one)."""
    ok = (ev["status"] == Status.OK) & (ev["max_violation"] <= feas_tol)
    f = np.where(ok, ev["f"].astype(float), np.inf)
    return np.minimum.accumulate(f) if len(f) else f


def runs_table(runs: list[dict], schema: Schema, counts: dict) -> pd.DataFrame:
    """One row per optimisation run (unfinished ones with their status)."""
    obj = schema[schema.objective]
    rows = []
    for r in runs:
        if r["kind"] != "optimize":
            continue
        res = r.get("result") or {}
        if "error" in res or not res:
            rows.append({"backend": r["run"], "status": r["status"],
                         "distinct evaluations": counts.get(r["run"], 0), "success": False,
                         "message": res.get("error", "")})
            continue
        rows.append({
            "backend": r["run"],
            "status": r["status"],
            f"final {obj.heading()}": obj.show(res.get("objective_value")),
            "reduction %": 100.0 * res["reduction"] if res.get("reduction") is not None
            else None,
            "max violation": res.get("max_violation"),
            "feasible": feasible(res, run_tolerance(r, 1e-6)),
            "distinct evaluations": res.get("n_evaluations"),
            "iterations": res.get("n_iterations"),
            "seconds": res.get("seconds"),
            "success": res.get("success"),
            "message": res.get("backend_message", ""),
        })
    return pd.DataFrame(rows)


def outputs_table(schema: Schema, start: dict, optimum: dict, label: str) -> pd.DataFrame:
    """Summary outputs at the start and at the optimum, in display units."""
    rows = []
    for o in schema.summary_outputs():
        a, b = start.get(o.name), optimum.get(o.name)
        change = 100.0 * (b / a - 1.0) if o.ratio and isinstance(a, int | float) and isinstance(
            b, int | float) and a else None
        rows.append({"output": o.label, "unit": o.shown_unit, "start": o.show(a),
                     label: o.show(b), "change %": change})
    return pd.DataFrame(rows)


def _pct(v):
    return None if v is None else 100.0 * v


def constraints_table(schema: Schema, rows: list[dict]) -> pd.DataFrame:
    """The constraints at the optimum: the true value and the value the optimiser constrained
    (e.g. a KS bound) side by side, the limit, an inequality's margin (of each) or an
    equality's deviation (:mod:`pdemesh.study.summary`), multiplier, status."""
    out = []
    for r in rows:
        o = schema[r["output"]]
        bound = r.get("bound_output", r["output"])
        out.append({
            "constraint": r["label"], "unit": o.shown_unit, "true value": o.show(r["value"]),
            "value the optimiser constrained": o.show(r.get("bound_value")),
            "as": schema[bound].label if bound in schema else bound,
            "limit": o.show(r["limit"]) if r["limit"] is not None else None,
            "margin % (true value)": _pct(r.get("margin")),
            "margin % (optimiser's value)": _pct(r.get("margin_bound")),
            "deviation %": _pct(r.get("deviation")),
            "multiplier": r["multiplier"], "status": r["status"],
        })
    return pd.DataFrame(out)


def variables_table(meta: dict, runs: list[dict], opt_runs: list[str]) -> pd.DataFrame:
    """The design variables in engineering units (a thickness in um, not bare metres): start,
    bounds and each run's result, with which bound it lies at."""
    names = list(meta.get("names") or [])
    lo, hi = meta.get("lower") or [], meta.get("upper") or []
    x0 = meta.get("x0") or []
    units = list(meta.get("units") or ["-"] * len(names))
    shown = [engineering(u, s) for u, s in zip(units, x0, strict=True)]
    factor = np.array([f for _, f in shown], dtype=float)
    df = pd.DataFrame({"variable": names, "unit": [u for u, _ in shown],
                       "start": np.asarray(x0, float) * factor,
                       "lower": np.asarray(lo, float) * factor,
                       "upper": np.asarray(hi, float) * factor})
    for r in runs:
        if r["run"] in opt_runs:
            x = r["result"].get("x")
            df[f"result ({r['run']})"] = np.asarray(x, float) * factor
            at = []
            for xi, a, b in zip(x, lo, hi, strict=True):
                # relative to the range (a thickness of 5e-5 m in [5e-5, 5e-4] has its own scale)
                span = b - a if np.isfinite(b - a) and b > a else max(1.0, abs(xi))
                tol = 1e-6 * span
                at.append("lower" if xi - a <= tol else "upper" if b - xi <= tol else "")
            df[f"at bound ({r['run']})"] = at
    return df


def display_columns(schema: Schema, df: pd.DataFrame, outputs: list[str]) -> pd.DataFrame:
    """``info.NAME`` columns of an evaluations table as 'label [unit]' in display units."""
    shown = {}
    for name in outputs:
        col = f"info.{name}"
        if col in df and name in schema:
            o = schema[name]
            shown[o.heading()] = df[col].astype(float) * o.scale
    return pd.DataFrame(shown, index=df.index)


def _certificate_columns(schema: Schema, table: pd.DataFrame) -> pd.DataFrame:
    """The certificate's columns, each output as 'label [unit]' in display units."""
    shown = {}
    for col in table.columns:
        if col in schema:
            o = schema[col]
            shown[o.heading()] = table[col].astype(float) * o.scale
        else:
            shown[col] = table[col]
    return pd.DataFrame(shown, index=table.index)


def certificate_tables(schema: Schema, cert: dict) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The certificate's analyses (outputs in display units) and its checks. The analyses
    hold the outputs the verdict judges (``cert["checked"]``) and every other column but the
    load cases' unchecked outputs, which :func:`certificate_case_tables` shows, one table per
    case (a certificate from before it listed its cases keeps all its columns here)."""
    table = pd.DataFrame(cert["table"])
    apart = {o for names in (cert.get("cases") or {}).values() for o in names}
    apart -= set(cert.get("checked") or [])
    table = table[[c for c in table.columns if c not in apart]]
    checks = pd.DataFrame([{"check": c["check"],
                            "value %": 100 * c["value"] if "value" in c else None,
                            "limit %": 100 * c["limit"] if "limit" in c else None,
                            "result": "pass" if c["passed"] else "FAIL",
                            "detail": c.get("detail", "")} for c in cert["checks"]])
    return _certificate_columns(schema, table), checks


ROW_KEYS = ("mesh", "backend", "analysis")  # what names a row of the certificate


def certificate_case_tables(schema: Schema, cert: dict) -> list[tuple[str, pd.DataFrame]]:
    """(case, table) per load case of the certificate (``cert["cases"]``): every output of
    the case, labelled with its name, in display units, in each (mesh, backend, analysis)
    row that computed any of them (a final case: the native linear rows; no case: the
    imperfect rows). A value the row did not compute is NaN."""
    table = pd.DataFrame(cert["table"])
    out = []
    for case, names in (cert.get("cases") or {}).items():
        values = table.reindex(columns=names).astype(float)
        computed = values.notna().any(axis=1)
        rows = pd.concat([table.reindex(columns=list(ROW_KEYS)), values], axis=1)[computed]
        out.append((case, _certificate_columns(schema, rows.reset_index(drop=True))))
    return out
