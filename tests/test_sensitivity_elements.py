"""Element-level derivatives of the shell sensitivities (pdemesh.shell.sensitivity.elements):
against brute-force central differences of the solver's own global element operators
(ShellElements rebuilt at moved nodes), the h^2 convergence of the element step with the
chosen step in the plateau, and the line load's derivative."""

from __future__ import annotations

import numpy as np
import pytest

from pdemesh.shell import Material, ShellModel, line_load
from pdemesh.shell.native.elements.element import ShellElements
from pdemesh.shell.native.elements.geometric import geometric_stiffness, membrane_forces
from pdemesh.shell.native.material.section import LayeredSection
from pdemesh.shell.options import Section
from pdemesh.shell.sensitivity.elements import STEP, element_derivatives
from pdemesh.shell.sensitivity.loads import LineLoad

MAT = Material(E=2.5e9, nu=0.35)


def curved_patch(n: int = 6):
    """A doubly curved patch of 2 n^2 triangles (cm scale) with thicknesses 0.2-0.3 mm."""
    s, t = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1), indexing="ij")
    x, y = 0.02 * s + 0.002 * t**2, 0.02 * t
    z = 0.004 * np.sin(2.0 * s) * np.cos(1.3 * t)
    nodes = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    tri = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    thick = 2e-4 + 1e-4 * np.random.default_rng(1).random(len(tri))
    return ShellModel(nodes, tri, thick, MAT)


def brute_force(model, membrane, a, b, u, phi):
    """Per-element a^T K_e b + phi^T K_g,e(u) phi from the solver's global operators."""
    el = ShellElements(model, membrane)
    S0 = LayeredSection(MAT, el.t, 3, 8).S0
    K = el.stiffness(S0)
    Kg = geometric_stiffness(el, membrane_forces(el, MAT, u))
    ae, be, pe = a[el.dofs], b[el.dofs], phi[el.dofs]
    return (np.einsum("mi,mij,mj->m", ae, K, be) + np.einsum("mi,mij,mj->m", pe, Kg, pe))


def functional(ctx):
    return ctx.stiffness_form("a", "b") + ctx.geometric_form(ctx.membrane_force("u"), "phi")


@pytest.fixture(scope="module")
def setup():
    model = curved_patch()
    rng = np.random.default_rng(0)
    ndof = 6 * model.n_nodes
    vec = {k: rng.standard_normal(ndof) * (1e-4 if k == "u" else 1.0) for k in "abu"}
    vec["phi"] = rng.standard_normal(ndof)
    return model, vec


@pytest.mark.parametrize("membrane", ["opt", "allman"])
def test_element_derivatives_match_the_solver_operators(setup, membrane):
    """The split p (local corners) + R (frame) against ShellElements rebuilt at moved nodes:
    1e-7 relative (the brute-force central difference itself, step 1e-5 of the element
    size, is good to ~1e-8)."""
    model, vec = setup
    ed = element_derivatives(model, Section(membrane=membrane), vec, [functional])
    ref = brute_force(model, membrane, vec["a"], vec["b"], vec["u"], vec["phi"])
    assert np.allclose(ed.values[0], ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    tri = model.triangles
    for node, comp in ((7, 0), (20, 2), (30, 1)):
        h = 1e-5 * 3e-3
        f = []
        for sign in (1, -1):
            nodes = model.nodes.copy()
            nodes[node, comp] += sign * h
            moved = ShellModel(nodes, tri, model.thickness, MAT)
            f.append(brute_force(moved, membrane, vec["a"], vec["b"], vec["u"], vec["phi"]))
        fd = (f[0] - f[1]) / (2 * h)
        exact = ed.node_gradient(0, tri, model.n_nodes)[node, comp]
        assert exact == pytest.approx(fd.sum(), rel=1e-7)
    # thickness: every element at once (each element's value depends on its own t only)
    ht = 1e-6 * model.element_thickness()
    f = [brute_force(ShellModel(model.nodes, tri, model.element_thickness() + s * ht, MAT),
                     membrane, vec["a"], vec["b"], vec["u"], vec["phi"]) for s in (1, -1)]
    assert np.allclose(ed.thickness[0], (f[0] - f[1]) / (2 * ht), rtol=1e-6)


def test_element_step_converges_as_h2_and_sits_in_the_plateau(setup):
    """The element step: the error of h = 1e-2 and 1e-3 (element sizes) falls ~100-fold
    (h^2), and STEP and 10 x smaller agree to 1e-8 (measured 5e-10: the round-off floor
    eps / h of the local perturbations)."""
    model, vec = setup
    sec = Section()
    d = {h: element_derivatives(model, sec, vec, [functional], step=h).coordinates[0]
         for h in (1e-2, 1e-3, STEP, STEP / 10)}
    ref = d[STEP]
    scale = np.abs(ref).max()
    e2, e3 = (np.abs(d[h] - ref).max() / scale for h in (1e-2, 1e-3))
    assert 50 < e2 / e3 < 200  # h^2: 100
    assert np.abs(d[STEP / 10] - ref).max() / scale < 1e-8
    assert e3 > 1e-8  # the plateau is below the truncation error of 1e-3


def test_line_load_derivative():
    """d(w^T f)/dX of the rim-type closed line load against central differences (1e-8:
    the lengths are smooth, step 1e-6 m)."""
    rng = np.random.default_rng(2)
    nodes = rng.standard_normal((12, 3))
    ring = np.array([0, 3, 5, 7, 9, 11])
    q = (0.0, 0.3, -15.0)
    w = rng.standard_normal((12, 6))
    g = LineLoad(ring, q, closed=True).gradient(nodes, w)
    for i, c in ((3, 0), (11, 2), (1, 1)):
        h = 1e-6
        f = []
        for sign in (1, -1):
            x = nodes.copy()
            x[i, c] += sign * h
            f.append(np.sum(w * line_load(x, ring, q, closed=True)))
        assert g[i, c] == pytest.approx((f[0] - f[1]) / (2 * h), rel=1e-8, abs=1e-10)
