"""The certificate's requirements of the final load cases (``when = "final"``): the limits the
optimiser never saw, checked on the design the certificate analyses (docs/theory.md, "The
flagship's criteria").

One job: name those requirements and check them on every mesh. A final case runs in the
native linear row of each mesh (its crush per imperfection, the stack through a lid, ...); its
limits, e.g. ``top_load.crush_load >= 94 N``, are requirements of the test the cup must pass,
so each must hold on every mesh, not only on the finest: an active requirement met on the
study mesh that fails once the mesh is refined is a failed certificate. The mesh change of the
required value between the two finest meshes is one of the certificate's convergence checks
(it follows the value like any constrained output).
"""

from __future__ import annotations

import pandas as pd

from pdemesh.container import loadcases


def final_requirements(model) -> list[tuple[str, str, str]]:
    """(output, sense ">=" or "<=", limit output) of the final load cases' limits."""
    return [(name, sense, limit) for name, sense, limit, _ in
            loadcases.constraints(model.spec.load_cases, final=True)]


def requirement_outputs(model) -> list[str]:
    """The outputs the certificate follows for the final cases: each required value and, for
    a top-load case, its perfect crush and knock-down (what the requirement rests on)."""
    out = []
    for case in model.spec.load_cases:
        if case.when != "final":
            continue
        names = [o for o, _, _ in case.limits]
        if case.kind == "top_load":
            names += ["crush_load_perfect", "knockdown"]
        out += [f"{case.name}.{o}" for o in dict.fromkeys(names)]
    return out


def requirement_checks(table: pd.DataFrame, model, limits: dict) -> list[dict]:
    """One check per final requirement: it holds on every mesh of the native linear rows
    (where the final cases run); ``limits`` maps limit outputs to their values."""
    rows = table[(table["backend"] == "native") & (table["analysis"] == "linear")
                 & (table["status"] == "ok")]
    out = []
    for name, sense, limit in final_requirements(model):
        lim = limits.get(limit)
        if name not in rows or lim is None or not len(rows):
            continue
        values = rows[["mesh", name]].dropna()
        if not len(values):
            continue
        held = (values[name] >= lim) if sense == ">=" else (values[name] <= lim)
        worst = values[name].min() if sense == ">=" else values[name].max()
        margin = (worst - lim) / abs(lim) if sense == ">=" else (lim - worst) / abs(lim)
        shown = ", ".join(f"{m} {v:.4g}" for m, v in zip(values["mesh"], values[name],
                                                         strict=True))
        out.append({"check": f"{name} {sense} {lim:.6g} on every mesh (native; {shown}); "
                             "worst margin",
                    "value": float(margin), "limit": 0.0, "passed": bool(held.all())})
    return out


def requirement_rows(model, info: dict) -> list[dict]:
    """One row per final requirement on one analysis (``info`` of ``analyse(...,
    final=True)``): output, sense, value, limit (SI), status ("held", "violated" or
    "not computed") and margin (the value's relative distance from its limit, positive when
    held); what ``pdemesh analyse`` prints and its JSON carries."""
    rows = []
    for name, sense, limit in final_requirements(model):
        value, lim = info.get(name), info.get(limit)
        row = {"output": name, "sense": sense, "value": value, "limit": lim,
               "status": "not computed", "margin": None}
        if value is not None and lim is not None:
            held = value >= lim if sense == ">=" else value <= lim
            margin = (value - lim) / abs(lim) if lim else None
            row.update(status="held" if held else "violated",
                       margin=None if margin is None else (margin if sense == ">=" else -margin))
        rows.append(row)
    return rows


__all__ = ["final_requirements", "requirement_checks", "requirement_outputs",
           "requirement_rows"]
