"""The optimisation problem: one black box giving objective and all constraints, plus bounds."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import numpy as np

__all__ = ["Problem"]


class _Combined:
    """Picklable ``evaluate`` built from separate callables (see ``Problem.from_functions``)."""

    def __init__(self, fun, eq, ineq):
        self.fun, self.eq, self.ineq = fun, tuple(eq), tuple(ineq)

    def __call__(self, x):
        return (
            self.fun(x),
            np.array([float(c(x)) for c in self.eq]),
            np.array([float(c(x)) for c in self.ineq]),
        )


class Problem:
    """min f(x) s.t. eq(x) = 0, ineq(x) <= 0, lower <= x <= upper.

    ``evaluate(x)`` returns ``(f, eq, ineq)`` or ``(f, eq, ineq, info)`` (info: dict of extra
    outputs to record); it may raise :class:`solvers.EvaluationFailed`, and a NaN/inf output
    also counts as a failure. For process-pool evaluation ``evaluate`` must be picklable.
    ``typical``: magnitudes for FD steps (h = rel_step max(|x|, typical)). With
    ``pass_base=True`` the black box is called as ``evaluate(x, base=b)``: b is the base point of
    the FD gradient x is a probe of (b = x for a base point), so a model can keep quantities
    such as mesh vertex positions fixed within one gradient.
    ``evaluate_group(xs, base)`` (optional, with ``pass_base``): the probes xs of one base
    point evaluated in one call, returning one entry per probe, each ``(output, seconds)``
    with output what ``evaluate(x, base=base)`` returns or the
    :class:`solvers.EvaluationFailed` it raises. It must give the same values as
    ``evaluate``; an executor with ``probe_groups = k`` then receives a gradient's base point
    alone and its probes in k groups (a model can prepare its probes while another worker
    evaluates the base point they need). Picklable for process pools, like ``evaluate``.
    Exact derivatives: :meth:`with_gradient`. A start point outside the bounds is projected
    onto them (with a warning).
    """

    gradient: Callable | None = None  # see with_gradient; None: finite differences

    def __init__(
        self,
        evaluate: Callable,
        x0,
        lower,
        upper,
        *,
        n_eq: int = 0,
        n_ineq: int = 0,
        names: Sequence[str] | None = None,
        typical=None,
        pass_base: bool = False,
        evaluate_group: Callable | None = None,
    ):
        if not callable(evaluate):
            raise TypeError("evaluate must be callable")
        if evaluate_group is not None and not (callable(evaluate_group) and pass_base):
            raise TypeError("evaluate_group must be callable and needs pass_base=True")
        x0 = np.atleast_1d(np.asarray(x0, dtype=float)).copy()
        if x0.ndim != 1 or x0.size == 0:
            raise ValueError(f"x0 must be a non-empty 1-D array, got shape {x0.shape}")
        n = x0.size
        self.names = [f"x{i}" for i in range(n)] if names is None else [str(s) for s in names]
        if len(self.names) != n:
            raise ValueError(f"names has {len(self.names)} entries, x0 has {n}")
        if len(set(self.names)) != n:
            raise ValueError("names must be unique")
        self.lower = self._bound(lower, n, -np.inf, "lower")
        self.upper = self._bound(upper, n, np.inf, "upper")
        bad = np.flatnonzero(self.lower > self.upper)
        if bad.size:
            i = bad[0]
            raise ValueError(
                f"inverted bounds for variable {self.names[i]!r}: "
                f"lower {self.lower[i]} > upper {self.upper[i]}"
            )
        if np.isnan(x0).any():
            raise ValueError("x0 contains NaN")
        clipped = np.clip(x0, self.lower, self.upper)
        if not np.array_equal(clipped, x0):
            moved = [self.names[i] for i in np.flatnonzero(clipped != x0)]
            warnings.warn(
                f"x0 outside the bounds; projected {', '.join(moved)} onto them",
                stacklevel=2,
            )
        self.x0 = clipped
        if int(n_eq) < 0 or int(n_ineq) < 0:
            raise ValueError("n_eq and n_ineq must be >= 0")
        self.n_eq, self.n_ineq = int(n_eq), int(n_ineq)
        self.evaluate = evaluate
        self.pass_base = bool(pass_base)
        self.evaluate_group = evaluate_group
        if typical is None:
            self.typical = np.ones(n)
        else:
            self.typical = self._bound(typical, n, 1.0, "typical")
            if (self.typical <= 0).any() or not np.isfinite(self.typical).all():
                raise ValueError("typical magnitudes must be finite and > 0")

    def with_gradient(self, gradient: Callable | None) -> Problem:
        """Give the problem exact derivatives (None: finite differences); returns it.

        ``gradient(x)`` is the black box with its derivatives, returning ``(f, eq, ineq, info,
        grad_f (n,), J_eq (n_eq, n), J_ineq (n_ineq, n))`` with the values ``evaluate(x)``
        gives; a row of NaN means "no exact derivative": that row is taken by finite
        differences (the backends' ``session.derivatives``). Picklable for process pools."""
        if gradient is not None and not callable(gradient):
            raise TypeError("gradient must be callable")
        self.gradient = gradient
        return self

    @staticmethod
    def _bound(value, n, default, what):
        if value is None:
            return np.full(n, default)
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            return np.full(n, float(arr))
        if arr.shape != (n,):
            raise ValueError(f"{what} has shape {arr.shape}, expected ({n},)")
        if np.isnan(arr).any():
            raise ValueError(f"{what} contains NaN")
        return arr.copy()

    @property
    def n(self) -> int:
        return self.x0.size

    @classmethod
    def from_functions(cls, fun, *, x0, lower, upper, eq=(), ineq=(), names=None, typical=None):
        """Build a Problem from an objective and separate scalar constraint callables."""
        if callable(eq):
            eq = (eq,)
        if callable(ineq):
            ineq = (ineq,)
        return cls(
            _Combined(fun, eq, ineq),
            x0,
            lower,
            upper,
            n_eq=len(eq),
            n_ineq=len(ineq),
            names=names,
            typical=typical,
        )

    def __repr__(self):
        return f"Problem(n={self.n}, n_eq={self.n_eq}, n_ineq={self.n_ineq})"
