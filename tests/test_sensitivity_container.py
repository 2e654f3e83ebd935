"""The container's shell gradients (pdemesh.container.sensitivities): stress_ks and
buckling_factor_ks with respect to the wall's node coordinates and element thicknesses,
against converged central differences of the whole shell analysis on a small mesh (the
topology fixed), a design whose first buckling factors lie within 1 %, and checks that fail
when a term of the gradient is dropped."""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest

from pdemesh.container import ContainerModel, parse
from pdemesh.container.sensitivities import differentiable_outputs, shell_gradients
from pdemesh.shell import buckle
from pdemesh.shell.sensitivity import aggregate, buckling, loads
from pdemesh.shell.sensitivity.buckling import cluster_average
from pdemesh.studyfile import read_study_file

RAW = read_study_file("tests/data/cup.toml").model_sections
NAMES = ("stress_ks", "buckling_factor_ks")
# relative FD steps (of the cup's size, 0.03 m, or of the thickness) per output and kind, two
# each to show convergence: the stress is piecewise smooth (the largest point of an element
# switches between the faces where bending is weak), so its steps are small; the buckling
# factors carry the eigensolver's noise (~1e-14 relative at tol 1e-14), which needs
# differences well above it (a thickness step moves F less than a node step)
STEPS = {("stress_ks", "nodes"): (1e-8, 3e-9), ("stress_ks", "thickness"): (1e-8, 3e-9),
         ("buckling_factor_ks", "nodes"): (1e-7, 3e-8),
         ("buckling_factor_ks", "thickness"): (1e-6, 3e-7)}
TOL = 1e-5  # the acceptance bound of issue 26 where the FD has converged


def container(measure="max_shear", n=400, sweeps=None, membrane="opt"):
    raw = copy.deepcopy(RAW)
    raw["mesh"].update({"n_triangles": n})
    if sweeps is not None:
        raw["mesh"]["sweeps"] = sweeps
    raw["model"].update({"membrane": membrane, "thickness": 2e-4, "buckling_min": 3.0,
                         "buckling_modes": 4, "buckling_rho": 100.0, "rim_zone": 0.1,
                         "stress_measure": measure, "ks_rho": 200.0,
                         "rim_bead": {"width": 8e-3, "thickness": 4e-4}})
    return ContainerModel(parse(raw, "sensitivity.toml"))


@pytest.fixture(scope="module")
def cup():
    cm = container()
    a = cm.analyse(cm.x0)
    return cm, a, shell_gradients(cm, a, NAMES)


def shell_outputs(cm, a, points, t):
    """Both outputs of the whole shell analysis (mesh topology fixed) at node positions
    ``points`` and element thicknesses t, as the container computes them (the eigensolver
    at tol 1e-14)."""
    wall = replace(a.mesh, points=points)
    model = cm.shell_model(wall, t, "elastic")
    b = buckle(model, n_modes=cm.spec.buckling_modes, membrane=cm.spec.membrane,
               count_negative=False, tol=1e-14)
    u_el = wall.uv[wall.triangles, 0].mean(axis=1)
    s = getattr(b.prebuckling, cm.spec.stress_measure)[u_el <= 1 - cm.spec.rim_zone]
    return {"stress_ks": aggregate.ks(s / cm.limit, cm.spec.ks_rho) * cm.limit,
            "buckling_factor_ks": aggregate.factor_ks(b.load_factors, cm.spec.buckling_rho)}


def central(cm, a, name, direction, h, kind):
    """Central difference of output ``name`` along a node (kind "nodes", (n, 3)) or thickness
    ((m,)) direction, the step h relative."""
    X, t = a.mesh.points, a.shell_model.element_thickness()
    step = h * (0.03 if kind == "nodes" else t.mean())
    f = []
    for sign in (1, -1):
        if kind == "nodes":
            f.append(shell_outputs(cm, a, X + sign * step * direction, t)[name])
        else:
            f.append(shell_outputs(cm, a, X, t + sign * step * direction)[name])
    return (f[0] - f[1]) / (2 * step)


def directions(a, seed=0):
    rng = np.random.default_rng(seed)
    return {"nodes": rng.standard_normal(a.mesh.points.shape),
            "thickness": rng.standard_normal(a.shell_model.n_elements)}


def test_values_are_the_analysis_outputs(cup):
    cm, a, g = cup
    assert differentiable_outputs(cm) == frozenset(NAMES)
    for name in NAMES:
        assert g[name].value == pytest.approx(a.info[name], rel=1e-14)
        assert g[name].nodes.shape == a.mesh.points.shape
        assert g[name].thickness.shape == (a.shell_model.n_elements,)
    # the FD's analysis is the container's: the same values (to the eigensolver's tol 1e-10)
    again = shell_outputs(cm, a, a.mesh.points, a.shell_model.element_thickness())
    for name in NAMES:
        assert again[name] == pytest.approx(a.info[name], rel=1e-10)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("kind", ["nodes", "thickness"])
def test_gradient_matches_converged_central_differences(cup, name, kind):
    """Exact against the FD of the whole analysis at two steps: both within TOL of the exact
    value (measured: 1e-8 to 2e-6) and of each other (converged). The first two factors of
    this cup lie within 1e-4 of each other (a pair): the clustered case."""
    cm, a, g = cup
    lam = a.buckling.load_factors
    assert (lam[1] - lam[0]) / lam[0] < 0.01
    d = directions(a)[kind]
    exact = np.sum(getattr(g[name], kind) * d)
    fd = [central(cm, a, name, d, h, kind) for h in STEPS[name, kind]]
    assert fd[0] == pytest.approx(fd[1], rel=TOL)
    assert exact == pytest.approx(fd[0], rel=TOL)


def test_von_mises_and_allman():
    """The von Mises measure and Allman's membrane (with its drilling penalty): the same
    check along one node direction, both outputs."""
    cm = container("von_mises", n=300, membrane="allman")
    a = cm.analyse(cm.x0)
    g = shell_gradients(cm, a, NAMES)
    d = directions(a, seed=3)["nodes"]
    for name in NAMES:
        fd = [central(cm, a, name, d, h, "nodes") for h in STEPS[name, "nodes"]]
        assert fd[0] == pytest.approx(fd[1], rel=TOL)
        assert np.sum(g[name].nodes * d) == pytest.approx(fd[0], rel=TOL)


def test_exactly_repeated_factors(monkeypatch):
    """The unsmoothed lattice is cyclically symmetric: its factors come in pairs equal to
    1e-13. Along random node and thickness directions (which split the pairs) the gradient
    with the pair's weights averaged matches the central FD of F (measured 4e-7 and 3e-8);
    the per-mode weights on the eigensolver's arbitrary basis of the pair do not (measured 3 %
    and 9e-4 off)."""
    cm = container(sweeps=0)
    a = cm.analyse(cm.x0)
    lam = a.buckling.load_factors
    assert (lam[1] - lam[0]) / lam[0] < 1e-10
    name = "buckling_factor_ks"
    g = shell_gradients(cm, a, [name])[name]
    steps = {"nodes": (1e-6, 1e-7), "thickness": (1e-5, 1e-6)}  # F is smooth on average here
    for kind, d in directions(a).items():
        fd = [central(cm, a, name, d, h, kind) for h in steps[kind]]
        assert fd[0] == pytest.approx(fd[1], rel=TOL)
        assert np.sum(getattr(g, kind) * d) == pytest.approx(fd[0], rel=TOL)
    average = buckling.cluster_average
    monkeypatch.setattr(buckling, "cluster_average", lambda lam, c: average(lam, c, 0.0))
    per_mode = shell_gradients(cm, a, [name])[name]
    d = directions(a)["nodes"]
    assert abs(np.sum(per_mode.nodes * d) / np.sum(g.nodes * d) - 1) > 100 * TOL


def relative_error(cm, a, name, kind, g):
    d = directions(a)[kind]
    fd = central(cm, a, name, d, STEPS[name, kind][0], kind)
    return abs(np.sum(getattr(g, kind) * d) - fd) / abs(fd)


def test_a_dropped_term_is_caught(cup, monkeypatch):
    """Dropping one term fails the check above by far: the pre-buckling adjoint term of the
    buckling factors (measured 1.8 along the node direction, 0.69 along the thickness one),
    the rim load's motion with the rim nodes (along a motion of the rim nodes), against the
    1e-5 bound."""
    cm, a, _ = cup
    prepare = buckling.BucklingKS.prepare

    def no_prebuckling_term(self, d, u):
        p = prepare(self, d, u)
        return replace(p, rhs=np.zeros_like(p.rhs))

    with monkeypatch.context() as mp:
        mp.setattr(buckling.BucklingKS, "prepare", no_prebuckling_term)
        g = shell_gradients(cm, a, ["buckling_factor_ks"])["buckling_factor_ks"]
        assert relative_error(cm, a, "buckling_factor_ks", "nodes", g) > 100 * TOL
        assert relative_error(cm, a, "buckling_factor_ks", "thickness", g) > 100 * TOL
    rim = a.mesh.row == a.mesh.row.max()
    d = directions(a)["nodes"] * rim[:, None]  # the rim nodes only
    with monkeypatch.context() as mp:
        mp.setattr(loads.LineLoad, "gradient", lambda self, nodes, w: np.zeros((len(nodes), 3)))
        g = shell_gradients(cm, a, NAMES)
        for name in NAMES:
            fd = central(cm, a, name, d, STEPS[name, "nodes"][0], "nodes")
            assert abs(np.sum(g[name].nodes * d) - fd) > 100 * TOL * abs(fd)


def test_factor_ks_weights_and_clusters():
    """dF/dlambda of the buckling KS bound against central differences (1e-8), homogeneity,
    and the averaging over a numerically repeated factor."""
    lam = np.array([2.0, 2.03, 2.5, 4.0])
    w = aggregate.factor_ks_weights(lam, 50.0)
    for j in range(len(lam)):
        h = 1e-6
        e = np.eye(len(lam))[j] * h
        fd = (aggregate.factor_ks(lam + e, 50.0) - aggregate.factor_ks(lam - e, 50.0)) / (2 * h)
        assert w[j] == pytest.approx(fd, rel=1e-8, abs=1e-9)  # FD round-off 1e-10
    assert w @ lam == pytest.approx(aggregate.factor_ks(lam, 50.0), rel=1e-14)
    pair = np.array([2.0, 2.0 * (1 + 1e-9), 3.0])
    assert np.allclose(cluster_average(pair, [0.6, 0.4, 0.1]), [0.5, 0.5, 0.1])


def test_only_linear_elastic_native_outputs_have_an_adjoint(cup):
    cm, a, _ = cup
    other = copy.copy(cm)
    other.backend = "calculix"
    assert differentiable_outputs(other) == frozenset()
    other = copy.copy(cm)
    other.spec = replace(cm.spec, analysis="elastoplastic")
    assert differentiable_outputs(other) == frozenset()
    with pytest.raises(ValueError, match="no adjoint for mass"):
        shell_gradients(cm, a, ["mass"])
    probe = replace(a, info={**a.info, "buckling_from_base": True})
    with pytest.raises(ValueError, match="base point's modes"):
        shell_gradients(cm, probe, ["buckling_factor_ks"])
