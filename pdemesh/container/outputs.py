"""The container's outputs, objective and constraints: its schema (docs/architecture.md,
"Adding an output: two files"). Every name the container logs is declared here, with its unit
and label; the report, ``pdemesh analyse``, run summaries and sweep tables read them from here.

Objective: mass / mass at the start design. Constraints, normalised (see
:mod:`pdemesh.models.schema`): volume = volume target; stress (the KS bound of the constrained
elements' stress) <= stress limit.
"""

from __future__ import annotations

from pdemesh.container import loadcases
from pdemesh.container.config import ContainerSpec
from pdemesh.models.schema import Constraint, Output, Schema

BANDS = (("rim_bead", "rim bead"), ("base_band", "base band"))


def _thickness_label(spec: ContainerSpec) -> str:
    if spec.forming is not None:
        return "sheet gauge (vacuum forming)"
    return "wall thickness" if spec.thickness_profile is None else "thinnest wall thickness"


def _forming_outputs(spec: ContainerSpec) -> tuple[Output, ...]:
    """The outputs of a vacuum-formed wall: its thinnest element and its draft angles."""
    if spec.forming is None:
        return ()
    deg = {"unit": "rad", "display_unit": "deg", "scale": 180.0 / 3.141592653589793}
    return (
        Output("formed_min_thickness", "thinnest formed wall", "m", "um", 1e6,
               description="the vacuum-formed wall's thinnest element (the sheet gauge is "
               "'thickness')"),
        Output("min_draft", "least draft angle of the wall", **deg,
               description="from the vertical, on the mean meridian: below 0 an undercut, "
               "which a female mould cannot release"),
        Output("min_draft_ks", "draft angle, KS bound", **deg,
               description="smooth lower bound, what the optimiser constrains"),
        *((Output("draft_min", "draft angle required", **deg),)
          if spec.forming.draft_min is not None else ()),
    )


def _draft_constraint(spec: ContainerSpec) -> tuple[Constraint, ...]:
    """The draft-angle constraint of ``[model.forming] draft_min``, absolute in radians:
    relative to a 1 deg limit it would be 57 times steeper than the angle (a 10 deg undercut
    a violation of 11)."""
    if spec.forming is None or spec.forming.draft_min is None:
        return ()
    return (Constraint("draft", "min_draft_ks", ">=", "draft_min", "draft angle >= minimum",
                       normalise="absolute", shows="min_draft"),)


def schema(spec: ContainerSpec) -> Schema:
    """The schema of a container model with this [model] section."""
    measure = "max shear stress" if spec.stress_measure == "max_shear" else "von Mises stress"
    region = " (outside the rim zone)" if spec.rim_zone > 0 else ""
    mpa = {"unit": "Pa", "display_unit": "MPa", "scale": 1e-6}
    count = {"unit": "-", "digits": 6}
    outputs = (
        Output("mass", "mass", "kg", "g", 1e3, description="wall and base"),
        Output("volume", "volume", "m^3", "ml", 1e6),
        Output("volume_target", "volume target", "m^3", "ml", 1e6),
        Output("wall_area", "wall area", "m^2", "cm^2", 1e4),
        Output("base_area", "base area", "m^2", "cm^2", 1e4),
        Output("thickness", _thickness_label(spec), "m", "um", 1e6),
        *(o for name, label in BANDS if getattr(spec, name) is not None for o in (
            Output(f"{name}_thickness", f"{label} thickness", "m", "um", 1e6),
            Output(f"{name}_width", f"{label} width along the wall", "m", "mm", 1e3,
                   description="whole element rows of the study mesh, at the start design"))),
        *_forming_outputs(spec),
        Output("stress", f"{measure}{region}", **mpa,
               description="true maximum over the constrained elements"),
        Output("stress_ks", f"{measure}, KS bound", **mpa,
               description="Kreisselmeier-Steinhauser bound, what the optimiser constrains"),
        Output("stress_limit", "stress limit", **mpa),
        Output("max_shear", "max shear stress (whole wall)", **mpa),
        Output("max_von_mises", "max von Mises stress (whole wall)", **mpa),
        Output("max_displacement", "max displacement", "m", "mm", 1e3),
        Output("deflection_ratio", "max displacement / wall thickness",
               description="above ~0.5 the linear (small-deflection) analysis is not valid",
               warn_above=None if spec.analysis == "nonlinear" else 0.5,
               warning="the linear (small-deflection) analysis is not valid above about 0.5 "
               "wall thicknesses: check with analysis = \"nonlinear\" or pdemesh verify"),
        Output("max_rotation", "max rotation", "rad", "deg", 180.0 / 3.141592653589793,
               description="largest nodal rotation (native solver; CalculiX prints none)"),
        Output("max_plastic_strain", "max equivalent plastic strain"),
        Output("min_alpha", "min triangle quality alpha"),
        Output("mean_alpha", "mean triangle quality alpha"),
        Output("inverted", "inverted triangles", **count),
        Output("n_triangles", "triangles", **count),
        Output("n_vertices", "vertices", **count),
        Output("fe_iterations", "Newton iterations", **count),
        Output("seconds_geometry", "seconds: surface, volume and areas", "s"),
        Output("seconds_mesh", "seconds: mesh mapped (and smoothed), quality", "s"),
        Output("seconds_fe", "seconds: shell analysis", "s"),
        Output("seconds", "seconds per evaluation", "s"),
    )
    constraints = (
        Constraint("volume", "volume", "==", "volume_target", "volume = target"),
        Constraint("stress", "stress_ks", "<=", "stress_limit", f"{measure} <= limit",
                   shows="stress"),
    )
    if spec.buckling_min is not None:
        outputs += (
            Output("buckling_factor", "lowest buckling factor of the rim load",
                   description="linear buckling about the linear pre-buckling state"),
            Output("buckling_factor_ks", "buckling factor, KS bound of the lowest modes",
                   description="smooth lower bound over the computed modes"),
            Output("buckling_min", "buckling factor required"),
            Output("buckling_waves", "dominant circumferential harmonic of the first mode",
                   digits=6, ratio=False,
                   description="the largest harmonic only: a localised mode has several (the "
                   "report's buckling table gives the spectrum)"),
            Output("seconds_buckling", "seconds: linear buckling", "s"),
        )
        constraints += (Constraint("buckling", "buckling_factor_ks", ">=", "buckling_min",
                                   "buckling factor >= minimum", shows="buckling_factor"),)
    constraints += _draft_constraint(spec)
    # [[model.load_cases]]: <case>.<output> and their constraints (pdemesh.container.loadcases)
    constraints += tuple(Constraint(name, name, sense, limit, label) for name, sense, limit,
                         label in loadcases.constraints(spec.load_cases))
    shown = {"Pa": ("MPa", 1e-6), "m": ("mm", 1e3), "N/m": ("N/mm", 1e-3)}
    outputs += tuple(Output(name, label, unit, *shown.get(unit, (None, 1.0))) for
                     name, label, unit in loadcases.outputs(spec.load_cases))
    bands = tuple(f"{name}_thickness" for name, _ in BANDS if getattr(spec, name) is not None)
    buckling = ("buckling_factor",) if spec.buckling_min is not None else ()
    cases = tuple(name for name, _, _ in loadcases.outputs(spec.load_cases))
    summary = ("mass", "volume", "thickness", *bands, "stress", "stress_limit", *buckling,
               "max_shear", "max_displacement", "deflection_ratio", "min_alpha", "n_triangles",
               *cases)
    return Schema(outputs, "mass", constraints, summary, objective_label="mass / start mass")
