"""The container's study-file sections: geometry (see :mod:`pdemesh.geometry`), ``[model]`` and
``[[variables]]`` (docs/theory.md, "The container problem").

    [model]          type = "container", thickness, rim_load, volume_target, stress_measure,
                     stress_fraction, backend, ks_rho, rim_zone, analysis, layers, load_steps,
                     ccx, membrane, buckling_min, buckling_modes, buckling_rho,
                     [model.material], [model.rim_bead], [model.base_band],
                     [model.thickness_profile], [model.forming],
                     [[model.load_cases]] (name, kind, ...: pdemesh.container.loadcases)

Design variables: the geometric ones of :mod:`pdemesh.geometry`, plus ``thickness`` (the wall
thickness in m), ``thickness_scale`` (a factor on ``[model] thickness``),
``rim_bead.thickness`` / ``base_band.thickness`` (m) and, with a thickness profile,
``thickness_profile.0``, ``thickness_profile.1``, ... (m, its control values;
:mod:`pdemesh.container.profile`). Units: SI (m, N, Pa, kg).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np

from pdemesh.container.forming import SLIP, FormingSpec
from pdemesh.container.loadcases import parse_cases
from pdemesh.container.profile import ProfileSpec
from pdemesh.errors import InputError, InputWarning
from pdemesh.geometry import GeometryConfig, MeshSpec, parse_geometry, with_waves
from pdemesh.validate import Section
from pdemesh.variables import VariableRule, Variables, parse_variables

STRESS_MEASURES = ("max_shear", "von_mises")
SHELL_BACKENDS = ("native", "calculix")
ANALYSES = ("elastoplastic", "elastic", "nonlinear")  # nonlinear: large rotations + J2
THICKNESS_VARIABLES = ("thickness", "thickness_scale")


@dataclass(frozen=True)
class MaterialSpec:
    """Polystyrene for thermoformed dairy cups (docs/container-study.md): E and yield in Pa,
    density in kg/m^3."""

    E: float = 2.5e9
    nu: float = 0.35
    density: float = 1050.0
    yield_stress: float | None = 25e6
    hardening: float = 0.0


@dataclass(frozen=True)
class BandSpec:
    """A band of the wall next to a boundary ring with its own thickness: a rim bead or
    flange (``[model.rim_bead]``) or a reinforced base edge (``[model.base_band]``).

    width: its extent along the wall, from the ring (m): the meridian arc length from the ring
    to the band's edge, on every design and every mesh (the mesh has a row at the edge:
    :mod:`pdemesh.container.bands`); thickness: its wall thickness (m), which may be less than
    the wall's (allowed, and said in the evaluation's ``warnings``).
    """

    width: float
    thickness: float


BANDS = ("rim_bead", "base_band")


@dataclass(frozen=True)
class ContainerSpec:
    """The [model] section of the container."""

    type: str = "container"
    thickness: float = 4e-4  # m
    rim_load: float = 15.0  # N/m, downwards along the rim
    volume_target: float = 150e-6  # m^3
    stress_measure: str = "max_shear"
    stress_fraction: float = 0.3  # of the shear yield stress sigma_y / sqrt(3) (or of sigma_y)
    backend: str = "native"
    ks_rho: float = 200.0  # Kreisselmeier-Steinhauser aggregation parameter (0: true maximum)
    rim_zone: float = 0.0  # u-band under the rim load left out of the stress constraint
    analysis: str = "elastoplastic"  # "elastic" (limit still from yield_stress), "nonlinear"
    # (corotational large rotations with J2 plasticity: the paper's analysis)
    layers: int = 8
    load_steps: int = 1
    ccx: str | None = None  # path of the CalculiX executable (else $CCX, else ccx on PATH)
    membrane: str = "opt"  # the native facet's membrane (pdemesh.shell.native.MEMBRANES)
    buckling_min: float | None = None  # lowest buckling factor allowed (None: not analysed)
    buckling_modes: int = 4  # modes computed and aggregated (pairs of equal factors: even)
    buckling_rho: float = 50.0  # KS aggregation of the modes, on factors relative to the lowest
    material: MaterialSpec = MaterialSpec()
    rim_bead: BandSpec | None = None
    base_band: BandSpec | None = None
    thickness_profile: ProfileSpec | None = None  # replaces the uniform wall thickness
    forming: FormingSpec | None = None  # the wall as vacuum-formed from a sheet (replaces it)
    load_cases: tuple = ()  # [[model.load_cases]] (pdemesh.container.loadcases.LoadCase)


@dataclass(frozen=True)
class ContainerConfig:
    """Validated model sections of a container study."""

    geometry: GeometryConfig
    model: ContainerSpec
    variables: Variables

    @property
    def source(self) -> str:
        return self.geometry.source

    @property
    def mesh(self) -> MeshSpec:
        return self.geometry.mesh

    def with_mesh(self, **changes) -> ContainerConfig:
        geo = replace(self.geometry, mesh=replace(self.geometry.mesh, **changes))
        return replace(self, geometry=geo)

    def with_model(self, **changes) -> ContainerConfig:
        return replace(self, model=replace(self.model, **changes))

    def thinnest_wall(self) -> float:
        """The thinnest wall (m) any design of the study can have (what meshes resolve); with
        a thickness profile, its smallest control value or lower bound."""
        profile = self.model.thickness_profile
        if self.model.forming is not None:
            return self._thinnest_formed()
        if profile is not None:
            low = {v.name: v.lower for v in self.variables}
            return min(low.get(n, t) for n, t in zip(profile.names(), profile.values,
                                                     strict=True))
        t = self.model.thickness
        for v in self.variables:
            if v.name == "thickness":
                t = v.lower
            elif v.name == "thickness_scale":
                t = self.model.thickness * v.lower
        return t

    def _thinnest_formed(self) -> float:
        """The formed start design's thinnest wall at the gauge's lower bound (m)."""
        from pdemesh.container import bands, forming
        from pdemesh.errors import GeometryError
        from pdemesh.geometry import build_design

        d = build_design(self.geometry, self.variables.values(self.variables.x0))
        try:
            _, ratio = forming.design_ratio(self.model.forming, d.surface, bands.axis_of(d))
        except GeometryError as exc:
            raise InputError(f"the start design cannot be vacuum-formed: {exc}",
                             source=self.source, key="model.forming") from None
        low = {v.name: v.lower for v in self.variables}
        return low.get("forming.gauge", self.model.forming.gauge) * float(ratio.min())

    def thickness(self, values: dict[str, float]) -> float:
        """Wall thickness (m) of a design; with a thickness profile its thinnest point, with
        a forming model the sheet gauge (the outputs add the formed wall's thinnest)."""
        if self.model.forming is not None:
            return self.model.forming.gauge_of(values)
        if self.model.thickness_profile is not None:
            from pdemesh.container.profile import thinnest

            return thinnest(self.model.thickness_profile, values)
        t = values.get("thickness", self.model.thickness)
        return t * values.get("thickness_scale", 1.0)

    def band_thickness(self, band: str, values: dict[str, float]) -> float | None:
        """Thickness (m) of a band (``rim_bead`` or ``base_band``) for a design; None if the
        study has no such band."""
        spec = getattr(self.model, band)
        if spec is None:
            return None
        return values.get(f"{band}.thickness", spec.thickness)


def parse(raw: dict, source: str, mtype: str = "container") -> ContainerConfig:
    """Validate the model sections of a container study (nothing is built)."""
    if "model" not in raw:
        raise InputError("the container model needs a [model] section", source=source,
                         key="model")
    geometry = parse_geometry(raw, source)
    model = _parse_model(raw["model"], source)

    def rule(name: str) -> VariableRule:
        if name == "thickness":
            return VariableRule(default=model.thickness, positive=True, scaled=True, unit="m")
        if name == "thickness_scale":
            return VariableRule(default=1.0, positive=True)
        band, _, field = name.partition(".")
        if band == "thickness_profile":
            return _profile_rule(model.thickness_profile, field)
        if name == "forming.gauge":
            if model.forming is None:
                return VariableRule(reason="forming.gauge needs a [model.forming] section")
            return VariableRule(default=model.forming.gauge, positive=True, scaled=True,
                                unit="m")
        if band in BANDS and field == "thickness":
            spec = getattr(model, band)
            if spec is None:
                return VariableRule(reason=f"{name} needs a [model.{band}] section")
            return VariableRule(default=spec.thickness, positive=True, scaled=True,
                                unit="m")
        r = geometry.variable_rule(name)
        if r.reason and r.reason.startswith("unknown design variable"):  # the full list
            own = [*THICKNESS_VARIABLES, *(f"{b}.thickness" for b in BANDS),
                   "thickness_profile.I", "forming.gauge"]
            return VariableRule(reason=f"{r.reason}; or {', '.join(own)}")
        return r

    variables = parse_variables(raw.get("variables"), source, rule)
    if set(THICKNESS_VARIABLES) <= set(variables.names):
        raise InputError("use either thickness or thickness_scale, not both", source=source,
                         key="variables")
    replaced = model.thickness_profile is not None or model.forming is not None
    if replaced and set(THICKNESS_VARIABLES) & set(variables.names):
        raise InputError("a thickness profile or forming model replaces the uniform wall "
                         "thickness: use thickness_profile.I or forming.gauge instead of "
                         "thickness/thickness_scale",
                         source=source, key="variables")
    _check_thickness(geometry, model, variables, source)
    return ContainerConfig(with_waves(geometry, variables), model, variables)


def load_config(path) -> ContainerConfig:
    """The validated container configuration of a study file (its model sections)."""
    from pdemesh.studyfile import read_study_file

    sf = read_study_file(path)
    return parse(sf.model_sections, sf.source)


def _parse_material(sec: Section) -> MaterialSpec:
    dm = MaterialSpec()
    material = MaterialSpec(
        E=sec.finite("E", dm.E, positive=True),
        nu=sec.finite("nu", dm.nu, lo=-0.99, hi=0.499),
        density=sec.finite("density", dm.density, positive=True),
        yield_stress=sec.finite("yield_stress", dm.yield_stress, positive=True),
        hardening=sec.finite("hardening", dm.hardening, nonneg=True),
    )
    sec.done()
    return material


def _parse_model(raw, source: str) -> ContainerSpec:
    sec = Section(raw, "model", source)
    sec.choice("type", ("container",), "container")
    d = ContainerSpec()
    material = _parse_material(sec.table("material"))
    layers = sec.integer("layers", d.layers, lo=2, hi=64)
    if layers % 2:
        raise sec.err("layers", f"must be even (integrates the fully plastic moment), got {layers}")
    spec = ContainerSpec(
        thickness=sec.finite("thickness", d.thickness, positive=True),
        rim_load=sec.finite("rim_load", d.rim_load, nonneg=True),
        volume_target=sec.finite("volume_target", d.volume_target, positive=True),
        stress_measure=sec.choice("stress_measure", STRESS_MEASURES, d.stress_measure),
        stress_fraction=sec.finite("stress_fraction", d.stress_fraction, positive=True, hi=10.0),
        backend=sec.choice("backend", SHELL_BACKENDS, d.backend),
        ks_rho=sec.finite("ks_rho", d.ks_rho, nonneg=True),
        rim_zone=sec.finite("rim_zone", d.rim_zone, nonneg=True, hi=0.5),
        analysis=sec.choice("analysis", ANALYSES, d.analysis),
        layers=layers,
        load_steps=sec.integer("load_steps", d.load_steps, lo=1, hi=1000),
        ccx=_ccx_path(sec),
        membrane=sec.choice("membrane", _membranes(), d.membrane),
        buckling_min=_optional(sec, "buckling_min"),
        buckling_modes=sec.integer("buckling_modes", d.buckling_modes, lo=1, hi=50),
        buckling_rho=sec.finite("buckling_rho", d.buckling_rho, positive=True),
        material=material,
        rim_bead=_parse_band(sec, "rim_bead"),
        base_band=_parse_band(sec, "base_band"),
        thickness_profile=_parse_profile(sec),
        forming=_parse_forming(sec),
        load_cases=parse_cases(sec),
    )
    sec.done()
    for key in ("thickness_profile", "forming"):
        if getattr(spec, key) is not None and (spec.rim_bead or spec.base_band):
            raise sec.err(key, "a thickness profile or forming model replaces the rim bead "
                          "and base band")
    if spec.thickness_profile is not None and spec.forming is not None:
        raise sec.err("forming", "give either a thickness profile or a forming model")
    return spec


def _parse_forming(sec: Section) -> FormingSpec | None:
    """[model.forming]: ``gauge`` (m), ``corner_radius`` (m, default 1 mm), ``slip`` (in
    [0, 1], default the calibrated ``forming.SLIP``) and ``draft_min`` (deg, in (0, 45]; none:
    no draft constraint)."""
    if not sec.has("forming"):
        sec.used.add("forming")
        return None
    f = sec.table("forming")
    draft = f.finite("draft_min", None, positive=True, hi=45.0) if "draft_min" in f.raw \
        else None
    spec = FormingSpec(gauge=f.finite("gauge", None, positive=True),
                       corner_radius=f.finite("corner_radius", 1e-3, positive=True, hi=0.02),
                       slip=f.finite("slip", SLIP, nonneg=True, hi=1.0), draft_min=draft)
    f.done()
    return spec


def _parse_profile(sec: Section) -> ProfileSpec | None:
    """[model.thickness_profile]: ``at`` (fractions of the meridian length from the base,
    increasing, 0 first and 1 last) and ``values`` (m, positive), as many of each."""
    if not sec.has("thickness_profile"):
        sec.used.add("thickness_profile")
        return None
    p = sec.table("thickness_profile")
    values = p.get("values", list, None)
    if not values:
        raise p.err("values", "missing: the control thicknesses (m) along the wall")
    n = len(values)
    values = p.numbers("values", n)
    at = p.numbers("at", n, tuple(np.linspace(0.0, 1.0, n)) if n > 1 else (0.0,))
    p.done()
    if any(t <= 0 for t in values):
        raise p.err("values", f"must be positive thicknesses (m), got {list(values)}")
    if n > 1 and not (at[0] == 0.0 and at[-1] == 1.0 and np.all(np.diff(at) > 0)):
        raise p.err("at", f"must increase from 0 (the base) to 1 (the rim), got {list(at)}")
    return ProfileSpec(at=at, values=values)


def _profile_rule(profile: ProfileSpec | None, index: str) -> VariableRule:
    if profile is None:
        return VariableRule(reason="thickness_profile.I needs a [model.thickness_profile] "
                            "section")
    if not (index.isdigit() and int(index) < len(profile.values)):
        return VariableRule(reason=f"thickness_profile.{index}: the profile has control "
                            f"values 0 to {len(profile.values) - 1}")
    return VariableRule(default=profile.values[int(index)], positive=True, scaled=True,
                        unit="m")


def _parse_band(sec: Section, name: str) -> BandSpec | None:
    if not sec.has(name):
        sec.used.add(name)
        return None
    b = sec.table(name)
    spec = BandSpec(width=b.finite("width", None, positive=True, hi=0.1),
                    thickness=b.finite("thickness", None, positive=True))
    b.done()
    return spec


def _optional(sec: Section, key: str) -> float | None:
    """A positive number, or None when the key is absent."""
    sec.used.add(key)
    return sec.finite(key, None, positive=True) if sec.has(key) else None


def _membranes() -> tuple[str, ...]:
    from pdemesh.shell.options import MEMBRANE_NAMES

    return MEMBRANE_NAMES


def _ccx_path(sec: Section) -> str | None:
    path = sec.get("ccx", str, None)
    if path is not None and not path.strip():
        raise sec.err("ccx", "must not be empty")
    return path


THIN_LIMIT = 0.05  # t / R above which a wall is no thin shell (Kirchhoff-Love: t/R << 1)


def _check_thickness(geometry: GeometryConfig, model: ContainerSpec, variables: Variables,
                     source: str) -> None:
    """Warn (InputWarning) when a wall thickness is implausible for a thin shell: SI metres
    given in millimetres are the usual slip (0.4 for 0.4 mm is a 1000x thicker wall)."""
    p1 = geometry.curves["p1"].build().samples
    radius = float(np.linalg.norm(p1 - p1.mean(axis=0), axis=1).mean())
    largest = [("[model] thickness", model.thickness)]
    for v in variables:
        if v.name == "thickness":
            largest.append(("variable thickness, upper bound", v.upper))
        elif v.name == "thickness_scale":
            largest.append(("thickness x thickness_scale upper bound",
                            model.thickness * v.upper))
    for what, t in largest:
        if t > THIN_LIMIT * radius:
            warnings.warn(f"{source}: {what} = {t:g} m is {t / radius:.2g} of the rim radius "
                          f"({radius:g} m): not a thin shell; thicknesses are in metres (did you "
                          f"mean {t * 1e-3:g} m = {t:g} mm?)", InputWarning, stacklevel=3)


def calculix_path(ccx: str | None, source: str) -> str:
    """The CalculiX executable ([model] ccx, else $CCX, else ccx on PATH); InputError if none."""
    from pdemesh.shell.calculix import CalculixNotFound, find_ccx

    try:
        return find_ccx(ccx)
    except CalculixNotFound as exc:
        raise InputError(f"{exc}; or set [model] ccx, --ccx or $CCX", source=source,
                         key="model.ccx") from None
