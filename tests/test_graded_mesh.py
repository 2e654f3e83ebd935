"""Acceptance test of the graded lattice against a closed form: the edge bending layer of a long
cylinder under a uniform radial ring shear Q0 on its free end (native shell solver).

Reference (Timoshenko & Woinowsky-Krieger 1959, "Theory of Plates and Shells", symmetrical
deformation of circular cylindrical shells; a semi-infinite shell loaded at its edge):

    w(x) = Q0 / (2 beta^3 D) e^{-beta x} cos(beta x),   M(x) = -(Q0 / beta) e^{-beta x} sin(beta x)

x the distance from the loaded edge, beta^4 = 3 (1 - nu^2) / (R t)^2, D = E t^3 / (12 (1 - nu^2)):
end deflection w0 = Q0 / (2 beta^3 D), peak meridional moment 0.3224 Q0 / beta at beta x = pi/4.

Cylinder R = 34 mm, t = 0.1 mm (sqrt(R t) = 1.84 mm, 1 / beta = 1.45 mm), E = 2.5 GPa,
nu = 0.35, length 6 * 2 pi / beta = 54.6 mm (e^{-beta L} = 4e-17: the clamped far end does not
feel the load; the theory is the semi-infinite shell's), u = 0 clamped, u = 1 loaded.

The shell result has no moment output. M is computed from the nodal rotations: on each row the
rotation about the circumferential direction, beta_t(x) = dw/dx (Kirchhoff), averaged over the
row (the response is axisymmetric), is interpolated by a quintic spline in x, and
M = D d(beta_t)/dx (the hoop curvature change adds nu w / R^2, 1e-3 of the peak, and is left
out as in the reference). The rotations are nodal unknowns of the DKT element, so this avoids
the element curvatures, which are linear per element and sample the peak only at the Gauss
points (on the graded mesh below they give 0.978 (centroids) and 0.981 (Gauss points) of the
peak against 0.985 from the rotations); the spline differentiation alone is checked on the
exact rotation at the same rows (error 0.01 %; a cubic spline overshoots by 1.2 %).
"""

import numpy as np
import pytest
import surfaces as S
from scipy.interpolate import make_interp_spline

from pdemesh.grading import Grading
from pdemesh.meshing import mesh_surface
from pdemesh.shell import Material, ShellModel, solve

R, T, E, NU = 0.034, 1e-4, 2.5e9, 0.35
BETA = (3 * (1 - NU**2) / (R * T) ** 2) ** 0.25
D = E * T**3 / (12 * (1 - NU**2))
Q0 = 1.0  # N/m, outward (linear analysis: the ratios do not depend on it)
L = 6 * 2 * np.pi / BETA
W0 = Q0 / (2 * BETA**3 * D)
M_PEAK = Q0 / BETA * np.exp(-np.pi / 4) * np.sin(np.pi / 4)  # 0.3224 Q0 / beta
TOL = 0.03  # the acceptance target of the graded mesh (measured errors below)


def cylinder():
    return S.cylinder(R, L)


def graded_mesh(n_triangles=12000, fraction=0.3):
    """The graded lattice with the defaults of Grading.for_shell, refined at the loaded end."""
    surf = cylinder()
    g = Grading.for_shell(surf, T, fraction=fraction, ends=(False, True))
    return mesh_surface(surf, n_triangles=n_triangles, grading=g)


def ring_shear_model(mesh) -> ShellModel:
    """Row 0 (z = 0) clamped; radial line load Q0 on the rim row (z = L), lumped by halves."""
    P = mesh.points
    base, rim = mesh.row_vertices(0), mesh.row_vertices(-1)
    fixed = np.column_stack([np.repeat(base, 6), np.tile(np.arange(6), len(base))])
    seg = np.linalg.norm(P[np.roll(rim, -1)] - P[rim], axis=1)
    e_r = P[rim] * [1, 1, 0] / np.hypot(P[rim, 0], P[rim, 1])[:, None]
    loads = np.zeros((len(P), 6))
    loads[rim, :3] = Q0 * 0.5 * (seg + np.roll(seg, 1))[:, None] * e_r
    return ShellModel(P, mesh.triangles, T, Material(E, NU), fixed, loads)


def row_profiles(mesh, u):
    """Row means of x (distance from the loaded end), w (radial) and beta_t (rotation about
    e_theta) from the displacement (n, 6), sorted by x."""
    P = mesh.points
    e_r = P * [1, 1, 0] / np.hypot(P[:, 0], P[:, 1])[:, None]
    e_t = np.column_stack([-e_r[:, 1], e_r[:, 0], np.zeros(len(P))])
    w = np.einsum("ij,ij->i", u[:, :3], e_r)
    rot = np.einsum("ij,ij->i", u[:, 3:], e_t)
    n = np.bincount(mesh.row)
    mean = lambda f: np.bincount(mesh.row, f) / n
    x, w, rot = mean(L - P[:, 2]), mean(w), mean(rot)
    o = np.argsort(x)
    return x[o], w[o], rot[o]


def peak_moment(x, rot):
    """(|M| max, beta x at the max) of M = D d(rot)/dx, rot interpolated over the rows by a
    quintic spline."""
    xf = np.linspace(0.0, 3.0 / BETA, 3001)
    M = D * make_interp_spline(x, rot, k=5)(xf, 1)
    k = int(np.argmax(np.abs(M)))
    return float(np.abs(M[k])), float(BETA * xf[k])


def edge_response(mesh):
    """(w0 / w0_ref, M_peak / M_ref, beta x of the peak) of the FE solution on ``mesh``."""
    res = solve(ring_shear_model(mesh))
    assert res.converged
    x, w, rot = row_profiles(mesh, res.displacement)
    assert x[0] == pytest.approx(0.0, abs=1e-12)
    m, bx = peak_moment(x, rot)
    return w[0] / W0, m / M_PEAK, bx


@pytest.fixture(scope="module")
def graded():
    m = graded_mesh()
    return m, edge_response(m)


def test_moment_extraction_on_the_exact_solution():
    # the spline derivative of the exact rotation, sampled at the graded mesh's rows, against
    # the exact peak moment: isolates the post-processing error from the FE error
    m = graded_mesh()
    x = row_profiles(m, np.zeros((m.n_vertices, 6)))[0]
    slope = lambda s: -W0 * BETA * np.exp(-BETA * s) * (np.cos(BETA * s) + np.sin(BETA * s))
    got, bx = peak_moment(x, slope(x))
    assert got == pytest.approx(M_PEAK, rel=1e-3)  # measured 0.01 % (a cubic spline: 1.2 %)
    assert bx == pytest.approx(np.pi / 4, abs=0.01)


def test_graded_mesh_meets_the_closed_form(graded):
    mesh, (w, m, bx) = graded
    # measured on 12.1k triangles (OPT membrane, the default): w0 1.0006, M 0.9989 (Allman:
    # 0.991, 0.985; the discretisation error is O(h^2))
    assert w == pytest.approx(1.0, abs=TOL)
    assert m == pytest.approx(1.0, abs=TOL)
    assert bx == pytest.approx(np.pi / 4, abs=0.05)  # the peak where the theory puts it
    assert mesh.alpha().min() >= 0.9 and mesh.n_triangles < 13000
    # the edge rows have the requested size: 0.3 sqrt(R t) = 0.55 mm
    h_rim = 2 * np.pi * R / mesh.row_columns[-1]
    assert h_rim == pytest.approx(0.3 * np.sqrt(R * T), rel=0.01)


def _error(w, m):
    return max(abs(w - 1), abs(m - 1))


def test_uniform_lattice_is_less_accurate_than_the_graded_one(graded):
    mesh, (wg, mg, _) = graded
    for factor in (1, 2.5):
        uni = mesh_surface(cylinder(), n_triangles=int(factor * mesh.n_triangles))
        w, m, _ = edge_response(uni)
        # measured (OPT): graded 12k error 0.11 %; uniform 12k: w0 1.0077, M 0.968 (3.2 %);
        # uniform 30k: w0 1.0032, M 1.0004 (0.32 %, still 2.9 times the graded error)
        assert _error(w, m) > 2 * _error(wg, mg), (factor, w, m)


@pytest.mark.slow
def test_convergence_table_uniform_against_graded():
    """The graded 12k mesh is as accurate as a uniform lattice of 60k (the table is printed;
    run with -s). Measured (OPT): uniform 12k / 30k / 45k / 60k errors 3.2 / 0.32 / 0.17 /
    0.14 %, graded 8k / 12k / 16k 0.24 / 0.11 / 0.07 %."""
    rows = []
    for n in (12000, 30000, 45000, 60000):
        m = mesh_surface(cylinder(), n_triangles=n)
        rows.append(("uniform", m.n_triangles) + edge_response(m))
    for n, frac in ((8000, 0.4), (12000, 0.3), (16000, 0.25)):
        m = graded_mesh(n, frac)
        rows.append((f"graded {frac}", m.n_triangles) + edge_response(m))
    print("\nlayout       triangles  w0/ref  M/ref  beta x(M max)")
    for r in rows:
        print(f"{r[0]:12s} {r[1]:9d}  {r[2]:.4f}  {r[3]:.4f}  {r[4]:.3f}")
    uniform = [r for r in rows if r[0] == "uniform"]
    err = [_error(r[2], r[3]) for r in uniform]
    assert err[0] > TOL > err[1]  # the uniform lattice meets 3 % between 12k and 30k
    assert all(b < a for a, b in zip(err, err[1:], strict=False))  # monotone convergence
    graded12 = next(r for r in rows if r[0] == "graded 0.3")
    assert _error(graded12[2], graded12[3]) < err[-1]  # 12k graded vs 60k uniform
