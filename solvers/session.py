"""What a backend sees: evaluation and FD derivatives, iteration history, best point, Result."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .errors import PointFailed, StopRequested
from .evaluator import EvaluationRecord, Evaluator, Status
from .fd import fd_derivatives
from .kkt import kkt_residual
from .problem import Problem
from .restore import MAX_VIOLATION, project
from .result import Result

__all__ = ["Session", "Outcome"]

MIDSEARCH_MARGIN = 0.3  # mid-search stops of the AL backends: stationarity <= this x kkt_tol


@dataclass
class Outcome:
    """What a backend hands back: its final x, its message and iteration count, its own flag."""

    x: np.ndarray
    message: str
    n_iterations: int
    backend_success: bool | None = None


class Session:
    """Shared machinery for one optimisation run."""

    def __init__(
        self,
        problem: Problem,
        evaluator: Evaluator,
        *,
        backend: str,
        fd: str = "forward",
        rel_step: float | None = None,
        tol: float = 1e-6,
        feas_tol: float | None = None,
        kkt_tol: float | None = None,
        callback=None,
    ):
        self.problem, self.evaluator, self.backend = problem, evaluator, backend
        self.fd, self.rel_step = fd, rel_step
        # exact derivatives when the problem has them (FD probes for the rows it has not)
        self.exact = problem.gradient is not None
        self.tol = float(tol)
        self.feas_tol = self.tol if feas_tol is None else float(feas_tol)
        # first-order residual ~ sqrt(objective error): sqrt(tol) by default
        self.kkt_tol = float(np.sqrt(self.tol)) if kkt_tol is None else float(kkt_tol)
        self.callback = callback
        self.rows: list[dict] = []
        self.best: EvaluationRecord | None = None  # best feasible base point
        self.least_violating: EvaluationRecord | None = None
        self.last_good: EvaluationRecord | None = None  # last ok iterate
        self.last_iterate: EvaluationRecord | None = None  # last iterate logged
        self.best_iterate_f = np.inf
        self.t0 = time.perf_counter()
        self.n_projections = 0  # feasibility projections tried (stop_point)
        self._projected_at = np.inf  # violation of the last projection that did not pass
        evaluator.add_listener(self._track)

    # ---- evaluation ----------------------------------------------------------------------
    def _track(self, rec: EvaluationRecord):
        if not rec.ok or rec.is_probe:
            return
        v = rec.max_violation
        if v <= self.feas_tol and (self.best is None or rec.f < self.best.f):
            self.best = rec
        if self.least_violating is None or v < self.least_violating.max_violation:
            self.least_violating = rec

    def clip(self, x) -> np.ndarray:
        return np.clip(np.asarray(x, dtype=float), self.problem.lower, self.problem.upper)

    def value(self, x) -> EvaluationRecord:
        """Record at x (clipped into the bounds); may be a failed record."""
        return self.evaluator.evaluate(self.clip(x))

    def value_ok(self, x) -> EvaluationRecord:
        rec = self.value(x)
        if not rec.ok:
            raise PointFailed(rec.x, rec.reason or "failed")
        return rec

    def derivatives(self, x):
        """(record, grad f, J_eq, J_ineq) at clip(x): exact where the problem gives them
        (``Problem.with_gradient``), finite differences for the rest (all of them for a
        problem without); raises PointFailed."""
        x = self.clip(x)
        if not self.exact:
            return fd_derivatives(self.evaluator, x, scheme=self.fd, rel_step=self.rel_step)
        rec, g, Je, Ji = self.evaluator.gradient(x)
        if g is None:
            raise PointFailed(rec.x, f"base point failed: {rec.reason}")
        D = np.vstack((g[None, :], Je, Ji))
        missing = ~np.isfinite(D).all(axis=1)
        if missing.any():  # FD probes for the outputs without an exact gradient
            _, *fd = fd_derivatives(self.evaluator, x, scheme=self.fd, rel_step=self.rel_step)
            D = np.where(missing[:, None], np.vstack((fd[0][None, :], fd[1], fd[2])), D)
        ne = self.problem.n_eq
        return rec, D[0], D[1:1 + ne], D[1 + ne:]

    # ---- iterations ----------------------------------------------------------------------
    def iterate(self, x, **extra) -> None:
        """Log one iteration at x (its record: ``last_iterate``); call the user callback
        (True return -> stop)."""
        rec = self.value(x)
        self.last_iterate = rec
        if rec.ok:
            self.last_good = rec
            if rec.max_violation <= self.feas_tol:
                self.best_iterate_f = min(self.best_iterate_f, rec.f)
        row = {
            "iteration": len(self.rows) + 1,
            "n_evaluations": self.evaluator.n_distinct,
            "f": rec.f,
            "max_violation": rec.max_violation,
            "best_feasible_f": self.best_iterate_f,
        }
        row.update(extra)
        row.update({name: float(v) for name, v in zip(self.problem.names, rec.x, strict=True)})
        self.rows.append(row)
        if self.callback is not None and self.callback(dict(row)):
            raise StopRequested("stopped by callback")

    @property
    def n_iterations(self) -> int:
        return len(self.rows)

    def restart_point(self) -> EvaluationRecord | None:
        """Where to step back to after a failure: last good iterate, else best base point."""
        if self.last_good is not None:
            return self.last_good
        return self.best or self.least_violating

    # ---- the kit's convergence test -------------------------------------------------------
    def kkt(self, rec: EvaluationRecord, g, Je, Ji):
        """First-order measures at a record with its derivatives (``kkt.kkt_residual``)."""
        pb = self.problem
        return kkt_residual(rec.x, rec.f, g, Je, Ji, rec.ineq, pb.lower, pb.upper,
                            act_tol=max(self.kkt_tol, self.feas_tol))

    def passes(self, rec: EvaluationRecord, kkt) -> bool:
        """The kit's test: violation <= feas_tol, stationarity <= kkt_tol, complementarity
        <= tol; the same test for every backend (``finish`` reports it)."""
        return bool(rec.ok and rec.max_violation <= self.feas_tol and kkt is not None
                    and kkt.stationarity <= self.kkt_tol and kkt.complementarity <= self.tol)

    def stop_point(self, rec: EvaluationRecord, g, Je, Ji, *, projection: bool = False,
                   margin: float = 1.0) -> EvaluationRecord | None:
        """The point a backend may stop at, or None: ``rec`` when it passes the kit's test
        with its stationarity at most ``margin`` kkt_tol (the AL backends, which check points
        in mid-search, pass ``MIDSEARCH_MARGIN``: HS071 from the study runner's start stopped
        at 5e-6 relative above the optimum without it, outside the suite's 1e-6).

        With ``projection=True`` (the augmented-Lagrangian backends), a ``rec`` that is
        stationary but infeasible is projected onto its active constraints
        (``restore.project``), and the projected point is returned if it passes the test (one
        FD gradient there). Stationary here means stationarity <= ``margin`` kkt_tol: the
        objective error grows like its square, and a point in mid-search is less settled than
        one that ends a subproblem. Infeasible means a violation in (feas_tol,
        ``restore.MAX_VIOLATION``]; the complementarity of a violated inequality is its
        violation times its multiplier, so it is judged after the step. A projection that
        does not pass is retried only from a point at least three times less infeasible. The
        check costs no evaluation when rec has its derivatives.
        """
        kkt = self.kkt(rec, g, Je, Ji)
        settled = kkt.stationarity <= margin * self.kkt_tol
        if settled and self.passes(rec, kkt):
            return rec
        v = rec.max_violation
        if not (projection and settled and rec.ok and self.feas_tol < v <= MAX_VIOLATION
                and v <= self._projected_at / 3):
            return None
        self.n_projections += 1
        self._projected_at = v
        new = project(self, rec, Je, Ji, kkt.mu_ineq)
        if new is None:
            return None
        try:
            new, g2, Je2, Ji2 = self.derivatives(new.x)
        except PointFailed:
            return None
        k2 = self.kkt(new, g2, Je2, Ji2)
        return new if self.passes(new, k2) and k2.stationarity <= margin * self.kkt_tol \
            else None

    # ---- result --------------------------------------------------------------------------
    def finish(self, outcome: Outcome) -> Result:
        ev, pb = self.evaluator, self.problem
        msgs = [outcome.message]
        rec = None
        try:
            rec = self.value(outcome.x)
        except Exception as exc:  # budget exhausted at the very end
            msgs.append(f"final point not evaluated ({exc})")
        if rec is None or not rec.ok or rec.max_violation > self.feas_tol:
            alt = self.best
            if alt is None and (rec is None or not rec.ok):
                alt = self.least_violating
            if alt is not None and alt is not rec:
                msgs.append("returning the best feasible point evaluated" if alt is self.best
                            else "returning the least infeasible point evaluated")
                rec = alt
        if rec is None:
            rec = EvaluationRecord(pb.x0.copy(), np.nan, np.full(pb.n_eq, np.nan),
                                   np.full(pb.n_ineq, np.nan), status=Status.FAILED,
                                   reason="no point could be evaluated")
        kkt = None
        if rec.ok:
            try:
                _, g, Je, Ji = self.derivatives(rec.x)
                kkt = self.kkt(rec, g, Je, Ji)
            except Exception as exc:
                msgs.append(f"KKT check failed ({exc})")
        viol = rec.max_violation
        stat = kkt.stationarity if kkt else np.nan
        comp = kkt.complementarity if kkt else np.nan
        success = self.passes(rec, kkt)
        verdict = "converged" if success else "not converged"
        verdict += (f": violation {viol:.2g} (tol {self.feas_tol:.2g}), stationarity {stat:.2g} "
                    f"(tol {self.kkt_tol:.2g}), complementarity {comp:.2g} (tol {self.tol:.2g})")
        hist = pd.DataFrame(self.rows)
        if hist.empty:
            hist = pd.DataFrame(columns=["iteration", "n_evaluations", "f", "max_violation",
                                         "best_feasible_f", *pb.names])
        return Result(
            x=rec.x.copy(),
            fun=float(rec.f),
            eq=np.array(rec.eq, dtype=float),
            ineq=np.array(rec.ineq, dtype=float),
            max_violation=float(viol),
            success=success,
            message="; ".join([verdict] + [m for m in msgs if m]),
            n_evaluations=ev.n_evaluations,
            n_iterations=self.n_iterations,
            history=hist,
            seconds=time.perf_counter() - self.t0,
            backend=self.backend,
            stationarity=float(stat),
            complementarity=float(comp),
            multipliers={} if kkt is None else {"eq": kkt.lam_eq, "ineq": kkt.mu_ineq},
            backend_success=outcome.backend_success,
            backend_message=outcome.message,
            n_cache_hits=ev.n_cache_hits,
            n_failed=ev.n_failed,
            n_replayed=ev.n_replayed,
            info={"tol": self.tol, "feas_tol": self.feas_tol, "kkt_tol": self.kkt_tol,
                  "n_projections": self.n_projections},
        )
