"""The KS bound over linear buckling factors as an adjoint functional.

One job: F = -lambda_1 KS_rho(-lambda / lambda_1) over the computed factors of K phi = lambda G
phi (G = -K_g(u), u the linear pre-buckling state K u = f). For a simple factor,
d lambda = phi^T (dK - lambda dG) phi / (phi^T G phi) = phi^T (dK + lambda dK_g) phi / gamma,
gamma = phi^T G phi > 0, whatever the scaling of phi. K_g depends on the design directly
(element geometry, thickness) and through u: the second part is the pre-buckling adjoint term,
one solve K psi = sum_j a_j lambda_j d(phi_j^T K_g phi_j)/du for the whole aggregate (K_g is
linear in the membrane forces, hence in u: the right-hand side is exact), a_j = (dF/dlambda_j)
/ gamma_j. Factors closer than ``CLUSTER`` (relative) count as one repeated factor: their
dF/dlambda are averaged, so that the gradient is the (basis independent) one of the cluster's
trace, and equals the central differences of F in any direction (docs/theory.md, "Design
sensitivities: the shell"). Factors dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdemesh.shell.native.analysis.discretisation import Discretisation
from pdemesh.shell.native.elements.geometric import shape_gradients
from pdemesh.shell.sensitivity import Prepared
from pdemesh.shell.sensitivity.aggregate import factor_ks, factor_ks_weights
from pdemesh.shell.sensitivity.elements import Context, corner_quadratic

CLUSTER = 1e-7  # factors within this relative gap are one repeated factor (the eigensolver's
# modes of a numerically double factor are an arbitrary basis of its plane; tol 1e-10)
NEGLIGIBLE = 1e-13  # dF/dlambda_j below this fraction of the largest: the mode is left out


def cluster_average(lam: np.ndarray, c: np.ndarray, tol: float = CLUSTER) -> np.ndarray:
    """c with its entries averaged over each run of factors within ``tol`` of the previous."""
    out = np.asarray(c, float).copy()
    start = 0
    for j in range(1, len(lam) + 1):
        if j == len(lam) or lam[j] - lam[j - 1] > tol * abs(lam[j - 1]):
            out[start:j] = out[start:j].mean()
            start = j
    return out


@dataclass(frozen=True)
class BucklingKS:
    """The output F = -lambda_1 KS_rho(-lambda / lambda_1) of the factors ``load_factors`` (k,)
    (ascending, positive) and their modes ``modes`` (k, n, 6) of the model's reference load."""

    load_factors: np.ndarray
    modes: np.ndarray
    rho: float

    def prepare(self, d: Discretisation, u: np.ndarray) -> Prepared:
        el = d.el
        lam = np.asarray(self.load_factors, float)
        c = cluster_average(lam, factor_ks_weights(lam, self.rho))
        value = factor_ks(lam, self.rho)
        # modes whose weight is below round-off of the largest (KS: exp(-rho gap)) add nothing
        keep = np.abs(c) > NEGLIGIBLE * np.abs(c).max()
        lam, c = lam[keep], c[keep]
        phi = np.asarray(self.modes, float)[keep].reshape(len(lam), -1)
        phi = np.where(d.free_mask, phi, 0.0)
        N = el.t[:, None] * (el.strains(u)[..., :3].mean(axis=1) @ d.sec.C.T)  # (m, 3)
        grad = shape_gradients(el.xy, el.area)
        q = [corner_quadratic(grad, p[el.dofs]) for p in phi]  # (m, 3) each
        gamma = np.array([-np.sum(el.area * np.einsum("mi,mi->m", N, qj)) for qj in q])
        a = c / gamma
        qa = sum(aj * lj * qj for aj, lj, qj in zip(a, lam, q, strict=True))
        # d(sum_j a_j lambda_j phi_j^T K_g phi_j)/du_e = A t mean_g(B_m)^T C qa
        Bm = el.B[:, :, :3].mean(axis=1)  # (m, 3, 18)
        rhs_e = (el.area * el.t)[:, None] * np.einsum("mij,mi->mj", Bm, qa @ d.sec.C)
        names = [f"mode:{j}" for j in range(len(lam))]
        return Prepared(value, d.asm.vector(rhs_e),
                        dict(zip(names, phi, strict=True)), _BucklingFunctional(names, a, lam))


@dataclass(frozen=True)
class _BucklingFunctional:
    names: list
    a: np.ndarray
    lam: np.ndarray

    def __call__(self, ctx: Context) -> np.ndarray:
        N = ctx.membrane_force("u")
        out = 0.0
        for name, aj, lj in zip(self.names, self.a, self.lam, strict=True):
            out = out + aj * (ctx.stiffness_form(name, name) + lj * ctx.geometric_form(N, name))
        return out
