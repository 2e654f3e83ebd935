"""The Kreisselmeier-Steinhauser aggregate of element stresses as an adjoint functional.

One job: J = limit x KS(s_e / limit) over the selected elements, s_e an element's stress as the
native result reports it (``ShellResult.max_shear`` or ``von_mises``: the largest over its
3 Gauss points and the section's points, faces included). At the design the element's
largest point (g*, z*) is fixed, so dJ = sum_e w_e ds_e with w_e the KS weights
exp(rho (v_e - max v)) / sum (rho = 0: the true maximum, weight 1 at its element) and s_e
the measure of the plane stress sigma = C (eps_m + t z* kappa) at (g*, z*): linear in the
element dofs (the adjoint's right-hand side, exact) and in t, a function of the geometry
through the strain operators (``elements``). Stresses in Pa; docs/theory.md, "Design
sensitivities: the shell".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdemesh.shell.model import plane_stress_max_shear, plane_stress_von_mises
from pdemesh.shell.native.analysis.discretisation import Discretisation
from pdemesh.shell.sensitivity import Prepared
from pdemesh.shell.sensitivity.aggregate import ks, ks_weights
from pdemesh.shell.sensitivity.elements import Context

MEASURES = ("max_shear", "von_mises")


def measure_of(name: str, sig: np.ndarray) -> np.ndarray:
    """The stress measure ``name`` of plane stresses sig (..., 3) (Pa)."""
    f = plane_stress_max_shear if name == "max_shear" else plane_stress_von_mises
    return f(sig[..., 0], sig[..., 1], sig[..., 2])


def measure_derivative(name: str, sig: np.ndarray) -> np.ndarray:
    """d measure / d (sxx, syy, sxy) (..., 3) at plane stresses sig (..., 3) (the branch of
    the max shear's max(|s1 - s2|, |s1|, |s2|) that is largest)."""
    sxx, syy, sxy = sig[..., 0], sig[..., 1], sig[..., 2]
    if name == "von_mises":
        vm = plane_stress_von_mises(sxx, syy, sxy)
        return np.stack([2 * sxx - syy, 2 * syy - sxx, 6 * sxy], -1) / (2 * vm[..., None])
    c = 0.5 * (sxx + syy)
    r = np.sqrt((0.5 * (sxx - syy)) ** 2 + sxy**2)
    dc = np.broadcast_to([0.5, 0.5, 0.0], sig.shape)
    dr = np.stack([0.25 * (sxx - syy), -0.25 * (sxx - syy), sxy], -1) / r[..., None]
    s1, s2 = c + r, c - r
    branch = np.argmax(np.stack([s1 - s2, np.abs(s1), np.abs(s2)], -1), axis=-1)[..., None]
    return np.where(branch == 0, dr, np.where(branch == 1, 0.5 * np.sign(s1)[..., None] * (dc + dr),
                                              0.5 * np.sign(s2)[..., None] * (dc - dr)))


@dataclass(frozen=True)
class StressKS:
    """The output limit x KS_rho(s_e / limit) over the elements of ``mask`` (m,) bool, s_e the
    element's ``measure`` ("max_shear" or "von_mises"), limit (Pa)."""

    measure: str
    limit: float
    rho: float
    mask: np.ndarray

    def prepare(self, d: Discretisation, u: np.ndarray) -> Prepared:
        el, sec = d.el, d.sec
        e = el.strains(u)
        sig = sec.point_strains(e) @ sec.C.T  # (m, g, nz, 3) as the result's fields
        tau = measure_of(self.measure, sig)
        m, g, nz = tau.shape
        flat = tau.reshape(m, -1).argmax(axis=1)
        gi, zi = flat // nz, flat % nz
        rows = np.arange(m)
        s = tau[rows, gi, zi]
        sel = np.flatnonzero(self.mask)
        value = ks(s[sel] / self.limit, self.rho) * self.limit
        w = np.zeros(m)
        w[sel] = ks_weights(s[sel] / self.limit, self.rho)
        # d s_e / d u_e: C (B_m + z B_b) at the element's point, z = t zr
        dsig = measure_derivative(self.measure, sig[rows, gi, zi]) @ sec.C  # (m, 3)
        B = el.B[rows, gi]  # (m, 6, 18)
        z = sec.z[rows, zi]
        rhs_e = w[:, None] * (np.einsum("mi,mij->mj", dsig, B[:, :3])
                              + z[:, None] * np.einsum("mi,mij->mj", dsig, B[:, 3:]))
        return Prepared(value, d.asm.vector(rhs_e), {}, _StressFunctional(self.measure, w, gi,
                                                                          zi))


@dataclass(frozen=True)
class _StressFunctional:
    measure: str
    w: np.ndarray
    gi: np.ndarray
    zi: np.ndarray

    def __call__(self, ctx: Context) -> np.ndarray:
        em, kb = ctx.strains("u")
        rows = np.arange(len(self.w))
        z = ctx.t * ctx.zr[self.zi]
        sig = (em[rows, self.gi] + z[:, None] * kb[rows, self.gi]) @ ctx.C.T
        return self.w * measure_of(self.measure, sig)
