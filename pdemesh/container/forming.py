"""Wall thickness of a cup vacuum-formed into a female mould: a contact model with slip
(``[model.forming]``; docs/theory.md, "Thermoformed walls: the forming model").

A sheet of gauge h0 clamped at the rim circle is drawn into an axisymmetric mould whose
inside is the cup's outer surface. The free part of the sheet has one thickness (uniform
biaxial thinning); sheet that touches the mould is held by it; material is conserved.
Three stages:

1. a spherical cap through the rim grows until it is tangent to the mould at the rim;
2. the contact circle runs down the wall; the free sheet is the spherical cap tangent to the
   wall at the contact circle (its centre on the axis, radius r / cos(beta), beta the wall's
   angle from the vertical), until the cap's pole reaches the base;
3. the free sheet is a toroidal fillet tangent to the wall and to the base, shrinking into
   the corner, until its radius reaches the mould's corner radius (the rest then lies on the
   mould's corner fillet at the last free thickness).

Sheet in contact slips a little: it takes a fixed fraction ``slip`` of the free sheet's
thinning strain (0: sticking contact, which keeps the thickness of first contact, the
idealised limit; ``[model.forming]``'s default :data:`SLIP` is calibrated against a typical
measured wall). Each stage conserves h A + the contact's material, integrated by the
implicit midpoint rule on the wall's arc length (second order; the total over the part
equals the sheet disk within the rim to 1e-4, tested). Lengths in m; thicknesses as ratios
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


class _Sheet:
    """The forming's running state: the free sheet's thickness ``h`` and area, the material
    in contact ``M`` (m^3 per unit gauge) and the log of the contact's thinning so far ``L``
    (the contact region thins by q^slip when the free sheet thins by q)."""

    def __init__(self, h: float, area: float, slip: float):
        self.h, self.area, self.slip, self.M, self.L = h, area, slip, 0.0, 0.0

    def advance(self, new_area: float, frozen: float) -> None:
        """The free sheet's area becomes ``new_area`` and an area ``frozen`` touches the
        mould: conservation h A + M = h' A' + M q^slip + frozen (h + h') / 2, q = h' / h,
        solved for q by Newton's method from the sticking value (slip 0: one step, exact)."""
        a, m, f, k = self.area, self.M / self.h, frozen, self.slip
        q = (a - 0.5 * f) / (new_area + 0.5 * f)
        for _ in range(MAX_NEWTON if k else 0):
            g = q * new_area + m * q**k + 0.5 * f * (1 + q) - a - m
            dq = g / (new_area + m * k * q ** (k - 1) + 0.5 * f)
            q -= dq
            if abs(dq) <= 1e-15 * q:
                break
        self.M = self.M * q**k + f * self.h * (1 + q) / 2
        self.L += k * np.log(q)
        self.h, self.area = self.h * q, new_area


MAX_NEWTON = 50  # Newton steps of one conservation update (quadratic: 4-6 are taken)


def vacuum_form(r, depth, corner_radius: float, slip: float = 0.0, *,
                undercut: bool = False) -> FormedWall:
    """The forming of a mould with meridian (r, depth) (m; from the rim, depth 0, down to
    the base corner, depth H; r > 0), flat base at depth H. ``slip`` in [0, 1): the fraction
    of the free sheet's thinning strain that sheet in contact still takes (0: sticking
    contact; docs/theory.md, "Thermoformed walls: the forming model"). GeometryError for a
    mould the model cannot form: an undercut (r growing downwards), a mould so shallow
    that the first cap touches the base before the wall, or a corner radius the fillet
    never reaches. ``undercut=True`` forms an undercut wall as if its negative draft angles
    were 0 (a continuous extension for an optimiser whose draft constraint rejects such a
    design; docs/theory.md, "The draft angle"); a wall turning back up is refused always."""
    r, depth = np.asarray(r, float), np.asarray(depth, float)
    # resample by arc length: the stages step along the wall
    s = np.r_[0.0, np.cumsum(np.hypot(np.diff(r), np.diff(depth)))]
    grid = np.linspace(0.0, s[-1], SAMPLES + 1)
    rr, zz = np.interp(grid, s, r), np.interp(grid, s, depth)
    sb, cb, _ = _angles(rr, zz)
    if undercut and np.all(cb > 0):
        cb = np.where(sb < 0, 1.0, cb)
        sb = np.maximum(sb, 0.0)
    if np.any(sb < -1e-9) or np.any(cb <= 0):
        raise GeometryError("the wall has an undercut (it widens downwards): a female mould "
                            "cannot form and release it")
    H = zz[-1]
    pole = zz + rr / cb * (1 - sb)
    if pole[0] >= H:
        raise GeometryError("the mould is too shallow for the forming model (the free sheet "
                            "touches the base before the wall)")
    cap = _cap_area(rr[0], sb[0], cb[0])
    sheet = _Sheet(np.pi * rr[0] ** 2 / cap, cap, slip)  # stage 1, tangent at the rim
    wall, logs = np.empty(len(grid)), np.zeros(len(grid))
    wall[0] = sheet.h
    i = 0
    while i < len(grid) - 1 and pole[i + 1] < H:  # stage 2: the cap runs down the wall
        sheet.advance(_cap_area(rr[i + 1], sb[i + 1], cb[i + 1]),
                      np.pi * (rr[i] + rr[i + 1]) * (grid[i + 1] - grid[i]))
        i += 1
        wall[i], logs[i] = sheet.h, sheet.L
    base_r, base, base_logs = [0.0], [sheet.h], [sheet.L]
    _, rf, sheet.area = _fillet(rr[i], zz[i], sb[i], cb[i], H)
    while i < len(grid) - 1:  # stage 3: the fillet shrinks into the corner
        a2, rf2, new = _fillet(rr[i + 1], zz[i + 1], sb[i + 1], cb[i + 1], H)
        if a2 < corner_radius:
            break
        sheet.advance(new, np.pi * (rr[i] + rr[i + 1]) * (grid[i + 1] - grid[i])
                      + np.pi * (rf2**2 - rf**2))
        rf, i = rf2, i + 1
        wall[i], logs[i] = sheet.h, sheet.L
        base_r.append(rf)
        base.append(sheet.h)
        base_logs.append(sheet.L)
    else:
        raise GeometryError("the forming model's corner fillet never reaches the mould's "
                            f"corner radius {corner_radius:g} m")
    wall[i + 1:], logs[i + 1:] = sheet.h, sheet.L  # on the corner fillet: the last free sheet
    wall *= np.exp(sheet.L - logs)  # the thinning in contact since each point touched
    base = np.array(base) * np.exp(sheet.L - np.array(base_logs))
    ratio = np.interp(s, grid, wall)  # back at the given samples
    return FormedWall(ratio, np.array(base_r + [rr[-1]]), np.r_[base, sheet.h],
                      float(sheet.h))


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


# The contact's slip calibrated against the typical wall of a cup vacuum-formed without plug
# assist at a depth to diameter of 1:1 (upper sidewall 0.55 of the gauge, lower 0.40, base
# corner 0.28, base centre 0.38): the least-squares fit of the last three relative to the
# upper sidewall, on a 68 mm deep mould of rim radius 34 mm, base radius 30 mm and a 1 mm
# corner (tests/test_forming.py; docs/theory.md, "Thermoformed walls: the forming model").
SLIP = 0.25


@dataclass(frozen=True)
class FormingSpec:
    """``[model.forming]``: the sheet ``gauge`` (m, the start value of the ``forming.gauge``
    variable), the mould's ``corner_radius`` (m) where wall meets base, the contact's
    ``slip`` (default :data:`SLIP`, the calibrated value; 0: sticking contact) and
    ``draft_min`` (deg, or None): the least draft angle of the wall the mould needs to
    release the part, a constraint on :func:`draft_ks` when given."""

    gauge: float
    corner_radius: float = 1e-3
    slip: float = SLIP
    draft_min: float | None = None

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
    return u, vacuum_form(r, depth, spec.corner_radius, spec.slip,
                          undercut=spec.draft_min is not None).wall


def element_thickness(spec: FormingSpec, values: dict, wall, surface, axis) -> np.ndarray:
    """Thickness (m) of each element of ``wall``: gauge x the formed ratio at its centroid's
    u (linear between the 801 meridian samples)."""
    u, ratio = design_ratio(spec, surface, axis)
    uc = wall.uv[wall.triangles, 0].mean(axis=1)
    return spec.gauge_of(values) * np.interp(uc, u[::-1], ratio[::-1])


# The KS bound of the draft angle: below the least sampled angle by at most
# ln(MERIDIAN_U) / DRAFT_RHO = 1.7e-3 rad (0.096 deg), smooth on the scale of 1 / DRAFT_RHO.
DRAFT_RHO = 4000.0  # 1/rad


def draft_angles(r, depth) -> np.ndarray:
    """The wall's draft angle beta (rad) from the vertical at each sample of the meridian
    (r, depth) (m; from the rim down): beta > 0 where the wall narrows downwards, as a female
    mould needs to release the part; beta < 0 is an undercut."""
    sb, cb, _ = _angles(np.asarray(r, float), np.asarray(depth, float))
    return np.arctan2(sb, cb)


def draft_ks(beta: np.ndarray, rho: float = DRAFT_RHO) -> float:
    """The Kreisselmeier-Steinhauser lower bound of the angles ``beta`` (rad):
    -log(sum exp(-rho beta)) / rho, within ln(len(beta)) / rho below their minimum."""
    b = np.asarray(beta, float)
    low = float(b.min())
    return low - float(np.log(np.sum(np.exp(-rho * (b - low))))) / rho


def design_draft(surface, axis) -> tuple[float, float]:
    """(least draft angle, its KS bound) (rad) of the design's mean meridian."""
    _, r, depth = design_meridian(surface, axis)
    beta = draft_angles(r, depth)
    return float(beta.min()), draft_ks(beta)
