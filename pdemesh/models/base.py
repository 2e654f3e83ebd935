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
  :mod:`pdemesh.variables`).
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


class Model:
    """Base class: ``evaluate`` and ``problem`` from ``outputs`` and the schema."""

    schema: Schema
    variables: Variables
    reference: float = 1.0  # the objective is outputs[schema.objective] / reference
    uses_base: bool = False  # outputs(x, base=...) reuses work of an FD probe's base point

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

    def analyse(self, x=None):
        """The full analysis of design x for renders (None: this model has none)."""
        return None

    def share(self, folder) -> None:
        """Use ``folder`` (a path, or None) for what this process shares with the other
        workers of its pool; the default model shares nothing."""

    def problem(self, evaluate=None):
        """The model as a solvers.Problem over its free variables.

        evaluate: the black box to use (e.g. a picklable reference for worker processes);
        default this model's ``evaluate``.
        """
        import solvers

        dm = self.variables.design_map()
        free = dm.free
        ev = evaluate or self.evaluate
        group = None
        if self.uses_base:
            group = self.evaluate_group if evaluate is None else evaluate.group
        if len(free) < len(self.variables) or np.any(dm.scale != 1.0):
            ev = OnDesignMap(ev, dm, group)
            group = None if group is None else ev.group
        return solvers.Problem(ev, dm.to_optimiser(self.x0), dm.to_optimiser(self.lower),
                               dm.to_optimiser(self.upper), n_eq=self.schema.n_eq,
                               n_ineq=self.schema.n_ineq, names=[self.names[i] for i in free],
                               pass_base=self.uses_base, evaluate_group=group)
