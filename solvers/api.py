"""``minimize``: one entry point for every backend."""

from __future__ import annotations

import importlib

from .evaluator import Evaluator
from .fd import DEFAULT_REL_STEP
from .problem import Problem
from .result import Result
from .session import Outcome, Session

__all__ = ["BACKENDS", "minimize"]

_MODULES = {
    "scipy-bfgs-al": "scipy_bfgs_al",
    "nlopt-auglag": "nlopt_auglag",
    "casadi-ipopt": "casadi_ipopt",
    "scipy-slsqp": "scipy_slsqp",
    "scipy-trust-constr": "scipy_trust_constr",
}
BACKENDS: tuple[str, ...] = tuple(_MODULES)


def minimize(
    problem: Problem,
    backend: str = "scipy-bfgs-al",
    *,
    executor=None,
    recorder=None,
    cache=None,
    evaluator: Evaluator | None = None,
    fd: str = "forward",
    rel_step: float | None = None,
    tol: float = 1e-6,
    feas_tol: float | None = None,
    kkt_tol: float | None = None,
    max_evaluations: int | None = None,
    callback=None,
    **options,
) -> Result:
    """Minimise ``problem`` with ``backend`` (one of ``BACKENDS``).

    executor: anything with ``map`` (serial default) for the FD batches; recorder(record) sees
    each distinct new evaluation once; cache: earlier records replayed without calling the black
    box; evaluator: an existing :class:`Evaluator` to share (then executor/recorder/cache/
    max_evaluations are taken from it). fd: 'forward' | 'central'; rel_step: relative FD step
    (default sqrt(eps) forward, eps^(1/3) central). tol: asked tolerance; feas_tol defaults to
    tol, kkt_tol to sqrt(tol). callback(row: dict) is called per iteration; returning True
    stops. Derivatives are the problem's exact ones where it has them
    (``Problem.with_gradient``; FD for the rest), else finite differences. Backend-specific
    ``options`` are documented in each backend module.
    """
    if backend not in _MODULES:
        raise ValueError(f"unknown backend {backend!r}; valid backends: {', '.join(BACKENDS)}")
    if fd not in DEFAULT_REL_STEP:
        raise ValueError(f"fd must be 'forward' or 'central', got {fd!r}")
    if rel_step is not None and not (0 < rel_step < 1):
        raise ValueError(f"rel_step must be in (0, 1), got {rel_step!r}")
    if not isinstance(problem, Problem):
        raise TypeError("problem must be a solvers.Problem")
    module = importlib.import_module(f".backends.{_MODULES[backend]}", __package__)
    if evaluator is None:
        evaluator = Evaluator(problem, executor=executor, recorder=recorder, cache=cache,
                              max_evaluations=max_evaluations)
    elif evaluator.problem is not problem:
        raise ValueError("evaluator wraps a different problem")
    session = Session(problem, evaluator, backend=backend, fd=fd, rel_step=rel_step, tol=tol,
                      feas_tol=feas_tol, kkt_tol=kkt_tol, callback=callback)
    outcome: Outcome = module.solve(session, **options)
    return session.finish(outcome)
