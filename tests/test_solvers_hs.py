"""The core backends on the public Hock-Schittkowski set (solvers/hs), and the safeguards of
the augmented-Lagrangian backends (docs/theory.md, "Safeguards of the augmented-Lagrangian
backends").

Solved means |f - f*| <= 1e-6 (1 + |f*|) and violation <= 1e-6 (``HSCase.solved``), the
benchmark's criterion (benchmarks/README.md). Evaluation counts move with round-off on
other CPUs (docs/theory.md, "Feasibility projection in the augmented-Lagrangian backends":
28 evaluations of 350 on the container study), so the bounds on them leave a margin.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import solvers
from solvers.evaluator import EvaluationRecord
from solvers.hs import HS_SET, hs_case
from solvers.safeguard import DROP, GROWTH, RISE, Guard
from solvers.testproblems import HS_NAMES, hs_problem

CORE = ("scipy-bfgs-al", "nlopt-auglag", "casadi-ipopt")

# The whole set runs with the benchmark's tolerances (benchmarks/README.md): feasibility 1e-6
# (tol, the criterion's violation) and stationarity kkt_tol 1e-4 (the default sqrt(tol) =
# 1e-3 stopped the flat minima HS046 and HS049 5e-6 above f*, outside the criterion's 1e-6).
SET_OPTIONS = {"tol": 1e-6, "kkt_tol": 1e-4}

# Every failure on the set, by name, with what the backend found instead: another local
# minimum, or a stationary point that is no minimum, reached from the standard start, or
# (marked) a run that did not converge. None is a formulation error: each failing problem
# was checked against the literature (solvers/hs, benchmarks/README.md).
KNOWN_FAILURES = {
    "casadi-ipopt": {
        "HS108": "local minimum f = -0.674981 (Graham's largest small hexagon); every IPOPT "
                 "option tried (benchmarks/README.md) and the revised model tp108r end there "
                 "or higher",
    },
    "scipy-bfgs-al": {
        "HS023": "local minimum (-1.618, 2.618), f = 9.472",
        "HS037": "KKT point (24.3, 0, 0), f = 0, not a minimum (grad f = 0 there)",
        "HS081": "local minimum f = 0.4389",
    },
    "nlopt-auglag": {},
}
# total evaluations on the set: scipy-bfgs-al and nlopt-auglag on the base commit 62cdd39
# measured 78,874 and 21,141 (default tolerances, benchmarks/README.md); now, with
# SET_OPTIONS, 22,061 and 10,749 (at the default tolerances 18,898 and 9,482), IPOPT 4,327
BEFORE = {"scipy-bfgs-al": 78874, "nlopt-auglag": 21141}
TOTAL_MAX = {"scipy-bfgs-al": BEFORE["scipy-bfgs-al"] // 2,  # the 2x, met 3.6x
             "nlopt-auglag": int(1.2 * 10749),  # 1.97x (2.23x at the default tolerances)
             "casadi-ipopt": int(1.2 * 4327)}


def _run(name, backend, **options):
    case = hs_case(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # overflow at trial points far out
        r = solvers.minimize(case.problem, backend, **options)
    return case, r


@pytest.mark.parametrize("backend", CORE)
@pytest.mark.parametrize("name", ["HS040", "HS024", "HS080"])
def test_core_backends_on_unbounded_and_bounded_problems(name, backend):
    """HS040 and HS024 are unbounded below without their constraints; HS080 has bounds and
    equalities. Measured: scipy-bfgs-al 301 / 135 / 301 evaluations, NLopt 227 / 15 / 643,
    IPOPT 30 / 48 / 36."""
    case, r = _run(name, backend)
    assert case.solved(r.fun, r.max_violation), r
    assert r.n_evaluations <= 1500, r  # 2x the largest measured (716 before NLopt's scale)


def _raw_start(backend, monkeypatch):
    """NLopt from the standard start itself with its objective unscaled (OBJECTIVE_SCALE 0):
    by default it starts on the equalities with f scaled, and then HS040 converges without
    the safeguard (measured: f = -0.2499999 in 266 evaluations), so no run-away to guard."""
    if backend == "nlopt-auglag":
        import solvers.backends.nlopt_auglag as na

        monkeypatch.setattr(na, "OBJECTIVE_SCALE", 0.0)


@pytest.mark.parametrize("backend", ["scipy-bfgs-al", "nlopt-auglag"])
def test_safeguard_recovers_an_unbounded_subproblem(backend, monkeypatch):
    """HS040 from its standard start: without the safeguard both AL backends run away
    (scipy-bfgs-al past |x| = 1e9 and f = -6.8e23 in its first 1100 evaluations, and on to a
    spurious "feasible" f = 3.3e14 at evaluation 38,486, where the constraints are below the
    round-off of their terms; NLopt, from the raw start, to f = 1.7e114 at a violation of
    2.6e72 in 1,294); with it the first subproblem trips it (scipy-bfgs-al: f fell from -0.41
    to -480 with the violation up from 0.29 to 33) and the run converges to f* = -0.25 (301
    and 547 evaluations)."""
    _raw_start(backend, monkeypatch)
    case, off = _run("HS040", backend, safeguard=False, max_evaluations=2000)
    assert not case.solved(off.fun, off.max_violation) and abs(off.fun) > 1e6, off
    case, on = _run("HS040", backend)
    assert case.solved(on.fun, on.max_violation) and on.success, on
    assert "safeguard tripped" in on.message, on
    assert on.n_evaluations < off.n_evaluations


@pytest.mark.parametrize("backend", ["scipy-bfgs-al", "nlopt-auglag"])
@pytest.mark.parametrize("name", HS_NAMES)
def test_safeguard_leaves_well_behaved_problems_alone(name, backend):
    """The suite's own HS cases (tests/test_solvers_backends.py): no trip, so their paths
    and evaluation counts are those without the safeguard."""
    case = hs_problem(name)
    r = solvers.minimize(case.problem, backend)
    off = solvers.minimize(case.problem, backend, safeguard=False)
    assert "safeguard" not in r.message
    assert r.n_evaluations == off.n_evaluations and np.array_equal(r.x, off.x)


def _rec(x, f, v):
    return EvaluationRecord(np.asarray(x, dtype=float), float(f), np.array([float(v)]),
                            np.zeros(0))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=2),
       st.floats(-1e3, 1e3), st.floats(0, 10),
       st.lists(st.floats(-1e9, 1e9), min_size=2, max_size=2),
       st.floats(-1e12, 1e12), st.floats(0, 1e9))
def test_guard_trips_only_when_more_infeasible_and_lower(xa, fa, va, x, f, v):
    """A point trips the guard only when it is RISE times more infeasible than the anchor,
    lower in f, and DROP times its size lower in f or GROWTH times its size away."""
    g = Guard(feas_tol=1e-6)
    g.offer(_rec(xa, fa, va))
    why = g.check(_rec(x, f, v))
    size = max(1.0, float(np.max(np.abs(xa))))
    far = float(np.max(np.abs(np.subtract(x, xa)))) > GROWTH * size
    low = f < fa - DROP * max(1.0, abs(fa))
    expected = v > RISE * max(va, 1e-6) and f < fa and (far or low)
    assert (why is not None) == expected


def test_every_core_backend_on_the_whole_set():
    """The whole set (70 problems, about 8 s for the three backends): the failures are the
    known ones above (a new failure, or an old one fixed, shows up here), and the totals
    of evaluations stay within TOTAL_MAX."""
    for backend in CORE:
        failed, total, trips = [], 0, []
        for name in HS_SET:
            case, r = _run(name, backend, **SET_OPTIONS)
            total += r.n_evaluations
            if not case.solved(r.fun, r.max_violation):
                failed.append(name)
            if "safeguard tripped" in r.message:
                trips.append(name)
        assert set(failed) == set(KNOWN_FAILURES[backend]), (backend, failed)
        assert total <= TOTAL_MAX[backend], (backend, total)
        # the safeguard trips only on problems unbounded below without their constraints
        assert all("unbounded" in hs_case(n).tags for n in trips), (backend, trips)


@pytest.mark.parametrize("backend", ["scipy-bfgs-al", "nlopt-auglag"])
def test_a_run_that_keeps_diverging_says_why_and_keeps_the_best_point(backend, monkeypatch):
    """With no recovery allowed (MAX_TRIPS = 0) the first trip on HS040 ends the run: the
    message names the trip, and the point returned is the best one seen (the start, the
    least infeasible point before the run-away), not the run-away point."""
    import solvers.safeguard

    monkeypatch.setattr(solvers.safeguard, "MAX_TRIPS", 0)
    _raw_start(backend, monkeypatch)
    case, r = _run("HS040", backend)
    assert "augmented Lagrangian diverges" in r.message, r
    assert "f fell" in r.message or "x moved" in r.message, r
    assert "no feasible point was found" in r.message, r
    assert not r.success and r.max_violation < 1.0 and abs(r.fun) < 1.0, r


def test_dependent_constraints_do_not_hide_the_gradient():
    """HS055's six equalities have rank five: with its FD Jacobian (a singular value of FD
    noise, 7e-10 against 5.7) plain least-squares multipliers of 3e7 cancelled the gradient
    at points of its feasible line (stationarity 1.1e-8 at t = 0.2, where df/dt = 1.04; the
    revised bound x3 >= 1 keeps t <= 1/2); with the ridge (solvers.kkt.RANK_TOL) the point
    fails the test, the optimum passes."""
    from solvers.session import Session

    case = hs_case("HS055")
    pb = case.problem

    def stationarity(x):
        s = Session(pb, solvers.Evaluator(pb), backend="scipy-bfgs-al")
        rec, g, Je, Ji = s.derivatives(np.asarray(x, dtype=float))
        return s.kkt(rec, g, Je, Ji).stationarity

    t = 0.2
    on_line = [t, (t + 4) / 3, (5 - 4 * t) / 3, 1 - t, (2 - t) / 3, (1 + 4 * t) / 3]
    assert stationarity(on_line) > 1e-3  # 0.060: above kkt_tol (1e-3), as it must be
    assert stationarity(case.x_star) < 1e-6


def test_the_al_start_is_pushed_inside_its_bounds():
    """IPOPT's rule: min(0.01 max(1, |bound|), 0.01 width) inside; infinite sides untouched.
    HS033's start (0, 0, 3) becomes (0.01, 0.01, 3): off x2 = 0, where no gradient moves x2."""
    from solvers.stepback import BOUND_PUSH, pushed_inside

    inf = np.inf
    x = pushed_inside(np.array([0.0, 0.0, 3.0, 5.0, 1.0]), np.array([0, 0, 0, -inf, 1.0]),
                      np.array([inf, inf, 5, 5, 1.0]), BOUND_PUSH)
    np.testing.assert_allclose(x, [0.01, 0.01, 3.0, 4.95, 1.0])


def test_nlopt_starts_equality_problems_on_their_constraints(monkeypatch):
    """Without inequalities NLopt starts on the equalities (restore.feasible_start) and sees
    f / (10 max(1, |grad f|)) (OBJECTIVE_SCALE): its AUGLAG penalty, started at 2|f0|/|h0|^2
    and capped at 10, is then large enough for the first subproblems to keep near the
    constraints. HS079 (start violation 7.8): Gauss-Newton reaches 4.3e-9 in 30 evaluations;
    the runs, measured: HS052 258 against 1,266 from the raw start unscaled, HS079 360 / 866,
    HS081 168 / 1,153, all solved either way."""
    import solvers.backends.nlopt_auglag as na
    from solvers.restore import feasible_start
    from solvers.session import Session

    pb = hs_case("HS079").problem
    s = Session(pb, solvers.Evaluator(pb), backend="test")
    x = feasible_start(s, pb.x0, pb.lower, pb.upper)
    assert s.value(x).max_violation <= 0.1 * s.feas_tol and s.evaluator.n_distinct <= 60
    for name in ("HS052", "HS079"):
        case, new = _run(name, "nlopt-auglag", **SET_OPTIONS)
        with monkeypatch.context() as m:
            m.setattr(na, "OBJECTIVE_SCALE", 0.0)
            _, raw = _run(name, "nlopt-auglag", **SET_OPTIONS)
        assert case.solved(new.fun, new.max_violation) and case.solved(raw.fun, raw.max_violation)
        assert new.n_evaluations < 0.6 * raw.n_evaluations, (new, raw)  # measured 0.20, 0.42
