"""The geometry sections of a study file and the design path x -> curves -> surface.

Sections (every mistake is an ``InputError`` naming file and key)::

    [surface]        a, s, t, samples, modes, remainder
    [curves.NAME]    NAME in p0 d0 c0 p1 d1 c1: shape (circle | ellipse | superellipse | fourier
                     | file) with its parameters, optional fixed radial ``harmonics`` and
                     optional transform keys (dx dy dz scale scale_r scale_x scale_y scale_z
                     rot_x rot_y rot_z)
    [mesh]           n_triangles, layout, sweeps, slide_boundary, rows, columns,
                     boundary_refine, boundary_fraction, boundary_widths, boundary_growth,
                     boundary_thickness, per_design, per_design_sweeps

Geometric design variables (docs/theory.md, "Boundary curves and the design parameterisation"):
``a``, ``s0``, ``s1``, ``t0``, ``t1`` (the PDE's scalars), ``CURVE.FIELD`` (one field of one
curve's transform, e.g. ``d0.scale_r``), ``CURVE.cos.K`` / ``CURVE.sin.K`` (the amplitude, m, of
the radial harmonic K of a ring: r(v) -> r(v) + a cos(K v) + b sin(K v), added to the base ring
before its transform) and, on a superellipse, ``CURVE.exponent`` and ``CURVE.aspect``. Units: m,
angles in degrees. A ring's samples are affine in each variable except the rotations and the
superellipse exponent; :func:`curve_sample_derivative` gives d(samples)/d(variable) exactly.

:func:`build_design` is the one place where a design's values become curves and a surface.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from pdemesh import curves
from pdemesh.curves import Curve, Transform
from pdemesh.errors import InputError
from pdemesh.validate import Section
from pdemesh.variables import VariableRule

CURVE_NAMES = ("p0", "d0", "c0", "p1", "d1", "c1")
SHAPES = ("circle", "ellipse", "superellipse", "fourier", "file")
LAYOUTS = ("grid", "lattice")
SURFACE_VARIABLES = ("a", "s0", "s1", "t0", "t1")
HARMONIC_KINDS = ("cos", "sin")
SUPERELLIPSE_VARIABLES = ("exponent", "aspect")


@dataclass(frozen=True)
class SuperellipseSpec:
    """A superellipse ring's keys (:func:`pdemesh.curves.superellipse`): radius (m), center
    (m), exponent, aspect (ry / rx), angle (degrees)."""

    radius: float
    center: tuple
    exponent: float = 4.0
    aspect: float = 1.0
    angle: float = 0.0


@dataclass(frozen=True)
class CurveSpec:
    """One boundary curve: a base shape, fixed radial harmonics and the transform applied.

    harmonics: {(kind, k): amplitude (m)}, kind "cos" or "sin"; superellipse: its keys when
    the shape is a superellipse (then ``curve`` is the superellipse of those keys, and its
    exponent and aspect may be design variables).
    """

    name: str
    curve: Curve
    transform: Transform = Transform()
    harmonics: dict = field(default_factory=dict)
    superellipse: SuperellipseSpec | None = None

    def harmonic(self, kind: str, k: int) -> float:
        return float(self.harmonics.get((kind, int(k)), 0.0))

    def shaped(self, values: dict | None = None) -> Curve:
        """The ring before its transform: the base shape with the design's exponent and
        aspect (superellipse) and the radial harmonics (the file's, or the design's)."""
        values = values or {}
        M = self.curve.n_samples
        radial = self._radial(values)
        if self.superellipse is not None:
            e = self.superellipse
            return curves.superellipse(
                e.radius, e.center, exponent=values.get(self.name + ".exponent", e.exponent),
                aspect=values.get(self.name + ".aspect", e.aspect), angle=e.angle, samples=M,
                radial=radial)
        if radial is None:
            return self.curve
        return Curve(self.curve.samples + radial[:, None] * self.directions())

    def directions(self) -> np.ndarray:
        """(M, 3) radial unit vectors of the base ring (not a superellipse's)."""
        return curves.radial_directions(self.curve.samples)

    def _radial(self, values: dict) -> np.ndarray | None:
        """Sum of the radial harmonics (M,), m; None when there are none."""
        amps = dict(self.harmonics)
        prefix = self.name + "."
        for key, val in values.items():
            kind, k = harmonic_of(key, prefix)
            if kind:
                amps[(kind, k)] = val
        if not amps:
            return None
        M = self.curve.n_samples
        return sum(a * curves.harmonic(k, kind, M) for (kind, k), a in sorted(amps.items()))

    def transform_of(self, values: dict | None = None) -> Transform:
        """The transform with the design's values of its fields."""
        tr = self.transform
        for key, val in (values or {}).items():
            curve, _, fld = key.partition(".")
            if curve == self.name and fld in Transform.field_names():
                tr = tr.with_value(fld, val)
        return tr

    def build(self, transform: Transform | None = None, values: dict | None = None) -> Curve:
        return self.shaped(values).transformed(transform or self.transform_of(values))


def harmonic_of(name: str, prefix: str = "") -> tuple[str | None, int]:
    """(kind, k) of a variable named PREFIX + "cos.K" or "sin.K"; (None, 0) otherwise."""
    if not name.startswith(prefix):
        return None, 0
    kind, _, k = name[len(prefix):].partition(".")
    if kind in HARMONIC_KINDS and k.isdigit() and str(int(k)) == k:  # no "cos.012"
        return kind, int(k)
    return None, 0


@dataclass(frozen=True)
class SurfaceSpec:
    a: float = 1.0
    s: tuple[float, float] = (1.0, 1.0)
    t: tuple[float, float] = (1.0, 1.0)
    samples: int = 64
    modes: int | None = None
    remainder: bool = False


REFINE_ENDS = {"none": (False, False), "base": (True, False), "rim": (False, True),
               "both": (True, True)}
PER_DESIGN = ("fixed", "smooth")


@dataclass(frozen=True)
class MeshSpec:
    """The [mesh] section (docs/theory.md, "Graded lattice and transition rows").

    boundary_refine: which boundary rings get rows graded to fraction * sqrt(R t) over
    widths * sqrt(R t) (R the radius around the ring, t ``boundary_thickness`` or the model's
    thinnest wall); per_design: "fixed" maps the start design's (u, v) mesh to every design,
    "smooth" re-runs ``per_design_sweeps`` smoothing sweeps on it for every design.
    """

    n_triangles: int = 4000
    layout: str = "lattice"
    sweeps: int = 10
    slide_boundary: bool = True
    rows: int | None = None
    columns: int | None = None
    boundary_refine: str = "none"
    boundary_fraction: float = 0.3
    boundary_widths: float = 2.0
    boundary_growth: float = 1.2
    boundary_thickness: float | None = None
    per_design: str = "fixed"
    per_design_sweeps: int = 3
    waves: int = 0  # most waves around a ring of any design: not a key (:func:`with_waves`)


@dataclass(frozen=True)
class GeometryConfig:
    """Validated [surface], [curves.*] and [mesh] sections."""

    source: str
    surface: SurfaceSpec
    curves: dict[str, CurveSpec] = field(default_factory=dict)
    mesh: MeshSpec = MeshSpec()

    def variable_rule(self, name: str) -> VariableRule:
        """Validity and identity value of a geometric design variable."""
        if name in SURFACE_VARIABLES:
            if name == "a":
                return VariableRule(default=self.surface.a, positive=True)
            pair = self.surface.s if name[0] == "s" else self.surface.t
            return VariableRule(default=pair[int(name[1])])
        if "." in name:
            curve, fld = name.split(".", 1)
            if curve in CURVE_NAMES and fld in Transform.field_names():
                return VariableRule(default=getattr(self.curves[curve].transform, fld))
            if curve in CURVE_NAMES:
                rule = self._shape_rule(self.curves[curve], fld)
                if rule is not None:
                    return rule
        valid = (", ".join(SURFACE_VARIABLES) + ", or CURVE.FIELD with CURVE in "
                 + " ".join(CURVE_NAMES) + " and FIELD in " + " ".join(Transform.field_names())
                 + ", cos.K, sin.K (a radial harmonic) or, on a superellipse, "
                 + " ".join(SUPERELLIPSE_VARIABLES))
        return VariableRule(reason=f"unknown design variable {name!r}; valid: {valid}")

    @property
    def harmonic_limit(self) -> int:
        """The highest radial harmonic a ring may carry: K + 1 <= the surface's modes N (a
        radial harmonic K of a ring moves its Cartesian Fourier modes K - 1 and K + 1)."""
        n = self.surface.modes if self.surface.modes is not None else (
            (self.surface.samples - 1) // 2)
        return n - 1

    def _shape_rule(self, spec: CurveSpec, fld: str) -> VariableRule | None:
        """The rule of a curve-shape variable (cos.K, sin.K, exponent, aspect), else None."""
        kind, k = harmonic_of(fld)
        if kind:
            top = self.harmonic_limit
            if not 1 <= k <= top:
                return VariableRule(reason=(
                    f"harmonic {k} of {spec.name} is outside 1..{top}: with [surface] samples ="
                    f" {self.surface.samples}" + (f" and modes = {self.surface.modes}"
                                                  if self.surface.modes is not None else "")
                    + f" the surface keeps Fourier modes up to {top + 1}, and a radial "
                    "harmonic K needs mode K + 1 (raise samples)"))
            return VariableRule(default=spec.harmonic(kind, k), scaled=True, unit="m")
        if fld in SUPERELLIPSE_VARIABLES:
            e = spec.superellipse
            if e is None:
                return VariableRule(reason=f"{spec.name}.{fld} needs [curves.{spec.name}] "
                                    "shape = \"superellipse\"")
            if fld == "exponent":
                return VariableRule(default=e.exponent, minimum=curves.MIN_EXPONENT)
            return VariableRule(default=e.aspect, positive=True)
        return None


@dataclass(frozen=True)
class Design:
    """One design's geometry: its variable values, boundary curves and PDE surface."""

    values: dict[str, float]
    curves: dict[str, Curve]
    surface: object


def parse_geometry(raw: dict, source: str) -> GeometryConfig:
    """Validate the [surface], [curves.*] and [mesh] sections of a (merged) study file."""
    surface = _parse_surface(Section(raw.get("surface"), "surface", source))
    modes = surface.modes if surface.modes is not None else (surface.samples - 1) // 2
    curve_specs = _parse_curves(raw.get("curves"), source, surface.samples, modes - 1)
    mesh = parse_mesh(Section(raw.get("mesh"), "mesh", source))
    return GeometryConfig(source, surface, curve_specs, mesh)


def _parse_surface(sec: Section) -> SurfaceSpec:
    a = sec.finite("a", 1.0, positive=True)
    s = _scalar_or_pair(sec, "s")
    t = _scalar_or_pair(sec, "t")
    samples = sec.integer("samples", 64, lo=8, hi=4096)
    modes = sec.integer("modes", None, lo=0, hi=(samples - 1) // 2)
    remainder = sec.get("remainder", bool, False)
    sec.done()
    return SurfaceSpec(a, s, t, samples, modes, remainder)


def _scalar_or_pair(sec: Section, key: str) -> tuple[float, float]:
    v = sec.raw.get(key, 1.0)
    if isinstance(v, list):
        a, b = sec.numbers(key, 2)
        return a, b
    x = sec.finite(key, 1.0)
    return x, x


def _parse_curves(raw, source: str, samples: int, top: int) -> dict[str, CurveSpec]:
    sec = Section(raw, "curves", source)
    out = {}
    for name in CURVE_NAMES:
        if name not in sec.raw:
            raise sec.err(name, "missing (a study needs the six curves p0 d0 c0 p1 d1 c1)")
        out[name] = _parse_curve(sec.table(name), name, samples, top)
    sec.done()
    return out


def _parse_curve(sec: Section, name: str, samples: int, top: int) -> CurveSpec:
    """One [curves.NAME] table; ``top``: the highest radial harmonic the surface keeps."""
    shape = sec.choice("shape", SHAPES, "circle")
    center = sec.numbers("center", 3, (0.0, 0.0, 0.0))
    try:
        if shape == "circle":
            curve = curves.circle(sec.finite("radius", None, positive=True), center,
                                  samples=samples)
        elif shape == "ellipse":
            curve = curves.ellipse(sec.finite("rx", None, positive=True),
                                   sec.finite("ry", None, positive=True), center,
                                   angle=sec.finite("angle", 0.0), samples=samples)
        elif shape == "superellipse":
            sup = SuperellipseSpec(
                sec.finite("radius", None, positive=True), center,
                exponent=sec.finite("exponent", 4.0, lo=curves.MIN_EXPONENT, hi=1000.0),
                aspect=sec.finite("aspect", 1.0, positive=True), angle=sec.finite("angle", 0.0))
            curve = curves.superellipse(sup.radius, center, exponent=sup.exponent,
                                        aspect=sup.aspect, angle=sup.angle, samples=samples)
        elif shape == "fourier":
            curve = curves.fourier(_fourier_coefficients(sec), center, samples=samples)
        else:
            path = Path(sec.required("path", str))
            if not path.is_absolute():  # the reader resolves them; a raw dict may not have
                path = Path(sec.source).parent / path
            try:
                curve = curves.from_file(path, samples=samples)
            except InputError as exc:
                raise sec.err("path", f"{exc}") from None
    except ValueError as exc:  # the curve constructors' own checks
        raise sec.err("shape", str(exc)) from None
    values = {}
    for key in Transform.field_names():
        if sec.has(key):
            values[key] = sec.finite(key, None)
    harmonics = _harmonics(sec, top)
    spec = CurveSpec(name, curve, Transform(**values), harmonics,
                     sup if shape == "superellipse" else None)
    if harmonics and spec.superellipse is None:
        try:
            spec.directions()
        except ValueError as exc:
            raise sec.err("harmonics", str(exc)) from None
    sec.done()
    return spec


def _harmonics(sec: Section, top: int) -> dict:
    """The ``harmonics`` key: a list of [K, a, b] (K an integer 1..top, a and b the cos and
    sin amplitudes in m) -> {(kind, K): amplitude}."""
    raw = sec.get("harmonics", list, [])
    out = {}
    for row in raw:
        ok = (isinstance(row, list) and len(row) == 3 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in row)
            and float(row[0]).is_integer() and np.all(np.isfinite(row)))
        if not ok:
            raise sec.err("harmonics", f"must be a list of [K, a, b] (K an integer, a and b in "
                          f"m), got {row!r}")
        k = int(row[0])
        if not 1 <= k <= top:
            raise sec.err("harmonics", f"harmonic {k} is outside 1..{top} (the surface keeps "
                          f"Fourier modes up to {top + 1}, a radial harmonic K needs K + 1)")
        if ("cos", k) in out:
            raise sec.err("harmonics", f"harmonic {k} given twice")
        out[("cos", k)], out[("sin", k)] = float(row[1]), float(row[2])
    return out


def _fourier_coefficients(sec: Section) -> np.ndarray:
    coef = sec.get("coefficients", list, None)
    if coef is None:
        raise sec.err("coefficients", "missing")
    try:
        arr = np.asarray(coef, dtype=float)
    except (TypeError, ValueError):
        raise sec.err("coefficients", "must be a list of [[ax, ay, az], [bx, by, bz]] per mode"
                      ) from None
    if arr.ndim != 3 or arr.shape[1:] != (2, 3) or not np.all(np.isfinite(arr)):
        raise sec.err("coefficients", f"must have shape (N, 2, 3), got {arr.shape}")
    return arr


def parse_mesh(sec: Section) -> MeshSpec:
    d = MeshSpec()
    spec = MeshSpec(
        n_triangles=sec.integer("n_triangles", d.n_triangles, lo=20, hi=5_000_000),
        layout=sec.choice("layout", LAYOUTS, d.layout),
        sweeps=sec.integer("sweeps", d.sweeps, lo=0, hi=10_000),
        slide_boundary=sec.get("slide_boundary", bool, True),
        rows=sec.integer("rows", None, lo=2, hi=100_000),
        columns=sec.integer("columns", None, lo=4, hi=100_000),
        boundary_refine=sec.choice("boundary_refine", tuple(REFINE_ENDS), d.boundary_refine),
        boundary_fraction=sec.finite("boundary_fraction", d.boundary_fraction, positive=True,
                                     hi=2.0),
        boundary_widths=sec.finite("boundary_widths", d.boundary_widths, nonneg=True, hi=50.0),
        boundary_growth=sec.finite("boundary_growth", d.boundary_growth, lo=1.01, hi=2.0),
        boundary_thickness=sec.finite("boundary_thickness", None, positive=True)
        if sec.has("boundary_thickness") else None,
        per_design=sec.choice("per_design", PER_DESIGN, d.per_design),
        per_design_sweeps=sec.integer("per_design_sweeps", d.per_design_sweeps, lo=1, hi=100),
    )
    if spec.boundary_refine != "none":
        if spec.layout != "lattice":
            raise sec.err("boundary_refine", "graded meshes need layout = \"lattice\"")
        if spec.rows is not None:
            raise sec.err("rows", "a graded mesh sets its own rows; give n_triangles (or "
                          "columns, the interior count)")
    sec.used.add("boundary_thickness")
    sec.done()
    return spec


# ----------------------------------------------------------------------------------------------
# The design path
# ----------------------------------------------------------------------------------------------


def build_curves(cfg: GeometryConfig, values: dict[str, float] | None = None) -> dict[str, Curve]:
    """The six boundary curves with the design values applied to their transforms."""
    values = values or {}
    return {name: spec.build(values=values) for name, spec in cfg.curves.items()}


def curve_sample_derivative(cfg: GeometryConfig, values: dict[str, float] | None,
                            name: str) -> tuple[str, np.ndarray]:
    """(curve, d(samples)/d(variable) (M, 3)) of a curve variable ``CURVE.FIELD`` at a design.

    Exact: harmonic amplitudes and aspects enter the samples linearly; translations and
    dilations affinely; rotations and the superellipse exponent by their analytic derivatives
    (a rotation's matrix by complex step, which is exact to round-off). The surface's
    coefficients are linear in the six rings' samples (:mod:`pdemesh.surface`), so this and
    the surface's linearity give d(X(u, v))/d(variable). KeyError for a name that is not a
    curve variable.
    """
    values = dict(values or {})
    curve, _, fld = name.partition(".")
    if curve not in cfg.curves or not fld:
        raise KeyError(name)
    spec = cfg.curves[curve]
    tr = spec.transform_of(values)
    x = spec.shaped(values).samples
    if fld in Transform.field_names():
        if fld in ("dx", "dy", "dz"):
            return curve, np.broadcast_to(np.eye(3)["xyz".index(fld[1])], x.shape).copy()
        h = 1e-30
        dM = np.imag(replace(tr, **{fld: getattr(tr, fld) + 1j * h}).matrix()) / h
        return curve, (x - x.mean(axis=0)) @ dM.T
    dx = _shape_derivative(spec, values, fld)
    M = tr.matrix()
    return curve, dx.mean(axis=0) + (dx - dx.mean(axis=0)) @ M.T


def _shape_derivative(spec: CurveSpec, values: dict, fld: str) -> np.ndarray:
    """d(shaped samples)/d(fld) (M, 3) before the transform: a harmonic, exponent or aspect."""
    M = spec.curve.n_samples
    kind, k = harmonic_of(fld)
    e = spec.superellipse
    if kind and e is None:
        return curves.harmonic(k, kind, M)[:, None] * spec.directions()
    if e is None or not (kind or fld in SUPERELLIPSE_VARIABLES):
        raise KeyError(f"{spec.name}.{fld}")
    exponent = values.get(spec.name + ".exponent", e.exponent)
    aspect = values.get(spec.name + ".aspect", e.aspect)
    if kind:  # a radial harmonic of the superellipse: added to its polar radius
        return curves.polar_ring(curves.harmonic(k, kind, M), aspect=aspect, angle=e.angle)
    if fld == "exponent":
        return curves.superellipse_exponent_derivative(e.radius, exponent=exponent,
                                                       aspect=aspect, angle=e.angle, samples=M)
    x = spec.shaped(values).samples - np.asarray(e.center, float)  # aspect: linear stretch
    a = np.radians(e.angle)
    y_own = -x[:, 0] * np.sin(a) + x[:, 1] * np.cos(a)  # the stretched own-y coordinate
    return (y_own / aspect)[:, None] * np.array([-np.sin(a), np.cos(a), 0.0])


def surface_options(cfg: GeometryConfig, values: dict[str, float] | None = None) -> dict:
    """Keyword arguments of PDESurface.from_curves (a, s, t, modes, remainder) for a design."""
    values = values or {}
    s = (values.get("s0", cfg.surface.s[0]), values.get("s1", cfg.surface.s[1]))
    t = (values.get("t0", cfg.surface.t[0]), values.get("t1", cfg.surface.t[1]))
    return {"a": values.get("a", cfg.surface.a), "s": s, "t": t, "modes": cfg.surface.modes,
            "remainder": cfg.surface.remainder}


def build_design(cfg: GeometryConfig, values: dict[str, float] | None = None) -> Design:
    """Curves and PDE surface of a design (default: the study's base geometry)."""
    from pdemesh.surface import PDESurface

    values = dict(values or {})
    c = build_curves(cfg, values)
    surface = PDESurface.from_curves(*(c[n] for n in CURVE_NAMES), **surface_options(cfg, values))
    return Design(values, c, surface)


def load_geometry(path) -> GeometryConfig:
    """The validated geometry sections of a study file (read with its bases)."""
    from pdemesh.studyfile import read_study_file

    sf = read_study_file(path)
    return parse_geometry(sf.model_sections, sf.source)


# Circumferential resolution of the waves around the rings (docs/theory.md, "Meshing fluted
# walls"): columns (vertices around a row, = elements per band) per wave of the highest
# harmonic
ELEMENTS_PER_WAVE = 10
# a ring's Cartesian Fourier mode counts when above this fraction of its radius: 2.4 um on the
# cup's 24 mm base, about 1 % of the thinnest wall (0.05 mm), a shape error no stress sees
WAVE_TOL = 1e-4


def wave_columns(waves: int) -> int:
    """Columns a mesh needs for ``waves`` waves around: ELEMENTS_PER_WAVE per wave."""
    return int(ELEMENTS_PER_WAVE * waves)


def ring_waves(curve: Curve, top: int) -> int:
    """The most radial waves around a ring, from its Cartesian spectrum: n - 1 for its highest
    Fourier mode n (2 <= n <= ``top``, the surface's modes) whose amplitude exceeds WAVE_TOL of
    its mean radius (a radial harmonic K moves the Cartesian modes K - 1 and K + 1; 0 for a
    circle, a translated or an elliptic ring, whose only mode is 1)."""
    x = curve.samples
    radius = float(np.linalg.norm(x - x.mean(axis=0), axis=1).mean())
    amp = np.abs(np.fft.rfft(x, axis=0)).max(axis=1) * 2.0 / len(x)
    n = np.flatnonzero(amp[: top + 1] > WAVE_TOL * radius)
    n = n[n >= 2]
    return int(n.max()) - 1 if n.size else 0


def study_waves(cfg: GeometryConfig, variables) -> int:
    """The most waves around any ring of any design of a study: the highest harmonic variable
    whose bounds allow a non-zero amplitude (counted at amplitude 0 too, so that the mesh is
    the same for every design), the rings' fixed harmonics, and the spectra of the start
    rings (with each superellipse exponent variable at its upper bound: the sharpest
    corners)."""
    waves, values = 0, variables.values()
    for v in variables:
        curve, _, fld = v.name.partition(".")
        kind, k = harmonic_of(fld)
        if curve in cfg.curves and kind and (v.lower, v.upper) != (0.0, 0.0):
            waves = max(waves, k)
        if curve in cfg.curves and fld == "exponent" and np.isfinite(v.upper):
            values[v.name] = v.upper
    top = cfg.harmonic_limit + 1
    for spec in cfg.curves.values():
        waves = max([waves, ring_waves(spec.build(values=values), top),
                     *(k for (_, k), a in spec.harmonics.items() if a != 0.0)])
    return waves


def with_waves(cfg: GeometryConfig, variables) -> GeometryConfig:
    """``cfg`` with ``mesh.waves`` set to :func:`study_waves` of its design variables."""
    return replace(cfg, mesh=replace(cfg.mesh, waves=study_waves(cfg, variables)))


def grading_for(spec: MeshSpec, surface, *, thickness: float | None = None,
                extent_extra=(0.0, 0.0), source: str = "mesh"):
    """The boundary grading of ``spec`` on ``surface`` (None: a uniform mesh).

    thickness: the wall thickness (m) the grading resolves (``boundary_thickness`` wins);
    extent_extra: metres added to the fine zone at (u = 0, u = 1), e.g. a rim bead's width.
    """
    from pdemesh.grading import Grading

    if spec.boundary_refine == "none":
        return None
    t = spec.boundary_thickness or thickness
    if t is None:
        raise InputError("a graded mesh needs a wall thickness: set [mesh] boundary_thickness "
                         "(m)", source=source, key="mesh.boundary_refine")
    g = Grading.for_shell(surface, t, fraction=spec.boundary_fraction,
                          widths=spec.boundary_widths, ends=REFINE_ENDS[spec.boundary_refine],
                          growth=spec.boundary_growth)
    extent = tuple(e + x for e, x in zip(g.extent, extent_extra, strict=True))
    return Grading(size=g.size, extent=extent, growth=g.growth)


def layout(spec: MeshSpec, surface, grading=None, *, source: str = "mesh", knots=None):
    """The unsmoothed (u, v) layout of ``spec``; InputError when the counts cannot work.

    knots: {key: u} rows the mesh must have exactly at u (increasing u), e.g. the edges of
    bands; a knot the mesh cannot resolve is an InputError naming its key. The columns
    resolve ``spec.waves`` waves around (:func:`wave_columns`): a mesh with fewer is laid out
    again with that many columns and the rows to match (more triangles than asked); explicit
    ``rows`` or ``columns`` that give fewer are an InputError.
    """
    mesh = _layout(spec, surface, grading, source, knots)
    need = wave_columns(spec.waves)
    if mesh.n_columns >= need:
        return mesh
    if spec.rows is not None or spec.columns is not None:
        key = "mesh.columns" if spec.columns is not None else "mesh.rows"
        raise InputError(f"{mesh.n_columns} columns resolve {spec.waves} waves around with "
                         f"{mesh.n_columns / spec.waves:.3g} elements per wave; the rings need "
                         f"{need} ({ELEMENTS_PER_WAVE} per wave): raise mesh.columns or drop "
                         "rows and columns", source=source, key=key)
    n_triangles = int(np.ceil(spec.n_triangles * (need / mesh.n_columns) ** 2))
    return _layout(replace(spec, n_triangles=n_triangles, columns=need), surface, grading,
                   source, knots)


def _layout(spec: MeshSpec, surface, grading, source: str, knots):
    """:func:`layout` without the wave rule."""
    from pdemesh.meshing import KnotError, layout_mesh

    knots = knots or {}
    try:
        return layout_mesh(surface, n_triangles=spec.n_triangles, layout=spec.layout,
                           rows=spec.rows, columns=spec.columns, grading=grading,
                           knots=tuple(knots.values()))
    except KnotError as exc:
        key = list(knots)[exc.index]
        raise InputError(f"{exc}: refine the mesh towards that boundary or change {key}",
                         source=source, key=key) from None
    except ValueError as exc:  # the layout's own checks of the counts against the grading
        hint = ""
        if grading is not None and "too small for boundary element sizes" in str(exc):
            fraction = fitting_fraction(spec, surface, grading)
            hint = ("; or set mesh.boundary_fraction to " + (
                f"{fraction:.3g} or more (now {spec.boundary_fraction:g}), which fits "
                f"{spec.n_triangles} triangles" if fraction is not None else
                "its largest, 2") + ": coarser boundary rows")
        raise InputError(f"{exc}: raise mesh.n_triangles{hint}", source=source,
                         key="mesh.n_triangles") from None


def fitting_fraction(spec: MeshSpec, surface, grading) -> float | None:
    """The smallest ``boundary_fraction`` (3 digits, rounded up) whose boundary rows fit
    ``spec.n_triangles``; None when not even the largest allowed (2) does. ``grading``: the
    grading of ``spec.boundary_fraction`` (its sizes scale with the fraction)."""
    from pdemesh.grading import Grading
    from pdemesh.meshing import _graded_interior, ring_profile

    profile = ring_profile(surface)

    def fits(fraction: float) -> bool:
        k = fraction / spec.boundary_fraction
        g = Grading(size=tuple(None if h is None else h * k for h in grading.size),
                    extent=grading.extent, growth=grading.growth, max_ratio=grading.max_ratio)
        try:
            _graded_interior(surface, profile, g, spec.n_triangles, spec.columns)
        except ValueError:
            return False
        return True

    lo, hi = spec.boundary_fraction, 2.0
    if not fits(hi):
        return None
    for _ in range(12):  # bisection to 0.05 % of the span
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if fits(mid) else (mid, hi)
    digits = 10 ** (np.floor(np.log10(hi)) - 2)
    return float(min(2.0, np.ceil(hi / digits) * digits))


def build_mesh(spec: MeshSpec, surface, *, thickness: float | None = None,
               extent_extra=(0.0, 0.0), source: str = "mesh", knots=None):
    """The study's (u, v) mesh of ``surface``: layout, grading and smoothing per ``spec``;
    ``knots`` ({key: u}): rows kept exactly at those u (:func:`layout`)."""
    from pdemesh.smoothing import smooth

    grading = grading_for(spec, surface, thickness=thickness, extent_extra=extent_extra,
                          source=source)
    return smooth(layout(spec, surface, grading, source=source, knots=knots),
                  sweeps=spec.sweeps, slide_boundary=spec.slide_boundary)
