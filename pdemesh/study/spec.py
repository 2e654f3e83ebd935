"""A study: its model (see :mod:`pdemesh.models`) and what to do with it.

The study-kind sections ``[study] [optimize] [sweep] [compare]`` are validated here, the model
sections by the model type (:func:`pdemesh.models.parse_model`). Validation builds nothing.
Command-line overrides go through :func:`apply_overrides` and are checked like the file. Every
mistake raises :class:`pdemesh.errors.InputError` naming the file (or option) and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from pdemesh.errors import InputError
from pdemesh.models import ModelSpec, parse_model
from pdemesh.studyfile import KIND_SECTIONS, MODEL_SECTIONS, StudyFile, read_study_file
from pdemesh.validate import Section

KINDS = ("optimize", "sweep", "compare")
SWEEP_METHODS = ("grid", "lhs", "sobol")


def backends() -> tuple[str, ...]:
    """Backend names of solvers/."""
    import solvers

    return tuple(solvers.BACKENDS)


@dataclass(frozen=True)
class OptimizeSpec:
    backend: str = "scipy-bfgs-al"
    tol: float = 1e-6
    max_evaluations: int = 2000
    fd: str = "forward"
    rel_step: float | None = None  # None: solvers' default for the scheme
    options: dict = field(default_factory=dict)
    workers: int = 1
    scheduler: str = ""
    gradients: str = "exact"  # exact gradients where the model has them, FD for the rest


@dataclass(frozen=True)
class SweepSpec:
    method: str = "sobol"
    n: int | tuple[int, ...] = 64
    seed: int = 0
    variables: tuple[str, ...] = ()
    workers: int = 2
    scheduler: str = ""


@dataclass(frozen=True)
class CompareSpec:
    backends: tuple[str, ...] = ("scipy-bfgs-al", "nlopt-auglag", "casadi-ipopt")


@dataclass(frozen=True)
class StudySpec:
    """A validated study file: the model and the study-kind sections."""

    file: StudyFile
    kind: str
    name: str
    out: Path
    optimize: OptimizeSpec
    sweep: SweepSpec
    compare: CompareSpec
    model: ModelSpec
    certify: bool = True  # run the model's convergence certificate after an optimisation

    @property
    def source(self) -> str:
        return self.file.source

    @property
    def names(self) -> list[str]:
        return self.model.variables.names

    @property
    def x0(self) -> np.ndarray:
        return self.model.variables.x0

    @property
    def lower(self) -> np.ndarray:
        return self.model.variables.lower

    @property
    def upper(self) -> np.ndarray:
        return self.model.variables.upper


# --- sections ----------------------------------------------------------------------------

def _string_list(sec: Section, key: str, default) -> tuple[str, ...]:
    v = sec.get(key, list, None)
    if v is None:
        return tuple(default)
    for i, item in enumerate(v):
        if not isinstance(item, str):
            raise sec.err(f"{key}[{i}]", f"must be a string, got {item!r}")
    return tuple(v)


def _check_backend(name: str, known, raise_) -> str:
    if name not in known:
        raise raise_(f"unknown backend {name!r}; valid: {', '.join(known)}")
    return name


def parse_study_section(raw, source):
    """(kind, name, out, certify) of the [study] section."""
    sec = Section(raw.get("study"), "study", source)
    kind = sec.choice("kind", KINDS, "optimize")
    name = sec.get("name", str, Path(source).stem)
    if not name.strip():
        raise sec.err("name", "must not be empty")
    out = sec.get("out", str, str(Path("results") / name))
    if not out.strip():
        raise sec.err("out", "must not be empty")
    certify = sec.get("certify", bool, True)
    sec.done()
    return kind, name, Path(out), certify


def _parse_optimize(raw, source, known) -> OptimizeSpec:
    sec = Section(raw.get("optimize"), "optimize", source)
    d = OptimizeSpec()
    backend = _check_backend(sec.get("backend", str, d.backend), known,
                             lambda m: sec.err("backend", m))
    tol = sec.finite("tol", d.tol, positive=True)
    max_ev = sec.integer("max_evaluations", d.max_evaluations, lo=1)
    fd = sec.choice("fd", ("forward", "central"), d.fd)
    rel_step = sec.finite("rel_step", None, positive=True, hi=0.5) if sec.has("rel_step") \
        else None
    options = sec.get("options", dict, {})
    workers = sec.integer("workers", 1, lo=1)
    scheduler = sec.get("scheduler", str, "")
    if scheduler:
        check_scheduler(scheduler, source, "optimize.scheduler")
    gradients = sec.choice("gradients", ("exact", "fd"), d.gradients)
    sec.done()
    return OptimizeSpec(backend, tol, max_ev, fd, rel_step, dict(options), workers, scheduler,
                        gradients)


def _sweep_count(sec: Section, method: str, n_vars: int):
    n_raw = sec.raw.get("n", SweepSpec.n)
    sec.used.add("n")
    if isinstance(n_raw, list):
        if method != "grid":
            raise sec.err("n", "a list of point counts is only for method = \"grid\"")
        if len(n_raw) != n_vars:
            raise sec.err("n", f"needs one count per variable ({n_vars}), got {len(n_raw)}")
        for i, k in enumerate(n_raw):
            if isinstance(k, bool) or not isinstance(k, int) or k < 1:
                raise sec.err(f"n[{i}]", f"must be an integer >= 1, got {k!r}")
        return tuple(n_raw)
    n = sec.integer("n", SweepSpec.n, lo=1)
    return n


def _parse_sweep(raw, source, model: ModelSpec) -> SweepSpec:
    sec = Section(raw.get("sweep"), "sweep", source)
    names = model.names
    free = [v.name for v in model.variables if not v.fixed]
    method = sec.choice("method", SWEEP_METHODS, SweepSpec.method)
    variables = _string_list(sec, "variables", free)
    for i, v in enumerate(variables):
        if v not in names:
            valid = ", ".join(names) or "(none: the study has no [[variables]])"
            raise sec.err(f"variables[{i}]", f"unknown variable {v!r}; valid: {valid}")
    if len(set(variables)) != len(variables):
        raise sec.err("variables", "lists a variable twice")
    n = _sweep_count(sec, method, len(variables))
    total = int(np.prod(n)) if isinstance(n, tuple) else (
        n ** len(variables) if method == "grid" else n)
    if total > 1_000_000:
        raise sec.err("n", f"asks for {total} points (more than 1000000)")
    seed = sec.integer("seed", SweepSpec.seed, lo=0)
    workers = sec.integer("workers", SweepSpec.workers, lo=1)
    scheduler = sec.get("scheduler", str, "")
    if scheduler:
        check_scheduler(scheduler, source, "sweep.scheduler")
    sec.done()
    return SweepSpec(method, n, seed, variables, workers, scheduler)


def _check_sweep_bounds(spec: SweepSpec, model: ModelSpec, source: str) -> None:
    byname = {v.name: v for v in model.variables}
    for v in spec.variables:
        var = byname[v]
        if not (math.isfinite(var.lower) and math.isfinite(var.upper)):
            raise InputError(f"sweep variable {v!r} needs finite bounds", source=source,
                             key="sweep.variables")
        if var.fixed:
            raise InputError(f"sweep variable {v!r} is fixed (lower == upper)", source=source,
                             key="sweep.variables")
    if not spec.variables:
        raise InputError("must name at least one free variable", source=source,
                         key="sweep.variables")


def _parse_compare(raw, source, known) -> CompareSpec:
    sec = Section(raw.get("compare"), "compare", source)
    names = _string_list(sec, "backends", CompareSpec.backends)
    if not names:
        raise sec.err("backends", "must name at least one backend")
    for i, b in enumerate(names):
        _check_backend(b, known, lambda m, i=i: sec.err(f"backends[{i}]", m))
    if len(set(names)) != len(names):
        raise sec.err("backends", "lists a backend twice")
    sec.done()
    return CompareSpec(names)


def parse(study: StudyFile | dict, source: str | None = None) -> StudySpec:
    """Validate a study file (from :func:`read_study_file`, or a raw dict and its source)."""
    if not isinstance(study, StudyFile):
        source = source or "study"
        if not isinstance(study, dict):
            raise InputError("must be a TOML table", source=source)
        for key in study:
            if key not in KIND_SECTIONS and key not in MODEL_SECTIONS:
                raise InputError("unknown section", source=source, key=str(key))
        study = StudyFile(source, study, (source,), "")
    raw, source = study.raw, study.source
    kind, name, out, certify = parse_study_section(raw, source)
    known = backends()
    opt = _parse_optimize(raw, source, known)
    model = parse_model(study.model_sections, source)
    sweep = _parse_sweep(raw, source, model)
    if kind == "sweep":
        _check_sweep_bounds(sweep, model, source)
    cmp_ = _parse_compare(raw, source, known)
    return StudySpec(study, kind, name, out, opt, sweep, cmp_, model, certify)


def load(path: str | Path, **overrides) -> StudySpec:
    """Read and validate a study file; ``overrides`` as for :func:`apply_overrides`."""
    return apply_overrides(parse(read_study_file(path)), **overrides)


def apply_overrides(spec: StudySpec, *, out=None, backend=None, backends_=None, workers=None,
                    scheduler=None, ccx=None, certify=None) -> StudySpec:
    """Command-line overrides, validated like the file; returns the changed spec."""
    known = backends()
    changes = {}
    if certify is not None:
        changes["certify"] = bool(certify)
    if ccx is not None:
        changes["model"] = override_ccx(spec.model, ccx)
    if out is not None:
        if not str(out).strip():
            raise InputError("must not be empty", source="--out")
        changes["out"] = Path(out)
    if backend is not None:
        _check_backend(backend, known, lambda m: InputError(m, source="--backend"))
        changes["optimize"] = replace(spec.optimize, backend=backend)
    if backends_ is not None:
        names = tuple(b.strip() for b in backends_.split(",") if b.strip()) \
            if isinstance(backends_, str) else tuple(backends_)
        if not names:
            raise InputError("must name at least one backend", source="--backends")
        for b in names:
            _check_backend(b, known, lambda m: InputError(m, source="--backends"))
        changes["compare"] = replace(spec.compare, backends=tuple(dict.fromkeys(names)))
    sweep = spec.sweep
    if workers is not None:
        if workers < 1:
            raise InputError(f"must be >= 1, got {workers}", source="--workers")
        sweep = replace(sweep, workers=workers, scheduler="")
    if scheduler is not None:
        sweep = replace(sweep, scheduler=check_scheduler(scheduler, "--scheduler"))
    if sweep is not spec.sweep:
        changes["sweep"] = sweep
    return replace(spec, **changes) if changes else spec


def override_ccx(model: ModelSpec, ccx: str) -> ModelSpec:
    """The model with another CalculiX executable (``--ccx``); the model key is unchanged."""
    if not ccx.strip():
        raise InputError("must not be empty", source="--ccx")
    if not hasattr(model.config, "with_model"):
        raise InputError(f"a {model.type} model runs no CalculiX", source="--ccx")
    return replace(model, config=model.config.with_model(ccx=ccx), variant=f"ccx={ccx}")


def check_scheduler(address: str, source: str, key: str | None = None) -> str:
    """A dask scheduler address of the form [tcp://]host:port (InputError otherwise)."""
    a = address.strip()
    if not a:
        raise InputError("must not be empty", source=source, key=key)
    rest = a.split("://", 1)[1] if "://" in a else a
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(f"not a scheduler address {address!r}; expected tcp://HOST:PORT",
                         source=source, key=key)
    return a
