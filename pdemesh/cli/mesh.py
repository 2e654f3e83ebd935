"""``pdemesh mesh STUDY.toml``: build, mesh and smooth a study's PDE surface; write VTU and PNG."""

from __future__ import annotations

import time
from pathlib import Path

from pdemesh.cli.jsonout import dumps
from pdemesh.cli.options import positive_int
from pdemesh.errors import InputError
from pdemesh.geometry import LAYOUTS, build_design, parse_geometry, study_waves
from pdemesh.study.folder import prepare_folder
from pdemesh.studyfile import read_study_file


def register(sub) -> None:
    p = sub.add_parser("mesh", help="mesh and smooth a study's PDE surface",
                       description="Build the study's PDE surface, mesh it in (u, v), smooth the"
                       " mesh, write mesh.vtu and mesh.png, and print a quality summary.")
    p.add_argument("study", help="study file (TOML)")
    p.add_argument("--out", help="output folder (default: the study's out, or results/NAME)")
    p.add_argument("--layout", choices=LAYOUTS, help="override [mesh] layout")
    p.add_argument("--triangles", type=int, help="override [mesh] n_triangles")
    p.add_argument("--sweeps", type=int, help="override [mesh] sweeps")
    p.add_argument("--fixed-boundary", action="store_true",
                   help="keep boundary vertices fixed (the paper's procedure)")
    p.add_argument("--no-render", action="store_true", help="skip the PNG render")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(func=run)


def default_out(sf) -> Path:
    """The study's [study] out (validated), else results/<file stem>."""
    from pdemesh.study.spec import parse_study_section

    return parse_study_section(sf.raw, sf.source)[2]


def _start_design(sf, cfg) -> tuple:
    """(design variables, thinnest wall or None) of a study file.

    A container study gives both (the wall is what a graded mesh resolves); a geometry-only
    file may still list geometric [[variables]].
    """
    from pdemesh.variables import parse_variables

    model = sf.model_sections.get("model")
    if isinstance(model, dict) and model.get("type", "container") == "container":
        from pdemesh.container import parse

        c = parse(sf.model_sections, sf.source)
        return c.variables, c.thinnest_wall()
    return parse_variables(sf.model_sections.get("variables"), sf.source,
                           cfg.variable_rule), None


def run(args) -> int:
    from dataclasses import replace

    from pdemesh.geometry import grading_for, layout
    from pdemesh.smoothing import smooth

    positive_int("--triangles", args.triangles, 20)
    positive_int("--sweeps", args.sweeps, 0)
    sf = read_study_file(args.study)
    cfg = parse_geometry(sf.model_sections, sf.source)
    m = cfg.mesh
    changes = {"slide_boundary": m.slide_boundary and not args.fixed_boundary}
    if args.triangles is not None:
        changes.update(n_triangles=args.triangles, rows=None, columns=None)
    if args.layout is not None:
        changes["layout"] = args.layout
    if args.sweeps is not None:
        changes["sweeps"] = args.sweeps
    variables, thickness = _start_design(sf, cfg)
    m = replace(m, waves=study_waves(cfg, variables), **changes)  # columns resolve the waves
    out = Path(args.out) if args.out else default_out(sf)

    seconds = {}
    t = time.perf_counter()
    try:
        surface = build_design(cfg, variables.values()).surface
    except ValueError as exc:
        raise InputError(f"cannot build the surface: {exc}", source=args.study) from None
    seconds["surface"] = time.perf_counter() - t
    t = time.perf_counter()
    grading = grading_for(m, surface, thickness=thickness, source=sf.source)
    initial = layout(m, surface, grading, source=sf.source)
    seconds["layout"] = time.perf_counter() - t
    t = time.perf_counter()
    mesh = smooth(initial, sweeps=m.sweeps, slide_boundary=m.slide_boundary)
    seconds["smoothing"] = time.perf_counter() - t

    before, after = initial.summary(), mesh.summary()
    prepare_folder(out)
    t = time.perf_counter()
    vtu = mesh.write_vtu(out / "mesh.vtu")
    png = None
    if not args.no_render:
        from pdemesh.render import render_png

        png = out / "mesh.png"
        render_png(mesh.to_pyvista(), "alpha", "alpha", path=png, clim=(0.6, 1.0))
    seconds["output"] = time.perf_counter() - t
    summary = {
        "study": str(args.study), "layout": m.layout, "graded": grading is not None,
        "sweeps": len(mesh.history) - 1,
        "n_vertices": after["n_vertices"], "n_triangles": after["n_triangles"],
        "alpha_min": after["alpha_min"], "alpha_p01": after["alpha_p01"],
        "alpha_mean": after["alpha_mean"], "share_below_0.6": after["share_below"],
        "alpha_min_initial": before["alpha_min"], "alpha_p01_initial": before["alpha_p01"],
        "alpha_mean_initial": before["alpha_mean"],
        "share_below_0.6_initial": before["share_below"],
        "inverted": after["inverted"], "seconds": seconds,
        "n_columns": int(mesh.n_columns), "waves": int(m.waves),
        "vtu": str(vtu), "png": str(png) if png else None,
    }
    if args.json:
        print(dumps(summary))
    else:
        print_summary(summary)
    return 0


def print_summary(s: dict) -> None:
    print(f"{s['study']}: {s['layout']} layout, {s['n_vertices']} vertices, "
          f"{s['n_triangles']} triangles, {s['sweeps']} smoothing sweeps")
    print(f"{'alpha':>22} {'min':>8} {'1st pct':>8} {'mean':>8} {'< 0.6':>8}")
    for label, suffix in (("before smoothing", "_initial"), ("after smoothing", "")):
        print(f"{label:>22} {s['alpha_min' + suffix]:8.4f} {s['alpha_p01' + suffix]:8.4f} "
              f"{s['alpha_mean' + suffix]:8.4f} {100 * s['share_below_0.6' + suffix]:7.2f}%")
    print(f"inverted triangles: {s['inverted']}")
    if s["waves"]:
        print(f"columns around: {s['n_columns']} for the rings' {s['waves']} waves "
              f"({s['n_columns'] / s['waves']:.3g} elements per wave)")
    print("seconds: " + ", ".join(f"{k} {v:.3f}" for k, v in s["seconds"].items()))
    print(f"wrote {s['vtu']}" + (f" and {s['png']}" if s["png"] else ""))

