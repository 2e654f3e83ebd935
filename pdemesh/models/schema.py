"""Output schemas: the named outputs of a model, with units and labels, and which of them are
the objective and the constraints (docs/architecture.md, "Adding an output: two files").

A model declares its schema once. Everything downstream (the study log, `pdemesh analyse`,
run summaries, sweep tables, reports) takes names, units, labels and the meaning of ``f``,
``eq`` and ``ineq`` from it; no other module lists output names.

Conventions:

- values are stored in SI (``unit``); ``display_unit`` and ``scale`` say how to show them
  (shown = value * scale, e.g. m^3 -> ml is scale 1e6);
- an output with ``warn_above`` makes a warning when it exceeds it (``Schema.warnings``: a
  linear analysis whose deflection leaves its validity), shown with the evaluation wherever a
  person reads it (``analyse``, run summaries, the report, ``evaluations()``);
- the objective is ``outputs[objective] / reference`` (the model's value at the start design,
  or 1), so optimisers see an O(1) number;
- a constraint compares an output with a limit that is itself an output (so that both are in
  the log of every evaluation) and is normalised: ``relative`` gives value/limit - 1 for "=="
  and "<=" and 1 - value/limit for ">=", ``absolute`` gives value - limit (or limit - value).
  Equalities go to ``eq`` (= 0), the others to ``ineq`` (<= 0), in declaration order.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

SENSES = ("==", "<=", ">=")


@dataclass(frozen=True)
class Output:
    """One named output of a model evaluation."""

    name: str
    label: str
    unit: str = "-"
    display_unit: str | None = None  # None: the SI unit
    scale: float = 1.0
    digits: int = 4  # significant digits when shown
    description: str = ""
    ratio: bool = True  # False: a relative change means nothing (a wave number, a code)
    warn_above: float | None = None  # above it the value is suspect: see ``warning``
    warning: str = ""  # why, e.g. "the linear analysis is not valid above about 0.5"

    @property
    def shown_unit(self) -> str:
        return self.display_unit or self.unit

    def show(self, value) -> float | None:
        """The value in its display unit (None stays None)."""
        if value is None:
            return None
        return float(value) * self.scale

    def heading(self) -> str:
        """'label [unit]' for tables and axes."""
        u = self.shown_unit
        return f"{self.label} [{u}]" if u and u != "-" else self.label


@dataclass(frozen=True)
class Constraint:
    """``output`` (sense) ``limit``, where limit names the output holding the limit value."""

    name: str
    output: str
    sense: str
    limit: str
    label: str = ""
    normalise: str = "relative"  # or "absolute"
    shows: str | None = None  # the output to show as "the value" (e.g. true max vs KS bound)
    description: str = ""

    def __post_init__(self):
        if self.sense not in SENSES:
            raise ValueError(f"constraint {self.name}: sense must be one of {SENSES}")
        if self.normalise not in ("relative", "absolute"):
            raise ValueError(f"constraint {self.name}: normalise must be relative or absolute")

    @property
    def is_equality(self) -> bool:
        return self.sense == "=="

    def value(self, info: dict) -> float:
        """The normalised constraint value (eq: = 0, ineq: <= 0)."""
        v, lim = float(info[self.output]), float(info[self.limit])
        if self.normalise == "absolute":
            return lim - v if self.sense == ">=" else v - lim
        return 1.0 - v / lim if self.sense == ">=" else v / lim - 1.0


@dataclass(frozen=True)
class Schema:
    """A model's outputs, its objective and its constraints."""

    outputs: tuple[Output, ...]
    objective: str
    constraints: tuple[Constraint, ...] = ()
    summary: tuple[str, ...] = ()  # outputs for start/optimum tables (default: all)
    objective_label: str = ""
    _index: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        idx = {o.name: o for o in self.outputs}
        if len(idx) != len(self.outputs):
            raise ValueError("output names must be unique")
        for name in (self.objective, *self.summary):
            if name not in idx:
                raise ValueError(f"schema names unknown output {name!r}")
        for c in self.constraints:
            for name in (c.output, c.limit, c.shows or c.output):
                if name not in idx:
                    raise ValueError(f"constraint {c.name} names unknown output {name!r}")
        self._index.update(idx)

    def __getitem__(self, name: str) -> Output:
        return self._index[name]

    def __contains__(self, name: str) -> bool:
        return name in self._index

    @property
    def names(self) -> list[str]:
        return [o.name for o in self.outputs]

    @property
    def equalities(self) -> tuple[Constraint, ...]:
        return tuple(c for c in self.constraints if c.is_equality)

    @property
    def inequalities(self) -> tuple[Constraint, ...]:
        return tuple(c for c in self.constraints if not c.is_equality)

    @property
    def n_eq(self) -> int:
        return len(self.equalities)

    @property
    def n_ineq(self) -> int:
        return len(self.inequalities)

    @property
    def constraint_columns(self) -> list[str]:
        """Names of the entries of eq then ineq, in the order the black box returns them."""
        return [c.name for c in self.equalities] + [c.name for c in self.inequalities]

    def warnings(self, info: dict) -> list[str]:
        """One message per output above its ``warn_above`` in one evaluation's outputs, after
        the model's own warnings (``info["warnings"]``, "; "-separated text: a rim bead
        thinner than the wall, say)."""
        own = info.get("warnings") if info else None
        out = [w for w in own.split("; ") if w] if isinstance(own, str) else []
        for o in self.outputs:
            v = info.get(o.name) if info else None
            if o.warn_above is not None and isinstance(v, int | float) and v > o.warn_above:
                out.append(f"{o.label} = {o.show(v):.3g} > {o.show(o.warn_above):g}: "
                           f"{o.warning or 'outside its range of validity'}")
        return out

    def summary_outputs(self) -> list[Output]:
        return [self[n] for n in self.summary] if self.summary else list(self.outputs)

    def evaluate(self, info: dict, reference: float = 1.0):
        """(f, eq, ineq) of one evaluation's outputs."""
        f = float(info[self.objective]) / reference
        eq = np.array([c.value(info) for c in self.equalities], dtype=float)
        ineq = np.array([c.value(info) for c in self.inequalities], dtype=float)
        return f, eq, ineq

    def jacobian(self, info: dict, grads: dict, n: int, reference: float = 1.0):
        """(grad f (n,), J_eq (n_eq, n), J_ineq (n_ineq, n)) of :meth:`evaluate` from the
        gradients of the outputs (``grads``: name -> (n,)); a row whose output (or limit) has
        no gradient is NaN (the optimisers take it by finite differences)."""
        nan = np.full(n, np.nan)
        g = np.asarray(grads.get(self.objective, nan), float) / reference

        def row(c: Constraint) -> np.ndarray:
            dv, dl = grads.get(c.output, nan), grads.get(c.limit, nan)
            if c.normalise == "absolute":
                return dl - dv if c.sense == ">=" else dv - dl
            v, lim = float(info[c.output]), float(info[c.limit])
            d = dv / lim - v * dl / lim**2
            return -d if c.sense == ">=" else d

        Je = np.array([row(c) for c in self.equalities], dtype=float).reshape(-1, n)
        Ji = np.array([row(c) for c in self.inequalities], dtype=float).reshape(-1, n)
        return g, Je, Ji

    def to_dict(self) -> dict:
        """Plain data (for the study log's meta table)."""
        return {"outputs": [asdict(o) for o in self.outputs], "objective": self.objective,
                "constraints": [asdict(c) for c in self.constraints],
                "summary": list(self.summary), "objective_label": self.objective_label}

    @classmethod
    def from_dict(cls, d: dict) -> Schema:
        return cls(tuple(Output(**o) for o in d["outputs"]), d["objective"],
                   tuple(Constraint(**c) for c in d.get("constraints", ())),
                   tuple(d.get("summary", ())), d.get("objective_label", ""))
