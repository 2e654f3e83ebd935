"""What every model offers the study layer (docs/architecture.md, "Modules, one job each").

A model is built from its validated configuration and has

- ``schema`` (:class:`~pdemesh.models.schema.Schema`): its named outputs, objective and
  constraints;
- ``variables`` (:class:`~pdemesh.variables.Variables`): its design variables;
- ``outputs(x, base=None) -> dict``: every output of design x, SI units; raises a
  :class:`~pdemesh.errors.DesignError` for a design that cannot be evaluated; ``base`` is
  the base point when x is a finite-difference probe of it, None otherwise. Every model takes
  it; a model that reuses work of the base point (its buckling modes, its factorised
  stiffness) declares ``uses_base = True``, so that the optimisers send it the base point
  and group a gradient's probes (``solvers.Problem(pass_base=True)``);
- ``evaluate(x, base=None) -> (f, eq, ineq, info)``: the black box the optimisers see; a
  ``DesignError`` (and nothing else) becomes ``solvers.EvaluationFailed``;
- ``analyse(x)``: the full analysis of one design for renders and VTU files, or None;
- ``share(folder)``: the folder a local pool's workers share (None: nothing shared), handed
  to the model each worker builds; a model whose FD probes reuse work across processes
  passes it to what owns that reuse (the container: ``probes.ProbeBases``);
- ``problem()``: the ``solvers.Problem`` over the free variables, scaled (see
  :mod:`pdemesh.variables`);
- ``differentiable()``: the outputs with exact gradients (default none), and
  ``gradient(x, names=None) -> {name: (n,) array}``: their gradients w.r.t. the full design
  vector, in each output's unit per the variable's own unit; ``evaluate_gradient(x)``: the
  black box with the gradients of its objective and constraints (rows without an exact
  gradient NaN: the optimisers take those by finite differences).
"""

from __future__ import annotations

import time

import numpy as np

from pdemesh.errors import DesignError
from pdemesh.models.schema import Schema
from pdemesh.variables import Variables


class OnDesignMap:
    """Picklable black box over the optimisers' vector: maps it to the full design vector
    (fixed variables inserted, scales undone; :class:`~pdemesh.variables.DesignMap`), then
    evaluates; ``group`` does the same for ``evaluate_group`` (given as ``evaluate_group``)."""

    def __init__(self, evaluate, design_map, evaluate_group=None):
        self.evaluate, self.map, self.evaluate_group = evaluate, design_map, evaluate_group

    def __call__(self, z, base=None):
        return self.evaluate(self.map.to_full(z),
                             base=None if base is None else self.map.to_full(base))

    def group(self, zs, base):
        return self.evaluate_group([self.map.to_full(z) for z in zs], self.map.to_full(base))


class OnDesignGradient:
    """Picklable ``evaluate_gradient`` over the optimisers' vector: the full design vector's
    gradients restricted to the free variables and multiplied by their scales (dx/dz)."""

    def __init__(self, evaluate_gradient, design_map):
        self.evaluate_gradient, self.map = evaluate_gradient, design_map

    def __call__(self, z):
        f, eq, ineq, info, g, Je, Ji = self.evaluate_gradient(self.map.to_full(z))
        free, scale = self.map.free, self.map.scale
        return f, eq, ineq, info, g[free] * scale, Je[:, free] * scale, Ji[:, free] * scale


class Model:
    """Base class: ``evaluate`` and ``problem`` from ``outputs`` and the schema."""

    schema: Schema
    variables: Variables
    reference: float = 1.0  # the objective is outputs[schema.objective] / reference
    uses_base: bool = False  # outputs(x, base=...) reuses work of an FD probe's base point
    constant_outputs: frozenset = frozenset()  # outputs that do not depend on x (limits)

    def differentiable(self) -> frozenset:
        """The outputs whose exact gradient :meth:`gradient` gives (default: none, FD)."""
        return frozenset()

    def outputs_and_gradient(self, x, names=None) -> tuple[dict, dict]:
        """(``outputs(x)``, {name: (n,) gradient}) of the outputs ``names`` (default every
        differentiable one; others are left out). Default: the outputs, then
        :meth:`output_gradients`; a model that can share the analysis overrides this."""
        info = self.outputs(np.asarray(x, dtype=float))
        return info, self.output_gradients(np.asarray(x, dtype=float), info, names)

    def output_gradients(self, x, info: dict, names=None) -> dict:
        """{name: (n,) gradient} at x of the outputs in ``names`` (default: differentiable)
        that the model can differentiate; constant outputs give zeros."""
        return self._constants(names)

    def _constants(self, names=None) -> dict:
        want = self.differentiable() if names is None else set(names)
        return {k: np.zeros(len(self.names)) for k in self.constant_outputs if k in want}

    def gradient(self, x, names=None) -> dict:
        """{name: d output / d x (n,)} over the full design vector (variables' own units)."""
        return self.outputs_and_gradient(x, names)[1]

    def needed_outputs(self) -> set:
        """The outputs the objective and constraints read (values and limits)."""
        s = self.schema
        return {s.objective, *(c.output for c in s.constraints),
                *(c.limit for c in s.constraints)}

    def exact_outputs(self) -> set:
        """The needed outputs that have an exact gradient, constants left out."""
        return (self.needed_outputs() & set(self.differentiable())) - set(self.constant_outputs)

    def evaluate_gradient(self, x):
        """(f, eq, ineq, info, grad f, J_eq, J_ineq) at the full design vector x; rows whose
        output has no exact gradient are NaN. A DesignError becomes solvers.EvaluationFailed."""
        from solvers import EvaluationFailed

        names = self.needed_outputs() & set(self.differentiable())
        try:
            info, grads = self.outputs_and_gradient(np.asarray(x, dtype=float), names)
        except DesignError as exc:
            info = dict(getattr(exc, "info", None) or {})
            raise EvaluationFailed(str(exc), info=info) from None
        f, eq, ineq = self.schema.evaluate(info, self.reference)
        grads = {k: np.asarray(v, float) for k, v in grads.items()}
        return (f, eq, ineq, info, *self.schema.jacobian(info, grads, len(self.names),
                                                         self.reference))

    @property
    def names(self) -> list[str]:
        return self.variables.names

    @property
    def x0(self) -> np.ndarray:
        return self.variables.x0

    @property
    def lower(self) -> np.ndarray:
        return self.variables.lower

    @property
    def upper(self) -> np.ndarray:
        return self.variables.upper

    def outputs(self, x, base=None) -> dict:  # pragma: no cover - every model implements it
        raise NotImplementedError

    def evaluate(self, x, base=None):
        """(f, eq, ineq, info); raises solvers.EvaluationFailed for a design that fails.

        base: the FD base point when x is one of its probes (see ``uses_base``)."""
        from solvers import EvaluationFailed

        try:
            x = np.asarray(x, dtype=float)
            info = self.outputs(x, base)
        except DesignError as exc:
            info = dict(getattr(exc, "info", None) or {})
            raise EvaluationFailed(str(exc), info=info) from None
        f, eq, ineq = self.schema.evaluate(info, self.reference)
        return f, eq, ineq, info

    def evaluate_group(self, xs, base):
        """The FD probes xs of base point ``base`` in one call (``solvers.Problem``'s
        ``evaluate_group``): a list of (``evaluate(x, base)``'s result or the
        ``solvers.EvaluationFailed`` it raises, seconds). Models whose probes wait for work
        of the base point (``outputs_group``) prepare them all first."""
        from solvers import EvaluationFailed

        results = self.outputs_group(xs, base)
        if len(results) != len(xs):
            raise ValueError(f"outputs_group gave {len(results)} results for {len(xs)} probes")
        out = []
        for info, seconds in results:
            if isinstance(info, DesignError):
                info = EvaluationFailed(str(info), info=dict(getattr(info, "info", None) or {}))
            else:
                f, eq, ineq = self.schema.evaluate(info, self.reference)
                info = (f, eq, ineq, info)
            out.append((info, seconds))
        return out

    def outputs_group(self, xs, base) -> list:
        """``outputs(x, base)`` of every probe x: a list of (outputs or the DesignError
        raised, seconds). Default: one after the other."""
        out = []
        for x in xs:
            t0 = time.perf_counter()
            try:
                info = self.outputs(np.asarray(x, dtype=float), base)
            except DesignError as exc:
                info = exc
            out.append((info, time.perf_counter() - t0))
        return out

    def analyse(self, x=None, *, final: bool = True):
        """The full analysis of design x for renders (None: this model has none); ``final``
        False leaves out what only a chosen design runs (a container's final load cases)."""
        return None

    def share(self, folder) -> None:
        """Use ``folder`` (a path, or None) for what this process shares with the other
        workers of its pool; the default model shares nothing."""

    def problem(self, evaluate=None, gradients: str = "exact"):
        """The model as a solvers.Problem over its free variables.

        evaluate: the black box to use (e.g. a picklable reference for worker processes,
        with ``group`` and ``evaluate_gradient`` methods); default this model's ``evaluate``.
        gradients: "exact" gives the Problem the model's exact gradients when an output of
        its objective or constraints has one (the others by FD probes); "fd": none.
        """
        import solvers

        dm = self.variables.design_map()
        free = dm.free
        ev = evaluate or self.evaluate
        group = None
        if self.uses_base:
            group = self.evaluate_group if evaluate is None else evaluate.group
        grad = None
        if gradients == "exact" and self.exact_outputs():
            grad = OnDesignGradient(self.evaluate_gradient if evaluate is None
                                    else evaluate.evaluate_gradient, dm)
        if len(free) < len(self.variables) or np.any(dm.scale != 1.0):
            ev = OnDesignMap(ev, dm, group)
            group = None if group is None else ev.group
        return solvers.Problem(ev, dm.to_optimiser(self.x0), dm.to_optimiser(self.lower),
                               dm.to_optimiser(self.upper), n_eq=self.schema.n_eq,
                               n_ineq=self.schema.n_ineq, names=[self.names[i] for i in free],
                               pass_base=self.uses_base, evaluate_group=group
                               ).with_gradient(grad)
