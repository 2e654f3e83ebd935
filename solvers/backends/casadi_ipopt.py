"""``casadi-ipopt``: a casadi.Callback around the black box, IPOPT with a limited-memory Hessian.

The callback maps x to y = [f; eq; ineq]; its Jacobian is another Callback returning the kit's
FD Jacobian [grad f; J_eq; J_ineq] (one batch). IPOPT runs with
``hessian_approximation=limited-memory`` and ``bound_relax_factor=0`` (with
``honor_original_bounds``), so no point outside the bounds is evaluated. A failed point returns
NaN: IPOPT cuts the step back itself (up to ``max_cutbacks`` failed points per solve); a failed
Jacobian, or more failures, end the solve and the kit's step-back driver restarts from the last
good iterate in a smaller box. Python exceptions in callbacks are
stashed and re-raised after the solve. History rows come from the iteration callback. Python
references to all callbacks are kept on the solver object while it runs.

With ``stop_at_test=True`` (the default) the iteration callback also applies the kit's
convergence test (``Session.passes``, the test every backend is judged by) at each iterate
whose Jacobian IPOPT has just had (IPOPT checks its own convergence, and then calls the
callback, after evaluating the derivatives at the new iterate, so the test costs no
evaluation) and stops IPOPT there (``User_Requested_Stop``). Without it IPOPT goes on to its
own ``tol`` (0.01 tol): on the default container study it polished on to 336 evaluations;
stopping at the test took 185 (153 in a run with a slightly different buckling shift), with
masses 1e-6 (4.6e-5) relative above the polished one.
Options: ``max_iter`` (3000), ``ipopt`` (dict of extra IPOPT options), ``stop_at_test``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..errors import PointFailed
from ..session import Outcome, Session
from ..stepback import run_guarded

NAME = "casadi-ipopt"


class _Jac(ca.Callback):
    def __init__(self, owner, name):
        ca.Callback.__init__(self)
        self.owner = owner
        self.construct(name, {})

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        o = self.owner
        return ca.Sparsity.dense(o.n, 1) if i == 0 else ca.Sparsity(o.m, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self.owner.m, self.owner.n)

    def eval(self, arg):
        return [self.owner.jacobian(np.asarray(arg[0]).ravel())]


class _BlackBox(ca.Callback):
    def __init__(self, session: Session, stash: list, max_cutbacks: int):
        ca.Callback.__init__(self)
        pb = session.problem
        self.session, self.stash = session, stash
        self.failures, self.max_cutbacks = 0, max_cutbacks
        self.n, self.m = pb.n, 1 + pb.n_eq + pb.n_ineq
        self.jac_cb = None
        self.last_jacobian = None  # (x, g, J_eq, J_ineq) of the latest Jacobian call
        self.construct("blackbox", {})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.n, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self.m, 1)

    def eval(self, arg):
        x = np.asarray(arg[0]).ravel()
        nan = np.full(self.m, np.nan)
        if self.stash:
            return [nan]
        try:
            rec = self.session.value(x)
        except BaseException as exc:  # noqa: BLE001 - re-raised after the solve
            self.stash.append(exc)
            return [nan]
        if not rec.ok:
            self.failures += 1
            if self.failures > self.max_cutbacks:  # IPOPT keeps cutting back: step back instead
                self.stash.append(PointFailed(rec.x, rec.reason or "failed"))
            return [nan]
        return [np.concatenate(([rec.f], rec.eq, rec.ineq))]

    def jacobian(self, x):
        nan = np.full((self.m, self.n), np.nan)
        if self.stash:
            return nan
        try:
            _, g, Je, Ji = self.session.derivatives(x)
        except BaseException as exc:  # noqa: BLE001 - re-raised after the solve
            self.stash.append(exc)
            return nan
        self.last_jacobian = (x.copy(), g, Je, Ji)
        return np.vstack((g[None, :], Je, Ji))

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self.jac_cb = _Jac(self, name)  # keep a Python reference alive
        return self.jac_cb


class _Iter(ca.Callback):
    def __init__(self, session: Session, stash: list, nx: int, ng: int,
                 blackbox: _BlackBox | None = None):
        """``blackbox``: test the kit's convergence at iterates with a fresh Jacobian there."""
        ca.Callback.__init__(self)
        self.session, self.stash, self.nx, self.ng = session, stash, nx, ng
        self.blackbox = blackbox
        self.passed: np.ndarray | None = None  # the iterate that passed the kit's test
        self.construct("iterations", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name in ("f",):
            return ca.Sparsity.dense(1, 1)
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx, 1)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng, 1)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        if self.stash:
            return [1]
        x = np.asarray(arg[0]).ravel()
        try:
            self.session.iterate(x)
            if self._passes(x):
                self.passed = x.copy()
                return [1]
        except BaseException as exc:  # noqa: BLE001 - re-raised after the solve
            self.stash.append(exc)
            return [1]
        return [0]

    def _passes(self, x: np.ndarray) -> bool:
        """The kit's test at x, when the latest Jacobian was taken at exactly x (cached record,
        no new evaluation)."""
        last = self.blackbox.last_jacobian if self.blackbox is not None else None
        if last is None or not np.array_equal(last[0], x):
            return False
        rec = self.session.value(x)
        return self.session.passes(rec, self.session.kkt(rec, *last[1:]))


def solve(session: Session, *, max_iter: int = 3000, ipopt: dict | None = None,
          max_cutbacks: int = 5, max_failures: int = 20, stop_at_test: bool = True) -> Outcome:
    pb = session.problem
    ng = pb.n_eq + pb.n_ineq

    def attempt(x0, lo, hi):
        stash: list = []
        bb = _BlackBox(session, stash, max_cutbacks)
        it = _Iter(session, stash, pb.n, ng, bb if stop_at_test else None)
        xs = ca.MX.sym("x", pb.n)
        y = bb(xs)
        nlp = {"x": xs, "f": y[0]}
        if ng:
            nlp["g"] = y[1:]
        opts = {
            "ipopt.hessian_approximation": "limited-memory",
            "ipopt.bound_relax_factor": 0.0,
            "ipopt.honor_original_bounds": "yes",
            "ipopt.tol": 0.01 * session.tol,
            "ipopt.constr_viol_tol": 0.1 * session.feas_tol,
            "ipopt.max_iter": int(max_iter),
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "show_eval_warnings": False,
            "iteration_callback": it,
            "iteration_callback_ignore_errors": False,
        }
        opts.update({f"ipopt.{k}": v for k, v in (ipopt or {}).items()})
        solver = ca.nlpsol("ipopt_blackbox", "ipopt", nlp, opts)
        solver._keep = (bb, it, bb.jac_cb)
        args = {"x0": np.asarray(x0, dtype=float), "lbx": lo, "ubx": hi}
        if ng:
            args["lbg"] = np.concatenate((np.zeros(pb.n_eq), np.full(pb.n_ineq, -np.inf)))
            args["ubg"] = np.zeros(ng)
        try:
            sol = solver(**args)
        except RuntimeError:
            sol = None
        if stash:
            raise stash[0]
        stats = solver.stats()
        status = stats.get("return_status", "unknown")
        if it.passed is not None:
            return Outcome(it.passed, "IPOPT stopped at the kit's convergence test", 0, True)
        if sol is None or status in ("Invalid_Number_Detected", "Error_In_Step_Computation"):
            rec = session.last_good
            bad = np.asarray(sol["x"]).ravel() if sol is not None else np.asarray(x0)
            if rec is not None and not np.array_equal(rec.x, bad):
                raise PointFailed(bad, f"IPOPT: {status}")
        x = np.asarray(sol["x"]).ravel() if sol is not None else np.asarray(x0, dtype=float)
        return Outcome(x, f"IPOPT: {status}", 0, bool(stats.get("success", False)))

    return run_guarded(session, attempt, max_failures=max_failures)
