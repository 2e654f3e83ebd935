"""Exact gradients through solvers.Problem: every backend takes them, an evaluation with its
gradient is recorded once, rows without an exact gradient are taken by FD probes."""

import numpy as np
import pytest

import solvers
from solvers.errors import PointFailed
from solvers.testproblems import hs071, hs071_grad

X0 = [1.0, 5.0, 5.0, 1.0]
F_STAR = 17.0140173  # HS071's optimum (Hock and Schittkowski)


class _WithGradient:
    """HS071's black box with its exact gradient; ``drop`` rows are NaN (no exact gradient)."""

    def __init__(self, drop=()):
        self.drop, self.calls = tuple(drop), 0

    def __call__(self, x):
        self.calls += 1
        f, eq, ineq = hs071(x)
        g, Je, Ji = hs071_grad(x)
        D = np.vstack((g[None, :], Je, Ji)).astype(float)
        D[list(self.drop)] = np.nan
        return f, eq, ineq, {}, D[0], D[1:2], D[2:3]


def _problem(gradient=None):
    return solvers.Problem(hs071, X0, [1.0] * 4, [5.0] * 4, n_eq=1, n_ineq=1
                           ).with_gradient(gradient)


@pytest.mark.parametrize("backend", solvers.BACKENDS)
def test_every_backend_reaches_hs071_with_exact_gradients(backend):
    grad = _WithGradient()
    seen = []
    res = solvers.minimize(_problem(grad), backend=backend, tol=1e-6, recorder=seen.append)
    assert res.success, res.message
    assert res.fun == pytest.approx(F_STAR, rel=1e-6)  # the kit's tolerance tol = 1e-6
    assert grad.calls > 0
    assert not any(r.is_probe for r in seen)  # no FD probe at all
    xs = [solvers.key_of(r.x) for r in seen]
    assert len(xs) == len(set(xs))  # every design recorded once, gradient or not
    fd = solvers.minimize(_problem(), backend=backend, tol=1e-6)
    assert fd.fun == pytest.approx(res.fun, rel=1e-6)
    # without probes the run needs fewer black-box calls (4 variables: 4 probes a gradient)
    assert res.n_evaluations + grad.calls < fd.n_evaluations


def test_missing_rows_are_taken_by_fd_probes():
    ev = solvers.Evaluator(_problem(_WithGradient(drop=(2,))))
    session = solvers.session.Session(ev.problem, ev, backend="scipy-slsqp")
    x = np.array([1.5, 4.0, 4.0, 1.5])
    rec, g, Je, Ji = session.derivatives(x)
    g0, Je0, Ji0 = hs071_grad(x)
    np.testing.assert_array_equal(g, g0)  # exact rows untouched
    np.testing.assert_array_equal(Je, Je0)
    # the product's row by forward differences: sqrt(eps)-relative steps, ~1e-7 relative
    np.testing.assert_allclose(Ji, Ji0, rtol=1e-6)
    assert sum(r.is_probe for r in ev.records) == 4  # one probe per variable
    assert rec.ok and not rec.is_probe


def test_gradient_must_be_callable():
    with pytest.raises(TypeError, match="callable"):
        _problem("exact")
    assert _problem(None).gradient is None  # finite differences


def test_a_known_point_keeps_its_record():
    seen = []
    grad = _WithGradient()
    ev = solvers.Evaluator(_problem(grad), recorder=seen.append)
    x = np.array([1.5, 4.0, 4.0, 1.5])
    first = ev.evaluate(x)
    rec, g, _, _ = ev.gradient(x)
    assert rec is first and len(seen) == 1 and grad.calls == 1
    again = ev.gradient(x)  # kept: no second call
    assert again[0] is first and grad.calls == 1 and np.array_equal(again[1], g)
    y = np.array([2.0, 4.0, 4.0, 1.5])
    rec_y, *_ = ev.gradient(y)  # a new point: recorded once, as a base point
    assert len(seen) == 2 and seen[-1] is rec_y and not rec_y.is_probe


def test_failed_gradient_point_is_a_failed_record():
    def failing(x):
        raise solvers.EvaluationFailed("folded", info={"why": 1})

    ev = solvers.Evaluator(_problem(failing))
    rec, g, Je, Ji = ev.gradient(np.array([1.5, 4.0, 4.0, 1.5]))
    assert not rec.ok and g is None and rec.reason == "folded"
    session = solvers.session.Session(ev.problem, ev, backend="scipy-slsqp")
    with pytest.raises(PointFailed):
        session.derivatives(np.array([1.5, 4.0, 4.0, 1.5]))
