"""Design variables: the ``[[variables]]`` tables and the design space they span.

One parser, one set of rules for every model type (docs/architecture.md, "Conventions"):

- ``name`` (required, unique): the model type says which names are valid;
- ``lower``, ``upper`` (required numbers; ``-inf``/``inf`` allowed, but a sweep needs finite
  bounds); ``lower == upper`` makes a *fixed* variable: it keeps its value, the optimisers and
  sweeps see only the free ones;
- ``start`` (default: the model's identity value for that name, e.g. 1 for a scale and 0 for a
  shift; a model without one requires it) inside the bounds.

``Variables`` holds them in file order with vectors ``x0``, ``lower``, ``upper`` and maps full
design vectors to the free ones and back.

Scaling: the optimisers see every free variable divided by a power of two near its magnitude
(``scale``: 1 for the O(1) shape factors, about 1e-4 for a wall thickness in metres), so that
finite-difference steps and quasi-Newton updates see O(1) numbers; a power of two makes the
map exact both ways, so a resumed study finds its logged designs bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pdemesh.errors import InputError
from pdemesh.validate import Section


@dataclass(frozen=True)
class Variable:
    name: str
    lower: float
    upper: float
    start: float
    scale: float = 1.0  # a power of two: the optimisers see value / scale
    unit: str = "-"  # SI unit of its value ("m" for a thickness): how reports show it

    @property
    def fixed(self) -> bool:
        return self.lower == self.upper


@dataclass(frozen=True)
class VariableRule:
    """What a model type says about one variable name.

    reason: None if the name is valid, else why not; default: the identity value (None: start
    is required); positive: the variable must stay > 0 (a scale, a thickness).
    """

    reason: str | None = None
    default: float | None = None
    positive: bool = False
    scaled: bool = False  # a dimensional quantity (a length in m): scaled by its magnitude
    unit: str = "-"  # SI unit of the value (pdemesh.units shows it in engineering units)
    minimum: float | None = None  # the smallest valid value (the lower bound may not be below)


@dataclass(frozen=True)
class Variables:
    """The design variables of a model, in file order."""

    items: tuple[Variable, ...] = ()

    def __len__(self) -> int:
        return len(self.items)

    def __iter__(self):
        return iter(self.items)

    @property
    def names(self) -> list[str]:
        return [v.name for v in self.items]

    @property
    def x0(self) -> np.ndarray:
        return np.array([v.start for v in self.items], dtype=float)

    @property
    def lower(self) -> np.ndarray:
        return np.array([v.lower for v in self.items], dtype=float)

    @property
    def upper(self) -> np.ndarray:
        return np.array([v.upper for v in self.items], dtype=float)

    @property
    def free(self) -> np.ndarray:
        """Indices of the free (not fixed) variables."""
        return np.array([i for i, v in enumerate(self.items) if not v.fixed], dtype=int)

    @property
    def units(self) -> list[str]:
        return [v.unit for v in self.items]

    @property
    def scales(self) -> np.ndarray:
        return np.array([v.scale for v in self.items], dtype=float)

    def design_map(self) -> DesignMap:
        return DesignMap(self.x0, self.free, self.scales[self.free])

    def values(self, x=None) -> dict[str, float]:
        """Name -> value of the full design vector x (default: the start values)."""
        x = self.x0 if x is None else np.asarray(x, dtype=float)
        if x.shape != (len(self.items),):
            raise ValueError(f"design vector must have {len(self.items)} entries, got {x.shape}")
        return dict(zip(self.names, (float(v) for v in x), strict=True))

    def vector(self, values: dict[str, float], *, source: str = "design") -> np.ndarray:
        """The full design vector from name -> value (others at their start); checked."""
        x = self.x0.copy()
        names = self.names
        for name, val in values.items():
            if name not in names:
                raise InputError(f"unknown design variable {name!r}; valid: {', '.join(names)}",
                                 source=source)
            i = names.index(name)
            v = self.items[i]
            if not (math.isfinite(val) and v.lower <= val <= v.upper):
                raise InputError(f"{name} = {val:g} lies outside [{v.lower:g}, {v.upper:g}]",
                                 source=source)
            x[i] = val
        return x


def parse_variables(raw, source: str, rule: Callable[[str], VariableRule], *,
                    required: bool = False) -> Variables:
    """Validate the ``[[variables]]`` array of tables with the model type's ``rule``."""
    if raw is None:
        if required:
            raise InputError("needs at least one [[variables]] table", source=source,
                             key="variables")
        return Variables()
    if not isinstance(raw, list) or not all(isinstance(t, dict) for t in raw):
        raise InputError("must be an array of tables ([[variables]])", source=source,
                         key="variables")
    if required and not raw:
        raise InputError("needs at least one [[variables]] table", source=source,
                         key="variables")
    out: list[Variable] = []
    for i, item in enumerate(raw):
        sec = Section(item, f"variables[{i}]", source)
        name = sec.required("name", str)
        if not name.strip():
            raise sec.err("name", "must not be empty")
        r = rule(name)
        if r.reason:
            raise sec.err("name", r.reason)
        if name in [v.name for v in out]:
            raise sec.err("name", f"duplicate variable {name!r}")
        lower = _bound(sec, "lower")
        upper = _bound(sec, "upper")
        if lower > upper:
            raise sec.err("upper", f"inverted bounds: lower {lower:g} > upper {upper:g}")
        if r.default is None and not sec.has("start"):
            raise sec.err("start", "missing (this model has no default for it)")
        start = sec.finite("start", r.default)
        if not lower <= start <= upper:
            raise sec.err("start", f"{start:g} lies outside [{lower:g}, {upper:g}]")
        if r.positive and lower <= 0:
            raise sec.err("lower", f"{name} must stay > 0, got lower {lower:g}")
        if r.minimum is not None and lower < r.minimum:
            raise sec.err("lower", f"{name} must stay >= {r.minimum:g}, got lower {lower:g}")
        sec.done()
        out.append(Variable(name, lower, upper, start, _power_of_two(start, upper)
                            if r.scaled else 1.0, r.unit))
    return Variables(tuple(out))


def _power_of_two(start: float, upper: float) -> float:
    """The power of two nearest the variable's magnitude (its start, else its upper bound)."""
    m = abs(start) or abs(upper)
    return float(2.0 ** round(math.log2(m))) if m and math.isfinite(m) else 1.0


@dataclass(frozen=True)
class DesignMap:
    """Full design vectors <-> the optimisers' vectors: the free variables, divided by their
    (power-of-two) scales; exact both ways."""

    x_full: np.ndarray  # the values of the fixed variables (and a template for the others)
    free: np.ndarray
    scale: np.ndarray  # of the free variables

    def to_full(self, z) -> np.ndarray:
        x = np.array(self.x_full, dtype=float)
        x[self.free] = np.asarray(z, float) * self.scale
        return x

    def to_optimiser(self, x) -> np.ndarray:
        return np.asarray(x, float)[self.free] / self.scale


def _bound(sec: Section, key: str) -> float:
    v = sec.required(key, float)
    if math.isnan(v):
        raise sec.err(key, "must be a number, got nan")
    return v
