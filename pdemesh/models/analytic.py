"""Cheap analytic models with the model interface, for testing studies without FE.

``[model] type = "quadratic"``: f = sum((x - target)^2) (target: the middle of the bounds unless
given); with a finite ``budget`` one constraint sum(x) <= budget.
``[model] type = "hs071"``: Hock-Schittkowski problem 71 (four variables; the functions are
``solvers.testproblems.hs071``), with sum(x^2) = 40 and prod(x) >= 25 as relative constraints.
Both accept ``sleep`` (seconds per evaluation, to test parallel sweeps and interruptions) and
``fail_above = {variable, value}``: designs with that variable above the value fail, as a
folded mesh would; ``scaled = true`` scales every variable by a power of two near its magnitude
(as the container scales its thicknesses, :mod:`pdemesh.variables`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from pdemesh.errors import DesignError, InputError
from pdemesh.models.base import Model
from pdemesh.models.schema import Constraint, Output, Schema
from pdemesh.validate import Section
from pdemesh.variables import VariableRule, Variables, parse_variables

GEOMETRY_SECTIONS = ("surface", "curves", "mesh")


@dataclass(frozen=True)
class AnalyticConfig:
    """Validated [model] and [[variables]] of an analytic test model."""

    type: str
    variables: Variables
    sleep: float = 0.0
    fail_variable: str | None = None
    fail_value: float = math.inf
    target: tuple[float, ...] | None = None
    budget: float = math.inf


def parse(raw: dict, source: str, mtype: str) -> AnalyticConfig:
    for key in GEOMETRY_SECTIONS:
        if key in raw:
            raise InputError("not used by analytic test models", source=source, key=key)
    sec = Section(raw.get("model"), "model", source)
    sec.get("type", str, mtype)
    scaled = sec.get("scaled", bool, False)
    variables = parse_variables(raw.get("variables"), source,
                                lambda name: VariableRule(scaled=scaled), required=True)
    names = variables.names
    sleep = sec.finite("sleep", 0.0, nonneg=True)
    budget = sec.get("budget", float, math.inf)
    if math.isnan(budget):
        raise sec.err("budget", "must be a number, got nan")
    target = sec.numbers("target", len(names))
    fail_var, fail_value = None, math.inf
    if sec.has("fail_above"):
        fsec = sec.table("fail_above")
        fail_var = fsec.required("variable", str)
        if fail_var not in names:
            raise fsec.err("variable", f"unknown variable {fail_var!r}; valid: {', '.join(names)}")
        fail_value = fsec.finite("value", 0.0)
        fsec.done()
    sec.done()
    if mtype == "hs071" and len(names) != 4:
        raise InputError(f"hs071 needs 4 variables, got {len(names)}", source=source,
                         key="variables")
    return AnalyticConfig(mtype, variables, sleep, fail_var, fail_value, target, budget)


def build(cfg: AnalyticConfig) -> AnalyticModel:
    return AnalyticModel(cfg)


def _schema(cfg: AnalyticConfig) -> Schema:
    common = (Output("f", "objective"), Output("seconds", "seconds per evaluation", "s"))
    if cfg.type == "hs071":
        outputs = common + (Output("sum_of_squares", "sum of x^2"), Output("product", "prod x"),
                            Output("sum_target", "40"), Output("product_min", "25"))
        cons = (Constraint("sum of squares", "sum_of_squares", "==", "sum_target",
                           "sum x^2 = 40"),
                Constraint("product", "product", ">=", "product_min", "prod x >= 25"))
    else:
        outputs = common + (Output("sum", "sum of x"), Output("budget", "budget"))
        cons = ((Constraint("budget", "sum", "<=", "budget", "sum x <= budget",
                            normalise="absolute"),) if math.isfinite(cfg.budget) else ())
    return Schema(outputs, "f", cons)


class AnalyticModel(Model):
    """The quadratic or HS071 test model (no mesh, so ``analyse`` gives None)."""

    def __init__(self, cfg: AnalyticConfig):
        self.cfg = cfg
        self.variables = cfg.variables
        self.schema = _schema(cfg)
        self._fail_index = self.names.index(cfg.fail_variable) if cfg.fail_variable else None
        self.constant_outputs = frozenset(("sum_target", "product_min") if cfg.type == "hs071"
                                          else ("budget",))

    def differentiable(self) -> frozenset:
        """Every output but ``seconds`` has an exact gradient."""
        own = ("f", "sum_of_squares", "product") if self.cfg.type == "hs071" else ("f", "sum")
        return frozenset(own) | self.constant_outputs

    def output_gradients(self, x, info: dict, names=None) -> dict:
        """Exact gradients of the analytic outputs (per unit of each variable)."""
        x = np.asarray(x, float)
        if self.cfg.type == "hs071":
            from solvers.testproblems import hs071_grad

            g, Je, Ji = hs071_grad(x)
            own = {"f": g, "sum_of_squares": Je[0], "product": -Ji[0]}
        else:
            target = np.asarray(self.cfg.target) if self.cfg.target is not None else 0.5 * (
                self.lower + self.upper)
            own = {"f": 2.0 * (x - target), "sum": np.ones_like(x)}
        want = self.differentiable() if names is None else set(names)
        return {**self._constants(names), **{k: v for k, v in own.items() if k in want}}

    def outputs(self, x, base=None) -> dict:
        """The analytic outputs of x (``base``, an FD probe's base point, is not needed)."""
        t0 = time.perf_counter()
        x = np.asarray(x, float)
        if self.cfg.sleep > 0:
            time.sleep(self.cfg.sleep)
        if self._fail_index is not None and x[self._fail_index] > self.cfg.fail_value:
            v = x[self._fail_index]
            raise DesignError(f"{self.cfg.fail_variable} = {v:.6g} > {self.cfg.fail_value:g}")
        if self.cfg.type == "hs071":
            from solvers.testproblems import hs071

            f, eq, ineq = hs071(x)
            info = {"f": float(f), "sum_of_squares": float(eq[0]) + 40.0,
                    "product": 25.0 - float(ineq[0]), "sum_target": 40.0, "product_min": 25.0}
        else:
            lo, hi = self.lower, self.upper
            target = np.asarray(self.cfg.target) if self.cfg.target is not None else 0.5 * (
                lo + hi)
            info = {"f": float(((x - target) ** 2).sum()), "sum": float(x.sum()),
                    "budget": self.cfg.budget}
        info["seconds"] = time.perf_counter() - t0
        return info
