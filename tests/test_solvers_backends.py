"""Every backend on the Hock-Schittkowski set through the black-box interface, and failures."""

import numpy as np
import pytest

import solvers
from solvers.testproblems import HS_NAMES, hs_problem


@pytest.mark.parametrize("backend", solvers.BACKENDS)
@pytest.mark.parametrize("name", HS_NAMES)
def test_hock_schittkowski(backend, name):
    case = hs_problem(name)
    r = solvers.minimize(case.problem, backend)
    assert case.f_error(r.fun) <= 1e-6 * max(1.0, abs(case.f_star)), r
    assert r.max_violation <= 1e-6, r
    assert r.success, r
    assert np.all(r.x >= case.problem.lower) and np.all(r.x <= case.problem.upper)
    h = r.history
    assert list(h.columns[:5]) == ["iteration", "n_evaluations", "f", "max_violation",
                                   "best_feasible_f"]
    assert set(case.problem.names) <= set(h.columns) and len(h) == r.n_iterations > 0
    assert h["n_evaluations"].is_monotonic_increasing
    assert r.backend == backend and r.seconds > 0 and r.n_evaluations > 0


def test_trust_constr_restarts_survive_round_off():
    """Whether trust-constr's barrier subproblem stalls on HS071 (f 0.66 % above the optimum for
    all 3000 iterations) is decided by round-off: of these three starts, perturbed by 1e-12
    relative, the first stalled without restarts (and 4 of 8 such starts did). Restarting with
    fresh quasi-Newton approximations every 200 iterations converges from all of them."""
    import copy

    case = hs_problem("HS071")
    rng = np.random.default_rng(1)
    for _ in range(3):
        pb = copy.copy(case.problem)
        pb.x0 = np.clip(pb.x0 * (1 + 1e-12 * rng.standard_normal(pb.x0.size)), pb.lower,
                        pb.upper)
        r = solvers.minimize(pb, "scipy-trust-constr")
        assert r.success and case.f_error(r.fun) <= 1e-6 * abs(case.f_star), r


def _cliff(x):
    """Optimum (3, 1) lies in a region where the black box fails (x0 > 2)."""
    if x[0] > 2.0:
        raise solvers.EvaluationFailed("design folds")
    if x[1] > 4.0:
        return np.nan, [], []
    return (x[0] - 3) ** 2 + (x[1] - 1) ** 2, [], [x[0] + x[1] - 10.0]


@pytest.mark.parametrize("backend", solvers.BACKENDS)
def test_backend_survives_failing_region(backend):
    pb = solvers.Problem(_cliff, [0.5, 0.5], [0, 0], [5, 5], n_ineq=1)
    seen = []
    r = solvers.minimize(pb, backend, recorder=seen.append)
    failed = [s for s in seen if s.status == "failed"]
    assert failed and all(s.reason for s in failed) and r.n_failed == len(failed)
    assert r.x[0] <= 2.0 and np.isfinite(r.fun)
    assert r.fun < 1.2  # best reachable is f = 1 at (2, 1); start f = 6.5
    assert any(np.array_equal(s.x, r.x) and s.ok for s in seen)


@pytest.mark.parametrize("backend", solvers.BACKENDS)
def test_no_point_outside_bounds_is_evaluated(backend):
    case = hs_problem("HS071")  # optimum on the bound x0 = 1
    seen = []
    solvers.minimize(case.problem, backend, recorder=seen.append)
    xs = np.array([s.x for s in seen])
    assert np.all(xs >= case.problem.lower) and np.all(xs <= case.problem.upper)


@pytest.mark.parametrize("local", ["LD_SLSQP", "LN_BOBYQA"])
@pytest.mark.parametrize("name", ["HS015", "HS071"])
def test_nlopt_local_variants(name, local):
    case = hs_problem(name)
    r = solvers.minimize(case.problem, "nlopt-auglag", local=local)
    assert case.f_error(r.fun) <= 1e-6 * max(1.0, abs(case.f_star)) and r.max_violation <= 1e-6


def _buggy(x):
    if x[0] > 1.5:
        raise KeyError("bug in the black box")
    return float((x[0] - 3) ** 2), [], []


@pytest.mark.parametrize("backend", solvers.BACKENDS)
def test_unexpected_exceptions_come_back_unmangled(backend):
    pb = solvers.Problem(_buggy, [1.0], [0.0], [5.0])
    with pytest.raises(KeyError, match="bug in the black box"):
        solvers.minimize(pb, backend)


def test_success_is_judged_by_the_numbers():
    case = hs_problem("HS071")
    r = solvers.minimize(case.problem, "scipy-slsqp", maxiter=2)
    assert not r.success and r.message.startswith("not converged")
    assert r.stationarity > r.info["kkt_tol"] or r.max_violation > r.info["feas_tol"]


def test_central_differences_option():
    case = hs_problem("HS035")
    r = solvers.minimize(case.problem, "casadi-ipopt", fd="central")
    assert r.success and case.f_error(r.fun) <= 1e-6
    with pytest.raises(ValueError, match="forward' or 'central"):
        solvers.minimize(case.problem, "scipy-slsqp", fd="backward")


def _steep(case, k):
    """The case with every constraint multiplied by k: the same optimum, k times steeper."""
    pb = case.problem

    def evaluate(x):
        f, eq, ineq = pb.evaluate(x)[:3]
        return f, list(k * np.asarray(eq, float)), list(k * np.asarray(ineq, float))

    return solvers.Problem(evaluate, pb.x0, pb.lower, pb.upper, n_eq=pb.n_eq, n_ineq=pb.n_ineq,
                           names=pb.names)


# NLopt with every constraint penalised (AUGLAG, L-BFGS); its default on problems with
# inequalities is AUGLAG_EQ, which hands them to SLSQP (solvers/backends/nlopt_auglag.py)
_PENALISED = {"nlopt-auglag": {"local": "LD_LBFGS"}}


@pytest.mark.parametrize("backend", ["scipy-bfgs-al", "nlopt-auglag"])
def test_augmented_lagrangian_is_blind_to_constraint_scale(backend):
    """Gradient-based constraint scaling.

    See docs/theory.md, "Constraint scaling in the augmented-Lagrangian backends".

    HS035's inequality made 1000 times steeper has the same optimum. Scaled, both AL backends
    find it with less than twice the work on the original (measured 1.15x for scipy-bfgs-al,
    216 / 188 evaluations, and 1.47x for NLopt, 212 / 144, both stopping at the kit's test:
    bound 2x). Unscaled, the steep penalty costs scipy-bfgs-al 5.0x the evaluations and makes
    NLopt miss the tolerance, so the last assertion (3x or a failure) discriminates.
    """
    case = hs_problem("HS035")
    # without the final feasibility projection, which shortens the plain run more than the
    # steep one (NLopt: 132 against 144 evaluations) and is not what this test measures;
    # NLopt's AUGLAG with L-BFGS penalises the inequality (its default, AUGLAG_EQ, hands it
    # to SLSQP, which does not see the constraint's scale: 28 evaluations either way)
    opts = _PENALISED.get(backend, {})
    plain = solvers.minimize(case.problem, backend, projection=False, **opts)
    steep = solvers.minimize(_steep(case, 1e3), backend, projection=False, **opts)
    assert steep.success and case.f_error(steep.fun) <= 1e-6, steep
    assert steep.n_evaluations <= 2.0 * plain.n_evaluations
    off = solvers.minimize(_steep(case, 1e3), backend, scaling="none", projection=False,
                           **opts)
    assert off.n_evaluations > 3.0 * plain.n_evaluations or not off.success


@pytest.mark.parametrize(("name", "backend"), [
    ("HS035", "nlopt-auglag"), ("HS071", "nlopt-auglag"), ("HS035", "casadi-ipopt"),
    ("HS071", "casadi-ipopt"), ("HS071", "scipy-bfgs-al")])
def test_backend_stops_at_the_kits_convergence_test(name, backend):
    """NLopt's xtol, IPOPT's tol (0.01 tol) and the last subproblem of scipy-bfgs-al (solved to
    a hundredth of kkt_tol) polish past the test every backend is judged by. Evaluations when
    they stop at the first point that passes it (for the AL backends with the feasibility
    projection and the mid-search margin, 0.3 kkt_tol), against finishing: NLopt HS035 132 /
    196, HS071 266 / 505; IPOPT HS035 39 / 159, HS071 40 / 127; scipy-bfgs-al HS071 230 / 275
    (on HS035 188 either way: its first point that passes ends its last subproblem).
    ``stop_at_test`` (the default) stops there, ``False`` lets the backend finish."""
    case = hs_problem(name)
    opts = _PENALISED.get(backend, {})
    early = solvers.minimize(case.problem, backend, **opts)
    late = solvers.minimize(case.problem, backend, stop_at_test=False, **opts)
    assert early.success and "stopped at the kit's convergence test" in early.message, early
    assert late.success and "stopped at the kit's" not in late.message, late
    assert early.n_evaluations < late.n_evaluations
    # the point it stops at passes the same test finish() applies (success above) and is
    # within the suite's objective tolerance (1e-6 relative, tests/test_hock_schittkowski)
    assert case.f_error(early.fun) <= 1e-6 * max(1.0, abs(case.f_star))


@pytest.mark.parametrize("backend", ["scipy-bfgs-al", "nlopt-auglag"])
def test_feasibility_projection_ends_the_augmented_lagrangian_sooner(backend):
    """An AL iterate can be stationary long before its multipliers make it feasible; the
    projection onto the active constraints (solvers/restore.py) stops it there. HS071:
    NLopt 266 against 450 evaluations, scipy-bfgs-al 230 against 270; both within the suite's
    objective tolerance (1e-6 relative)."""
    case = hs_problem("HS071")
    opts = _PENALISED.get(backend, {})
    fast = solvers.minimize(case.problem, backend, **opts)
    slow = solvers.minimize(case.problem, backend, projection=False, **opts)
    assert fast.success and "after a feasibility projection" in fast.message, fast
    assert fast.info["n_projections"] >= 1 and slow.info["n_projections"] == 0
    assert "projection" not in slow.message, slow
    assert fast.n_evaluations < 0.9 * slow.n_evaluations
    assert case.f_error(fast.fun) <= 1e-6 * max(1.0, abs(case.f_star))


def test_projection_lands_on_the_active_constraints_near_the_point():
    """restore.project from a point of HS071 moved off its equality (sum of squares = 40) and
    its active product constraint (x1 x2 x3 x4 >= 25): the chord steps reach feas_tol / 10 and
    move x by about the violation over the constraint slope, not more; the bound x1 = 1 stays."""
    from solvers.evaluator import Evaluator
    from solvers.restore import project
    from solvers.session import Session

    case = hs_problem("HS071")
    pb = case.problem
    sess = Session(pb, Evaluator(pb), backend="test")
    x0 = case.x_star * np.array([1.0, 1.0 + 1e-4, 1.0 - 2e-4, 1.0 + 1e-4])
    rec, g, Je, Ji = sess.derivatives(x0)
    assert rec.max_violation > 1e-4
    kkt = sess.kkt(rec, g, Je, Ji)
    new = project(sess, rec, Je, Ji, kkt.mu_ineq)
    assert new is not None and new.max_violation <= 0.1 * sess.feas_tol
    assert new.x[0] == x0[0]  # on its lower bound: held
    assert np.max(np.abs(new.x - x0)) <= 10 * rec.max_violation
