"""Wall thickness of a cup vacuum-formed into a female mould: the sticking-contact model
(``[model.forming]``; docs/theory.md, "Thermoformed walls: the forming model").

A sheet of gauge h0 clamped at the rim circle is drawn into an axisymmetric mould whose
inside is the cup's outer surface. The free part of the sheet has one thickness (uniform
biaxial thinning); sheet that touches the mould sticks and keeps the thickness it had then;
material is conserved. Three stages:

1. a spherical cap through the rim grows until it is tangent to the mould at the rim;
2. the contact circle runs down the wall; the free sheet is the spherical cap tangent to the
   wall at the contact circle (its centre on the axis, radius r / cos(beta), beta the wall's
   angle from the vertical), until the cap's pole reaches the base;
3. the free sheet is a toroidal fillet tangent to the wall and to the base, shrinking into
   the corner, until its radius reaches the mould's corner radius (the rest then lies on the
   mould's corner fillet at the last free thickness).

Each stage conserves h A + frozen area x its thickness, integrated by the implicit midpoint
rule on the wall's arc length (second order; the total over the part equals the sheet disk
within the rim to 1e-6 at the default sampling, tested). Lengths in m; thicknesses as ratios
of the gauge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdemesh.errors import GeometryError

SAMPLES = 4000  # arc-length steps along the wall (the midpoint rule's error ~ 1 / SAMPLES^2)


@dataclass(frozen=True)
class FormedWall:
    """Thickness ratios h / h0 of a formed part: ``wall`` at the samples of the mould's
    meridian (from the rim down, as given), ``base_r`` (m) and ``base`` on the flat base from
    the centre out, ``corner`` the ratio on the corner fillet (the last free sheet)."""

    wall: np.ndarray
    base_r: np.ndarray
    base: np.ndarray
    corner: float


def _angles(r, depth):
    """sin and cos of the wall's angle beta from the vertical along the meridian (beta > 0:
    the wall narrows downwards, the draft a female mould needs)."""
    dr, dz = np.gradient(r), np.gradient(depth)
    ds = np.hypot(dr, dz)
    return -dr / ds, dz / ds, ds


def _cap_area(r, sb, cb):
    """Area of the spherical cap below a contact circle of radius r, tangent to the wall."""
    rho = r / cb
    return 2 * np.pi * rho**2 * (1 - sb)


def _fillet(r, depth, sb, cb, base_depth):
    """Radius a, centre radius r_f and area of the toroidal fillet tangent to the wall at
    (r, depth) and to the base plane."""
    a = (base_depth - depth) / (1 - sb)
    rf = r - a * cb
    phi = 0.5 * np.pi - np.arcsin(sb)
    return a, rf, 2 * np.pi * a * (rf * phi + a * (1 - np.cos(phi)))


def vacuum_form(r, depth, corner_radius: float) -> FormedWall:
    """The sticking-contact forming of a mould with meridian (r, depth) (m; from the rim,
    depth 0, down to the base corner, depth H; r > 0), flat base at depth H. GeometryError
    for a mould the model cannot form: an undercut (r growing downwards), a mould so shallow
    that the first cap touches the base before the wall, or a corner radius the fillet
    never reaches."""
    r, depth = np.asarray(r, float), np.asarray(depth, float)
    # resample by arc length: the stages step along the wall
    s = np.r_[0.0, np.cumsum(np.hypot(np.diff(r), np.diff(depth)))]
    grid = np.linspace(0.0, s[-1], SAMPLES + 1)
    rr, zz = np.interp(grid, s, r), np.interp(grid, s, depth)
    sb, cb, _ = _angles(rr, zz)
    if np.any(sb < -1e-9) or np.any(cb <= 0):
        raise GeometryError("the wall has an undercut (it widens downwards): a female mould "
                            "cannot form and release it")
    H = zz[-1]
    pole = zz + rr / cb * (1 - sb)
    if pole[0] >= H:
        raise GeometryError("the mould is too shallow for the forming model (the free sheet "
                            "touches the base before the wall)")
    h = np.pi * rr[0] ** 2 / _cap_area(rr[0], sb[0], cb[0])  # stage 1, tangent at the rim
    wall = np.empty(len(grid))
    wall[0] = h
    area = _cap_area(rr[0], sb[0], cb[0])
    i = 0
    while i < len(grid) - 1 and pole[i + 1] < H:  # stage 2: the cap runs down the wall
        new = _cap_area(rr[i + 1], sb[i + 1], cb[i + 1])
        frozen = np.pi * (rr[i] + rr[i + 1]) * (grid[i + 1] - grid[i])
        h = h * (area - 0.5 * frozen) / (new + 0.5 * frozen)
        area, i = new, i + 1
        wall[i] = h
    base_r, base = [0.0], [h]
    _, rf, area = _fillet(rr[i], zz[i], sb[i], cb[i], H)
    while i < len(grid) - 1:  # stage 3: the fillet shrinks into the corner
        a2, rf2, new = _fillet(rr[i + 1], zz[i + 1], sb[i + 1], cb[i + 1], H)
        if a2 < corner_radius:
            break
        frozen = (np.pi * (rr[i] + rr[i + 1]) * (grid[i + 1] - grid[i])
                  + np.pi * (rf2**2 - rf**2))
        h = h * (area - 0.5 * frozen) / (new + 0.5 * frozen)
        rf, area, i = rf2, new, i + 1
        wall[i] = h
        base_r.append(rf)
        base.append(h)
    else:
        raise GeometryError("the forming model's corner fillet never reaches the mould's "
                            f"corner radius {corner_radius:g} m")
    wall[i + 1:] = h  # on the corner fillet: the last free thickness
    base_r.append(rr[-1])
    base.append(h)
    ratio = np.interp(s, grid, wall)  # back at the given samples
    return FormedWall(ratio, np.array(base_r), np.array(base), float(h))


def formed_mass(formed: FormedWall, r, depth, gauge: float, density: float) -> float:
    """Mass (kg) of the formed part by quadrature of its thickness (trapezoid on the wall
    samples and the base radii); the sheet disk within the rim, density gauge pi r_rim^2,
    to the model's conservation error."""
    r, depth = np.asarray(r, float), np.asarray(depth, float)
    ds = np.hypot(np.diff(r), np.diff(depth))
    f = formed.wall * r
    wall = np.sum(0.5 * (f[1:] + f[:-1]) * ds)
    g = formed.base * formed.base_r
    base = np.sum(0.5 * (g[1:] + g[:-1]) * np.diff(formed.base_r))
    return float(density * gauge * 2 * np.pi * (wall + base))


@dataclass(frozen=True)
class FormingSpec:
    """``[model.forming]``: the sheet ``gauge`` (m, the start value of the ``forming.gauge``
    variable) and the mould's ``corner_radius`` (m) where wall meets base."""

    gauge: float
    corner_radius: float = 1e-3

    def gauge_of(self, values: dict) -> float:
        return values.get("forming.gauge", self.gauge)


MERIDIAN_U = 801  # u samples of the design's mean meridian handed to the model


def design_meridian(surface, axis):
    """u (n,) from the rim down, and the mean meridian's r (distance from the axis) and depth
    below the rim (m) there (means taken around, as the bands' widths)."""
    u = np.linspace(1.0, 0.0, MERIDIAN_U)
    v = 2 * np.pi * np.arange(128) / 128
    X = np.asarray(surface.evaluate_grid(u, v))
    r = np.linalg.norm(X[..., :2] - np.asarray(axis, float), axis=-1).mean(axis=1)
    z = X[..., 2].mean(axis=1)
    return u, r, z[0] - z


def design_ratio(spec: FormingSpec, surface, axis):
    """(u from the rim down, h / gauge there) of a design formed into a mould of its shape."""
    u, r, depth = design_meridian(surface, axis)
    return u, vacuum_form(r, depth, spec.corner_radius).wall


def element_thickness(spec: FormingSpec, values: dict, wall, surface, axis) -> np.ndarray:
    """Thickness (m) of each element of ``wall``: gauge x the formed ratio at its centroid's
    u (linear between the 801 meridian samples)."""
    u, ratio = design_ratio(spec, surface, axis)
    uc = wall.uv[wall.triangles, 0].mean(axis=1)
    return spec.gauge_of(values) * np.interp(uc, u[::-1], ratio[::-1])
