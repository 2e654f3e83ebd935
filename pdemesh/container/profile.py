"""A wall thickness that varies along the meridian: a few control values, a smooth profile
(``[model.thickness_profile]``; docs/theory.md, "Thermoformed walls: a thickness profile").

The profile is the natural cubic spline through the control points (s_i, t_i): s is the
fraction of the wall's meridian length from the base ring (s = 0) to the rim (s = 1), measured
along the mean meridian (``bands.meridian_speed``: the distance from the axis and the height,
averaged around), so a control point sits at the same physical place on every mesh and moves
with the wall when the shape changes. t(s) = sum_i N_i(s) t_i with the spline's cardinal basis
N_i, linear in the control values (their derivatives are the basis itself). Each element
takes t at its centroid's u; the mass integrates t(s(u)) over the continuous surface, and the
base disk, which the shell does not model, takes the profile's base value t(0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdemesh.container import bands
from pdemesh.errors import GeometryError

TABLE_U = 129  # u nodes of the s(u) table; cubic Hermite between them (error ~1e-12, tested)
TABLE_GAUSS = 8  # Gauss-Legendre points per table interval (a smooth integrand)
QUAD_U = 48  # Gauss-Legendre points along u of the mass integral (as measures.QUAD_U)
QUAD_V = 128  # trapezoid points around (as measures.QUAD_V)


@dataclass(frozen=True)
class ProfileSpec:
    """Control points of the thickness profile: ``at`` the fractions s_i of the meridian
    length (increasing, from 0 to 1 inclusive), ``values`` the start thicknesses t_i (m)."""

    at: tuple[float, ...]
    values: tuple[float, ...]

    def names(self) -> list[str]:
        """The design variable of each control value."""
        return [f"thickness_profile.{i}" for i in range(len(self.at))]

    def control_values(self, values: dict[str, float]) -> np.ndarray:
        """t_i (m) of a design: its variables where they are, else the file's values."""
        return np.array([values.get(n, t) for n, t in zip(self.names(), self.values,
                                                          strict=True)])

    def basis(self, s) -> np.ndarray:
        """(len(s), k) cardinal basis N_i(s) of the natural cubic spline through ``at``
        (k = 1: the constant; k = 2: linear)."""
        s = np.atleast_1d(np.asarray(s, float))
        k = len(self.at)
        if k == 1:
            return np.ones((len(s), 1))
        from scipy.interpolate import CubicSpline

        return CubicSpline(np.asarray(self.at), np.eye(k), bc_type="natural")(s)

    def thickness(self, s, values: dict[str, float]) -> np.ndarray:
        """t(s) (m) of a design at meridian fractions s: t_0 + sum_i N_i(s) (t_i - t_0),
        which is sum_i N_i t_i (the basis sums to 1) and gives equal control values back
        exactly, so a flat profile is the uniform wall bit for bit."""
        t = self.control_values(values)
        return t[0] + self.basis(s) @ (t - t[0])


class MeridianFraction:
    """s(u): the fraction of the mean meridian's length from the base ring to u, on one
    surface; a table at TABLE_U nodes (composite Gauss-Legendre) with cubic Hermite
    interpolation (its derivative, the meridian speed, is known at the nodes)."""

    def __init__(self, surface, axis):
        from scipy.interpolate import CubicHermiteSpline

        nodes = np.linspace(0.0, 1.0, TABLE_U)
        x, w = np.polynomial.legendre.leggauss(TABLE_GAUSS)
        h = np.diff(nodes)
        uq = (nodes[:-1, None] + 0.5 * (x + 1.0) * h[:, None]).ravel()
        speed_q = bands.meridian_speed(surface, axis, uq).reshape(len(h), TABLE_GAUSS)
        length = np.r_[0.0, np.cumsum(0.5 * h * (speed_q @ w))]
        self.length = float(length[-1])  # m, the mean meridian from base to rim
        speed = bands.meridian_speed(surface, axis, nodes)
        self._s = CubicHermiteSpline(nodes, length / self.length, speed / self.length)

    def __call__(self, u) -> np.ndarray:
        return self._s(np.clip(np.asarray(u, float), 0.0, 1.0))


def element_thickness(spec: ProfileSpec, values: dict, wall, fraction: MeridianFraction):
    """Thickness (m) of each element of ``wall`` (a SurfaceMesh): the profile at the meridian
    fraction of its centroid's u. GeometryError when the profile is not positive there."""
    u = wall.uv[wall.triangles, 0].mean(axis=1)
    t = spec.thickness(fraction(u), values)
    if not np.all(t > 0):
        i = int(np.argmin(t))
        raise GeometryError(f"the thickness profile reaches {t[i]:.3g} m at s = "
                            f"{float(fraction(u[i])):.3f} of the wall: not positive")
    return t


def profile_mass(spec: ProfileSpec, values: dict, surface, base_area: float,
                 fraction: MeridianFraction, density: float) -> float:
    """Mass (kg) of a wall of thickness t(s(u)) on the continuous surface (Gauss-Legendre x
    trapezoid, as the wall's area) and of the base disk of thickness t(0)."""
    xg, wg = np.polynomial.legendre.leggauss(QUAD_U)
    u, wu = 0.5 * (xg + 1.0), 0.5 * wg
    v = 2 * np.pi * np.arange(QUAD_V) / QUAD_V
    d = surface.evaluate_grid(u, v, derivatives=True)
    dA = np.linalg.norm(np.cross(d.Xu, d.Xv), axis=-1).sum(axis=1) * (2 * np.pi / QUAD_V)
    t = spec.thickness(fraction(u), values)
    t0 = float(spec.thickness(0.0, values)[0])
    return density * (float(wu @ (t * dA)) + t0 * base_area)


def thinnest(spec: ProfileSpec, values: dict, n: int = 201) -> float:
    """The smallest t(s) (m) of a design, sampled at n fractions."""
    return float(spec.thickness(np.linspace(0.0, 1.0, n), values).min())
