"""``pdemesh analyse STUDY.toml``: one evaluation of the container, with VTU and PNG output.

Names, units and labels come from the model's output schema; each constraint is printed as
the value it constrains next to its limit, and the whole-wall maxima separately, labelled.
"""

from __future__ import annotations

from pathlib import Path

from pdemesh.cli.jsonout import dumps
from pdemesh.cli.options import add_key_values, key_values, positive_int
from pdemesh.container.config import SHELL_BACKENDS
from pdemesh.errors import DesignError, InputError
from solvers import Status


def register(sub) -> None:
    p = sub.add_parser("analyse", aliases=["analyze"], help="analyse one container design",
                       description="Evaluate the container at the study's start design (or the"
                       " given values): volume, mass, shell stresses, constraints, mesh"
                       " quality; write VTU and PNG.")
    p.add_argument("study", help="study file (TOML) with a container [model] section")
    add_key_values(p, "--design", "design variable values (others stay at their start)")
    p.add_argument("--backend", choices=SHELL_BACKENDS, help="shell solver (default: study's)")
    p.add_argument("--ccx", help="CalculiX executable (default: [model] ccx, $CCX, ccx on PATH)")
    p.add_argument("--triangles", type=int, help="override [mesh] n_triangles")
    p.add_argument("--out", help="output folder (default: the study's out)/analyse")
    p.add_argument("--no-render", action="store_true", help="skip the PNG render")
    p.add_argument("--json", action="store_true", help="print the outputs as one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from pdemesh.container import ContainerModel
    from pdemesh.container.requirements import requirement_rows
    from pdemesh.study.folder import prepare_folder
    from pdemesh.study.spec import load
    from pdemesh.study.summary import constraint_rows

    positive_int("--triangles", args.triangles, 20)
    values = key_values(args.design, "--design")
    spec = load(args.study, ccx=args.ccx)
    if spec.model.type != "container":
        raise InputError(f"analyse needs a container model, this is {spec.model.type!r}",
                         source=args.study, key="model.type")
    x = spec.model.variables.vector(values, source="--design")
    out = Path(args.out) if args.out else spec.out / "analyse"
    model = ContainerModel(spec.model.config, n_triangles=args.triangles, backend=args.backend)
    schema = model.schema
    from pdemesh.units import text

    summary = {"status": Status.OK.value, "reason": "", "backend": model.backend,
               "design": dict(zip(spec.names, map(float, x), strict=True)),
               "design_text": {v.name: text(v.unit, float(xi), magnitude=v.start)
                               for v, xi in zip(spec.model.variables, x, strict=True)}}
    try:
        an = model.analyse(x)
    except DesignError as exc:
        an = None
        summary.update(status=Status.FAILED.value, reason=str(exc), **exc.info)
    if an is not None:
        f, eq, ineq = schema.evaluate(an.info, model.reference)
        summary.update(an.info)
        summary["constraints"] = constraint_rows(schema, an.info, eq, ineq, {}, 1e-6)
        summary["requirements"] = requirement_rows(model, an.info)
        summary["warnings"] = schema.warnings(an.info)
        prepare_folder(out)
        from pdemesh.shell.vtk import write_vtu

        vtu = out / "analysis.vtu"
        write_vtu(vtu, an.shell_model, an.shell_result,
                  cell_data=an.cell_data())
        summary["vtu"] = str(vtu)
        if not args.no_render:
            from pdemesh.render import render_png

            poly = an.mesh.to_pyvista()
            poly.cell_data["max shear [MPa]"] = an.shell_result.max_shear * 1e-6
            png = out / "analysis.png"
            render_png(poly, "max shear [MPa]", "max shear [MPa]", path=png, cmap="inferno")
            summary["png"] = str(png)
    if args.json:
        print(dumps(summary))
    else:
        print_summary(summary, schema)
    return 0 if summary["status"] == Status.OK else 1


def distance(row: dict, schema) -> str:
    """How far a constraint row is from its limit: an equality's deviation, an inequality's
    margin of the true value and, if the optimiser constrained another value (a KS bound),
    that one's margin too, each labelled."""
    def pct(v):
        return "-" if v is None else f"{100 * v:+.2f} %"

    if row["sense"] == "==":
        return f"deviation {pct(row.get('deviation'))}"
    text = f"margin {pct(row.get('margin'))}"
    bound = row.get("bound_output", row["output"])
    if bound != row["output"]:
        o = schema[row["output"]]
        text += (f"; {schema[bound].label} {o.show(row['bound_value']):.5g} {o.shown_unit}, "
                 f"margin {pct(row.get('margin_bound'))}")
    return text


def print_summary(s: dict, schema) -> None:
    design = ", ".join(f"{k} = {v}" for k, v in (s.get("design_text") or {
        k: f"{v:g}" for k, v in s["design"].items()}).items())
    print(f"design: {design}")
    if s["status"] != Status.OK:
        print(f"FAILED: {s['reason']}")
    shown = {c.limit for c in schema.constraints}
    for row in s.get("constraints", []):
        o = schema[row["output"]]
        lim = o.show(row["limit"])
        print(f"{row['label']:<34} {o.show(row['value']):12.5g} {o.shown_unit:<5} limit "
              f"{lim:.5g} {o.shown_unit}  ({row['status']}, {distance(row, schema)})")
        shown.add(row["output"])
    for row in s.get("requirements", []):
        o = schema[row["output"]]
        value = "-" if row["value"] is None else f"{o.show(row['value']):.5g}"
        margin = "" if row["margin"] is None else f", margin {100 * row['margin']:+.2f} %"
        lim = "-" if row["limit"] is None else f"{o.show(row['limit']):.5g}"
        print(f"requirement {o.label} {row['sense']} {lim} {o.shown_unit}: {value} "
              f"{o.shown_unit} ({row['status']}{margin}; final case, not in the optimiser)")
        shown.update((row["output"], f"{row['output']}_limit"))
    for o in schema.summary_outputs():
        if o.name in s and o.name not in shown:
            print(f"{o.label:<34} {o.show(s[o.name]):12.5g} {o.shown_unit}")
    for w in schema.warnings(s) if s["status"] == Status.OK else []:
        print(f"warning: {w}")
    if "fe_iterations" in s:
        print(f"shell: {s['backend']}, {s['fe_iterations']} Newton iteration(s), "
              f"{s['seconds_fe']:.3f} s (evaluation {s['seconds']:.3f} s)")
    if "vtu" in s:
        print(f"wrote {s['vtu']}" + (f" and {s['png']}" if s.get("png") else ""))
