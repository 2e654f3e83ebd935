"""The one Newton-Raphson iteration of the native shell: the loop, its tests, correction rules.

One job: iterate ``state <- problem.update(state, rule.correction(state, r))`` until the
residual ``r = problem.residual(state, rule.lam)`` satisfies |r| <= tol ref. Every driver
runs this loop: load control (a fixed load factor, :class:`FixedLoad`,
``loadcontrol.newton``) and arc length (the corrector on the arc constraint, whose rule also
moves the load factor, and the fixed-load start and landing; ``arcstep``). The rule decides
the correction; the tests are the same for every driver (docs/theory.md, "Load control"):

- converged: |r| <= tol ref (``ref``: |lambda f| for load control, |f_ref| for arc length),
  unless the problem measures its elements' deformational rotation
  (``max_deformational_rotation``, the corotational shell) and it exceeds
  ``MAX_DEFORMATIONAL_ROTATION``: the corotated small-strain facet no longer represents the
  curvature, and the point is refused (refine the mesh);
- failed: a non-finite residual, ``max_iterations`` corrections, a residual larger than three
  iterations before, or a correction the rule cannot give (:class:`CorrectionFailed`: a
  singular or indefinite tangent, complex roots of the arc constraint).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdemesh.shell.options import Newton

MAX_DEFORMATIONAL_ROTATION = 1.0  # rad: beyond, elements are too coarse for the curvature


class CorrectionFailed(Exception):
    """A correction rule could not give a correction; the message says why."""


@dataclass
class NewtonOutcome:
    """What :func:`iterate` ends with: the last state, the corrections made, whether it
    converged, a message, and |r| / ref before each iteration (the last entry the final one)."""

    state: object
    iterations: int
    converged: bool
    message: str
    residuals: list[float]


def iterate(problem, state, rule, options: Newton, ref) -> NewtonOutcome:
    """Newton-Raphson on ``problem`` from ``state`` with the correction ``rule`` (an object
    with ``lam``, the load factor of the residual, and ``correction(state, r) -> du``, which
    may raise :class:`CorrectionFailed` and may move ``lam``; optionally ``note()``, text for
    the no-convergence message); tol and max_iterations of ``options``; ``ref`` > 0 the
    residual's reference norm, or a callable ``ref(state, lam)`` giving it at each iterate
    (a displacement-driven problem measures its residual against its support forces)."""
    hist: list[float] = []
    scale = ref if callable(ref) else None
    for it in range(options.max_iterations + 1):
        r = problem.residual(state, rule.lam)
        if scale is not None:
            ref = scale(state, rule.lam)
        rn = float(np.linalg.norm(r))
        hist.append(rn / ref)
        if not np.isfinite(rn):
            return NewtonOutcome(state, it, False, "non-finite residual", hist)
        if rn <= options.tol * ref:
            return _converged(problem, state, it, hist)
        if it == options.max_iterations or (it >= 4 and rn > hist[-4] * ref):
            note = getattr(rule, "note", lambda: "")()
            msg = f"no convergence (|r|/|f| = {rn / ref:.2e}) at load factor {rule.lam:.6g}"
            return NewtonOutcome(state, it, False, msg + note, hist)
        try:
            du = rule.correction(state, r)
        except CorrectionFailed as exc:
            return NewtonOutcome(state, it, False, str(exc), hist)
        state = problem.update(state, du)
    raise AssertionError("unreachable")


def _converged(problem, state, it: int, hist: list[float]) -> NewtonOutcome:
    measure = getattr(problem, "max_deformational_rotation", None)
    rot = 0.0 if measure is None else measure(state)
    if rot > MAX_DEFORMATIONAL_ROTATION:
        msg = (f"an element's deformational rotation reached {rot:.2f} rad (limit "
               f"{MAX_DEFORMATIONAL_ROTATION:g}): elements too large for the curvature")
        return NewtonOutcome(state, it, False, msg, hist)
    return NewtonOutcome(state, it, True, "converged", hist)


class FixedLoad:
    """The correction at a fixed load factor ``lam``: du = -K(state)^-1 r, by ``solver``
    (an object with ``solve(state, r) -> K^-1 r``; ``loadcontrol.TangentSolver``, or
    ``arcstep.Refactorising`` over an indefinite solver). The norm of each correction is
    appended to ``corrections`` when given; a correction with r . du > 0 (r . K^-1 r < 0)
    marks the tangent indefinite, which the no-convergence message then says."""

    def __init__(self, lam: float, solver, corrections: list | None = None):
        self.lam, self.solver, self.corrections = lam, solver, corrections
        self.indefinite = False

    def correction(self, state, r: np.ndarray) -> np.ndarray:
        from pdemesh.shell.native.algebra.linsolve import NotPositiveDefinite

        try:
            du = -self.solver.solve(state, r)
        except NotPositiveDefinite:
            raise CorrectionFailed("the tangent stiffness is not positive definite") from None
        except (RuntimeError, np.linalg.LinAlgError) as exc:
            raise CorrectionFailed(f"tangent solve failed ({exc})") from None
        self.indefinite |= float(r @ du) > 0
        if self.corrections is not None:
            self.corrections.append(float(np.linalg.norm(du)))
        return du

    def note(self) -> str:
        return "; the tangent is not positive definite (r . K^-1 r < 0)" if self.indefinite else ""
