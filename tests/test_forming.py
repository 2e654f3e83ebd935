"""The vacuum-forming model of a thermoformed wall (pdemesh/container/forming.py;
docs/theory.md, "Thermoformed walls: the forming model"): the closed form on a conical mould,
conservation of the sheet, the container model it gives, its draft-angle constraint, bad
input."""

import numpy as np
import pytest
from test_thickness_profile import raw_cup

from pdemesh.container import ContainerModel
from pdemesh.container.config import parse
from pdemesh.container.forming import (
    DRAFT_RHO,
    MERIDIAN_U,
    SLIP,
    draft_angles,
    draft_ks,
    formed_mass,
    vacuum_form,
)
from pdemesh.errors import GeometryError, InputError

R1, H = 0.034, 0.055  # the test cup's rim radius and depth (m)


def cone(beta_deg: float, n: int = 500):
    z = np.linspace(0.0, H, n)
    return R1 - z * np.tan(np.radians(beta_deg)), z


@pytest.mark.parametrize("beta", [10.3, 20.0])
def test_conical_mould_against_the_closed_form(beta):
    """While the free sheet is a sphere tangent to a cone of half-angle beta, the wall takes
    h / h0 = (1 + sin b) / 2 (r / R1)^((1 - sin b) / sin b) (docs/theory.md: the ODE of the
    model solved in closed form); the model integrates it by the midpoint rule."""
    r, z = cone(beta)
    f = vacuum_form(r, z, 1e-5)
    sb = np.sin(np.radians(beta))
    exact = (1 + sb) / 2 * (r / R1) ** ((1 - sb) / sb)
    pole = z + r / np.sqrt(1 - sb**2) * (1 - sb)
    sphere = pole < H  # stage 2: the cap has not reached the base
    assert sphere.sum() > 50
    # second-order midpoint rule on 4000 steps: 1e-8 measured, 1e-6 allowed
    assert np.max(np.abs(f.wall[sphere] / exact[sphere] - 1)) < 1e-6


@pytest.mark.parametrize("slip", [0.0, SLIP, 0.9])
@pytest.mark.parametrize("beta", [5.0, 10.3, 20.0])
def test_the_sheet_is_conserved(beta, slip):
    """The formed wall and base hold the sheet disk within the rim (pi R1^2 at gauge 1): the
    model's midpoint rule and the trapezoid quadrature of the part, 1e-4 (2e-5 to 5e-5
    measured with a 10 um corner radius, with and without slip)."""
    r, z = cone(beta)
    f = vacuum_form(r, z, 1e-5, slip)
    assert formed_mass(f, r, z, 1.0, 1.0) == pytest.approx(np.pi * R1**2, rel=1e-4)
    # the thinnest point is the corner; the wall thins downwards; base centre above corner
    assert f.corner == pytest.approx(f.wall.min()) and np.all(np.diff(f.wall) <= 1e-12)
    assert f.base[0] > f.corner


# A typical wall of a cup vacuum-formed without plug assist at a depth to diameter of 1:1, as
# fractions of the sheet gauge: the upper and lower sidewall, the base corner and the base
# centre (the flange keeps the gauge).
PUBLISHED = {"upper": 0.55, "lower": 0.40, "corner": 0.28, "centre": 0.38}


def figures(slip: float, depth: float = 0.068, rim: float = 0.034, base: float = 0.030):
    """The model's four figures on a mould of that depth, rim and base radius (m), 1 mm
    corner: the sidewall at a quarter and three quarters of the depth."""
    z = np.linspace(0.0, depth, 2000)
    r = rim + (base - rim) * z / depth
    f = vacuum_form(r, z, 1e-3, slip)
    upper, lower = np.interp([0.25 * depth, 0.75 * depth], z, f.wall)
    return {"upper": upper, "lower": lower, "corner": f.corner, "centre": float(f.base[0])}


def test_the_calibrated_model_against_the_published_wall():
    """With the calibrated slip the model's wall, relative to its upper sidewall, matches the
    published one within 15 % at the lower sidewall, the corner and the base centre
    (measured -13.6 %, +7.5 %, +1.6 %; sticking contact misses by -42 %, -63 %, -22 %: the
    calibration is what makes it match, one parameter for three figures). The absolute
    level cannot match: the sheet disk within the rim of an H = D cup spreads over about
    4.5 times its area, so the part's mean is 0.22 of the gauge whatever the model, while
    the published figures average about 0.45 (that part held material drawn in from beyond
    its rim). The model is thinner, conservative."""
    got = figures(SLIP)
    for key in ("lower", "corner", "centre"):
        assert got[key] / got["upper"] == pytest.approx(
            PUBLISHED[key] / PUBLISHED["upper"], rel=0.15), key
    sticking = figures(0.0)
    assert sticking["corner"] / sticking["upper"] < 0.5 * PUBLISHED["corner"] / PUBLISHED["upper"]
    # the calibration is the least-squares optimum of the three relative errors (to 0.01)
    def misfit(k):
        f = figures(k)
        return sum((f[key] / f["upper"] / (PUBLISHED[key] / PUBLISHED["upper"]) - 1) ** 2
                   for key in ("lower", "corner", "centre"))
    assert misfit(SLIP) <= min(misfit(SLIP - 0.01), misfit(SLIP + 0.01))
    # as published, the upper sidewall is the thickest and the corner the thinnest (the model
    # puts the base centre 12 % above the lower sidewall, the published wall 5 % below it)
    assert got["upper"] == max(got.values()) and got["corner"] == min(got.values())


def test_bad_moulds():
    z = np.linspace(0.0, H, 200)
    with pytest.raises(GeometryError, match="undercut"):
        vacuum_form(R1 + 0.1 * z, z, 1e-3)  # widening downwards
    zs = np.linspace(0.0, 0.005, 50)
    with pytest.raises(GeometryError, match="too shallow"):
        vacuum_form(R1 - 0.01 * zs, zs, 1e-3)


def test_an_undercut_formed_as_vertical_for_the_draft_constraint():
    """undercut=True (a study with draft_min) forms negative draft angles as 0: continuous
    across 0, the vertical wall's own thickness for a wall whose angles are all negative."""
    z = np.linspace(0.0, H, 400)

    def gap(deg):  # +-deg of draft: the largest relative difference of the two walls
        eps = np.tan(np.radians(deg))
        inward = vacuum_form(R1 - eps * z, z, 1e-3).wall
        outward = vacuum_form(R1 + eps * z, z, 1e-3, undercut=True).wall
        return np.max(np.abs(outward / inward - 1))

    # continuous at 0: the gap shrinks with the angle (1.16e-3 at 0.01 deg, measured; the
    # rim's first contact alone differs by sin(0.01 deg) / 2 = 8.7e-5 of its 0.5)
    assert gap(0.01) < 2e-3
    assert gap(0.001) < 0.15 * gap(0.01)
    vertical = vacuum_form(np.full_like(z, R1), z, 1e-3).wall
    steep = vacuum_form(R1 + 0.1 * z, z, 1e-3, undercut=True).wall
    # the same angles (0) along a longer wall: the thicknesses differ with r alone
    assert np.all(np.isfinite(steep)) and np.all(steep > 0)
    assert steep[0] == pytest.approx(vertical[0], rel=1e-12)  # the rim's first contact


def test_the_formed_container():
    # sticking contact (slip 0): its upper wall has the closed form below
    raw = raw_cup(forming={"gauge": 5e-4, "corner_radius": 1e-3, "slip": 0.0})
    raw["variables"] = [{"name": "forming.gauge", "lower": 2e-4, "upper": 1e-3, "start": 6e-4}]
    model = ContainerModel(parse(raw, "cup.toml"))
    an = model.analyse(model.x0)
    t = an.shell_model.element_thickness()
    u = an.mesh.uv[an.mesh.triangles, 0].mean(axis=1)
    # the test cup is the cone of half-angle atan(10 / 55), radius 24 + 10 u mm: its upper
    # wall (the cap still off the base) follows the closed form at each centroid's radius
    # (linear interpolation between 801 meridian samples: 1e-4)
    sb = np.sin(np.arctan(10 / 55))
    upper = u > 0.7
    r = 0.024 + 0.010 * u[upper]
    exact = 6e-4 * (1 + sb) / 2 * (r / R1) ** ((1 - sb) / sb)
    assert np.allclose(t[upper], exact, rtol=1e-4)
    assert t[np.argmin(u)] < 0.3 * 6e-4  # the lower wall: the free sheet has thinned
    assert an.info["formed_min_thickness"] == pytest.approx(t.min())
    # the mass is the sheet disk within the rim, whatever the shape
    assert an.info["mass"] == pytest.approx(1050.0 * 6e-4 * np.pi * R1**2, rel=1e-12)
    assert an.info["thickness"] == 6e-4  # the gauge
    assert model.cfg.thinnest_wall() < 0.3 * 2e-4  # the corner at the gauge's lower bound


def test_forming_input_errors():
    with pytest.raises(InputError, match="either a thickness profile or a forming model"):
        parse(raw_cup(forming={"gauge": 5e-4}, thickness_profile={"values": [1e-4, 2e-4]}),
              "cup.toml")
    raw = raw_cup()
    raw["variables"] = [{"name": "forming.gauge", "lower": 2e-4, "upper": 1e-3,
                         "start": 6e-4}]
    with pytest.raises(InputError, match="needs a \\[model.forming\\]"):
        parse(raw, "cup.toml")
    # a bulged start design that widens below its rim cannot leave a female mould
    raw = raw_cup(forming={"gauge": 5e-4})
    raw["variables"] = [{"name": "c1.scale_r", "lower": 0.7, "upper": 1.6, "start": 1.5}]
    with pytest.raises(InputError, match="cannot be vacuum-formed.*undercut"):
        ContainerModel(parse(raw, "cup.toml"))


@pytest.mark.parametrize("beta", [0.5, 10.3, 20.0])
def test_the_draft_of_a_conical_mould(beta):
    """A cone of half-angle beta has the draft beta everywhere (np.gradient is exact on
    linear data); the KS bound lies below it by ln(n) / rho at most, here exactly (equal
    angles); an undercut gives a negative draft."""
    r, z = cone(beta, MERIDIAN_U)
    b = draft_angles(r, z)
    assert np.allclose(b, np.radians(beta), rtol=0, atol=1e-12)
    assert draft_ks(b) == pytest.approx(np.radians(beta) - np.log(MERIDIAN_U) / DRAFT_RHO,
                                        abs=1e-12)
    assert np.all(draft_angles(R1 + 0.1 * z, z) < 0)
    # one low sample among higher ones: the bound within ln(n) / rho below it
    b2 = np.r_[np.full(800, 0.2), 0.05]
    assert 0.05 - np.log(801) / DRAFT_RHO <= draft_ks(b2) <= 0.05


def test_the_draft_constraint_of_a_formed_cup():
    """[model.forming] draft_min (deg) constrains the KS bound of the wall's draft; the
    test cup is the cone of half-angle atan(10 / 55) = 10.3 deg; the gradient (central
    differences of the meridian alone) against central differences of the whole model."""
    raw = raw_cup(forming={"gauge": 5e-4, "draft_min": 2.0})
    raw["variables"] = [{"name": "d1.scale_r", "lower": 0.8, "upper": 1.3, "start": 1.05},
                        {"name": "forming.gauge", "lower": 2e-4, "upper": 1e-3, "start": 6e-4}]
    model = ContainerModel(parse(raw, "cup.toml"))
    c = {c.name: c for c in model.schema.constraints}["draft"]
    assert (c.output, c.sense, c.limit, c.shows) == ("min_draft_ks", ">=", "draft_min",
                                                     "min_draft")
    info = model.outputs(model.x0)
    assert info["draft_min"] == pytest.approx(np.radians(2.0), rel=1e-15)
    assert 0 < info["min_draft"] - info["min_draft_ks"] <= np.log(MERIDIAN_U) / DRAFT_RHO
    # d1 (the rim's derivative ring) pulled out to 1.05 steepens the upper wall: the least
    # draft is no longer the cone's
    assert np.degrees(info["min_draft"]) < np.degrees(np.arctan(10 / 55)) - 1.0
    names = ["min_draft", "min_draft_ks", "draft_min"]
    grads = model.gradient(model.x0, names)
    x = model.x0
    for j, name in enumerate(model.names):
        h = 1e-5 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        p, m = model.outputs(xp), model.outputs(xm)
        for k in names:
            fd = (p[k] - m[k]) / (2 * h)
            # the meridian's differences at 1e-6 against the model's at 1e-5: both
            # central, O(h^2) apart; 1e-5 of the largest slope (0.36 rad per unit of
            # d1.scale_r here) is far above both errors and far below a wrong slope
            assert abs(grads[k][j] - fd) <= 1e-5 * max(1.0, abs(fd)), (k, name, grads[k][j],
                                                                       fd)
    assert grads["min_draft"][1] == 0.0 and grads["draft_min"].tolist() == [0.0, 0.0]
    assert abs(grads["min_draft_ks"][0]) > 0.1
    # an undercut design is evaluated (formed as vertical where it widens), its draft
    # constraint violated: the optimiser sees the violation, not a failed evaluation
    bulged = model.outputs(np.array([1.25, 6e-4]))
    assert bulged["min_draft"] < 0 and bulged["min_draft_ks"] < bulged["min_draft"]
    assert np.isfinite(bulged["stress_ks"]) and bulged["formed_min_thickness"] > 0
    # without draft_min the angles are outputs, with no constraint
    plain = ContainerModel(parse(raw_cup(forming={"gauge": 5e-4}), "cup.toml"))
    assert "draft" not in {c.name for c in plain.schema.constraints}
    # the PDE surface reproduces the cone to 0.6 um in r: its draft to 2e-4 relative
    # (10.3028 to 10.3070 deg along the wall, measured)
    assert plain.outputs(plain.x0)["min_draft"] == pytest.approx(np.arctan(10 / 55), rel=1e-3)
    raw["model"]["forming"].pop("draft_min")
    strict = ContainerModel(parse(raw, "cup.toml"))
    with pytest.raises(GeometryError, match="undercut"):
        strict.outputs(np.array([1.25, 6e-4]))  # refused without the constraint


@pytest.mark.parametrize("value, why", [(0.0, "must be > 0"), (-1.0, "must be > 0"),
                                        (60.0, "must be <= 45")])
def test_draft_min_input_errors(value, why):
    with pytest.raises(InputError, match=f"draft_min.*{why}"):
        parse(raw_cup(forming={"gauge": 5e-4, "draft_min": value}), "cup.toml")
