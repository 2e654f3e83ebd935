"""Load cases of the container: ``[[model.load_cases]]``, each evaluated on the design's mesh.

One job: parse the cases (``parse_cases``) and evaluate them (``evaluate``) on the wall's shell
model (mesh, thickness, supports built once per design by the container model), giving
outputs named ``<case>.<output>`` (declared by ``outputs``, read by the container's schema).
Kinds (SI units; docs/theory.md, "Rigid platens"):

- ``rim_line``: the paper's line load ``load`` (N/m, default ``[model] rim_load``) down on
  the rim, the study's analysis: ``max_shear``, ``max_von_mises``, ``max_displacement``;
- ``stack``: ``count`` filled cups above this one (contents ``density`` kg/m^3 filling the
  volume, plus the cup's mass) on the rim through a rigid lid (a platen held laterally),
  linear elastic: ``load`` (N), ``max_shear``, ``max_displacement``, ``buckling_factor``
  (the lid's buckling force over the load), and their smooth KS bounds ``max_shear_ks``,
  ``buckling_factor_ks`` (exact gradients: constrain these);
- ``top_load``: the crush test, the rim platen driven to ``travel`` (m) in large rotations
  with the material's plasticity (``shell.crush``), optionally once per imperfection
  (``shell.imperfections.crush_imperfections``): ``imperfection`` (m, the amplitude of the
  first ``modes`` buckling modes under the platen, each in both signs) and ``perturbation``
  (N, the single lateral perturbation load at mid-height, held during the travel, spread
  over a patch of ``perturbation_radius`` m, default 0: a point force); absent
  or 0: none. ``crush_load`` (N, the least peak over the imperfections asked for; the
  perfect peak without any), ``crush_load_perfect`` (N), ``knockdown`` (crush_load /
  crush_load_perfect), ``travel_at_peak`` (m, of crush_load), ``stiffness`` (N/m, initial
  slope); the force-travel paths go to ``curves`` (:func:`evaluate`);
- ``side_squeeze``: two opposed pads (lateral "held") of ``width`` (m, around the wall) and
  ``height`` (m, up the wall) centred at ``at`` (m above the base) on the x axis, each
  pressed in by ``travel`` (m), linear elastic: ``force`` (N per pad), ``stiffness`` (N/m,
  pad force per closing 2 travel), ``max_shear``;
- ``fill``: the contents' hydrostatic pressure (``density``, free surface ``level`` m above
  the base, default the rim), the study's analysis: ``max_shear``, ``max_von_mises``,
  ``max_displacement``, ``max_shear_ks`` (the KS bound, exact gradients).

``with_fill = "<fill case>"`` on a rim_line, stack or side_squeeze case adds that fill case's
pressure to its own load (the bottom cup of a stack is full too): one analysis of both
loads (the study's for rim_line, linear elastic for the others); the stack's lid then
carries the weight less what the contents push on it, and its ``buckling_factor`` stays
that of the lid load alone (the contents' pressure, hoop tension in the wall, is left
out); the squeeze's ``stiffness`` is that of the pads alone, its ``force`` the pad force
with the contents.

A case may constrain its outputs: ``constrain`` (an output's name) with ``min`` or ``max``
(SI), and the table ``limits`` (``{ max_shear = { max = 4.3e6 }, buckling_factor = { min =
2.7 } }``): the schema then has the constraints ``<case>.<output>`` >= (<=)
``<case>.<output>_limit``.
``when = "final"`` evaluates a case only in the analyses of a chosen design (``pdemesh
analyse``, the report, the certificate), not in the optimiser's evaluations, where its outputs
are absent: a crush is minutes a design. Its limits are then requirements the certificate
checks, not constraints of the optimiser.
Bad input is a one-line InputError (exit 2): an unknown kind, a count below 1, a pad
outside the wall or on no node, a travel that is not positive, a constraint on an output
the kind does not have, a ``with_fill`` naming no fill case or on a kind that takes none.
Evaluation: :func:`evaluate` per case (the linear kinds in ``linearcases``), its solves by
``casesolve.CaseSolves`` (one per design: the linear cases share the element stiffness
and, with the same supports, one factorisation; :func:`solve_order`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from pdemesh.container import linearcases as lc
from pdemesh.container.linearcases import _outward  # noqa: F401 (loadcase_gradients')
from pdemesh.container.linearcases import platen_model as _platen_model
from pdemesh.errors import AnalysisError, InputError
from pdemesh.validate import Section

KINDS = ("rim_line", "stack", "top_load", "side_squeeze", "fill")
WHEN = ("always", "final")
OUTPUTS = {
    "rim_line": (("max_shear", "Pa"), ("max_von_mises", "Pa"), ("max_displacement", "m")),
    "stack": (("load", "N"), ("max_shear", "Pa"), ("max_displacement", "m"),
              ("buckling_factor", "-"), ("max_shear_ks", "Pa"), ("buckling_factor_ks", "-")),
    "top_load": (("crush_load", "N"), ("crush_load_perfect", "N"), ("knockdown", "-"),
                 ("travel_at_peak", "m"), ("stiffness", "N/m")),
    "side_squeeze": (("force", "N"), ("stiffness", "N/m"), ("max_shear", "Pa")),
    "fill": (("max_shear", "Pa"), ("max_von_mises", "Pa"), ("max_displacement", "m"),
             ("max_shear_ks", "Pa")),
}
GRAVITY = 9.81  # m/s^2, as pdemesh.shell.model.GRAVITY


@dataclass(frozen=True)
class LoadCase:
    """One ``[[model.load_cases]]`` table (fields not used by its kind keep their defaults)."""

    name: str
    kind: str
    load: float | None = None  # rim_line: N/m
    count: int = 1  # stack: cups above
    density: float = 1000.0  # stack, fill: contents (kg/m^3)
    travel: float = 1e-3  # top_load, side_squeeze (m)
    width: float = 0.02  # side_squeeze pads (m)
    height: float = 0.02
    at: float = 0.03
    level: float | None = None  # fill: free surface above the base (m), default the rim
    load_steps: int = 20  # top_load: initial travel increments
    # "always": every evaluation; "final": only the analyses of a chosen design (analyse, the
    # report, the certificate), never the optimiser's (a crush is minutes per design)
    when: str = "always"
    # (output, ">=" or "<=", limit SI): ``constrain`` with ``min`` / ``max``, and ``limits``
    limits: tuple = ()
    imperfection: float | None = None  # top_load: mode amplitude (m); None: no mode
    modes: int = 1  # top_load: buckling modes used, each in both signs
    perturbation: float | None = None  # top_load: SPLA force (N); None: none
    perturbation_radius: float = 0.0  # top_load: SPLA patch radius (m); 0: a point force
    with_fill: str | None = None  # rim_line, stack, side_squeeze: a fill case's contents too
    contents: LoadCase | None = None  # the fill case with_fill names (set by parse_cases)


FILLABLE = ("rim_line", "stack", "side_squeeze")


def parse_cases(sec: Section) -> tuple[LoadCase, ...]:
    """The cases of ``[[model.load_cases]]`` (empty when absent); InputError on bad input."""
    raw = sec.get("load_cases", list, [])
    cases, names = [], set()
    for i, item in enumerate(raw):
        s = Section(item if isinstance(item, dict) else {}, f"model.load_cases[{i}]", sec.source)
        kind = s.choice("kind", KINDS, "rim_line") if isinstance(item, dict) else None
        if kind is None or "kind" not in item:
            raise s.err("kind", f"required, one of {', '.join(KINDS)}")
        name = s.get("name", str, kind)
        if name in names or not name.isidentifier():
            raise s.err("name", f"must be a unique identifier, got {name!r}")
        names.add(name)
        d = LoadCase(name, kind)
        case = LoadCase(
            name, kind, load=_optional(s, "load"),
            count=s.integer("count", d.count, lo=1),
            density=s.finite("density", d.density, nonneg=True),
            travel=s.finite("travel", d.travel, positive=True),
            width=s.finite("width", d.width, positive=True),
            height=s.finite("height", d.height, positive=True),
            at=s.finite("at", d.at, nonneg=True),
            level=_optional(s, "level"),
            load_steps=s.integer("load_steps", d.load_steps, lo=1, hi=1000),
            **_imperfections(s, kind),
            when=s.choice("when", WHEN, d.when), limits=_limits(s, kind),
            with_fill=s.get("with_fill", str, None))
        s.done()
        cases.append(case)
    return _with_contents(cases, sec)


def _with_contents(cases: list[LoadCase], sec: Section) -> tuple[LoadCase, ...]:
    """The cases with ``contents`` resolved from ``with_fill``; InputError when it names no
    fill case or stands on a kind that takes none."""
    fills = {c.name: c for c in cases if c.kind == "fill"}
    out = []
    for c in cases:
        if c.with_fill is not None:
            key = f"model.load_cases.{c.name}.with_fill"
            if c.kind not in FILLABLE:
                raise InputError(f"with_fill is for kinds {', '.join(FILLABLE)}, not "
                                 f"{c.kind!r}", source=sec.source, key=key)
            if c.with_fill not in fills:
                raise InputError(f"must name a fill case ({', '.join(fills) or 'none given'})"
                                 f", got {c.with_fill!r}", source=sec.source, key=key)
            c = replace(c, contents=fills[c.with_fill])
        out.append(c)
    return tuple(out)


def _imperfections(s: Section, kind: str) -> dict:
    """The top_load case's imperfection keys (0 or absent: none); other kinds leave them
    unread, so that ``Section.done`` refuses them there."""
    if kind != "top_load":
        return {}
    amp, force = _optional(s, "imperfection"), _optional(s, "perturbation")
    return {"imperfection": amp or None, "perturbation": force or None,
            "modes": s.integer("modes", LoadCase.modes, lo=1, hi=20),
            "perturbation_radius": s.finite("perturbation_radius", 0.0, nonneg=True, hi=0.05)}


def _limits(s: Section, kind: str) -> tuple:
    """The case's constraints: ``constrain`` (an output) with one of ``min`` / ``max``, and the
    table ``limits`` (output -> {min = v} or {max = v}); each output at most once."""
    names = [o for o, _ in OUTPUTS[kind]]
    out: list = []

    def add(key: str, name: str, sense: str, value: float) -> None:
        if name not in names:
            raise s.err(key, f"{name!r} is no output of kind {kind!r}: {', '.join(names)}")
        if any(name == o for o, _, _ in out):
            raise s.err(key, f"{name!r} is constrained twice")
        out.append((name, sense, value))

    constrain = s.get("constrain", str, None)
    lo, hi = _optional(s, "min"), _optional(s, "max")
    if constrain is None and (lo is not None or hi is not None):
        raise s.err("constrain", "required with min or max (the output they bound)")
    if constrain is not None:
        if (lo is not None) + (hi is not None) != 1:
            raise s.err("constrain", "needs exactly one of min and max")
        add("constrain", constrain, ">=" if lo is not None else "<=",
            lo if lo is not None else hi)
    t = s.table("limits")  # absent: an empty table
    for name in list(t.raw):
        b = t.table(name)
        if set(b.raw) - {"min", "max"} or len(b.raw) != 1:
            raise t.err(name, "must be a table with exactly one of min and max, e.g. "
                        "{ max = 4.3e6 }")
        sense = ">=" if "min" in b.raw else "<="
        add("limits", name, sense, b.finite("min" if sense == ">=" else "max", None,
                                            nonneg=True))
        b.done()
    t.done()
    return tuple(out)


def constraints(cases, final: bool = False) -> list[tuple[str, str, str, str]]:
    """(constrained output, sense, limit output, label) of the cases' constraints: the
    output ``<case>.<output>`` against ``<case>.<output>_limit`` (an output too). With
    ``final=True``, those of the cases evaluated only at the end (``when = "final"``): no
    optimiser constraints, the requirements the certificate checks."""
    out = []
    for c in cases:
        if (c.when == "final") != final:
            continue
        for output, sense, _ in c.limits:
            name = f"{c.name}.{output}"
            out.append((name, sense, f"{name}_limit", f"{c.name}: {output} {sense} limit"))
    return out


def check_cases(cases, z_base: float, z_rim: float, source: str) -> None:
    """InputError when a side-squeeze pad lies outside the wall's height (m, of the start
    design, from the base ring to the rim ring)."""
    for c in cases:
        lo, hi = c.at - c.height / 2, c.at + c.height / 2
        if c.kind == "side_squeeze" and (lo < z_base - 1e-12 or hi > z_rim + 1e-12):
            raise InputError(f"pads from {lo:.4g} to {hi:.4g} m lie outside the wall "
                             f"({z_base:.4g} to {z_rim:.4g} m)", source=source,
                             key=f"model.load_cases.{c.name}")


def check_backend(cases, backend: str, source: str) -> None:
    """InputError when a top_load perturbation meets a backend without the held-load crush
    (CalculiX: ``shell.crush(..., held=)`` is native only)."""
    for c in cases:
        if c.kind == "top_load" and c.perturbation is not None and backend != "native":
            raise InputError(f"the perturbation load (SPLA) needs backend = \"native\", not "
                             f"{backend!r}", source=source,
                             key=f"model.load_cases.{c.name}.perturbation")


def _optional(s: Section, key: str) -> float | None:
    """A number >= 0, or None when the key is absent."""
    s.used.add(key)
    return s.finite(key, None, nonneg=True) if s.has(key) else None


def output_names(cases) -> list[str]:
    """Every output ``<case>.<output>`` of the cases, in their order (no limit outputs)."""
    return [f"{c.name}.{o}" for c in cases for o, _ in OUTPUTS[c.kind]]


def outputs(cases) -> list[tuple[str, str, str]]:
    """(name, label, SI unit) of every case output, ``<case>.<output>``."""
    rows = [(f"{c.name}.{o}", f"{c.name}: {o.replace('_', ' ')}" + (
        f" (with {c.with_fill})" if c.with_fill else ""), unit)
            for c in cases for o, unit in OUTPUTS[c.kind]]
    units = {name: unit for name, _, unit in rows}
    return rows + [(limit, f"{name} limit", units[name]) for final in (False, True)
                   for name, _, limit, _ in constraints(cases, final)]


def solve_order(cases) -> list[LoadCase]:
    """The cases in the order that lets equal supports share a factorisation (one is held
    at a time, ``casesolve``): the free wall's (rim_line, fill), the squeezes (by pad
    position and size), the stacks (their buckling analysis first releases the shared
    memory), then the crushes; stable within a group. Outputs do not depend on it."""
    group = {"rim_line": 0, "fill": 0, "side_squeeze": 1, "stack": 2, "top_load": 3}

    def key(c):
        pads = (c.at, c.width, c.height) if c.kind == "side_squeeze" else ()
        return (group.get(c.kind, 4), pads)
    return sorted(cases, key=key)


def evaluate(case: LoadCase, model, rim: np.ndarray, solve_study, info: dict,
             backend: dict | None = None, curves: dict | None = None,
             keep: dict | None = None) -> dict:
    """The outputs ``<case>.<output>`` of one case on the wall's shell model ``model`` (its
    supports, thickness and material; loads replaced), ``rim`` its rim nodes in order around
    the ring. ``solve_study(model)`` runs the study's own analysis, or ``solve_study`` is the
    design's ``casesolve.CaseSolves``, whose solves its cases share (a callable: a
    CaseSolves of this case alone, which shares nothing); ``info`` holds the
    design's ``mass`` (kg), ``volume`` (m^3), ``rim_load`` (N/m, the default line load) and
    ``plastic`` (the wall's Material with its yield stress: the crush test yields whatever
    the study's own analysis). ``backend``: the keywords of the shell backend (``backend``,
    ``ccx``) for the platen cases (stack, top_load, side_squeeze); default native.
    ``curves``: a dict that receives the top_load case's force-travel paths under its name (a
    DataFrame: imperfection, travel m, force N; one block of rows per imperfection).
    ``keep``: a dict that receives the linear cases' (model, result, buckling result or
    None) under the case's name (their KS outputs and gradients:
    :mod:`pdemesh.container.loadcase_gradients`); the stack's buckling takes
    ``info["buckling_modes"]`` modes (default 1); with ``with_fill`` the state kept is the
    combined one (the stack's at its weight)."""
    be = dict(backend or {})
    from pdemesh.container.casesolve import CaseSolves
    from pdemesh.shell import Platen

    solves = solve_study if isinstance(solve_study, CaseSolves) else \
        CaseSolves(solve_study, be, share=False)
    k = case.kind
    extra = None if case.contents is None else lc.fill_pressure(model, case.contents)
    if k in ("rim_line", "fill"):
        out = lc.study_case(case, model, rim, info, solves, extra, keep)
    elif k == "stack":
        out = lc.stack(case, model, rim, info, solves, extra, keep)
    elif k == "top_load":
        m = _platen_model(replace(model, material=info.get("plastic", model.material)),
                          [Platen(rim, (0, 0, -1), 0.0, "held")])
        out = _memo_top_load(case, m, be, curves)
    else:  # side_squeeze
        out = lc.squeeze(case, model, solves, extra, keep)
    for output, _, limit in case.limits:
        out[f"{output}_limit"] = limit
    return {f"{case.name}.{key}": float(v) for key, v in out.items()}


def _memo_top_load(case: LoadCase, m, be: dict, curves: dict | None) -> dict:
    """``_top_load`` through the process's memo of recent crushes (``crushmemo``)."""
    from pdemesh.container import crushmemo

    k = crushmemo.key(case, m, be)
    hit = crushmemo.get(k)
    if hit is None:  # the memo keeps copies: these stay the caller's
        got: dict = {}
        hit = _top_load(case, m, be, got), got.get(case.name)
        crushmemo.put(k, *hit)
    out, paths = hit
    if curves is not None and paths is not None:
        curves[case.name] = paths
    return out


def _top_load(case: LoadCase, m, be: dict, curves: dict | None) -> dict:
    """The top_load outputs: one crush (no imperfection asked), or one per imperfection."""
    from pdemesh.shell import crush
    from pdemesh.shell.imperfections import crush_imperfections

    if case.imperfection is None and case.perturbation is None:
        c = crush(m, case.travel, load_steps=case.load_steps, **be)
        rows = [("perfect", c.peak_force, c.travel_at_peak, c.path)]
        stiffness = c.stiffness
    else:
        t = crush_imperfections(m, case.travel, modes=case.modes, amplitude=case.imperfection,
                                perturbations=() if case.perturbation is None else
                                (case.perturbation,), radius=case.perturbation_radius,
                                load_steps=case.load_steps, **be)
        rows = list(t[["imperfection", "peak_force", "travel_at_peak", "path"]]
                    .itertuples(index=False, name=None))
        stiffness = t.attrs["stiffness"]
    if curves is not None:
        curves[case.name] = pd.concat([p.assign(imperfection=label) for label, _, _, p in rows],
                                      ignore_index=True)[["imperfection", "travel", "force"]]
    failed = [label for label, peak, _, _ in rows if not np.isfinite(peak)]
    if failed:
        raise AnalysisError(f"load case {case.name!r}: no crush path for {', '.join(failed)} "
                            "(the perturbation load was not carried)")
    asked = rows[1:] or rows  # the imperfect crushes; the perfect one without any
    least = min(asked, key=lambda r: r[1])
    return {"crush_load": least[1], "crush_load_perfect": rows[0][1],
            "knockdown": least[1] / rows[0][1], "travel_at_peak": least[2],
            "stiffness": stiffness}
