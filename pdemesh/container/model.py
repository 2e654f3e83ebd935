"""The yogurt container of the paper's numerical example as a black box (docs/theory.md, "The
container problem").

The wall is a PDE patch from the base circle (u = 0) to the rim circle (u = 1); the flat base
disk closes the bottom. The base edge is clamped, a vertical line load (default 15 N/m) pushes
down along the rim. Design variables transform the boundary curves (and optionally set the
s, t scalars and the wall thickness).

One evaluation: curves -> PDE surface -> the study's fixed (u, v) mesh mapped through X(u, v)
-> shell analysis -> outputs (declared in :mod:`pdemesh.container.outputs`). The (u, v) mesh is
built and smoothed once, at the start design, and kept for the whole study, so the black box is
a smooth function of x (no mesh noise in finite-difference gradients); only the rows on the
edges of the bands (rim bead, base band) move, to each design's edges, so that the bands keep
the file's widths (:mod:`pdemesh.container.bands`). Volume and areas come from the continuous
surface by quadrature.

The stress limit is stress_fraction * sigma_y / sqrt(3) for the max-shear measure (von Mises
shear yield) or stress_fraction * sigma_y for von Mises. With ``rim_zone > 0`` elements in the
band u > 1 - rim_zone are left out of the constrained stress (the true maximum over the whole
wall is still logged as ``max_shear``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from pdemesh.container import bands, forming, loadcases, resources
from pdemesh.container import profile as thickness_profile
from pdemesh.container.config import ContainerConfig, ContainerSpec, calculix_path
from pdemesh.container.loadcases import check_backend, check_cases
from pdemesh.container.measures import Measures, measure
from pdemesh.container.outputs import schema
from pdemesh.container.probes import ProbeBases, analyse_group, model_tag, run_to_end
from pdemesh.container.reductions import circumferential_waves, ks_max
from pdemesh.errors import AnalysisError, DesignError, GeometryError, InputError
from pdemesh.geometry import Design, build_design, build_mesh
from pdemesh.meshing import SurfaceMesh, remap_mesh
from pdemesh.models.base import Model
from pdemesh.surfacemesh import knot_u, move_knots


@dataclass
class ContainerAnalysis:
    """Everything about one analysed design: outputs, design, mesh, FE model and result."""

    info: dict
    design: Design
    mesh: SurfaceMesh
    shell_model: object | None
    shell_result: object | None

    zones: dict | None = None  # name -> (m,) 0/1 element mask
    buckling: object | None = None  # pdemesh.shell.BucklingResult, when the study asks for it
    # load case name -> force-travel DataFrame (imperfection, travel m, force N) of the
    # platen cases: the top-load crush paths, the side squeeze's linear line
    curves: dict | None = None
    cases: dict | None = None  # load case name -> (model, result, buckling) of the linear cases

    @property
    def surface(self):
        return self.design.surface

    def cell_data(self) -> dict:
        """Per-triangle arrays for VTU files and renders: alpha and the zone masks."""
        return {"alpha": np.asarray(self.mesh.alpha(), float), **(self.zones or {})}


def stress_limit(spec: ContainerSpec) -> float:
    """Allowed stress (Pa) of the study's measure."""
    sy = spec.material.yield_stress
    base = sy / np.sqrt(3.0) if spec.stress_measure == "max_shear" else sy
    return spec.stress_fraction * base


BASE_STEP = 1e-6  # largest relative FD step whose buckling factors come from the base modes
PREPARED_DOFS = 500_000  # dofs of the probes a group holds paused at once (~1.5 GB at 3 kB/dof)


class ContainerModel(Model):
    """The container study as a black box: ``evaluate(x) -> (f, eq, ineq, info)``.

    Built from a validated :class:`ContainerConfig`. ``n_triangles`` and ``backend`` override the
    study's mesh size and shell backend.
    """

    def __init__(self, cfg: ContainerConfig, *, n_triangles: int | None = None,
                 backend: str | None = None):
        self.cfg = cfg
        self.spec = cfg.model
        self.backend = backend or self.spec.backend
        self.variables = cfg.variables
        self.schema = schema(self.spec)
        self.limit = stress_limit(self.spec)
        self.uses_base = self.spec.buckling_min is not None and self.backend == "native"
        if self.backend == "calculix":
            self.ccx = calculix_path(self.spec.ccx, cfg.source)
        self.mesh_spec = cfg.mesh if n_triangles is None else cfg.with_mesh(
            n_triangles=n_triangles, rows=None, columns=None).mesh
        # memory and time of one evaluation, from the mesh size: refused before anything is
        # built when the machine cannot hold it (InputError)
        self.resources = resources.guard(self.mesh_spec, cfg.source)
        widths = tuple(getattr(self.spec, b).width if getattr(self.spec, b) else 0.0
                       for b in ("base_band", "rim_bead"))
        try:
            d = self.design(self.x0)
            edges = bands.edges(self.spec, d)  # a row of the mesh at each band's edge
            self.base_mesh = build_mesh(self.mesh_spec, d.surface, thickness=cfg.thinnest_wall(),
                                        extent_extra=widths, source=cfg.source,
                                        knots={f"model.{b}.width": u for b, u in edges.items()})
            m0 = measure(d.surface, d.curves["p0"], d.curves["p1"])
        except GeometryError as exc:
            raise InputError(f"the start design is not a valid container: {exc}",
                             source=cfg.source, key="variables") from None
        if self.base_mesh.n_triangles > resources.triangles_of(self.mesh_spec):
            # the wave rule laid out more columns than asked (geometry.layout): guard the
            # mesh as built
            self.resources = resources.guard(replace(
                self.mesh_spec, n_triangles=self.base_mesh.n_triangles, rows=None,
                columns=None), cfg.source)
        z = np.concatenate([d.curves["p0"].samples[:, 2], d.curves["p1"].samples[:, 2]])
        check_cases(self.spec.load_cases, float(z.min()), float(z.max()), cfg.source)
        check_backend(self.spec.load_cases, self.backend, cfg.source)
        self.band_rows = dict(zip(edges, self.base_mesh.knot_rows, strict=True))
        self.bands = bands.masks(self.base_mesh, self.band_rows)  # name -> element mask
        # what FD probes reuse from their base point: modes and factorised stiffness; the tag
        # names this model (configuration and mesh) in a pool's shared folder
        self.probe_bases = ProbeBases(
            self._design_shell_model, self.spec.buckling_modes, self.spec.membrane,
            model_tag(cfg, self.mesh_spec, self.base_mesh.uv, self.base_mesh.triangles))
        self.reference = self.mass_ref = self._mass(m0, d, edges)
        # the load cases' constraint limits are constants too (zero gradients)
        self.constant_outputs = type(self).constant_outputs | {
            limit for _, _, limit, _ in loadcases.constraints(self.spec.load_cases)} | (
            {"draft_min"} if self.spec.forming is not None
            and self.spec.forming.draft_min is not None else set())

    def share(self, folder) -> None:
        """The pool's shared folder (or None) for the FD probes' base modes and claims."""
        self.probe_bases.folder = None if folder is None else Path(folder)

    constant_outputs = frozenset(("volume_target", "stress_limit", "buckling_min"))
    last: tuple | None = None  # (design bytes, ContainerAnalysis) of the latest evaluation

    def differentiable(self) -> frozenset:
        """Outputs with exact gradients (:mod:`pdemesh.container.gradients`)."""
        from pdemesh.container import gradients

        return gradients.differentiable(self)

    def outputs_and_gradient(self, x, names=None) -> tuple[dict, dict]:
        """Outputs of x and the exact gradients of ``names`` from one analysis."""
        from pdemesh.container import gradients

        return gradients.outputs_and_gradient(self, x, names)

    @classmethod
    def from_config(cls, cfg: ContainerConfig, **kwargs) -> ContainerModel:
        return cls(cfg, **kwargs)

    @classmethod
    def from_file(cls, path, **kwargs) -> ContainerModel:
        from pdemesh.container.config import load_config

        return cls(load_config(path), **kwargs)

    # -- pieces ---------------------------------------------------------------------------------

    def design(self, x) -> Design:
        """Values, curves and surface of design x (the one design path)."""
        return build_design(self.cfg.geometry, self.variables.values(x))

    def element_thickness(self, values: dict, n_elements: int) -> np.ndarray | float:
        """Wall thickness per element (m): the wall's, the bands' where they are."""
        t = self.cfg.thickness(values)
        if not self.bands:
            return t
        out = np.full(n_elements, t)
        for name, mask in self.bands.items():
            out[mask] = self.cfg.band_thickness(name, values)
        return out

    def wall_thickness(self, d: Design, wall: SurfaceMesh) -> np.ndarray | float:
        """Thickness (m) of each element of design d's wall mesh: uniform with the bands, or
        the thickness profile at each element's meridian fraction."""
        profile = self.spec.thickness_profile
        if self.spec.forming is not None:
            return forming.element_thickness(self.spec.forming, d.values, wall, d.surface,
                                             bands.axis_of(d))
        if profile is None:
            return self.element_thickness(d.values, wall.n_triangles)
        return thickness_profile.element_thickness(profile, d.values, wall,
                                                   self.meridian_fraction(d))

    def _draft(self, d: Design) -> dict:
        """The formed wall's least draft angle and its KS bound (rad), and the limit (rad)
        when ``[model.forming] draft_min`` (deg) asks for one."""
        low, ks = forming.design_draft(d.surface, bands.axis_of(d))
        out = {"min_draft": low, "min_draft_ks": ks}
        if self.spec.forming.draft_min is not None:
            out["draft_min"] = float(np.radians(self.spec.forming.draft_min))
        return out

    def meridian_fraction(self, d: Design) -> thickness_profile.MeridianFraction:
        """s(u) of design d (the thickness profile's coordinate along the wall), built once
        per design: the mass and the element thicknesses of one evaluation share it."""
        kept = getattr(self, "_fraction", None)
        if kept is None or kept[0] is not d.surface:
            kept = self._fraction = (d.surface, thickness_profile.MeridianFraction(
                d.surface, bands.axis_of(d)))
        return kept[1]

    def _mass(self, m: Measures, d: Design, edges: dict) -> float:
        """Density x (wall thickness x (wall + base area) + the bands' extra thickness x their
        area), every area from the continuous surface (a band's between its ring and its
        edge u, ``edges``), so the mass does not depend on the mesh; with a thickness profile
        the integral of the profile over the wall plus the base disk at its base value; with
        a forming model the sheet disk within the rim (gauge x its area), which the formed
        wall and base conserve."""
        profile = self.spec.thickness_profile
        if self.spec.forming is not None:  # the sheet within the rim: the model conserves it
            return (self.spec.material.density * self.spec.forming.gauge_of(d.values)
                    * abs(d.curves["p1"].projected_area()))
        if profile is not None:
            return thickness_profile.profile_mass(profile, d.values, d.surface, m.base_area,
                                                  self.meridian_fraction(d),
                                                  self.spec.material.density)
        rho, t = self.spec.material.density, self.cfg.thickness(d.values)
        mass = rho * t * (m.wall_area + m.base_area)
        for name, (u0, u1) in bands.spans(edges).items():
            mass += rho * (self.cfg.band_thickness(name, d.values) - t) * bands.band_area(
                d.surface, u0, u1)
        return mass

    def _material(self, analysis: str | None = None):
        from pdemesh.shell import Material

        m = self.spec.material
        plastic = (analysis or self.spec.analysis) != "elastic"
        yield_stress = m.yield_stress if plastic else None
        return Material(E=m.E, nu=m.nu, density=m.density, yield_stress=yield_stress,
                        hardening=m.hardening)

    def shell_model(self, mesh: SurfaceMesh, thickness, analysis: str | None = None):
        """The FE model of the wall: base row clamped (6 dofs), rim line load downwards;
        thickness (m): one value, or one per element; the material yields unless the
        analysis (default the study's) is "elastic"."""
        from pdemesh.shell import ShellModel, line_load

        base = np.flatnonzero(mesh.row == 0)
        rim = np.flatnonzero(mesh.row == mesh.row.max())
        rim = rim[np.argsort(mesh.uv[rim, 1])]
        fixed = np.column_stack([np.repeat(base, 6), np.tile(np.arange(6), len(base))])
        loads = line_load(mesh.points, rim, (0.0, 0.0, -self.spec.rim_load), closed=True)
        return ShellModel(mesh.points, mesh.triangles, thickness, self._material(analysis), fixed,
                          loads)

    # -- the black box --------------------------------------------------------------------------

    def analyse(self, x=None, *, mesh: SurfaceMesh | None = None, backend: str | None = None,
                fe: bool = True, base=None, analysis: str | None = None,
                with_buckling: bool = True, buckling_estimate: float | None = None,
                final: bool = True) -> ContainerAnalysis:
        """Full analysis of design x (default: the start). Raises a DesignError on bad designs.

        mesh: a (u, v) mesh to use instead of the study's (it is re-mapped to this design);
        base: the base point when x is a finite-difference probe of it (the buckling factors
        then come from the base point's modes, see :meth:`_buckle`); analysis: override the
        study's ("elastic", "elastoplastic", "nonlinear"); with_buckling=False skips the buckling
        analysis; buckling_estimate: a known lowest factor (e.g. the native one) that saves
        CalculiX a rescaling run; final=False leaves out the load cases evaluated only at
        the end (``when = "final"``), as the optimiser's evaluations do.
        """
        return run_to_end(self._analysis(x, mesh=mesh, backend=backend, fe=fe, base=base,
                                          analysis=analysis, with_buckling=with_buckling,
                                          buckling_estimate=buckling_estimate, final=final),
                           self.probe_bases)

    def outputs_group(self, xs, base) -> list:
        """Every output of the FD probes xs of base point ``base`` (``Model.outputs_group``):
        each probe is analysed up to where it needs the base point's buckling modes (its
        linear solve included), then the modes are fetched once (in a pool: waited for while
        another worker computes them, :mod:`pdemesh.container.probes`), then every probe is
        finished (in chunks of at most ``PREPARED_DOFS`` dofs of paused probes: 10 probes of
        the 16k study). The values are those of :meth:`outputs`, bit for bit: each probe
        runs the same steps, only interleaved. Seconds per probe: its own steps, the wait
        counted to the first."""
        # a paused probe holds its stiffness, element operators and stresses (about 3 kB per
        # dof): so many are prepared at a time that they hold at most PREPARED_DOFS dofs
        size = max(1, PREPARED_DOFS // (6 * self.base_mesh.n_vertices))
        return analyse_group(lambda x: self._analysis(x, base=base, final=False), xs,
                             self.probe_bases, size)

    def _analysis(self, x=None, *, mesh: SurfaceMesh | None = None, backend: str | None = None,
                  fe: bool = True, base=None, analysis: str | None = None,
                  with_buckling: bool = True, buckling_estimate: float | None = None,
                  final: bool = True):
        """:meth:`analyse` as a generator: a finite-difference probe pauses once, yielding its
        base point, to be sent that base point's buckling modes (``probes.run_to_end`` does, or
        :meth:`outputs_group` for several probes); it returns the ContainerAnalysis.
        ``info["seconds"]`` leaves out the pause."""
        t0 = time.perf_counter()
        paused = [0.0]  # seconds spent paused (for the base modes)
        x = self.x0 if x is None else np.asarray(x, dtype=float)
        d = self.design(x)
        m = measure(d.surface, d.curves["p0"], d.curves["p1"])
        thick = self.cfg.thickness(d.values)
        edges = bands.edges(self.spec, d)  # this design's band edges (u)
        t1 = time.perf_counter()
        wall = self.wall_mesh(d, mesh, edges)
        a = wall.alpha()
        n_inverted = int(wall.inverted().sum())
        t2 = time.perf_counter()
        info = {
            "seconds_geometry": t1 - t0, "seconds_mesh": t2 - t1,
            "mass": self._mass(m, d, edges), "volume": m.volume,
            "volume_target": self.spec.volume_target, "wall_area": m.wall_area,
            "base_area": m.base_area, "thickness": thick,
            **{f"{b}_thickness": self.cfg.band_thickness(b, d.values) for b in self.bands},
            **self._band_widths(d, wall),
            "min_alpha": float(a.min()), "mean_alpha": float(a.mean()),
            "inverted": n_inverted, "n_triangles": wall.n_triangles,
            "n_vertices": wall.n_vertices, "stress_limit": self.limit,
        }
        if self.spec.forming is not None:
            info.update(self._draft(d))
        warned = bands.warnings_of(self.cfg, d.values)
        if warned:  # plain data (one string), for the log and the report
            info["warnings"] = "; ".join(warned)
        if n_inverted:
            raise GeometryError(f"the design folds the mesh ({n_inverted} inverted triangles)",
                                info=info)
        model = result = buckling = None
        curves: dict = {}
        cases: dict = {}
        if fe:
            backend = backend or self.backend
            analysis = analysis or self.spec.analysis
            info["analysis"] = analysis
            model = self.shell_model(wall, self.wall_thickness(d, wall),
                                     analysis)
            if self.spec.buckling_min is not None and with_buckling:
                buckling = yield from self._buckle(model, backend, wall, info, x, base,
                                                   buckling_estimate, paused)
            prebuckling = getattr(buckling, "prebuckling", None)
            if prebuckling is not None and analysis == "elastic":
                result = prebuckling  # the linear elastic state the buckling analysis solved
                info["fe_iterations"], info["seconds_fe"] = 1, 0.0
            else:
                result = self._solve(model, backend, info, analysis)
            if self.spec.forming is not None:  # deflection against the thinnest formed wall
                thick = info["formed_min_thickness"] = float(np.min(model.element_thickness()))
            info.update(self._stress_outputs(wall, result, thick))
            info.update(self._load_cases(model, wall, backend, analysis, info, curves, final,
                                         cases))
        info["seconds"] = time.perf_counter() - t0 - paused[0]
        return ContainerAnalysis(info, d, wall, model, result, self.zones(wall), buckling,
                                 curves or None, cases or None)

    def _buckle(self, model, backend: str, wall: SurfaceMesh, info: dict, x=None, base=None,
                estimate: float | None = None, paused: list | None = None):
        """Linear buckling of the rim load: the lowest factor, its KS bound over the computed
        modes (smooth where modes cross), and the first mode's circumferential wave count.
        A generator (driven by :meth:`_analysis`): a probe pauses for its base point's modes,
        and adds the seconds of the pause to ``paused[0]``.

        A finite-difference probe x of a base point (native solver, |x - base| <= BASE_STEP
        relative) takes its factors by Rayleigh-Ritz on the base point's modes: exact to
        O(|x - base|^2) (1e-14 relative at the default forward steps, measured against full
        solves), at the cost of the linear solve alone. The base modes come from the base
        point's own evaluation (in a pool, waited for while another worker computes them:
        :mod:`pdemesh.container.probes`), or are recomputed the same way, so the answer does
        not depend on which process evaluated what.
        """
        from pdemesh.shell import BucklingResult, buckle

        t1 = time.perf_counter()
        options = {"membrane": self.spec.membrane, "count_negative": False} \
            if backend == "native" else {"ccx": calculix_path(self.spec.ccx, self.cfg.source),
                                         "estimate": estimate}
        probe = (backend == "native" and base is not None and x is not None
                 and 0 < np.max(np.abs(x - base) / np.maximum(1.0, np.abs(base))) <= BASE_STEP)
        if probe:
            from pdemesh.shell.buckling import probe_state, ritz_factors

            base = np.asarray(base, float)
            # the probe's own linear solve first, then a pause for the base modes: another
            # worker may be computing them (ProbeBases.claim)
            st = probe_state(model, membrane=self.spec.membrane,
                             base=self.probe_bases.stiffness(base))
            t_pause = time.perf_counter()
            modes = yield base
            t_paused = time.perf_counter() - t_pause
            if paused is not None:
                paused[0] += t_paused
            lam, pre = ritz_factors(st, modes)
            b = BucklingResult(lam, modes[: len(lam)], time.perf_counter() - t1 - t_paused,
                               message="Rayleigh-Ritz on the base point's modes",
                               prebuckling=pre)
        else:
            keep = backend == "native" and x is not None
            claim = None
            if keep and base is not None:  # a point of an FD gradient: its probes follow
                options["keep_stiffness"] = True
                claim = self.probe_bases.claim(np.asarray(x, float))
            try:
                b = buckle(model, n_modes=self.spec.buckling_modes, backend=backend, **options)
                if keep:
                    self.probe_bases.remember(np.asarray(x, float), b.modes, b.stiffness)
                    b.stiffness = None
            finally:
                self.probe_bases.release(claim)
        info["buckling_from_base"] = bool(probe)
        lam = np.asarray(b.load_factors, float)
        if lam.size == 0:
            raise AnalysisError(f"no positive buckling factor: {b.message}", info=info)
        info["buckling_factor"] = float(lam[0])
        info["buckling_factor_ks"] = float(lam[0] * -ks_max(-lam / lam[0],
                                                             self.spec.buckling_rho))
        info["buckling_min"] = self.spec.buckling_min
        info["buckling_waves"] = circumferential_waves(wall, b.modes[0])
        info["seconds_buckling"] = time.perf_counter() - t1 - (0.0 if paused is None
                                                               else paused[0])
        # of which the linear pre-buckling state (native full solves; None otherwise)
        info["seconds_prebuckling"] = (b.info or {}).get("seconds_prebuckling")
        return b

    def _design_shell_model(self, x: np.ndarray):
        """The shell model of design x on the study's mesh (the probes' base points)."""
        d = self.design(x)
        wall = self.wall_mesh(d)
        return self.shell_model(wall, self.wall_thickness(d, wall))

    def wall_mesh(self, d: Design, mesh: SurfaceMesh | None = None,
                  edges: dict | None = None) -> SurfaceMesh:
        """The study's (u, v) mesh mapped to design d, its band-edge rows moved to d's band
        edges (``edges``, else computed; :mod:`pdemesh.container.bands`); with ``[mesh]
        per_design = "smooth"`` re-smoothed for this design (the paper's procedure: same
        topology, the band-edge rows kept on their u)."""
        mesh = mesh or self.base_mesh
        if mesh.knot_rows:
            edges = bands.edges(self.spec, d) if edges is None else edges
            wall = move_knots(mesh, list(edges.values()), d.surface)
        else:
            wall = remap_mesh(mesh, d.surface)
        if self.mesh_spec.per_design == "smooth":
            from pdemesh.smoothing import smooth

            wall = smooth(wall, sweeps=self.mesh_spec.per_design_sweeps,
                          slide_boundary=self.mesh_spec.slide_boundary)
        return wall

    def _band_widths(self, d: Design, wall: SurfaceMesh) -> dict:
        """{NAME_width: m} of each band on this design's mesh: the meridian arc length from
        its ring to its knot row (the file's width, to round-off, on every mesh)."""
        spans = bands.spans(dict(zip(self.band_rows, knot_u(wall), strict=True)))
        axis = bands.axis_of(d)
        return {f"{b}_width": bands.arc_length(d.surface, axis, u0, u1)
                for b, (u0, u1) in spans.items()}

    def zones(self, wall: SurfaceMesh) -> dict:
        """Element masks (0/1) of the zones the model treats apart (VTU, renders)."""
        u_el = wall.uv[wall.triangles, 0].mean(axis=1)
        out = {name: mask.astype(np.uint8) for name, mask in self.bands.items()}
        if self.spec.rim_zone > 0:
            out["rim_zone_excluded"] = (u_el > 1.0 - self.spec.rim_zone).astype(np.uint8)
        return out

    def _load_cases(self, model, wall: SurfaceMesh, backend: str, analysis: str,
                    info: dict, curves: dict, final: bool = True,
                    keep: dict | None = None) -> dict:
        """The outputs of ``[[model.load_cases]]`` on this design's shell model (its mesh,
        supports, thickness and material; :mod:`pdemesh.container.loadcases`), with the KS
        outputs of the linear cases (:mod:`~.loadcase_gradients`); none without. ``curves``
        receives the platen cases' force-travel paths (``ContainerAnalysis``), ``keep`` the
        linear cases' states (their exact gradients read them)."""
        if not self.spec.load_cases:
            return {}
        from pdemesh.container import loadcase_gradients, loadcases
        from pdemesh.container.casesolve import CaseSolves
        from pdemesh.shell.options import Section

        rim = np.flatnonzero(wall.row == wall.row.max())
        rim = rim[np.argsort(wall.uv[rim, 1])]
        spec = self.spec
        design = {"mass": info["mass"], "volume": info["volume"], "rim_load": spec.rim_load,
                  "plastic": self._material("elastoplastic"), "limit": self.limit,
                  "ks_rho": spec.ks_rho, "buckling_rho": spec.buckling_rho,
                  "buckling_modes": spec.buckling_modes}
        shell = {"backend": backend} if backend == "native" else {
            "backend": backend, "ccx": calculix_path(self.spec.ccx, self.cfg.source)}
        # the linear cases share the element stiffness and, with the same supports, one
        # factorisation (the study's own analysis too when it is linear elastic and native)
        study = Section(membrane=self.spec.membrane, layers=self.spec.layers) \
            if analysis == "elastic" else None
        out: dict = {}
        keep = {} if keep is None else keep
        cases = [c for c in spec.load_cases if final or c.when != "final"]
        paths: dict = {}  # filled in the solve order, handed on in the cases' order
        with CaseSolves(lambda m: self._solve(m, backend, {}, analysis), shell,
                        study_section=study) as solves:
            for case in loadcases.solve_order(cases):
                res = out[case.name] = loadcases.evaluate(case, model, rim, solves, design,
                                                          shell, paths, keep)
                if case.name in keep:
                    res.update(loadcase_gradients.case_outputs(case, keep[case.name], design))
                if case.kind == "side_squeeze":  # linear elastic: the line through its point
                    paths[case.name] = pd.DataFrame({
                        "imperfection": "linear", "travel": [0.0, case.travel],
                        "force": [0.0, res[f"{case.name}.force"]]})
        curves.update({c.name: paths[c.name] for c in cases if c.name in paths})
        return {k: v for case in cases for k, v in out[case.name].items()}

    def _solve(self, model, backend: str, info: dict, analysis: str | None = None):
        from pdemesh.shell import solve

        t1 = time.perf_counter()
        # CalculiX: in-plane stresses, as the native shell computes them (its 3D stress from the
        # expanded solid has a spurious through-thickness part at clamped edges)
        options = {"stress": "plane", "ccx": calculix_path(self.spec.ccx, self.cfg.source)} \
            if backend == "calculix" else {"membrane": self.spec.membrane}
        try:
            geometry = "nonlinear" if (analysis or self.spec.analysis) == "nonlinear" else "linear"
            result = solve(model, backend=backend, geometry=geometry, layers=self.spec.layers,
                           load_steps=self.spec.load_steps, **options)
        except np.linalg.LinAlgError as exc:
            raise AnalysisError(f"shell analysis failed: {exc}", info=info) from None
        info["seconds_fe"] = time.perf_counter() - t1
        info["fe_iterations"] = int(result.iterations)
        if not result.converged:
            raise AnalysisError(f"shell analysis did not converge: {result.message}", result,
                                info=info)
        return result

    def _stress_outputs(self, wall: SurfaceMesh, result, thickness: float) -> dict:
        field = "max_shear" if self.spec.stress_measure == "max_shear" else "von_mises"
        u_el = wall.uv[wall.triangles, 0].mean(axis=1)
        element_stress = np.asarray(getattr(result, field))[u_el <= 1.0 - self.spec.rim_zone]
        u_max = float(np.linalg.norm(result.displacement[:, :3], axis=1).max())
        rotation = (float(np.linalg.norm(result.displacement[:, 3:], axis=1).max())
                    if result.backend != "calculix" else None)
        return {
            "max_shear": result.max_max_shear,
            "max_von_mises": result.max_von_mises,
            "stress": float(element_stress.max()),
            "stress_ks": ks_max(element_stress / self.limit, self.spec.ks_rho) * self.limit,
            "max_plastic_strain": float(np.max(result.plastic_strain)),
            "max_displacement": u_max,
            "deflection_ratio": u_max / thickness,
            "max_rotation": rotation,
        }

    def meridian(self, x=None, n: int = 201, n_around: int = 64):
        """The wall's meridian profile of design x: u (n,), and r, z (n, n_around) in m.

        r is the distance from the cup's axis (the line through the base and rim centroids'
        xy), sampled at n_around equal steps of v; for an axisymmetric cup every column is the
        same profile.
        """
        d = self.design(self.x0 if x is None else np.asarray(x, float))
        u = np.linspace(0.0, 1.0, n)
        v = 2 * np.pi * np.arange(n_around) / n_around
        X = np.asarray(d.surface.evaluate_grid(u, v))
        axis = 0.5 * (d.curves["p0"].centroid[:2] + d.curves["p1"].centroid[:2])
        return u, np.linalg.norm(X[..., :2] - axis, axis=-1), X[..., 2]

    def certificate_estimate(self, calculix: bool = True) -> dict:
        """Seconds and the finest mesh's peak bytes of :meth:`certificate` (its defaults)."""
        return resources.certificate_estimate(self.base_mesh.n_triangles, calculix)

    def certificate(self, x, **options):
        """The convergence certificate of design x (:mod:`pdemesh.container.certificate`)."""
        from pdemesh.container.certificate import certify

        return certify(self, np.asarray(x, float), **options)

    def outputs(self, x, base=None) -> dict:
        """Every output of design x (SI units); raises a DesignError for a bad design.
        The analysis of the latest design that is not an FD probe is kept (``last``): its
        exact gradient (:meth:`outputs_and_gradient`) reuses it. x None: the start design."""
        x = self.x0 if x is None else np.asarray(x, dtype=float)
        a = self.analyse(x, base=base, final=False)
        if base is None or np.array_equal(base, x):
            self.last = (x.tobytes(), a)
        return a.info


__all__ = ["ContainerAnalysis", "ContainerModel", "DesignError", "ks_max", "stress_limit"]
