"""A wall thickness varying along the meridian (``[model.thickness_profile]``,
pdemesh/container/profile.py; docs/theory.md, "Thermoformed walls: a thickness profile"): the
spline, the meridian coordinate, the mass against a closed form, the shell model it gives, bad
input."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pdemesh.container import ContainerModel
from pdemesh.container import profile as tp
from pdemesh.container.config import parse
from pdemesh.errors import InputError
from pdemesh.studyfile import read_study_file

CUP = Path(__file__).parent / "data" / "cup.toml"


def raw_cup(**model) -> dict:
    """The test cup's model sections: a straight cone at its file values (no variables),
    a 600-triangle mesh, the given [model] keys."""
    raw = copy.deepcopy(read_study_file(CUP).model_sections)
    raw["variables"] = []
    raw["mesh"]["n_triangles"] = 600
    raw["model"].update(model)
    return raw


PROFILE = {"at": [0.0, 0.4, 1.0], "values": [1.0e-4, 1.5e-4, 3.0e-4]}


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(0.05, 0.9), min_size=1, max_size=4, unique=True),
       st.floats(-1.0, 1.0), st.floats(0.1, 2.0))
def test_the_spline_reproduces_linear_profiles(inner, slope, offset):
    """A natural cubic spline is exact for linear data: its cardinal basis sums to 1 and
    reproduces s (so a linear thickness profile is represented exactly)."""
    at = tuple(sorted({0.0, 1.0, *inner}))
    spec = tp.ProfileSpec(at=at, values=tuple(offset + slope * a for a in at))
    s = np.linspace(0.0, 1.0, 37)
    basis = spec.basis(s)
    assert np.allclose(basis.sum(axis=1), 1.0, atol=1e-12)
    assert np.allclose(spec.thickness(s, {}), offset + slope * s, atol=1e-12)


def test_meridian_fraction_against_the_direct_arc_length():
    from pdemesh.container import bands

    model = ContainerModel(parse(raw_cup(thickness_profile=PROFILE), "cup.toml"))
    d = model.design(model.x0)
    frac = model.meridian_fraction(d)
    axis = (0.0, 0.0)
    total = bands.arc_length(d.surface, axis, 0.0, 1.0)
    for u in (0.013, 0.25, 0.5, 0.77, 0.999):
        # the table (129 nodes, cubic Hermite) against a 32-point Gauss-Legendre arc length
        # of its own: both converged to round-off on this smooth wall
        assert frac(u) == pytest.approx(bands.arc_length(d.surface, axis, 0.0, u) / total,
                                        abs=1e-11)
    # the straight cone of the test cup: slant length from the radii and the height (the PDE
    # surface reproduces the cone to 3e-10 relative here: 1e-9)
    assert frac.length == pytest.approx(math.hypot(0.034 - 0.024, 0.055), rel=1e-9)


def test_mass_of_a_linear_profile_on_a_cone_against_the_closed_form():
    """Straight cone, radii r0 = 24 mm (base) and r1 = 34 mm, slant L, t(s) linear from t0 to
    t1: wall mass rho 2 pi L int_0^1 t(s) r(s) ds, base disk rho t0 pi r0^2."""
    t0, t1 = 1.0e-4, 3.0e-4
    model = ContainerModel(parse(raw_cup(thickness_profile={"at": [0.0, 1.0],
                                                            "values": [t0, t1]}), "cup.toml"))
    mass = model.outputs(model.x0)["mass"]
    r0, r1 = 0.024, 0.034
    L = math.hypot(r1 - r0, 0.055)
    dt, dr = t1 - t0, r1 - r0
    wall = 2 * math.pi * L * (t0 * r0 + (t0 * dr + dt * r0) / 2 + dt * dr / 3)
    exact = 1050.0 * (wall + t0 * math.pi * r0**2)
    # the PDE surface of the test cup is the cone to 9.3e-6 in area (its wall area
    # 0.010185887 m^2 against pi (r0 + r1) L = 0.010185981): 2e-5
    assert mass == pytest.approx(exact, rel=2e-5)


def test_a_flat_profile_is_the_uniform_wall():
    """Equal control values give the uniform wall: mass, and every output of the shell, as
    with [model] thickness (the profile's element thicknesses are that value exactly)."""
    t = 2.0e-4
    uniform = ContainerModel(parse(raw_cup(thickness=t), "cup.toml"))
    flat = ContainerModel(parse(raw_cup(thickness=t, thickness_profile={
        "at": [0.0, 0.3, 1.0], "values": [t, t, t]}), "cup.toml"))
    a, b = uniform.analyse(uniform.x0), flat.analyse(flat.x0)
    assert np.all(b.shell_model.element_thickness() == t)  # the spline reproduces constants exactly
    # the mass: two quadratures of the same integral (the profile's and the area's), 1e-12
    assert b.info["mass"] == pytest.approx(a.info["mass"], rel=1e-12)
    for key in ("volume", "stress", "stress_ks", "max_displacement", "thickness"):
        assert b.info[key] == pytest.approx(a.info[key], rel=1e-12), key


def test_element_thickness_follows_the_profile_and_the_variables():
    raw = raw_cup(thickness_profile=PROFILE)
    raw["variables"] = [{"name": "thickness_profile.1", "lower": 5e-5, "upper": 5e-4,
                         "start": 2.5e-4}]
    model = ContainerModel(parse(raw, "cup.toml"))
    an = model.analyse(model.x0)
    wall = an.mesh
    u = wall.uv[wall.triangles, 0].mean(axis=1)
    s = model.meridian_fraction(an.design)(u)
    spec = model.spec.thickness_profile
    expected = spec.basis(s) @ np.array([1.0e-4, 2.5e-4, 3.0e-4])
    # t_0 + N (t - t_0) against N t: equal up to the basis' round-off (rows sum to 1 +- 1e-16)
    assert np.allclose(an.shell_model.element_thickness(), expected, rtol=1e-13, atol=0)
    # thicker upward on this profile: the rim's elements are the thickest
    t = an.shell_model.element_thickness()
    assert t[np.argmax(u)] > t[np.argmin(u)]
    assert an.info["thickness"] == pytest.approx(1.0e-4, rel=1e-9)  # the thinnest, at s = 0
    assert model.cfg.thinnest_wall() == pytest.approx(5e-5)  # the variable's lower bound


@pytest.mark.parametrize("change, key, message", [
    ({"thickness_profile": {"at": [0.0, 0.6, 0.5, 1.0], "values": [1e-4] * 4}}, "at",
     "increase from 0"),
    ({"thickness_profile": {"at": [0.1, 1.0], "values": [1e-4, 2e-4]}}, "at", "increase from 0"),
    ({"thickness_profile": {"values": [1e-4, -2e-4]}}, "values", "positive"),
    ({"thickness_profile": {"values": []}}, "values", "missing"),
    ({"thickness_profile": {"at": [0.0, 1.0], "values": [1e-4, 2e-4, 3e-4]}}, "at",
     "list of 3"),
    ({"thickness_profile": PROFILE, "rim_bead": {"width": 2e-3, "thickness": 4e-4}},
     "thickness_profile", "replaces the rim bead"),
])
def test_bad_profiles_get_one_line(change, key, message):
    with pytest.raises(InputError, match=message) as exc:
        parse(raw_cup(**change), "cup.toml")
    assert key in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("name, message", [
    ("thickness_profile.3", "control values 0 to 2"),
    ("thickness", "replaces the uniform wall thickness"),
])
def test_bad_profile_variables(name, message):
    raw = raw_cup(thickness_profile=PROFILE)
    raw["variables"] = [{"name": name, "lower": 5e-5, "upper": 5e-4, "start": 2e-4}]
    with pytest.raises(InputError, match=message):
        parse(raw, "cup.toml")
    raw = raw_cup()
    raw["variables"] = [{"name": "thickness_profile.0", "lower": 5e-5, "upper": 5e-4,
                         "start": 2e-4}]
    with pytest.raises(InputError, match="needs a \\[model.thickness_profile\\]"):
        parse(raw, "cup.toml")


def test_a_profile_that_dips_below_zero_is_a_failed_evaluation():
    """A spline through positive values can still dip below zero between them: the design
    is refused (GeometryError: a recorded failed evaluation), never analysed."""
    from pdemesh.errors import GeometryError

    # the natural spline through these dips to -3.6e-5 m at s = 0.14
    raw = raw_cup(thickness_profile={"at": [0.0, 0.1, 0.2, 1.0],
                                     "values": [5e-4, 1e-5, 1e-5, 5e-4]})
    model = ContainerModel(parse(raw, "cup.toml"))
    with pytest.raises(GeometryError, match="not positive"):
        model.outputs(model.x0)
