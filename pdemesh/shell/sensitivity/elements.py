"""Element-level derivatives of per-element functionals of the facet shell, all elements at once.

One job: given global dof vectors (displacements, adjoints, modes) held fixed and functionals
that map the element operators and those vectors to one number per element (e.g. the
adjoint-weighted residual lambda_e^T K_e u_e), return each element's derivative with respect to
its 9 corner coordinates and its thickness. A functional depends on the geometry in two ways:
through the local corner coordinates p = (x1, x2, y2) of the element frame (node 0 at the
origin, node 1 at (x1, 0); the membrane and DKT operators are functions of p alone) and through
the frame R, which turns the fixed global vectors into element-frame ones. R changes by
dR = W R, W skew with axial vector omega, so the element-frame vectors change by omega x v:
dPhi/dX = dPhi/dp dp/dX + dPhi/domega omega(X). dPhi/dp by central differences with the
operators rebuilt 6 times (p +- h e_k, h = ``STEP`` x the element size sqrt(2 A)), dPhi/domega
by central differences along e_k x v (angle ``STEP``, no rebuild); dp/dX and omega(X) in closed
form (:func:`frame_rates`). The steps sit in the plateau between truncation (h^2) and
round-off (eps |X| / h) errors (tests/test_sensitivity_elements.py). The thickness enters the
section (t, t^2, t^3), the drilling penalty and the membrane forces polynomially and the
stresses linearly: a 5-point stencil (exact to degree 4). Units SI; docs/theory.md, "Design
sensitivities: the shell".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from pdemesh.shell.model import ShellModel
from pdemesh.shell.native.elements.bending import dkt
from pdemesh.shell.native.elements.element import BENDING_LOCAL, MEMBRANE_LOCAL, MEMBRANES
from pdemesh.shell.native.elements.frames import GAUSS_L, GAUSS_W, element_frames
from pdemesh.shell.native.elements.geometric import shape_gradients
from pdemesh.shell.native.material.plasticity import plane_stress_C
from pdemesh.shell.native.material.section import layer_rule
from pdemesh.shell.options import Section

STEP = 3e-6  # relative element-level step (of the element size for p, in rad for omega): the
# perturbations act on local quantities of size L, so truncation ~STEP^2 and round-off
# ~1e-16 / STEP (not |X| / L times that): 1e-10 relative at 3e-6 (measured plateau 1e-5..1e-6)
THICKNESS_STEP = 1e-3  # relative thickness step of the 5-point stencil (exact to degree 4)


@dataclass(frozen=True)
class LocalOperators:
    """Element-frame operators of all elements at local corner coordinates xy (m, 3, 2).

    Bm (m, g, 3, 9) membrane strains from (u, v, rz) per corner; Bb (m, g, 3, 9) curvatures
    from (w, rx, ry) per corner; drill (m, 9) and penalty the drilling mismatch row and factor
    (None, 0 without); area (m,) (m^2); grad (m, 3, 2) the linear shape-function gradients.
    """

    Bm: np.ndarray
    Bb: np.ndarray
    drill: np.ndarray | None
    penalty: float
    area: np.ndarray
    grad: np.ndarray

    @cached_property
    def transposed(self) -> tuple[np.ndarray, np.ndarray]:
        """Bm and Bb as (m, 9, 3 g) (contiguous), the right factor of the batched strains."""
        m = len(self.Bm)
        return tuple(np.ascontiguousarray(B.reshape(m, -1, 9).transpose(0, 2, 1))
                     for B in (self.Bm, self.Bb))

    @cached_property
    def corner_cache(self) -> dict:
        """name -> :func:`corner_quadratic` of a global vector (the same for every R)."""
        return {}


def local_operators(xy: np.ndarray, area: np.ndarray, membrane: str, nu: float
                    ) -> LocalOperators:
    """The operators ``ShellElements`` builds, in the element frame (DKT bending)."""
    mem = MEMBRANES[membrane](xy, area, GAUSS_L, nu=nu)
    return LocalOperators(mem.B, dkt(xy, area, GAUSS_L), mem.drill, mem.penalty, area,
                          shape_gradients(xy, area))


class Context:
    """What a functional sees for one geometry and thickness: the operators, the element
    vectors in global components (``glob``, name -> (m, 18)) and, stacked, in the element
    frame (``local`` (m, k, 3 corners, 6 dofs)), the thickness t (m,), the elastic constants
    (C, G) and the section's thickness rule (zr (nz,) point heights / t, s the sums of w, w z,
    w z^2 of the layers). The strains of every vector come from one batched product per
    operator."""

    def __init__(self, ops: LocalOperators, glob: dict, local: np.ndarray, t: np.ndarray,
                 material: tuple, zr: np.ndarray, s: tuple):
        self.ops, self.glob, self.local, self.t, self.zr, self.s = ops, glob, local, t, zr, s
        self.C, self.G = material
        self.index = {k: i for i, k in enumerate(glob)}
        self._em = self._kb = self._Cem = self._Ckb = None

    def with_local(self, local: np.ndarray) -> Context:
        """The same operators and thickness with other element-frame vectors (m, k, 3, 6)."""
        return Context(self.ops, self.glob, local, self.t, (self.C, self.G), self.zr, self.s)

    def _all(self):
        """Strains, curvatures and C times each, (m, k, g, 3) for the k vectors."""
        if self._em is None:
            m, k = self.local.shape[:2]
            g = self.ops.Bm.shape[1]
            vm = self.local[..., MEMBRANE_LOCAL].reshape(m, k, 9)
            vb = self.local[..., BENDING_LOCAL].reshape(m, k, 9)
            BmT, BbT = self.ops.transposed
            self._em = (vm @ BmT).reshape(m, k, g, 3)
            self._kb = (vb @ BbT).reshape(m, k, g, 3)
            self._Cem, self._Ckb = apply3(self.C, self._em), apply3(self.C, self._kb)
        return self._em, self._kb, self._Cem, self._Ckb

    def strains(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(membrane strains, curvatures) (m, g, 3) of element vector ``name``."""
        em, kb, _, _ = self._all()
        j = self.index[name]
        return em[:, j], kb[:, j]

    def stiffness_form(self, a: str, b: str) -> np.ndarray:
        """a_e^T K_e b_e (m,) for the linear elastic element stiffness K_e."""
        em, kb, Cem, Ckb = self._all()
        i, j = self.index[a], self.index[b]
        t, m = self.t, len(self.t)
        s0, s1, s2 = (self.s[n] * t ** (n + 1) for n in range(3))
        w = np.repeat(GAUSS_W, 3)  # the in-plane rule over (g, component)
        ea, ka, Ceb, Ckbb = em[:, i], kb[:, i], Cem[:, j], Ckb[:, j]

        def rule(x):
            return x.reshape(m, -1) @ w

        out = s0 * rule(ea * Ceb) + s2 * rule(ka * Ckbb)
        if self.s[1] != 0.0:
            out += s1 * rule(ea * Ckbb + ka * Ceb)
        out *= self.ops.area
        if self.ops.drill is not None:
            dr = self.local[:, [i, j]][..., MEMBRANE_LOCAL].reshape(m, 2, 9)
            d = np.einsum("mj,mkj->mk", self.ops.drill, dr)
            out += self.ops.penalty * self.G * t * self.ops.area * d[:, 0] * d[:, 1]
        return out

    def membrane_force(self, name: str) -> np.ndarray:
        """Element-mean linear elastic membrane forces (m, 3) t C mean(eps_m) (N/m)."""
        return self.t[:, None] * (self.strains(name)[0].mean(axis=1) @ self.C.T)

    def geometric_form(self, N: np.ndarray, name: str) -> np.ndarray:
        """phi_e^T K_g,e(N) phi_e (m,) of element vector ``name``: A sum_c g_c^T N g_c, g_c the
        gradient of translation component c (rotation invariant: global components)."""
        cache = self.ops.corner_cache
        if name not in cache:
            cache[name] = corner_quadratic(self.ops.grad, self.glob[name])
        return self.ops.area * np.einsum("mi,mi->m", N, cache[name])

    def shifted(self, direction: Context, h: np.ndarray) -> Context:
        """The context with element vectors local + h direction.local (h (m,)): the strains
        are linear in them, so they come as the same combination, without a product."""
        other = object.__new__(Context)
        other.__dict__.update(self.__dict__)
        hb = h[:, None, None, None]
        other.local = self.local + hb * direction.local
        other._em, other._kb, other._Cem, other._Ckb = (
            a + hb * b for a, b in zip(self._all(), direction._all(), strict=True))
        return other

    def with_thickness(self, t: np.ndarray) -> Context:
        """The same geometry and vectors at thickness t (the strains are kept)."""
        self._all()
        other = object.__new__(Context)
        other.__dict__.update(self.__dict__)
        other.t = t
        return other


def apply3(C: np.ndarray, a: np.ndarray) -> np.ndarray:
    """C (3, 3) applied to the last axis of a (..., 3), elementwise (no BLAS call: these
    products are too thin for it)."""
    return np.stack([a[..., 0] * C[i, 0] + a[..., 1] * C[i, 1] + a[..., 2] * C[i, 2]
                     for i in range(3)], axis=-1)


def corner_quadratic(grad: np.ndarray, ve: np.ndarray) -> np.ndarray:
    """(m, 3) (sum_c gx^2, sum_c gy^2, 2 sum_c gx gy) of the translations of ve (m, 18): the
    coefficients of (Nxx, Nyy, Nxy) in the geometric form per unit area."""
    T = ve.reshape(-1, 3, 6)[:, :, :3]  # (m, corner, component)
    g = np.einsum("mai,mac->mci", grad, T)  # (m, component, 2)
    return np.stack([np.sum(g[..., 0] ** 2, 1), np.sum(g[..., 1] ** 2, 1),
                     2 * np.sum(g[..., 0] * g[..., 1], 1)], 1)


def section_rule(section: Section) -> tuple[np.ndarray, tuple]:
    """(zr, (sum w, sum w z, sum w z^2)) of the layered section (points include the faces)."""
    zr, wr = layer_rule(section.layers, section.thickness_rule)
    return np.concatenate([zr, [-0.5, 0.5]]), (wr.sum(), (wr * zr).sum(), (wr * zr**2).sum())


Functional = Callable[[Context], np.ndarray]


@dataclass(frozen=True)
class ElementDerivatives:
    """Per-element values (k, m), derivatives by corner coordinates (k, m, 3, 3) (corner,
    component) and by thickness (k, m) of k functionals."""

    values: np.ndarray
    coordinates: np.ndarray
    thickness: np.ndarray

    def node_gradient(self, i: int, triangles: np.ndarray, n_nodes: int) -> np.ndarray:
        """The element coordinate derivatives of functional i summed to the nodes (n, 3)."""
        out = np.zeros((n_nodes, 3))
        np.add.at(out, triangles.reshape(-1), self.coordinates[i].reshape(-1, 3))
        return out


def to_local(stacked: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Element vectors (m, k, 18) in global components to the frames R: (m, k, 3, 6)."""
    m, k = stacked.shape[:2]
    # R v per 3-block: as rows, v^T R^T
    return (stacked.reshape(m, 6 * k, 3) @ R.transpose(0, 2, 1)).reshape(m, k, 3, 6)


def spin(local: np.ndarray, axis: int) -> np.ndarray:
    """e_axis x v for every 3-block v (translations, rotations) of local (m, k, 3, 6): the
    change of the element-frame components per unit omega_axis when R changes by W R, W v =
    omega x v."""
    out = np.zeros_like(local)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    for b in (0, 3):
        out[..., b + j] = local[..., b + i]
        out[..., b + i] = -local[..., b + j]
    return out


def frame_rates(R: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """d p / d X and omega(X) (each (3, m, corner, component)) of the element frames, in
    closed form: p = (x1, x2, y2) the local corner coordinates, omega the rate of the frame's
    rotation as the element-frame vectors see it (d v_local = omega x v_local), per unit
    motion of each corner coordinate. With d1 = X1 - X0, d2 = X2 - X0 and the frame's rows
    e1, e2, e3: dx1 = e1.dd1, dx2 = (y2 / x1) e2.dd1 + e1.dd2, dy2 = -(x2 / x1) e2.dd1 +
    e2.dd2; e1 turns by e2.dd1 / x1 about e3 and e3 by e3.dn / (x1 y2), dn = dd1 x d2 + d1 x
    dd2, so omega = (e3.(x2 dd1 - x1 dd2), y2 e3.dd1, 0) / (x1 y2) - (0, 0, e2.dd1 / x1)."""
    e1, e2, e3 = R[:, 0], R[:, 1], R[:, 2]
    x1, x2, y2 = xy[:, 1, 0, None], xy[:, 2, 0, None], xy[:, 2, 1, None]
    a2 = x1 * y2
    zero = np.zeros_like(e1)
    # gradients (m, 3) of each quantity with respect to d1 and d2
    grads = [(e1, zero), (y2 * e2 / x1, e1), (-x2 * e2 / x1, e2),  # x1, x2, y2
             (x2 * e3 / a2, -x1 * e3 / a2), (y2 * e3 / a2, zero), (-e2 / x1, zero)]  # omega
    out = np.empty((6, len(R), 3, 3))
    for q, (g1, g2) in enumerate(grads):
        out[q, :, 0], out[q, :, 1], out[q, :, 2] = -(g1 + g2), g1, g2
    return out[:3], out[3:]


def _params(xy: np.ndarray) -> np.ndarray:
    return np.stack([xy[:, 1, 0], xy[:, 2, 0], xy[:, 2, 1]])


def _xy(p: np.ndarray) -> np.ndarray:
    xy = np.zeros((p.shape[1], 3, 2))
    xy[:, 1, 0], xy[:, 2, 0], xy[:, 2, 1] = p
    return xy


def element_derivatives(model: ShellModel, section: Section, vectors: dict,
                        functionals: list[Functional], step: float = STEP
                        ) -> ElementDerivatives:
    """Values and element derivatives of ``functionals`` with the global vectors ``vectors``
    (name -> (ndof,)) held fixed; ``section``: its membrane and thickness rule (DKT bending)."""
    if section.bending != "dkt":
        raise ValueError("shell sensitivities: DKT bending only (the DKMT shear depends on t)")
    mat = model.material
    tri, m = model.triangles, model.n_elements
    Xe = model.nodes[tri]  # (m, corner, component)
    flat = np.arange(3 * m).reshape(m, 3)
    R0, xy0, area0 = element_frames(Xe.reshape(-1, 3), flat)
    dofs = (6 * tri[:, :, None] + np.arange(6)).reshape(m, 18)
    glob = {k: np.asarray(v, float)[dofs] for k, v in vectors.items()}
    stacked = np.stack(list(glob.values()), axis=1)  # (m, k, 18)
    zr, sums = section_rule(section)
    C, G = plane_stress_C(mat.E, mat.nu), mat.E / (2 * (1 + mat.nu))
    t0 = model.element_thickness()

    def context(ops, R):
        return Context(ops, glob, to_local(stacked, R), t0, (C, G), zr, sums)

    def evaluate(ctx):
        return np.stack([f(ctx) for f in functionals])

    ops0 = local_operators(xy0, area0, section.membrane, mat.nu)
    base = context(ops0, R0)
    values = evaluate(base)
    h = step * np.sqrt(2 * area0)  # (m,) the element's step
    p0 = _params(xy0)
    dp = []  # dPhi/dp_k at fixed R
    for k in range(3):
        f = []
        for sign in (1.0, -1.0):
            p = p0.copy()
            p[k] += sign * h
            ops = local_operators(_xy(p), 0.5 * p[0] * p[2], section.membrane, mat.nu)
            f.append(evaluate(Context(ops, glob, base.local, t0, (C, G), zr, sums)))
        dp.append((f[0] - f[1]) / (2 * h))
    # the frame's part: R changes by dR = W R0, W skew (omega), so the element-frame vectors
    # change by omega x v; dPhi/domega_k by central differences along e_k x v (angle ``step``)
    theta = np.full(m, step)
    dw = []
    for k in range(3):
        turn = base.with_local(spin(base.local, k))
        f = [evaluate(base.shifted(turn, sign * theta)) for sign in (1.0, -1.0)]
        dw.append((f[0] - f[1]) / (2 * step))
    dpdx, omega = frame_rates(R0, xy0)  # (3, m, corner, component) each
    coords = sum(np.asarray(dp[k])[:, :, None, None] * dpdx[k]
                 + np.asarray(dw[k])[:, :, None, None] * omega[k] for k in range(3))
    ht = THICKNESS_STEP * t0
    ft = {j: evaluate(base.with_thickness(t0 + j * ht)) for j in (-2, -1, 1, 2)}
    dt = (8 * (ft[1] - ft[-1]) - (ft[2] - ft[-2])) / (12 * ht)
    return ElementDerivatives(values, coords, dt)
