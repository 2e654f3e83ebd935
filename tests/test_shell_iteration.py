"""The one Newton iteration of the native shell (``analysis/iteration.py``): its tests are the
same whichever driver runs it (load control's fixed load, arc length's corrector and landing;
docs/theory.md, "Load control")."""

import numpy as np
import pytest
import scipy.sparse as sp
from pdemesh.shell.native.pathfollow import VectorProblem, arc_length

from pdemesh.shell.native.analysis import arcstep, iteration, loadcontrol
from pdemesh.shell.native.analysis.iteration import FixedLoad, iterate
from pdemesh.shell.options import Newton

K, A = 1.0, 0.5  # a hardening spring: f_int(u) = K u + A u^3


class Spring(VectorProblem):
    """One dof, f_int = K u + A u^3, reference load 2: the exact equilibrium at load factor
    lam solves K u + A u^3 = 2 lam."""

    f_ref = np.array([2.0])

    def residual(self, u, lam):
        return K * u + A * u**3 - lam * self.f_ref

    def tangent(self, u):
        return sp.csr_matrix([[K + 3 * A * u[0] ** 2]])


class Dense:
    """``solve(state, r)`` of FixedLoad by a dense solve of the problem's tangent."""

    def __init__(self, problem):
        self.p = problem

    def solve(self, state, r):
        return np.linalg.solve(self.p.tangent(state).toarray(), r)


def exact(lam):
    roots = np.roots([A, 0.0, K, -2.0 * lam])
    return float(max(r.real for r in roots if abs(r.imag) < 1e-12))


def test_fixed_load_converges_quadratically_to_the_closed_form():
    p = Spring()
    out = iterate(p, np.zeros(1), FixedLoad(1.0, Dense(p)), Newton(tol=1e-14), 2.0)
    assert out.converged and out.message == "converged"
    assert abs(out.state[0] - exact(1.0)) < 1e-13  # tol 1e-14 on |r| / 2, K >= 1
    r = np.array(out.residuals)
    # quadratic: r_next <= C r^2 for the residuals relative to |f| = 2, with the asymptotic
    # C = 2 f'' / (2 f'^2) = 0.37 at the root u = 1.18 (f' = 3.09, f'' = 3.54); 0.5 leaves
    # room for the iterations before the asymptote; the first, from u = 0, overshoots
    assert np.all(r[2:] <= 0.5 * r[1:-1] ** 2 + 1e-15)


class Growing:
    """A rule whose corrections make the residual grow: the iteration must give up."""

    lam = 1.0

    def correction(self, state, r):
        return -3.0 * r  # residual of u - lam: u <- u - 3 (u - 1) doubles |r| each time


class Identity(VectorProblem):
    f_ref = np.array([1.0])

    def residual(self, u, lam):
        return u - lam


def test_a_growing_residual_stops_after_three_iterations_without_decrease():
    out = iterate(Identity(), np.zeros(1), Growing(), Newton(max_iterations=50), 1.0)
    assert not out.converged and "no convergence" in out.message and "load factor 1" in out.message
    assert out.iterations == 4  # |r| = 1, 2, 4, 8, 16: the fifth exceeds the second


class TooCurved(Spring):
    """The spring with a measured deformational rotation that passes the facet's limit
    beyond u = 1 (as the corotational shell does for elements too large for the curvature)."""

    def max_deformational_rotation(self, u):
        return 2.0 * abs(float(u[0]))


def test_the_rotation_limit_refuses_points_in_either_driver():
    p = TooCurved()
    out = iterate(p, np.zeros(1), FixedLoad(1.0, Dense(p)), Newton(), 2.0)
    assert not out.converged and "deformational rotation" in out.message
    # arc length runs the same iteration: it cannot pass u = 0.5 (rotation 1 rad), which
    # the spring reaches at lam = (K 0.5 + A 0.125) / 2 = 0.28
    res = arc_length(p, load_steps=10, max_cutbacks=3)
    assert not res.converged and "deformational rotation" in res.message
    assert res.load_factor < 0.29
    free = arc_length(Spring(), load_steps=10)  # the same spring without the measure
    assert free.converged and abs(free.state[0] - exact(1.0)) < 1e-5  # tol 1e-6 |f_ref|


def test_drivers_share_the_iteration(monkeypatch):
    calls = []
    real = iteration.iterate

    def counted(problem, state, rule, options, ref):
        calls.append(type(rule).__name__)
        return real(problem, state, rule, options, ref)

    monkeypatch.setattr(arcstep, "iterate", counted)
    monkeypatch.setattr(loadcontrol, "iterate", counted)
    assert arc_length(Spring(), load_steps=4).converged
    assert {"FixedLoad", "ArcCorrector"} <= set(calls)  # start and landing, corrector
    calls.clear()
    p = Spring()
    out = loadcontrol.newton(p, np.zeros(1), 1.0, Newton(), Dense(p))
    assert out.converged and calls == ["FixedLoad"]


def test_arc_length_options_and_old_keywords_agree():
    from pdemesh.shell.options import ArcLength

    a = arc_length(Spring(), Newton(load_steps=4), ArcLength(max_arc=2.0))
    b = arc_length(Spring(), load_steps=4, max_arc=2.0)
    assert a.path.equals(b.path)
    with pytest.raises(TypeError, match="unknown options layers"):
        arc_length(Spring(), layers=4)
    with pytest.raises(ValueError, match="max_steps must be >= 1"):
        arc_length(Spring(), max_steps=0)
