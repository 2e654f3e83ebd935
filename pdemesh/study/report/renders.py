"""Re-analysis of chosen designs for the report: pyvista renders, the quality histogram and
VTU files for ParaView.

The model is rebuilt from the study's config stored in the log (the report needs nothing but
the log folder). Start and optimum are coloured on one scale per field, so that their colours
compare.
"""

from __future__ import annotations

import os

import numpy as np

from pdemesh.study.report.document import WINDOW, Document, pyplot


def _model(meta: dict):
    from pdemesh.models import get_model
    from pdemesh.study.spec import parse

    return get_model(parse(meta["config"], meta.get("source", "study")).model)


def profiles(doc: Document, meta: dict, designs: list[tuple[str, list[float]]]) -> None:
    """Start-versus-optimum meridian profiles r(z) (models with a ``meridian`` method)."""
    try:
        model = _model(meta)
    except Exception:  # noqa: BLE001 - the renders section reports why
        return
    if not hasattr(model, "meridian"):
        return
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 6.0), layout="constrained")
    for k, (label, x) in enumerate(designs):
        _, r, z = model.meridian(np.asarray(x, float), n_around=256)
        ax.plot(1e3 * r.mean(axis=1), 1e3 * z.mean(axis=1), color=f"C{k}", lw=2, label=label)
        if np.ptp(r, axis=1).max() > 1e-3 * r.max():  # not axisymmetric: show the envelope
            ax.fill_betweenx(1e3 * z.mean(axis=1), 1e3 * r.min(axis=1), 1e3 * r.max(axis=1),
                             color=f"C{k}", alpha=0.2)
            # and the two meridians through the widest and the narrowest section (a flute's
            # crest and trough): v columns of the largest and smallest mean radius
            mean_r = r.mean(axis=0)
            for j, style in ((int(np.argmax(mean_r)), "--"), (int(np.argmin(mean_r)), ":")):
                ax.plot(1e3 * r[:, j], 1e3 * z[:, j], color=f"C{k}", lw=1, ls=style,
                        label=f"{label}, v = {360 * j / r.shape[1]:.0f}°")
    ax.set(xlabel="radius r [mm]", ylabel="height z [mm]", title="meridian profile")
    ax.set_xlim(0.0, None)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend()
    doc.figure(fig, f"Wall profile r(z) of the {' and the '.join(d[0] for d in designs)} "
               "design (mean over the circumference; where the wall is not axisymmetric, "
               "a band from its narrowest to its widest radius and the meridians of its "
               "widest and narrowest sections)", "profile", "fig-profile")


def renders(doc: Document, meta: dict, designs: list[tuple[str, list[float]]]) -> list:
    """Renders of each (label, x), coloured by the stress field and by alpha, plus VTU files;
    returns the (label, analysis) pairs it made (for the test-machine figure). Only the last
    design (the optimum, whose force-travel figure the report draws) runs its final load
    cases (``when = "final"``, the crush: minutes a design); the others are analysed as the
    optimiser saw them."""
    try:
        model = _model(meta)
    except Exception as exc:  # noqa: BLE001 - a report without renders is still a report
        doc.para(f"No renders: the model could not be rebuilt from the log ({exc}).")
        return []
    analyses = []
    for k, (label, x) in enumerate(designs):
        try:
            an = model.analyse(np.asarray(x, float), final=k == len(designs) - 1)
        except Exception as exc:  # noqa: BLE001
            doc.para(f"{label}: analysis failed ({exc}).")
            continue
        if an is not None:
            analyses.append((label, an))
    if not analyses:
        doc.para("No renders: this model has no mesh (analytic test model).")
        return []
    from pdemesh.render import render_png
    from pdemesh.shell.vtk import to_pyvista, write_vtu

    polys = [(label, an, to_pyvista(an.shell_model, an.shell_result, cell_data=_cells(an)))
             for label, an in analyses]
    zone = next((k for k in polys[0][2].cell_data if k.endswith("_excluded")), None)
    shear = [np.asarray(p.cell_data["max_shear"]) for _, _, p in polys]
    alpha = [np.asarray(p.cell_data["alpha"]) for _, _, p in polys]
    shear_clim = (0.0, max(float(s.max()) for s in shear))
    alpha_clim = (min(float(a.min()) for a in alpha), 1.0)
    for label, _, poly in polys:
        poly.cell_data["max shear [MPa]"] = poly.cell_data["max_shear"] * 1e-6
        doc.png(render_png(poly, "max shear [MPa]", "max shear [MPa]", cmap="inferno",
                           clim=(shear_clim[0] * 1e-6, shear_clim[1] * 1e-6),
                           show_edges=False, window_size=WINDOW, fmt="%.3g", outline=zone,
                           view=("side", "iso")),
                f"{label}: max shear stress (same colour scale for every design)"
                + (f"; cyan: the {zone.removesuffix('_excluded').replace('_', ' ')} left out "
                   "of the stress constraint" if zone else ""), f"{label}-shear")
        doc.png(render_png(poly, "alpha", "alpha", clim=alpha_clim, show_edges=True,
                           window_size=WINDOW, fmt="%.4f", view=("side", "iso")),
                f"{label}: triangle quality alpha (same scale for every design)",
                f"{label}-alpha")
    _quality_histogram(doc, [(label, a) for (label, _, _), a in zip(polys, alpha, strict=True)])
    from pdemesh.study.report.buckling import buckling_section

    for label, an, poly in polys[-1:]:  # the optimum (the last design)
        buckling_section(doc, label, an, poly)
    vtu_dir = doc.folder / "vtu"
    for label, an in analyses:
        try:
            path = write_vtu(vtu_dir / f"{label}.vtu", an.shell_model, an.shell_result,
                             cell_data=_cells(an))
            doc.link(f"{label}.vtu (open in ParaView)", os.path.relpath(path, doc.folder))
        except (OSError, ValueError) as exc:
            doc.para(f"{label}: no VTU file ({exc}).")
    return analyses


def _cells(an) -> dict:
    """Cell arrays of an analysis for VTU and renders (alpha and zone masks)."""
    if hasattr(an, "cell_data"):
        return an.cell_data()
    return {"alpha": np.asarray(an.mesh.alpha(), float)}


def _quality_histogram(doc: Document, hist: list[tuple[str, np.ndarray]]) -> None:
    plt = pyplot()
    lo = min(float(a.min()) for _, a in hist)
    hi = max(float(a.max()) for _, a in hist)
    span = max(hi - lo, 1e-6)
    fig, ax = plt.subplots(figsize=(8, 3.6), layout="constrained")
    for label, a in hist:
        ax.hist(a, bins=40, range=(lo - 0.02 * span, hi + 0.02 * span), alpha=0.5,
                label=f"{label} (min {a.min():.4f}, mean {a.mean():.4f})")
    ax.set(xlabel="alpha (1 = equilateral)", ylabel="triangles",
           title="mesh quality over its actual range")
    ax.ticklabel_format(axis="x", useOffset=False)
    ax.legend(fontsize=8)
    doc.figure(fig, "Mesh quality histogram (alpha per triangle)", "quality", "fig-quality")
