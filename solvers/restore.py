"""Feasibility projection: the last step of an augmented-Lagrangian run that is stationary
but not yet feasible.

An augmented Lagrangian approaches feasibility only as fast as its multipliers converge
(linearly): its iterates can be stationary to the kit's tolerance (``kkt_tol``) long before
the violation is down to ``feas_tol``. From such a point x, with the FD Jacobian J_A of its
active constraints c_A (every equality, every inequality that is violated or carries a
positive least-squares multiplier) and the variables on a bound held fixed, the least-norm
Gauss-Newton (chord) step

    x <- x - J_A^+ c_A(x),  J_A^+ the pseudo-inverse of J_A at the start point,

is repeated with value-only evaluations (no probes) until the violation is at most
``feas_tol / 10``, at most ``MAX_STEPS`` steps (the chord method converges linearly: on the
default container study 7.6e-3, 1.6e-5, 6.6e-8). The step moves x by O(violation): the
objective and the stationarity change by that much, so the projected point is then judged
by the kit's full test (``Session.passes``, with one FD gradient there). Birgin & Martinez
(2008, "Improving ultimate convergence of an augmented Lagrangian method") accelerate
ALGENCAN's final phase with Newton steps on the KKT system for the same reason; this is its
feasibility half. See docs/theory.md, "Feasibility projection in the augmented-Lagrangian
backends".
"""

from __future__ import annotations

import numpy as np

from .evaluator import EvaluationRecord

__all__ = ["project", "feasible_start", "MAX_STEPS", "MAX_VIOLATION", "MAX_MOVE"]

MAX_STEPS = 6  # chord steps; then the point is kept if its violation is <= feas_tol
MAX_VIOLATION = 1e-2  # only from points whose violation is at most this (normalised units)
MAX_MOVE = 0.05  # |step|_inf <= MAX_MOVE * max(1, |x|_inf): a projection, not a search
BOUND_TOL = 1e-12  # relative distance at which a variable counts as on its bound
START_STEPS = 10  # Gauss-Newton steps of feasible_start, each with its FD Jacobian
START_HALVINGS = 8  # step halvings per Gauss-Newton step before feasible_start gives up


def _active(rec: EvaluationRecord, Je, Ji, mu):
    """(Jacobian rows of the active constraints, mask of the active inequalities) at rec:
    every equality, and the inequalities violated or with a positive multiplier."""
    on = (rec.ineq > 0) | (mu > 0)
    return np.vstack([Je, Ji[on]]), on


def project(session, rec: EvaluationRecord, Je, Ji, mu) -> EvaluationRecord | None:
    """The projection of ``rec`` onto its active constraints, or None when it is not within
    ``feas_tol`` after ``MAX_STEPS`` chord steps (or would leave the neighbourhood).

    ``Je``, ``Ji``: the FD Jacobians at rec.x; ``mu``: its least-squares inequality
    multipliers (``kkt_residual``). Every point tried is a logged evaluation.
    """
    pb = session.problem
    x0 = np.asarray(rec.x, dtype=float)
    J, on = _active(rec, Je, Ji, mu)
    if not J.size:
        return None
    margin = BOUND_TOL * np.maximum(1.0, np.abs(x0))
    free = (x0 - pb.lower > margin) & (pb.upper - x0 > margin)
    if not free.any():
        return None
    pinv = np.linalg.pinv(J[:, free], rcond=1e-10)
    limit = MAX_MOVE * max(1.0, float(np.max(np.abs(x0))))
    target = 0.1 * session.feas_tol
    x, cur = x0.copy(), rec
    for _ in range(MAX_STEPS):
        c = np.concatenate([cur.eq, cur.ineq[on]])  # active: driven to 0
        x = x.copy()
        x[free] -= pinv @ c
        x = session.clip(x)
        if not np.max(np.abs(x - x0)) <= limit:
            return None
        cur = session.value(x)
        if not cur.ok:
            return None
        if cur.max_violation <= target:
            return cur
    return cur if cur.max_violation <= session.feas_tol else None


def feasible_start(session, x, lo, hi):
    """A start on the equality constraints: from x, up to ``START_STEPS`` least-norm
    Gauss-Newton steps x <- x - J^+ h(x) (J the FD Jacobian of the equalities at x, one
    batch per step; inside [lo, hi] by clipping), each halved until the violation falls (at
    most ``START_HALVINGS`` times), until it is at most feas_tol / 10. Returns the last
    point reached (x itself when no step lowers the violation or a point fails). For
    equality-only problems, where NLopt's AUGLAG starts its penalty from 2|f0| / |h0|^2 and
    a start far from the constraints makes its first subproblems nearly unconstrained
    (docs/theory.md, "Safeguards of the augmented-Lagrangian backends").
    """
    from .errors import PointFailed

    x = np.clip(np.asarray(x, dtype=float), lo, hi)
    target = 0.1 * session.feas_tol
    for _ in range(START_STEPS):
        try:
            rec, _, Je, _ = session.derivatives(x)
        except PointFailed:
            return x
        if rec.max_violation <= target:
            return x
        step, t = -np.linalg.pinv(Je, rcond=1e-10) @ rec.eq, 1.0
        for _ in range(START_HALVINGS):
            trial = session.value(np.clip(x + t * step, lo, hi))
            if trial.ok and trial.max_violation < rec.max_violation:
                break
            t *= 0.5
        else:
            return x
        x = trial.x
    return x
