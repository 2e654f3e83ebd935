"""Design sensitivities of the container, the geometry side (docs/theory.md, "Design
sensitivities: the geometry").

On the study's fixed (u, v) mesh a design x moves the nodes X_i = X(u_i(x), v_i; x): the PDE
surface is linear in its boundary data (:meth:`PDESurface.from_boundary_data`), the data are
linear in the curve samples and in s, t, and the samples are affine in each transform field.
So dX/dx_j at fixed (u, v) is the surface of the derivative data, evaluated at the nodes; the
smoothing parameter ``a`` (not linear) by a fourth-order central difference of the surface.
The band-edge rows move with the design (:func:`pdemesh.surfacemesh.move_knots`); their u
derivative follows from the edge equation arc length = width by the implicit function
theorem, and adds X_u du/dx. Mass and volume are differentiated through the same
quadratures that compute them (:mod:`pdemesh.container.measures`, :mod:`~.bands`).

Units: each gradient in the output's unit per the variable's own unit (m, degrees, -).
Shell outputs (stress and buckling KS bounds) come from :mod:`pdemesh.container.sensitivities`
(node and thickness gradients of the shell) chained with dX/dx and dt/dx here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdemesh.container import bands, measures
from pdemesh.geometry import CURVE_NAMES, build_curves, surface_options
from pdemesh.surface import PDESurface, boundary_data, evaluate_stack

A_STEP = 1e-3  # relative step of a's 4th-order central difference: h^4 ~ 1e-12, eps/h ~ 1e-13
GEOMETRY_OUTPUTS = ("mass", "volume", "wall_area", "base_area")


class _Combination:
    """A weighted sum of surfaces with the evaluation methods the sensitivities use."""

    def __init__(self, terms):
        self.terms = list(terms)  # (weight, PDESurface)

    def evaluate(self, u, v):
        return sum(w * s.evaluate(u, v) for w, s in self.terms)

    def evaluate_grid(self, u, v, *, derivatives=False):
        parts = [(w, s.evaluate_grid(u, v, derivatives=derivatives)) for w, s in self.terms]
        if derivatives == "first":
            return tuple(sum(w * p[k] for w, p in parts) for k in range(3))
        if derivatives:
            from pdemesh.surface import SurfaceDerivatives

            fields = ("X", "Xu", "Xv", "Xuu", "Xuv", "Xvv")
            return SurfaceDerivatives(*(sum(w * getattr(p, f) for w, p in parts)
                                        for f in fields))
        return sum(w * p for w, p in parts)


@dataclass(frozen=True)
class GeometrySensitivity:
    """d(geometry)/dx of one design: per variable of the full design vector, the surface of
    the derivative (None: the variable does not move the wall) and d(curve samples)/dx."""

    names: tuple[str, ...]
    surfaces: tuple  # per variable: dX/dx_j as a surface (m per unit of x_j), or None
    curves: dict  # curve name -> (n_vars, M, 3) d samples / dx

    def moving(self) -> list[int]:
        return [j for j, s in enumerate(self.surfaces) if s is not None]


def curve_derivatives(cfg, values: dict, names) -> dict[str, np.ndarray]:
    """{curve: (n_vars, M, 3)} derivatives of each boundary curve's samples (m per unit):
    ``geometry.curve_sample_derivative`` for every curve variable (transform fields,
    harmonic amplitudes, superellipse exponent and aspect), zero for the others."""
    from pdemesh.geometry import curve_sample_derivative

    out = {c: np.zeros((len(names), *cfg.curves[c].curve.samples.shape)) for c in CURVE_NAMES}
    for j, name in enumerate(names):
        if name.partition(".")[0] not in CURVE_NAMES:
            continue
        curve, d = curve_sample_derivative(cfg, values, name)
        out[curve][j] = d
    return out


def geometry_sensitivity(cfg, values: dict, names) -> GeometrySensitivity:
    """The derivative surfaces of design ``values`` w.r.t. every variable in ``names``.

    cfg: the GeometryConfig. Curve fields and s0 s1 t0 t1 exactly (linear); ``a`` by
    (8 (S(a+h) - S(a-h)) - (S(a+2h) - S(a-2h))) / 12h with h = A_STEP a."""
    names = tuple(names)
    opts = surface_options(cfg, values)
    curves = build_curves(cfg, values)
    samples = [curves[c].samples for c in CURVE_NAMES]
    dcurves = curve_derivatives(cfg, values, names)
    n_max = (samples[0].shape[0] - 1) // 2
    modes = n_max if opts["modes"] is None else opts["modes"]
    surf = []
    for j, name in enumerate(names):
        if name == "a":
            surf.append(_a_derivative(curves, opts))
            continue
        if name in ("s0", "s1", "t0", "t1"):
            data = np.zeros((samples[0].shape[0], 6, 3))
            p0, d0, c0, p1, d1, c1 = samples
            row = {"s0": (1, d0 - p0), "t0": (2, p0 - 2 * d0 + c0), "s1": (4, p1 - d1),
                   "t1": (5, p1 - 2 * d1 + c1)}[name]
            data[:, row[0]] = row[1]
        elif any(np.any(dcurves[c][j]) for c in CURVE_NAMES):
            data = boundary_data(*(dcurves[c][j] for c in CURVE_NAMES), s=opts["s"],
                                 t=opts["t"])
        else:
            surf.append(None)
            continue
        surf.append(PDESurface.from_boundary_data(data, a=opts["a"], modes=modes,
                                                  remainder=opts["remainder"]))
    return GeometrySensitivity(names, tuple(surf), dcurves)


def _a_derivative(curves, opts) -> _Combination:
    a = opts["a"]
    h = A_STEP * a

    def at(k):
        return PDESurface.from_curves(*(curves[c] for c in CURVE_NAMES), **{**opts, "a": a + k * h})

    w = 1.0 / (12.0 * h)
    return _Combination([(8 * w, at(1)), (-8 * w, at(-1)), (-w, at(2)), (w, at(-2))])


# ----------------------------------------------------------------------------------------------
# Band edges and node motion
# ----------------------------------------------------------------------------------------------


def _axis_derivative(sens: GeometrySensitivity) -> np.ndarray:
    """(n_vars, 2) d(axis xy)/dx, the axis being the mean of the p0 and p1 centroids."""
    return 0.5 * (sens.curves["p0"].mean(axis=1) + sens.curves["p1"].mean(axis=1))[:, :2]


def _speed_terms(surface, axis, u):
    """Pieces of the mean meridian speed at u: rel, r, Xu (grids) and R_u, Z_u, speed."""
    X, Xu, _ = surface.evaluate_grid(np.atleast_1d(u), bands._v(), derivatives="first")
    rel = X[..., :2] - axis
    r = np.linalg.norm(rel, axis=-1)
    r_u = np.einsum("uvi,uvi->uv", rel, Xu[..., :2]) / r
    Ru, Zu = r_u.mean(axis=1), Xu[..., 2].mean(axis=1)
    return rel, r, Xu, Ru, Zu, np.hypot(Ru, Zu)


def _speed_derivative(terms, dsurf, daxis, u) -> np.ndarray:
    """d speed/dx_j at u (the derivative surface dsurf, d axis daxis)."""
    rel, r, Xu, Ru, Zu, speed = terms
    drel = -np.asarray(daxis)[None, None, :] * np.ones_like(rel)
    dXu = np.zeros_like(Xu)
    if dsurf is not None:
        dX, dXu, _ = dsurf.evaluate_grid(np.atleast_1d(u), bands._v(), derivatives="first")
        drel = drel + dX[..., :2]
    dot = np.einsum("uvi,uvi->uv", rel, Xu[..., :2])
    ddot = np.einsum("uvi,uvi->uv", drel, Xu[..., :2]) + np.einsum("uvi,uvi->uv", rel,
                                                                    dXu[..., :2])
    dr = np.einsum("uvi,uvi->uv", rel, drel) / r
    dr_u = (ddot - dot * dr / r) / r
    return (Ru * dr_u.mean(axis=1) + Zu * dXu[..., 2].mean(axis=1)) / speed


def edge_derivatives(spec, design, u_edges: dict, sens: GeometrySensitivity) -> dict:
    """{band: (n_vars,) du_e/dx} of the band edges: s(u_e; x) = width, so
    du_e/dx = -(ds/dx)/(ds/du_e), with ds/du_e = +-speed(u_e)."""
    axis = bands.axis_of(design)
    daxis = _axis_derivative(sens)
    out = {}
    for name, (u0, u1) in bands.spans(u_edges).items():
        ue = u_edges[name]
        uq, wq = bands._gauss(u0, u1, bands.QUAD_U)
        terms = _speed_terms(design.surface, axis, uq)
        edge_speed = _speed_terms(design.surface, axis, ue)[-1][0]
        sign = 1.0 if name == "base_band" else -1.0  # ds/du_e
        d = np.zeros(len(sens.names))
        for j in range(len(sens.names)):
            if sens.surfaces[j] is None and not np.any(daxis[j]):
                continue
            d[j] = -(wq @ _speed_derivative(terms, sens.surfaces[j], daxis[j], uq)) / (
                sign * edge_speed)
        out[name] = d
    return out


def knot_weights(base_u: np.ndarray, old: np.ndarray) -> np.ndarray:
    """(n_nodes, n_knots) du_i/d(knot position) of the piecewise linear map of move_knots
    (knots old -> new, 0 and 1 fixed), at the base mesh's node u (base_u)."""
    grid = np.r_[0.0, old, 1.0]
    k = np.clip(np.searchsorted(grid, base_u, side="right") - 1, 0, len(grid) - 2)
    lam = (base_u - grid[k]) / (grid[k + 1] - grid[k])
    W = np.zeros((base_u.size, len(grid)))
    rows = np.arange(base_u.size)
    W[rows, k] = 1.0 - lam
    W[rows, k + 1] += lam
    return W[:, 1:-1]


def node_motion(model, design, wall, u_edges: dict, sens: GeometrySensitivity) -> np.ndarray:
    """(n_nodes, 3, n_vars) dX/dx of the wall mesh's nodes (ShellModel.nodes order)."""
    uv = wall.uv
    out = np.zeros((uv.shape[0], 3, len(sens.names)))
    linear = [j for j in sens.moving() if isinstance(sens.surfaces[j], PDESurface)
              and sens.surfaces[j]._remainder is None]
    if linear:  # one mode basis for all of them
        stack = evaluate_stack([sens.surfaces[j] for j in linear], uv[:, 0], uv[:, 1])
        out[:, :, linear] = stack.transpose(1, 2, 0)
    for j in set(sens.moving()) - set(linear):
        out[:, :, j] = sens.surfaces[j].evaluate(uv[:, 0], uv[:, 1])
    if model.base_mesh.knot_rows and u_edges:
        from pdemesh.surfacemesh import knot_u

        W = knot_weights(model.base_mesh.uv[:, 0], knot_u(model.base_mesh))
        de = edge_derivatives(model.spec, design, u_edges, sens)
        du = W @ np.array([de[b] for b in u_edges])  # (n_nodes, n_vars)
        Xu = design.surface.first_derivatives(uv[:, 0], uv[:, 1])[1]
        out += Xu[:, :, None] * du[:, None, :]
    return out


# ----------------------------------------------------------------------------------------------
# Thickness, mass and volume
# ----------------------------------------------------------------------------------------------


def thickness_derivatives(model, values: dict, names) -> tuple[np.ndarray, dict]:
    """(n_vars,) d(wall thickness)/dx and {band: (n_vars,)} d(band thickness)/dx (with a
    forming model the "thickness" output is the sheet gauge)."""
    cfg = model.cfg
    dt = np.zeros(len(names))
    for j, n in enumerate(names):
        if n in ("thickness", "forming.gauge"):
            dt[j] = values.get("thickness_scale", 1.0)
        elif n == "thickness_scale":
            dt[j] = values.get("thickness", cfg.model.thickness)
    dband = {b: np.array([1.0 if n == f"{b}.thickness" else 0.0 for n in names])
             for b in model.bands}
    return dt, dband


FORMING_STEP = 1e-6  # central-difference step of the forming model (x max(1, |x|))


def formed_thickness_derivative(model, x: np.ndarray, wall, thickness: np.ndarray,
                                gauge: float) -> np.ndarray:
    """(n_elements, n_vars) d(element thickness)/dx of a vacuum-formed wall, t_e = gauge x
    ratio(u_e; shape), from the design's element ``thickness`` (m) and sheet ``gauge`` (m):
    exact in the gauge (ratio_e = t_e / gauge), by central differences of the forming model
    alone in every other variable (steps FORMING_STEP x max(1, |x_j|); the forming model is
    cheap beside the shell, and its derivative at these steps agrees to 1e-6 with ten times
    larger ones, tests/test_design_gradients.py)."""
    from pdemesh.container import forming

    spec = model.spec.forming
    uc = wall.uv[wall.triangles, 0].mean(axis=1)

    def ratio(xv):
        d = model.design(xv)
        u, r = forming.design_ratio(spec, d.surface, bands.axis_of(d))
        return np.interp(uc, u[::-1], r[::-1])

    out = np.zeros((len(uc), len(model.names)))
    for j, name in enumerate(model.names):
        if name == "forming.gauge":
            out[:, j] = np.asarray(thickness, float) / gauge
            continue
        h = FORMING_STEP * max(1.0, abs(float(x[j])))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        out[:, j] = gauge * (ratio(xp) - ratio(xm)) / (2 * h)
    return out


def draft_derivatives(model, x: np.ndarray) -> dict:
    """{"min_draft", "min_draft_ks": (n_vars,)} d(draft angle)/dx (rad per variable unit) of
    a formed wall, by central differences of the mean meridian alone (steps FORMING_STEP x
    max(1, |x_j|), as :func:`formed_thickness_derivative`; the sheet gauge does not move the
    meridian). The least angle's derivative is that of its sample, one-sided where two
    samples tie (a kink of the minimum; the KS bound is the smooth one)."""
    from pdemesh.container import forming

    def drafts(xv):
        d = model.design(xv)
        return np.array(forming.design_draft(d.surface, bands.axis_of(d)))

    out = np.zeros((2, len(model.names)))
    for j, name in enumerate(model.names):
        if name == "forming.gauge":
            continue
        h = FORMING_STEP * max(1.0, abs(float(x[j])))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        out[:, j] = (drafts(xp) - drafts(xm)) / (2 * h)
    return {"min_draft": out[0], "min_draft_ks": out[1]}


def element_thickness_derivative(model, values: dict, n_elements: int, names) -> np.ndarray:
    """(n_elements, n_vars) d(element thickness)/dx, the band masks fixed (a uniform wall
    with bands; a formed wall: :func:`formed_thickness_derivative`)."""
    dt, dband = thickness_derivatives(model, values, names)
    out = np.tile(dt, (n_elements, 1))
    for name, mask in model.bands.items():
        out[mask] = dband[name]
    return out


def _projected_area_derivative(samples: np.ndarray, dsamples: np.ndarray) -> np.ndarray:
    """(n_vars,) derivative of Curve.projected_area (bilinear in the xy samples)."""
    M = samples.shape[0]
    F = np.fft.rfft(samples[:, :2], axis=0) / M
    dF = np.fft.rfft(dsamples[:, :, :2], axis=1) / M  # (n_vars, K, 2)
    n = np.arange(F.shape[0])
    if M % 2 == 0:
        F, dF, n = F[:-1], dF[:, :-1], n[:-1]
    term = np.conj(dF[..., 0]) * F[None, :, 1] + np.conj(F[None, :, 0]) * dF[..., 1]
    return -4 * np.pi * np.imag(term) @ n


def _wall_integrals(surface, sens: GeometrySensitivity, u, wu, v, wv):
    """Per variable, d/dx of int |n| and of int z n_z over the grid u x v (n = Xu x Xv)."""
    X, Xu, Xv = surface.evaluate_grid(u, v, derivatives="first")
    n = np.cross(Xu, Xv)
    norm = np.linalg.norm(n, axis=-1)
    W = np.outer(wu, np.full(len(v), wv))
    d_area = np.zeros(len(sens.names))
    d_wz = np.zeros(len(sens.names))
    for j in sens.moving():
        dX, dXu, dXv = sens.surfaces[j].evaluate_grid(u, v, derivatives="first")
        dn = np.cross(dXu, Xv) + np.cross(Xu, dXv)
        d_area[j] = np.sum(W * np.einsum("uvi,uvi->uv", n, dn) / norm)
        d_wz[j] = np.sum(W * (dX[..., 2] * n[..., 2] + X[..., 2] * dn[..., 2]))
    return d_area, d_wz


def _ring_area_density(surface, u) -> float:
    """d(area)/du of the wall at the ring u (m^2 per unit u), as bands.band_area integrates."""
    d = surface.evaluate_grid(np.atleast_1d(u), bands._v(), derivatives=True)
    return float(np.linalg.norm(np.cross(d.Xu, d.Xv), axis=-1).mean() * 2 * np.pi)


def geometry_gradients(model, design, sens: GeometrySensitivity, u_edges: dict) -> dict:
    """{output: (n_vars,)} of mass, volume, wall_area and base_area (SI per unit of x)."""
    xg, wg = np.polynomial.legendre.leggauss(measures.QUAD_U)
    u, wu = 0.5 * (xg + 1.0), 0.5 * wg
    v = 2 * np.pi * np.arange(measures.QUAD_V) / measures.QUAD_V
    d_area, d_wz = _wall_integrals(design.surface, sens, u, wu, v, 2 * np.pi / measures.QUAD_V)
    p0, p1 = design.curves["p0"], design.curves["p1"]
    A_rim, A_base = p1.projected_area(), p0.projected_area()
    dA_rim = _projected_area_derivative(p1.samples, sens.curves["p1"])
    dA_base = _projected_area_derivative(p0.samples, sens.curves["p0"])
    orient = np.sign(A_rim) or 1.0
    z0, z1 = float(p0.samples[:, 2].mean()), float(p1.samples[:, 2].mean())
    dz0, dz1 = sens.curves["p0"][:, :, 2].mean(axis=1), sens.curves["p1"][:, :, 2].mean(axis=1)
    d_volume = orient * (-d_wz + dz1 * A_rim + z1 * dA_rim - dz0 * A_base - z0 * dA_base)
    d_base = np.sign(A_base) * dA_base
    m = measures.measure(design.surface, p0, p1)
    rho = model.spec.material.density
    if model.spec.forming is not None:  # the sheet within the rim: rho gauge |A_rim|
        gauge = model.spec.forming.gauge_of(design.values)
        dg = np.array([1.0 if n == "forming.gauge" else 0.0 for n in sens.names])
        d_mass = rho * (dg * abs(A_rim) + gauge * orient * dA_rim)
        return {"mass": d_mass, "volume": d_volume, "wall_area": d_area, "base_area": d_base}
    t = model.cfg.thickness(design.values)
    dt, dband = thickness_derivatives(model, design.values, sens.names)
    d_mass = rho * (dt * (m.wall_area + m.base_area) + t * (d_area + d_base))
    de = edge_derivatives(model.spec, design, u_edges, sens) if u_edges else {}
    for name, (u0, u1) in bands.spans(u_edges).items():
        area = bands.band_area(design.surface, u0, u1)
        ug, wgb = bands._gauss(u0, u1, bands.AREA_U)
        da, _ = _wall_integrals(design.surface, sens, ug, wgb, bands._v(),
                                2 * np.pi / bands.QUAD_V)
        sign = 1.0 if name == "base_band" else -1.0  # the edge is the span's upper/lower end
        da = da + sign * _ring_area_density(design.surface, u_edges[name]) * de[name]
        tb = model.cfg.band_thickness(name, design.values)
        d_mass += rho * ((dband[name] - dt) * area + (tb - t) * da)
    return {"mass": d_mass, "volume": d_volume, "wall_area": d_area, "base_area": d_base}


# ----------------------------------------------------------------------------------------------
# The model's gradient
# ----------------------------------------------------------------------------------------------


def _shell_module():
    """pdemesh.container.sensitivities (the shell's node and thickness gradients), or None
    while it is not there."""
    import importlib

    try:  # by name: an optional module (the shell side's), absent until it is merged
        return importlib.import_module("pdemesh.container.sensitivities")
    except ModuleNotFoundError as exc:
        if exc.name != "pdemesh.container.sensitivities":
            raise  # the module is there but one of its own imports is missing: a bug
        return None


def shell_differentiable(model) -> frozenset:
    """The shell outputs with an adjoint for this model (none on a mesh re-smoothed per
    design: its nodes do not move with X(u, v) alone)."""
    mod = _shell_module()
    if mod is None or model.mesh_spec.per_design != "fixed":
        return frozenset()
    return frozenset(mod.differentiable_outputs(model))


def differentiable(model) -> frozenset:
    """Every output of the container with an exact gradient: mass, volume, the areas, the
    thicknesses, the constant limits and the shell outputs with an adjoint."""
    if model.spec.thickness_profile is not None:
        # the wall's thickness (and so the mass and every shell output) follows the profile,
        # which has no exact derivative here yet: FD probes
        shape_only = {"volume", "wall_area", "base_area"}
        return frozenset(shape_only | set(model.constant_outputs))
    if model.spec.forming is not None:  # the mass and the gauge exact, the shell through
        # formed_thickness_derivative, the draft angles through draft_derivatives
        own = {*GEOMETRY_OUTPUTS, "thickness", "min_draft", "min_draft_ks"}
        return frozenset(own | set(model.constant_outputs) | shell_differentiable(model))
    own = {*GEOMETRY_OUTPUTS, "thickness", *(f"{b}_thickness" for b in model.bands)}
    return frozenset(own | set(model.constant_outputs) | shell_differentiable(model))


def chain(shell_gradient, dX: np.ndarray, dT: np.ndarray) -> np.ndarray:
    """(n_vars,) d output/dx from the shell's d/d(node coordinates) (n_nodes, 3) and
    d/d(element thickness) (n_el,), with dX/dx (n_nodes, 3, n_vars), dt/dx (n_el, n_vars)."""
    return (np.einsum("nk,nkj->j", np.asarray(shell_gradient.nodes, float), dX)
            + np.asarray(shell_gradient.thickness, float) @ dT)


def outputs_and_gradient(model, x, names=None) -> tuple[dict, dict]:
    """(outputs of design x, {name: (n_vars,) gradient}) of the container; ``names``
    (default: every differentiable output) are cut to those with an exact gradient.
    The outputs are those of ``model.outputs(x)``, bit for bit (the same analysis)."""
    x = np.asarray(x, dtype=float)
    want = set(model.differentiable() if names is None else names) & model.differentiable()
    shell = want & shell_differentiable(model)
    last = getattr(model, "last", None)  # the analysis of the latest design evaluated
    if last is not None and last[0] == x.tobytes():
        analysis = last[1]
    else:  # base = x: FD probes of the outputs without an exact gradient may follow
        analysis = model.analyse(x, base=x, final=False)
        model.last = (x.tobytes(), analysis)
    info, d = dict(analysis.info), analysis.design
    u_edges = bands.edges(model.spec, d)
    sens = geometry_sensitivity(model.cfg.geometry, d.values, model.names)
    grads = dict(model._constants(want))
    geo = geometry_gradients(model, d, sens, u_edges)
    dt, dband = thickness_derivatives(model, d.values, model.names)
    geo.update({"thickness": dt, **{f"{b}_thickness": v for b, v in dband.items()}})
    grads.update({k: v for k, v in geo.items() if k in want})
    if want & {"min_draft", "min_draft_ks"}:
        grads.update({k: v for k, v in draft_derivatives(model, x).items() if k in want})
    if shell:
        wall = analysis.mesh
        dX = node_motion(model, d, wall, u_edges, sens)
        if model.spec.forming is not None:
            dT = formed_thickness_derivative(model, x, wall,
                                             analysis.shell_model.element_thickness(),
                                             model.spec.forming.gauge_of(d.values))
        else:
            dT = element_thickness_derivative(model, d.values, wall.n_triangles, model.names)
        for name, sg in _shell_module().shell_gradients(model, analysis, sorted(shell)).items():
            # a load case's dependence on the mass and the volume (the stack's weight)
            grads[name] = chain(sg, dX, dT) + sum(
                c * geo[k] for k, c in getattr(sg, "through", {}).items())
    return info, grads
