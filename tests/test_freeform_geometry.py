"""Free-form rings (issue 27, geometry): radial harmonics and superellipse rings as design
variables, the circumferential mesh-resolution rule, and non-axisymmetric cups."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pdemesh import curves
from pdemesh.container.config import parse
from pdemesh.container.measures import measure
from pdemesh.errors import GeometryError, InputError
from pdemesh.geometry import (
    ELEMENTS_PER_WAVE,
    build_curves,
    build_design,
    build_mesh,
    curve_sample_derivative,
    layout,
    study_waves,
)
from pdemesh.studyfile import read_study_file
from pdemesh.verification.flutes import convergence, fluted_config

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "studies" / "container.toml"


def _raw(variables=(), curves_=None, mesh=None):
    """The model sections of studies/container.toml with extra variables / curve keys."""
    raw = dict(read_study_file(STUDY).model_sections)
    raw["variables"] = [v for v in raw["variables"] if v["name"] != "rim_bead.thickness"] + [
        dict(v) for v in variables]
    raw["model"] = {k: v for k, v in raw["model"].items() if k != "rim_bead"}
    raw["curves"] = {k: dict(v) for k, v in raw["curves"].items()}
    for name, keys in (curves_ or {}).items():
        raw["curves"][name] = {**raw["curves"][name], **keys}
    if mesh is not None:
        raw["mesh"] = mesh
    return raw


def _var(name, start, lower=-3e-3, upper=3e-3):
    return {"name": name, "lower": lower, "upper": upper, "start": start}


FREEFORM = dict(
    variables=[_var("d1.cos.6", 1e-3), _var("c0.sin.3", 1.5e-3), _var("d0.cos.9", -5e-4),
               _var("p1.cos.4", 6e-4), _var("c1.sin.5", 0.0), _var("p0.sin.5", 3e-4),
               {"name": "p0.exponent", "lower": 2.0, "upper": 6.0, "start": 3.0},
               {"name": "p0.aspect", "lower": 0.8, "upper": 1.1, "start": 0.9}],
    curves_={"p0": {"shape": "superellipse", "radius": 0.024, "exponent": 3.0}},
)


def test_superellipse_exponent_2_is_the_ellipse():
    a = curves.superellipse(0.03, (0, 0, 0.01), exponent=2.0, aspect=0.7, angle=20, samples=32)
    b = curves.ellipse(0.03, 0.021, (0, 0, 0.01), angle=20, samples=32)
    assert np.allclose(a.samples, b.samples, rtol=0, atol=1e-15)  # the same formula, round-off
    with pytest.raises(ValueError, match="exponent must be >= 2"):
        curves.superellipse(0.03, exponent=1.5)


def test_harmonic_is_radial_about_the_centroid():
    cfg = parse(_raw([_var("d1.cos.6", 1e-3)]), str(STUDY))
    d1 = build_curves(cfg.geometry, cfg.variables.values())["d1"].samples
    r = np.hypot(d1[:, 0], d1[:, 1])
    v = 2 * np.pi * np.arange(32) / 32
    # d1 is a circle of 31.5 mm dilated by scale_r = 1.1: the amplitude scales with the ring
    assert np.allclose(r, 1.1 * (0.0315 + 1e-3 * np.cos(6 * v)), rtol=0, atol=1e-15)
    assert np.allclose(np.arctan2(d1[:, 1], d1[:, 0]) % (2 * np.pi), v, atol=1e-13)


@pytest.mark.parametrize("name", ["d1.cos.6", "c0.sin.3", "p0.exponent", "p0.aspect", "p0.sin.5",
                                  "p1.cos.4", "d0.scale_r", "d1.rot_z", "c1.dx", "p0.rot_x"])
def test_curve_sample_derivative_against_finite_differences(name):
    raw = _raw(**FREEFORM)
    raw["variables"] += [_var("d1.rot_z", 10.0, -90, 90), _var("c1.dx", 1e-3),
                         _var("p0.rot_x", 2.0, -10, 10)]
    cfg = parse(raw, str(STUDY))
    values = cfg.variables.values()
    curve, exact = curve_sample_derivative(cfg.geometry, values, name)
    h = 1e-6 * max(1.0, abs(values[name]))
    up = build_curves(cfg.geometry, {**values, name: values[name] + h})[curve].samples
    dn = build_curves(cfg.geometry, {**values, name: values[name] - h})[curve].samples
    fd = (up - dn) / (2 * h)
    # central differences: exact for the affine variables up to round-off (1e-16 m / 1e-6),
    # O(h^2) for rotations and the exponent
    assert np.abs(fd - exact).max() <= 1e-8 * max(1e-3, np.abs(exact).max())
    for other in set(cfg.geometry.curves) - {curve}:  # the other rings do not move
        assert np.array_equal(build_curves(cfg.geometry, {**values, name: values[name] + h})[
            other].samples, build_curves(cfg.geometry, values)[other].samples)


def test_volume_of_a_free_form_cup_against_an_independent_quadrature():
    """measure(): -int z n_z dA plus the caps' spectral areas, Gauss 48 x trapezoid 128; the
    reference: V = 1/2 int_wall (x n_x + y n_y) dA (div (x, y, 0) / 2 = 1; the horizontal
    caps add nothing), adaptive Gauss-Kronrod in u (scipy quad_vec) x 512 points around."""
    from scipy.integrate import quad_vec

    cfg = parse(_raw(**FREEFORM), str(STUDY))
    d = build_design(cfg.geometry, cfg.variables.values())
    m = measure(d.surface, d.curves["p0"], d.curves["p1"])
    v = 2 * np.pi * np.arange(512) / 512
    axis = 0.5 * (d.curves["p0"].centroid + d.curves["p1"].centroid)

    def ring(u):
        X, Xu, Xv = d.surface.first_derivatives(np.full(v.shape, u), v)
        n = np.cross(Xu, Xv)
        return np.array([np.mean((X[:, 0] - axis[0]) * n[:, 0] + (X[:, 1] - axis[1]) * n[:, 1])
                         * np.pi])

    ref, err = quad_vec(ring, 0.0, 1.0, epsabs=0, epsrel=1e-13)
    ref = abs(float(ref[0]))
    assert np.ptp(d.surface.evaluate_grid([0.5], v)[0, :, 0] ** 2
                  + d.surface.evaluate_grid([0.5], v)[0, :, 1] ** 2) > 1e-6  # not a circle
    assert abs(m.volume / ref - 1.0) <= 1e-8  # issue 27 acceptance (both are spectral)


def _outputs(cfg):
    from pdemesh.container.model import ContainerModel

    info = ContainerModel(cfg).outputs(None)
    return {k: info[k] for k in ("mass", "volume", "stress", "stress_ks", "buckling_factor",
                                 "max_displacement", "wall_area")}


def test_harmonic_variables_at_zero_reproduce_the_axisymmetric_cup_bit_for_bit():
    """Harmonic variables at amplitude 0 on the four derivative rings: the same numbers as the
    axisymmetric cup on the same (explicit) mesh, to the last bit."""
    fluted = fluted_config(4, 0.0, rows=12, columns=48)
    plain = fluted_config(4, 0.0, rows=12, columns=48, rings=())
    assert fluted.mesh.waves == 4 and plain.mesh.waves == 0
    assert len(fluted.variables) == len(plain.variables) + 4
    a, b = _outputs(fluted), _outputs(plain)
    assert a == b, (a, b)


def test_study_waves_counts_harmonic_variables_at_zero_and_the_rings_spectra():
    g = parse(_raw(), str(STUDY)).geometry
    assert g.mesh.waves == 0  # circles
    cfg = parse(_raw([_var("c1.sin.11", 0.0), _var("d0.cos.13", 0.0, 0.0, 0.0)]), str(STUDY))
    assert cfg.mesh.waves == 11  # a variable fixed at 0 does not count, one free at 0 does
    cfg = parse(_raw(curves_={"c0": {"harmonics": [[7, 1e-4, 0.0]]}}), str(STUDY))
    assert cfg.mesh.waves == 7  # a fixed harmonic of a ring
    # a superellipse ring: its 4-fold corners, sharper at the exponent's upper bound
    low = parse(_raw(**FREEFORM), str(STUDY))
    sharp = parse(_raw([*FREEFORM["variables"][:-2],
                        {"name": "p0.exponent", "lower": 2.0, "upper": 12.0, "start": 3.0}],
                       FREEFORM["curves_"]), str(STUDY))
    assert study_waves(sharp.geometry, sharp.variables) >= study_waves(low.geometry,
                                                                       low.variables) >= 8


def test_mesh_columns_follow_the_shortest_wave():
    """A mesh too coarse around for the highest harmonic gets ELEMENTS_PER_WAVE columns per
    wave (rows to match: near-equilateral), graded rows kept; explicit columns below it are
    refused in one line."""
    raw = _raw([_var(f"{r}.cos.14", 2e-3) for r in ("d0", "c0", "d1", "c1")])
    raw["mesh"] = {**raw["mesh"], "n_triangles": 12000}
    cfg = parse(raw, str(STUDY))
    d = build_design(cfg.geometry, cfg.variables.values())
    mesh = build_mesh(cfg.mesh, d.surface, thickness=cfg.thinnest_wall())
    plain = build_mesh(replace(cfg.mesh, waves=0), d.surface, thickness=cfg.thinnest_wall())
    need = ELEMENTS_PER_WAVE * 14
    assert plain.n_columns < need <= mesh.n_columns <= need + 1
    assert mesh.row_columns.max() > mesh.n_columns  # the boundary rows stay graded finer
    # min alpha >= 0.9 on a fluted wall at the default smoothing (issue 27 acceptance)
    assert mesh.alpha().min() >= 0.9 and mesh.inverted().sum() == 0
    with pytest.raises(InputError, match="mesh.columns: 40 columns resolve 14 waves"):
        layout(replace(cfg.mesh, columns=40), d.surface, None)


def test_bad_harmonics_and_superellipse_input():
    with pytest.raises(InputError, match=r"harmonic 15 of d1 is outside 1\.\.14") as e:
        parse(_raw([_var("d1.cos.15", 0.0)]), str(STUDY))
    assert "\n" not in str(e.value)
    with pytest.raises(InputError, match="needs \\[curves.d1\\] shape = \"superellipse\""):
        parse(_raw([{"name": "d1.exponent", "lower": 2, "upper": 4, "start": 3}]), str(STUDY))
    with pytest.raises(InputError, match="p0.exponent must stay >= 2"):
        parse(_raw([{"name": "p0.exponent", "lower": 1, "upper": 4, "start": 3}],
                   FREEFORM["curves_"]), str(STUDY))
    with pytest.raises(InputError, match="curves.p0.exponent"):
        parse(_raw(curves_={"p0": {"shape": "superellipse", "radius": 0.024,
                                   "exponent": 1.0}}), str(STUDY))
    with pytest.raises(InputError, match="curves.c0.harmonics"):
        parse(_raw(curves_={"c0": {"harmonics": [[30, 1e-4, 0.0]]}}), str(STUDY))


def test_a_self_intersecting_wall_is_bad_input_at_the_start_and_a_failed_evaluation_later():
    from pdemesh.container.model import ContainerModel

    raw = _raw([_var("p1.cos.3", 0.0, -0.05, 0.05)],
               mesh={"layout": "lattice", "rows": 12, "columns": 48})
    raw["variables"][-1]["start"] = 0.04  # larger than the rim's radius: the rim loops
    bad = "the wall (folds over|crosses) itself"
    with pytest.raises(InputError, match="start design is not a valid container: " + bad) as e:
        ContainerModel(parse(raw, str(STUDY)))
    assert "\n" not in str(e.value)
    raw["variables"][-1]["start"] = 0.0
    model = ContainerModel(parse(raw, str(STUDY)))
    x = model.x0.copy()
    x[-1] = 0.04
    with pytest.raises(GeometryError, match=bad):
        model.outputs(x)


def test_check_rings_finds_a_wall_that_passes_through_itself():
    """A ring r(v) = R + a cos(3 v) with a > R loops through its centre: its polygon crosses
    itself, whether or not the normals flip; a star-shaped ring passes."""
    from pdemesh.container.measures import check_rings

    v = 2 * np.pi * np.arange(128) / 128
    u = np.linspace(0, 1, 9)
    for a, crosses in ((0.5, False), (1.5, True)):
        r = 1.0 + a * np.cos(3 * v) * u[:, None]  # the loop grows towards u = 1
        X = np.stack([r * np.cos(v), r * np.sin(v), u[:, None] + 0 * v], axis=-1)
        if crosses:
            with pytest.raises(GeometryError, match="crosses itself near u = 1.000"):
                check_rings(X, u)
        else:
            check_rings(X, u)


def test_cli_refuses_a_harmonic_above_the_limit(tmp_path):
    text = STUDY.read_text() + '\n[[variables]]\nname = "d1.sin.16"\nlower = 0\nupper = 1e-3\n'
    study = tmp_path / "bad.toml"
    study.write_text(text)
    r = subprocess.run([sys.executable, "-m", "pdemesh.cli", "mesh", str(study), "--out",
                        str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "harmonic 16 of d1 is outside" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_report_profile_shows_the_meridians_of_a_fluted_wall(tmp_path, monkeypatch):
    """The report's meridian plot of a non-axisymmetric wall: the mean profile, the band
    between the narrowest and widest radius, and the crest and trough meridians."""
    from pdemesh.container.model import ContainerModel
    from pdemesh.study.report import renders
    from pdemesh.study.report.document import Document

    model = ContainerModel(fluted_config(6, 2e-3, rows=12, columns=60))
    monkeypatch.setattr(renders, "_model", lambda meta: model)
    doc = Document(tmp_path)
    renders.profiles(doc, {}, [("start", list(model.x0))])
    assert doc.n_fig == 1 and "widest and narrowest sections" in doc.md[-1]
    _, r, _ = model.meridian(model.x0, n_around=256)
    crest, trough = r.mean(axis=0).argmax(), r.mean(axis=0).argmin()
    # cos(6 v) flutes: crests at v = 0, 60, ... degrees; troughs half a wave further on, to
    # the nearest of the 256 columns (a wave is 42.7 columns: within 1/3 column)
    assert (crest * 6) % 256 == 0
    assert abs((6 * trough / 256 - 0.5) % 1.0) * 256 / 6 <= 1 / 3 + 1e-9


@pytest.mark.slow  # 20-40 s: two graded meshes of 16k and 28k triangles with buckling
def test_ten_elements_per_wave_keep_a_fluted_wall_within_one_percent():
    """The reference check behind ELEMENTS_PER_WAVE (docs/theory.md, "Meshing fluted
    walls"): deep flutes along the whole wall (K = 12, a = 0.33, 1 mm on the four derivative
    rings), E = 10 against E = 16 (which is within 0.07 % of E = 24 on both)."""
    assert ELEMENTS_PER_WAVE == 10
    coarse, fine = convergence(12, 1e-3, (10, 16), a=0.33)
    assert coarse["min_alpha"] >= 0.9 and fine["min_alpha"] >= 0.9
    # measured -0.33 % and -0.61 %: the 1 % of the rule
    assert abs(coarse["dev_buckling_factor"]) <= 0.01
    assert abs(coarse["dev_stress"]) <= 0.01


@pytest.mark.parametrize("name", ["d1.cos.6", "p0.exponent", "c0.scale_r"])
def test_wall_derivative_from_the_ring_derivative(name):
    """The hook for exact gradients: the surface is linear in the six rings' samples, so the
    PDE surface of the ring derivative (the other rings zero) is dX/d(variable)."""
    from pdemesh.geometry import CURVE_NAMES, surface_options
    from pdemesh.surface import PDESurface

    cfg = parse(_raw(**FREEFORM), str(STUDY))
    values = cfg.variables.values()
    curve, ds = curve_sample_derivative(cfg.geometry, values, name)
    rings = [ds if n == curve else np.zeros_like(ds) for n in CURVE_NAMES]
    dX = PDESurface.from_samples(*rings, **surface_options(cfg.geometry, values))
    u, v = np.linspace(0, 1, 7), np.linspace(0, 2 * np.pi, 13)
    h = 1e-6 * max(1.0, abs(values[name]))
    X = [build_design(cfg.geometry, {**values, name: values[name] + s}).surface.evaluate_grid(
        u, v) for s in (h, -h)]
    fd = (X[0] - X[1]) / (2 * h)
    exact = dX.evaluate_grid(u, v)
    # central differences of an affine map: round-off 1e-16 m / 1e-6 (the exponent: O(h^2))
    assert np.abs(fd - exact).max() <= 1e-8 * np.abs(exact).max()


def test_the_fluted_geometry_study_meshes_its_shortest_wave(tmp_path):
    """`pdemesh mesh studies/fluted-cup-geometry.toml`: 24 harmonic variables (30 in all),
    harmonic 12 sets 120 columns (16000 triangles alone give 114), min alpha >= 0.9."""
    import json

    from pdemesh.container.config import load_config

    cfg = load_config(ROOT / "studies" / "fluted-cup-geometry.toml")
    harmonics = [v for v in cfg.variables if ".cos." in v.name or ".sin." in v.name]
    assert len(harmonics) == 24 and len(cfg.variables) == 30 and cfg.mesh.waves == 12
    r = subprocess.run([sys.executable, "-m", "pdemesh.cli", "mesh",
                        "studies/fluted-cup-geometry.toml", "--out", str(tmp_path), "--json",
                        "--no-render"], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["waves"] == 12 and s["n_columns"] == 12 * ELEMENTS_PER_WAVE
    assert s["alpha_min"] >= 0.9 and s["inverted"] == 0  # issue 27: fluted walls, default smoothing


def test_native_and_calculix_buckle_a_fluted_cup_alike(ccx):
    """Issue 27 acceptance: native against CalculiX (S6) buckling of a fluted cup within 5 %:
    K = 6 flutes along the wall (a = 0.66, 1 mm on the four derivative rings), 10 elements per
    wave, 1680 triangles. Measured: 4.855 against 4.862 (-0.15 %), max shear -2.5 %; the deep
    K = 12 flutes (a = 0.33, 30 rows x 120 columns): 6.908 against 6.970 (-0.9 %)."""
    from pdemesh.container.model import ContainerModel

    model = ContainerModel(fluted_config(6, 1e-3, rows=15, columns=60, a=0.66))
    native = model.analyse(model.x0).info
    calculix = model.analyse(model.x0, backend="calculix").info
    assert abs(native["buckling_factor"] / calculix["buckling_factor"] - 1.0) <= 0.05
    # the max shear of the linear state: 2.5 % apart here, 3.8 % on the plain cup (30 rows)
    assert abs(native["stress"] / calculix["stress"] - 1.0) <= 0.05


def test_the_memory_guard_counts_the_columns_the_waves_add(monkeypatch):
    """The guard first estimates the triangles asked for, then the mesh as built: the wave
    rule may add columns (here 12000 asked, about 14000 built for harmonic 14), and a machine
    that holds the first but not the second refuses the model in one line."""
    from pdemesh.container import ContainerModel, resources

    raw = _raw([_var(f"{r}.cos.14", 2e-3) for r in ("d0", "c0", "d1", "c1")])
    raw["mesh"] = {**raw["mesh"], "n_triangles": 12000}
    cfg = parse(raw, str(STUDY))
    model = ContainerModel(cfg)
    built = model.base_mesh.n_triangles
    assert built > 12000
    assert model.resources == resources.estimate(built)
    between = 0.5 * (resources.estimate(12000)["bytes"] + resources.estimate(built)["bytes"])
    monkeypatch.setattr(resources, "free_memory", lambda: between)
    with pytest.raises(InputError, match=f"a mesh of {built} triangles"):
        ContainerModel(cfg)
