"""Entry point of the shell analysis: ``solve(model, backend=...) -> ShellResult``.

Dispatches to the native solver (``native.static.solve_native``, geometrically linear, or
``native.loadcontrol.solve_nonlinear``, corotational large rotations, both under load control;
``native.linearpath.solve_arc_length`` for arc-length path following in either geometry) or to
CalculiX
(``calculix.run.solve_calculix``, NLGEOM for the nonlinear geometry); all return the same
:class:`ShellResult`.
"""

from __future__ import annotations

from .model import ShellModel, ShellResult

BACKENDS = ("native", "calculix")
GEOMETRIES = ("linear", "nonlinear")
PATHS = ("load", "arc-length")


def solve(
    model: ShellModel,
    *,
    backend: str = "native",
    geometry: str = "linear",
    path: str = "load",
    load_steps: int = 1,
    layers: int = 8,
    tol: float = 1e-6,
    max_iterations: int = 25,
    raise_on_failure: bool = False,
    **options,
) -> ShellResult:
    """Static analysis of ``model``; linear elastic, or elasto-plastic if the material yields.

    backend      "native" (DKT + OPT facet shell, this package) or "calculix" (ccx, S6)
    geometry     "linear" (small displacements, the default) or "nonlinear" (large rotations,
                 small strains: native corotational facets, ccx NLGEOM); nodal forces are dead
                 loads, nodal moments fixed vectors conjugate to the spin of the node (see
                 docs/theory.md, "Loads and moments under large rotation")
    path         "load" (load control, the default: the load factor rises from 0 to 1 in
                 increments; it stops at a limit point) or "arc-length" (native only;
                 CalculiX has no arc-length method: ccx's *STATIC step is load-controlled)
    load_steps   initial number of equal load increments (native: cut back automatically)
    layers       through-thickness integration layers (plastic models)
    tol          Newton-Raphson tolerance on |residual| / |external force| (free dofs)
    max_iterations  per load increment
    raise_on_failure  raise ShellConvergenceError (carrying the partial result) instead of
                 returning a result with ``converged=False``
    options      backend-specific keywords. Both: ``track`` ((node, dof) pairs recorded in
                 ``result.path`` per converged increment). native: ``max_cutbacks`` (halvings
                 of the load increment, or of the arc, before giving up, default 10),
                 ``thickness_rule`` ("corrected": layer mid-plane points with weights making
                 the elastic stiffness and the fully plastic moment exact; "midpoint": plain
                 equal-layer midpoint rule), ``membrane`` (a key of
                 ``native.element.MEMBRANES``, default "opt"), ``bending`` ("dkt",
                 Kirchhoff, the default; "dkmt", with transverse shear: docs/theory.md,
                 "Transverse shear: the DKMT option"; on curved shells use it with the OPT
                 membrane: with Allman's it is over-flexible, "Scordelis-Lo: what the
                 converged shell gives"); with path="arc-length"
                 also ``max_steps`` (budget of increments, default 200),
                 ``desired_iterations`` (5), ``max_arc`` (largest arc over the first, 10),
                 ``psi`` (load weight of the constraint, 0: cylindrical), ``plateau`` and
                 ``stop_at_plateau`` (collapse plateau: stiffness ratio, 1e-3); see
                 ``native.linearpath.solve_arc_length``
    """
    if geometry not in GEOMETRIES:
        raise ValueError(f"unknown geometry {geometry!r}; valid: {', '.join(GEOMETRIES)}")
    if path not in PATHS:
        raise ValueError(f"unknown path {path!r}; valid: {', '.join(PATHS)}")
    if backend == "calculix" and path == "arc-length":
        raise ValueError("path='arc-length' needs backend='native': CalculiX has no arc-length "
                         "method (its *STATIC step is load-controlled)")
    common = dict(load_steps=load_steps, layers=layers, raise_on_failure=raise_on_failure)
    if backend == "native":
        common.update(tol=tol, max_iterations=max_iterations)
        if path == "arc-length":
            from .native import solve_arc_length

            return solve_arc_length(model, geometry=geometry, **common, **options)
        if geometry == "nonlinear":
            from .native.loadcontrol import solve_nonlinear

            return solve_nonlinear(model, **common, **options)
        from .native import solve_native

        return solve_native(model, **common, **options)
    if backend == "calculix":
        from .calculix import solve_calculix

        return solve_calculix(model, geometry=geometry, **common, **options)
    raise ValueError(f"unknown shell backend {backend!r}; valid: {', '.join(BACKENDS)}")
