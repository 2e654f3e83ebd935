"""Volume and areas of the container from the continuous PDE surface, by quadrature
(docs/theory.md, "The container problem").

The volume enclosed by the base disk, the wall and the rim plane follows from the divergence
theorem with F = (0, 0, z): V = -int_wall z n_z dA + z1 A(rim) - z0 A(base), with A the
projected areas of the planar boundary curves. Gauss-Legendre along u, the periodic trapezoid
rule around v: both spectrally accurate on the smooth wall.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdemesh.curves import first_crossing
from pdemesh.errors import GeometryError

QUAD_U = 48  # Gauss-Legendre points along u (volume, areas): spectrally converged, see tests
QUAD_V = 128  # trapezoid points around v (exact for the low modes of the cup)


@dataclass(frozen=True)
class Measures:
    volume: float  # m^3, enclosed by base disk, wall and rim plane
    wall_area: float  # m^2
    base_area: float  # m^2
    min_radius: float  # m, smallest distance of the wall from the axis


def measure(surface, p0, p1) -> Measures:
    """Volume and areas of the container from the continuous surface (Gauss x trapezoid).

    Raises GeometryError when the wall folds (normal flips), is singular, crosses itself
    (a ring, seen from above) or reaches the axis.
    """
    xg, wg = np.polynomial.legendre.leggauss(QUAD_U)
    u = 0.5 * (xg + 1.0)
    wu = 0.5 * wg
    v = 2 * np.pi * np.arange(QUAD_V) / QUAD_V
    wv = 2 * np.pi / QUAD_V
    full = surface.evaluate_grid(np.r_[0.0, u, 1.0], v, derivatives=True)
    n_full = np.cross(full.Xu, full.Xv)  # (nu + 2, nv, 3), boundary rows included for checks
    check_regular(n_full, np.r_[0.0, u, 1.0])
    check_rings(full.X, np.r_[0.0, u, 1.0])
    X = full.X[1:-1]
    n = n_full[1:-1]
    A_rim, A_base = p1.projected_area(), p0.projected_area()
    orient = np.sign(A_rim) or 1.0  # +1 when v runs counter-clockwise seen from +z
    z0, z1 = float(p0.samples[:, 2].mean()), float(p1.samples[:, 2].mean())
    axis = 0.5 * (p0.centroid[:2] + p1.centroid[:2])
    r = np.linalg.norm(full.X[..., :2] - axis, axis=-1)
    if r.min() <= 1e-3 * r.max():
        raise GeometryError("the wall reaches the axis")
    wall_z = float(np.einsum("u,uv->", wu, X[..., 2] * n[..., 2]) * wv)
    volume = orient * (-wall_z + z1 * A_rim - z0 * A_base)
    area = float(np.einsum("u,uv->", wu, np.linalg.norm(n, axis=-1)) * wv)
    return Measures(volume, area, abs(A_base), float(r.min()))


def check_regular(n: np.ndarray, u: np.ndarray) -> None:
    """GeometryError where the parameterisation folds: Xu x Xv vanishes or flips between grid
    neighbours (a smooth PDE surface turns its normal by a few degrees per grid step)."""
    norm = np.linalg.norm(n, axis=-1)
    if norm.min() <= 1e-9 * norm.mean():
        i = np.unravel_index(np.argmin(norm), norm.shape)[0]
        raise GeometryError(f"the wall is singular (Xu x Xv = 0) near u = {u[i]:.3f}")
    unit = n / norm[..., None]
    along = np.einsum("uvi,uvi->uv", unit[1:], unit[:-1])
    around = np.einsum("uvi,uvi->uv", unit, np.roll(unit, -1, axis=1))
    if along.min() < 0 or around.min() < 0:
        i = np.unravel_index(np.argmin(along), along.shape)[0] if along.min() < 0 else \
            np.unravel_index(np.argmin(around), around.shape)[0]
        raise GeometryError(f"the wall folds over itself near u = {u[i]:.3f}")


RING_STEP = 4  # every RING_STEP-th quadrature ring (and the rim) is tested for self-crossing


def check_rings(X: np.ndarray, u: np.ndarray) -> None:
    """GeometryError where a ring of the wall X (nu, nv, 3), projected on the xy-plane,
    crosses itself: the wall passes through itself (deep flutes whose crests overlap; a
    harmonic larger than the radius). Rings whose polygon is simple, as every star-shaped
    section is, pass."""
    for i in [*range(0, len(u), RING_STEP), len(u) - 1]:
        hit = first_crossing(X[i, :, :2])
        if hit is not None:
            raise GeometryError(f"the wall crosses itself near u = {u[i]:.3f} (its ring there "
                                "intersects itself)")
