"""``nlopt-auglag``: NLopt AUGLAG / AUGLAG_EQ with a local optimiser fed by the kit's gradients.

Options: ``local`` = 'LD_LBFGS', 'LD_SLSQP' or 'LN_BOBYQA' (derivative-free); ``variant`` =
'AUGLAG' (all constraints penalised) or 'AUGLAG_EQ' (only equalities penalised, inequalities
passed to the local optimiser: needs LD_SLSQP; the variant follows from ``local``).

Defaults, by the problem's constraints (measured on the 70-problem HS set at tol 1e-6,
kkt_tol 1e-4, and on the container test model ``tests/data/cup.toml``; benchmarks/README.md):

- only inequalities: AUGLAG_EQ with LD_SLSQP, which keeps them itself (the 30 such problems
  of the set: 1,490 evaluations, all solved, against 16,874 and four failures with
  AUGLAG/L-BFGS);
- only equalities (or none): AUGLAG with LD_LBFGS at local_xtol_rel 1e-8, local_ftol_rel
  1e-10 (the 37 such problems: 13,970 against 20,152 at 1e-5 / 1e-6, and HS047, HS081
  solved; at 1e-5 / 1e-6 a subproblem ends at a stationarity of about 1e-3, and AUGLAG then
  ends by its own xtol short of kkt_tol 1e-4 and is restarted). With equalities, the first
  start is moved onto them (``restore.feasible_start``: least-norm Gauss-Newton steps with
  the FD Jacobian) and NLopt sees f / s, s = ``OBJECTIVE_SCALE`` (10) max(1, |grad f|_inf)
  there. AUGLAG starts its penalty at 2|f0| / |h0|^2, capped at 10: from a start far from
  the constraints it is tiny (HS079: 0.03) and its first subproblems nearly ignore them;
  from a start on them it is the cap, and the scale makes the cap large against f's
  curvature. The 37 problems: 8,647 evaluations (s = max(1, |grad f|): 10,348; 5 max(..):
  8,284 and HS052 lost; 20 max(..): 8,355; 30 max(..): 9,141; 100 max(..): 10,069; the start
  alone, unscaled: 11,588; the factor is a round value in the flat part of that range, not
  the best of it);
- both: AUGLAG with LD_LBFGS at 1e-5 / 1e-6, as before. On the container test model (one
  equality, inequalities) that takes 192 evaluations; AUGLAG_EQ/SLSQP took 264 and L-BFGS
  at 1e-8 / 1e-10 312, to the same mass. With the earlier 1e-8 / 1e-10, LD_LBFGS spent up to
  28 calls (196 evaluations) creeping along one subproblem of the default container study at
  a constant violation.

LN_BOBYQA, which has no gradient to stop it otherwise, gets 1e-8 / 1e-10; local_maxeval 200.
Each subproblem is solved only as far as the next multiplier update needs, because the kit's
test, not the subproblem, decides convergence. The outer AUGLAG stops on xtol_rel 1e-7 /
ftol_rel 1e-10 between feasible iterates; constraint tolerances are feas_tol / 10.
With ``stop_at_test=True`` (the default) it also stops at the first objective call with gradient
whose point passes the kit's convergence test (violation, stationarity, complementarity: the
test every backend is judged by, ``Session.passes``), instead of polishing on to its own xtol:
in a logged run of the default container study without it, the first point that passed was
evaluation 637 of 805. With ``projection=True`` (the default for ``variant="AUGLAG"``) a
call whose point is stationary but not yet feasible is projected onto its active constraints
and stops there if the projected point passes (``Session.stop_point``,
``solvers/restore.py``). AUGLAG_EQ leaves the inequalities to SLSQP, which keeps them
feasible itself; there the projection is off by default (on HS071 it stopped SLSQP at an
objective 2e-6 relative above the optimum, outside the suite's 1e-6).

The first start is moved inside its finite bounds by IPOPT's rule (``stepback.pushed_inside``,
``BOUND_PUSH`` 0.01; HS033 had stayed on x2 = 0, where no gradient moves x2).

Constraint scaling (``scaling="gradient"``, the default; ``"none"`` switches it off): NLopt
sees w_j c_j with w_j = min(1, |grad f|_inf / |grad c_j|_inf) at the start point, the rule of
``scipy-bfgs-al`` (docs/theory.md, "Constraint scaling in the augmented-Lagrangian
backends"), with tolerances w_j feas_tol / 10, so that the unscaled violation is what is
controlled.

Safeguards (``safeguard=True``, ``solvers/safeguard.py``; docs/theory.md, "Safeguards of
the augmented-Lagrangian backends"): ``PERSIST`` (3) successive objective calls 100 times
more infeasible than the best point so far, with f lower and either f 100 times its size
below or x 100 times its size away, trip it (one such call is a line-search overshoot).
AUGLAG is then restarted from the best point, inside a box around it, with the backend's
own quadratic penalty pen/2 |w c+|^2 added to the objective NLopt sees (AUGLAG ignores a
``rho`` parameter), 100 times larger at each trip; it vanishes with its gradient at feasible
points, so the KKT points are unchanged. After six trips the best feasible point is kept.

When AUGLAG ends by its own xtol/ftol at a point that does not pass the kit's test, it is
restarted once from there (``RESTART_UNCONVERGED``): on the HS set this solves HS056 and
HS113 (stationarity 3.3e-3 and 0.039 at the first end) for 2,700 more evaluations; more
restarts cost far more (HS053 990 -> 8,346 with up to ten) and solved nothing more.

Python exceptions raised inside NLopt callbacks come back mangled, so each callback catches
everything, stashes it and raises nlopt.ForcedStop; the stashed exception is re-raised after
``optimize`` (a failed point then goes to the step-back driver). NLopt may return the start
point after a forced stop or a failure, so the kit keeps its own best feasible point; after a
generic NLopt failure (LD_LBFGS stuck on an active bound, roundoff) AUGLAG is restarted from the
last good iterate (up to ``max_restarts`` times), with ``local_fallback`` (LD_SLSQP) as the
local optimiser after a generic failure of LD_LBFGS (reported in the message). One history row
per objective call (with gradient for LD_ local optimisers). After a failed point the attempt
runs inside a step-back box; when ``box_side_calls`` successive objective calls lie on a side of
that box, AUGLAG is stopped and the point handed back so the driver enlarges the box (otherwise
AUGLAG sits on the artificial side raising its penalty until the budget is gone).
"""

from __future__ import annotations

from dataclasses import dataclass

import nlopt
import numpy as np

from ..errors import PassedTest
from ..restore import feasible_start
from ..safeguard import PENALTY_BOOST, Diverged, Guard
from ..scaling import check_scaling, gradient_weights
from ..session import MIDSEARCH_MARGIN, Outcome, Session
from ..stepback import BOUND_PUSH, pushed_inside, run_guarded

NAME = "nlopt-auglag"
RESTART_UNCONVERGED = 1  # AUGLAG runs restarted after ending short of the kit's test
PERSIST = 3  # successive diverging objective calls that trip the safeguard (see objective)
# without inequalities NLopt sees f / (OBJECTIVE_SCALE max(1, |grad f|_inf)) from a start on
# the equalities (module docstring; 0 switches both off)
OBJECTIVE_SCALE = 10.0


class _OnBoxSide(Exception):
    def __init__(self, x):
        super().__init__("on a step-back box side")
        self.x = x


_LOCALS = {"LD_LBFGS": nlopt.LD_LBFGS, "LD_SLSQP": nlopt.LD_SLSQP, "LN_BOBYQA": nlopt.LN_BOBYQA}
# the subsidiary optimiser's (xtol_rel, ftol_rel) by default; ("LD_LBFGS", "eq"): on
# problems without inequalities (module docstring)
LOCAL_TOLS = {"LD_LBFGS": (1e-5, 1e-6), ("LD_LBFGS", "eq"): (1e-8, 1e-10),
              "LD_SLSQP": (1e-5, 1e-6), "LN_BOBYQA": (1e-8, 1e-10)}



RESULTS = ("SUCCESS", "STOPVAL_REACHED", "FTOL_REACHED", "XTOL_REACHED", "MAXEVAL_REACHED",
           "MAXTIME_REACHED", "FAILURE", "INVALID_ARGS", "OUT_OF_MEMORY", "ROUNDOFF_LIMITED",
           "FORCED_STOP")


def result_name(code: int) -> str:
    """NLopt's result code by name (``XTOL_REACHED``, ...), as NLopt's documentation calls it."""
    import nlopt

    names = {getattr(nlopt, n): n for n in RESULTS if hasattr(nlopt, n)}
    return f"{names.get(code, 'code')} ({code})"

@dataclass
class Options:
    """The backend's keyword options, resolved (see the module docstring)."""

    local: str
    variant: str
    xtol_rel: float
    ftol_rel: float
    local_xtol_rel: float
    local_ftol_rel: float
    local_maxeval: int
    local_fallback: str | None
    max_restarts: int
    box_side_calls: int
    scaling: str
    stop_at_test: bool
    projection: bool
    safeguard: bool


def solve(session: Session, *, local: str | None = None, variant: str | None = None,
          xtol_rel: float = 1e-7, ftol_rel: float = 1e-10, local_xtol_rel: float | None = None,
          local_ftol_rel: float | None = None, local_maxeval: int = 200,
          local_fallback: str | None = "LD_SLSQP", max_restarts: int = 10,
          box_side_calls: int = 3, scaling: str = "gradient",
          stop_at_test: bool = True, projection: bool | None = None,
          safeguard: bool = True, max_failures: int = 20) -> Outcome:
    pb = session.problem
    if local is None:  # only inequalities: to SLSQP (AUGLAG_EQ); else L-BFGS (docstring)
        local = "LD_SLSQP" if pb.n_ineq and not pb.n_eq else "LD_LBFGS"
    if local not in _LOCALS:
        raise ValueError(f"local must be one of {', '.join(_LOCALS)}, got {local!r}")
    if variant is None:
        variant = "AUGLAG_EQ" if local == "LD_SLSQP" else "AUGLAG"
    tols = LOCAL_TOLS["LD_LBFGS", "eq"] if local == "LD_LBFGS" and not pb.n_ineq \
        else LOCAL_TOLS[local]
    if local_xtol_rel is None:
        local_xtol_rel = tols[0]
    if local_ftol_rel is None:
        local_ftol_rel = tols[1]
    if projection is None:
        projection = variant == "AUGLAG"
    if variant not in ("AUGLAG", "AUGLAG_EQ"):
        raise ValueError(f"variant must be 'AUGLAG' or 'AUGLAG_EQ', got {variant!r}")
    if variant == "AUGLAG_EQ" and local != "LD_SLSQP" and pb.n_ineq:
        raise ValueError("AUGLAG_EQ with inequalities needs local='LD_SLSQP'")
    check_scaling(scaling)
    opts = Options(local, variant, xtol_rel, ftol_rel, local_xtol_rel, local_ftol_rel,
                   local_maxeval, local_fallback, max_restarts, box_side_calls, scaling,
                   stop_at_test, projection, safeguard)
    run = _Run(session, opts)
    return run_guarded(session, lambda x, lo, hi: _Attempt(run, x, lo, hi).solve(),
                       max_failures=max_failures)


class _Run:
    """What the step-back driver's attempts share: weights, safeguard, its penalty."""

    def __init__(self, session: Session, opts: Options):
        pb = session.problem
        self.session, self.o = session, opts
        self.ctol = 0.1 * session.feas_tol
        self.weights: dict = {}  # "eq", "ineq": set once, from the first start point
        self.guard = Guard(session.feas_tol) if (opts.safeguard and pb.n_eq + pb.n_ineq) \
            else None
        self.pen = 0.0  # the safeguard's own quadratic penalty on the scaled constraints
        self.fscale = 1.0  # NLopt sees (f + the safeguard's penalty) / fscale

    def start(self, x, lo, hi):
        """The first start: on the equalities, with NLopt's objective scale set there, for
        problems with equalities and no inequalities (module docstring); else x."""
        pb = self.session.problem
        if not OBJECTIVE_SCALE or pb.n_ineq or not pb.n_eq:
            return x
        x = feasible_start(self.session, x, lo, hi)
        _, g, _, _ = self.session.derivatives(x)
        self.fscale = OBJECTIVE_SCALE * max(1.0, float(np.max(np.abs(g))))
        return x

    def set_weights(self, x):
        if not self.weights:
            _, g, Je, Ji = self.session.derivatives(x)
            self.weights["eq"], self.weights["ineq"] = gradient_weights(g, Je, Ji,
                                                                        self.o.scaling)

    def note(self):
        return "" if self.guard is None else self.guard.summary()

    def passes(self, z):
        """The kit's test at NLopt's returned point (its derivatives are cached)."""
        rec, g, Je, Ji = self.session.derivatives(z)
        return self.session.passes(rec, self.session.kkt(rec, g, Je, Ji))


class _Attempt:
    """One attempt inside [lo, hi]: AUGLAG with its restarts (see the module docstring)."""

    def __init__(self, run: _Run, x, lo, hi):
        self.run, self.session, self.o = run, run.session, run.o
        pb = self.session.problem
        self.lo, self.hi = lo, hi
        self.stash: list[BaseException] = []
        self.box_lo, self.box_hi = lo > pb.lower, hi < pb.upper  # sides of a step-back box
        self.on_side = 0
        self.diverging = 0  # successive objective calls the safeguard found diverging
        first = not run.weights
        if first:  # the run's first start: inside its bounds (stepback.BOUND_PUSH)
            x = pushed_inside(np.clip(np.asarray(x, dtype=float), lo, hi), lo, hi, BOUND_PUSH)
        self.callbacks = (self.guarded(self.objective), self.guarded(self.eq_con),
                          self.guarded(self.ineq_con))
        run.set_weights(np.clip(np.asarray(x, dtype=float), lo, hi))
        self.x = run.start(x, lo, hi) if first else x
        self.opt = nlopt.opt(getattr(nlopt, self.o.variant), pb.n)
        self.used = self.o.local
        self.set_local(self.used)
        self.opt.set_min_objective(self.callbacks[0])
        w, ctol = run.weights, run.ctol
        if pb.n_eq:
            self.opt.add_equality_mconstraint(self.callbacks[1], list(ctol * w["eq"]))
        if pb.n_ineq:
            self.opt.add_inequality_mconstraint(self.callbacks[2], list(ctol * w["ineq"]))
        self.opt.set_xtol_rel(self.o.xtol_rel)
        self.opt.set_ftol_rel(self.o.ftol_rel)

    def set_local(self, name):
        loc = nlopt.opt(_LOCALS[name], self.session.problem.n)
        loc.set_xtol_rel(self.o.local_xtol_rel)
        loc.set_ftol_rel(self.o.local_ftol_rel)
        loc.set_maxeval(self.o.local_maxeval)
        self.opt.set_local_optimizer(loc)

    def guarded(self, fn):
        """fn for NLopt: any exception is stashed, NLopt gets ForcedStop."""
        stash = self.stash

        def wrapper(*args):
            if stash:
                raise nlopt.ForcedStop("stop")
            try:
                return fn(*args)
            except BaseException as exc:  # noqa: BLE001 - re-raised after optimize
                stash.append(exc)
                raise nlopt.ForcedStop("stop") from None
        return wrapper

    def data(self, z, need_grad):
        if need_grad:
            return self.session.derivatives(z)
        return self.session.value_ok(z), None, None, None

    def objective(self, z, grad):
        run, session = self.run, self.session
        rec, g, Je, Ji = self.data(z, grad.size > 0)
        value = float(rec.f)
        if grad.size > 0:
            grad[:] = g
        if run.pen:  # f + pen/2 |w c|^2: zero, with zero gradient, at feasible points
            we, wi = run.weights["eq"], run.weights["ineq"]
            he, ci = we * rec.eq, np.maximum(wi * rec.ineq, 0.0)
            value += 0.5 * run.pen * float(he @ he + ci @ ci)
            if grad.size > 0:
                grad[:] += run.pen * ((we[:, None] * Je).T @ he + (wi[:, None] * Ji).T @ ci)
        session.iterate(z)
        if run.guard is not None:
            it = session.last_iterate
            why = run.guard.check(it)
            # NLopt calls the objective at line-search trials too: only PERSIST calls in a
            # row that diverge are a subproblem running away, not an overshoot
            self.diverging = self.diverging + 1 if why is not None else 0
            if self.diverging >= PERSIST:
                raise Diverged(why)
            if why is None:
                run.guard.offer(it)
        if self.o.stop_at_test and g is not None:
            hit = session.stop_point(rec, g, Je, Ji, projection=self.o.projection,
                                      margin=MIDSEARCH_MARGIN)
            if hit is not None:
                raise PassedTest(np.array(hit.x, dtype=float), hit is not rec)
        lo, hi = self.lo, self.hi
        slack = 1e-8 * (1.0 + np.abs(z))
        if (self.box_lo & (z - lo <= slack)).any() or (self.box_hi & (hi - z <= slack)).any():
            self.on_side += 1
            if self.on_side >= self.o.box_side_calls:
                # settled on a side of a step-back box: let the driver enlarge the box
                # instead of letting AUGLAG raise its penalty there
                raise _OnBoxSide(np.array(z, dtype=float))
        else:
            self.on_side = 0
        if grad.size > 0:
            grad[:] /= run.fscale
        return value / run.fscale

    def _constraints(self, kind: str, result, z, grad):
        """NLopt's vector constraint callback for ``kind`` ("eq" or "ineq"): the scaled
        values, and their Jacobian when NLopt asks for it."""
        rec, _, Je, Ji = self.data(z, grad.size > 0)
        w = self.run.weights[kind]
        result[:] = w * (rec.eq if kind == "eq" else rec.ineq)
        if grad.size > 0:
            grad[:, :] = w[:, None] * (Je if kind == "eq" else Ji)

    def eq_con(self, result, z, grad):
        self._constraints("eq", result, z, grad)

    def ineq_con(self, result, z, grad):
        self._constraints("ineq", result, z, grad)

    def solve(self) -> Outcome:
        """AUGLAG from x, restarted as the module docstring says."""
        o, guard, lo, hi = self.o, self.run.guard, self.lo, self.hi
        x0 = np.clip(np.asarray(self.x, dtype=float), lo, hi)
        restart, self.unconverged, why = 0, 0, "no run"
        while restart <= o.max_restarts:
            blo, bhi = (lo, hi) if guard is None else guard.box(x0, lo, hi)
            self.opt.set_lower_bounds(np.asarray(blo, dtype=float))
            self.opt.set_upper_bounds(np.asarray(bhi, dtype=float))
            self.stash.clear()
            self.diverging = 0
            try:
                xopt = np.asarray(self.opt.optimize(x0), dtype=float)
                step = self.ended(xopt, x0, blo, bhi, restart)
            except Exception as exc:  # ForcedStop, RoundoffLimited, generic NLopt failure
                step = self.stopped(exc)
            if isinstance(step, Outcome):
                return step
            if isinstance(step, np.ndarray):
                x0 = step
                restart += 1
                continue
            why = step
            # NLopt failed (e.g. LD_LBFGS stuck on an active bound) and may hand back the start
            # point: restart from the last good iterate the kit kept, if it moved.
            rec = self.session.last_good
            if rec is None or np.array_equal(rec.x, x0):
                break
            x0 = np.clip(rec.x, lo, hi)
            restart += 1
            if o.local_fallback and self.used != o.local_fallback and why == "runtime_error":
                self.used = o.local_fallback
                self.set_local(self.used)
        rec = self.session.best or self.session.restart_point()
        return Outcome(x0 if rec is None else rec.x,
                       f"NLopt {o.variant}/{self.used} stopped ({why}); best point kept"
                       f"{self.run.note()}", 0, False)

    def ended(self, xopt, x0, blo, bhi, restart):
        """AUGLAG returned xopt: the outcome, or the point to restart from."""
        guard, code = self.run.guard, self.opt.last_optimize_result()
        if guard is not None and blo is not self.lo and guard.on_side(xopt, self.lo, self.hi,
                                                                      blo, bhi):
            # ended on a side of the safeguard's box: recentre it there, wider
            guard.widen()
            return xopt
        if self.unconverged < RESTART_UNCONVERGED and not np.array_equal(xopt, x0) \
                and not self.run.passes(xopt):
            self.unconverged += 1
            return xopt
        return Outcome(xopt, f"NLopt {self.o.variant}/{self.used}: {result_name(code)}"
                       + (f" after {restart} restarts" if restart else "") + self.run.note(),
                       0, code > 0)

    def stopped(self, exc):
        """AUGLAG raised: the outcome, the point to restart from, or why NLopt failed."""
        stash, run, label = self.stash, self.run, f"NLopt {self.o.variant}/{self.used}"
        if stash and isinstance(stash[0], PassedTest):
            how = " after a feasibility projection" if stash[0].projected else ""
            return Outcome(stash[0].x, f"{label} stopped at the kit's convergence test{how}"
                           f"{run.note()}", 0, True)
        if stash and isinstance(stash[0], _OnBoxSide):
            return Outcome(stash[0].x, f"{label} stopped on a step-back box side", 0, False)
        if stash and isinstance(stash[0], Diverged):
            guard = run.guard
            if not guard.recover(stash[0].reason):
                best = self.session.best or guard.anchor
                return Outcome(best.x, guard.failure(self.session.best is not None), 0, False)
            # back to the best point, with the penalty raised (see safeguard.py)
            a = guard.anchor
            he, ci = run.weights["eq"] * a.eq, np.maximum(run.weights["ineq"] * a.ineq, 0.0)
            rho0 = 10 / max(1.0, 0.5 * float(he @ he + ci @ ci))
            run.pen = max(PENALTY_BOOST * run.pen, PENALTY_BOOST * rho0)
            return np.clip(a.x, self.lo, self.hi)
        if stash:
            raise stash[0] from None
        return type(exc).__name__
