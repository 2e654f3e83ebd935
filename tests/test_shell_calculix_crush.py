"""The CalculiX crush deck and its path (``shell.calculix.crushdeck``, ``calculix.crush``).

Without ccx: the static-then-dynamic steps written for a small tube (one amplitude in total
time over both steps, numbers within ccx's 20-character fields, the velocities printed in
the dynamic step, the platen's nodes driven directly), the path read back from a ``.dat``
excerpt in ccx's print format, and the bad inputs (one-line InputError). The crush of the
imperfect cone wall against the native solver is ``tests/test_shell_platens.py`` (slow,
needs ccx).
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from pdemesh.errors import InputError
from pdemesh.shell import Material, Platen, ShellModel, crush
from pdemesh.shell.calculix import QuasiStatic
from pdemesh.shell.calculix.crush import kinetic_energy, kinetic_fraction, read_path
from pdemesh.shell.calculix.crushdeck import crush_steps
from pdemesh.shell.calculix.deck import write_deck
from pdemesh.shell.crush import _driven
from pdemesh.verification.buckling import _cells


def _tube(density=1000.0):
    """A short tube (12 x 2 cells, axis z) on an axial base support, a held platen on top."""
    Z, P = np.meshgrid(np.linspace(0, 0.01, 3), np.linspace(0, 2 * np.pi, 13)[:-1],
                       indexing="ij")
    nodes = np.stack([0.02 * np.cos(P).ravel(), 0.02 * np.sin(P).ravel(), Z.ravel()], 1)
    ids = np.arange(len(nodes)).reshape(3, 12)
    tri = _cells(np.concatenate([ids, ids[:, :1]], 1))
    mat = Material(E=2e9, nu=0.3, density=density, yield_stress=40e6)
    fixed = [(n, 2) for n in ids[0]] + [(ids[1, 0], 0), (ids[1, 0], 1), (ids[1, 3], 0)]
    m = ShellModel(nodes, tri, 2e-3, mat, fixed=fixed,
                   platens=(Platen(ids[-1], (0, 0, -1), 0.0, "held"),))
    return _driven(m, 4e-4)


def _deck(tmp_path, quasi_static, load_steps=8):
    m = _tube()
    info = write_deck(m, tmp_path / "c.inp", load_steps=load_steps, layers=2,
                      geometry="nonlinear")
    text = crush_steps((tmp_path / "c.inp").read_text(), m.n_nodes, info["platen_refs"],
                       load_steps, quasi_static, 4e-4)
    return text, info


def test_static_then_dynamic_steps(tmp_path):
    q = QuasiStatic(start=0.25, speed=2e-3, increment=1e-6)
    text, info = _deck(tmp_path, q)
    steps = text.split("*STEP")[1:]
    assert len(steps) == 2 and "*STATIC" in steps[0] and "*DYNAMIC, ALPHA=-0.05" in steps[1]
    # one ramp in total time: 1/4 of the travel at the static step's end (time 1), all of
    # it after the dynamic period (3/4 of 0.4 mm at 2 mm/s = 0.15 s)
    assert "*AMPLITUDE, NAME=RAMP, TIME=TOTAL TIME\n0., 0., 1., 0.25, 1.15, 1.\n" in text
    ids, k, s, ref = info["platen_refs"][0]
    # the platen's nodes driven directly (u_z = -w), not tied to the reference node
    assert "*EQUATION" not in text
    for step in steps:
        assert f"*BOUNDARY, AMPLITUDE=RAMP\n{ref}, 1, 1, 0.0004\n{ids[0]}, 3, 3, -0.0004\n" in step
        assert "*NODE PRINT, NSET=NREF, FREQUENCY=1\nU\n" in step
    # the corner velocities, and ccx's energies (printed because ccx wants them from the
    # first step on; its ELKE is not usable after a static step), in both steps
    energies = "*EL PRINT, ELSET=EALL, TOTALS=ONLY, FREQUENCY=1\nELSE, ELKE\n"
    for step in steps:
        assert "NSET=NCORNER, FREQUENCY=1\nU, V\n" in step and energies in step
    # the static step: 2 increments of the 8 over the travel (0.05 mm each); the dynamic:
    # initial 1 um / 2 mm/s = 5e-4 s, largest the static travel increment 0.05 mm = 0.025 s
    assert "*STATIC\n0.5, 1.0, 0.0005, 0.5\n" in steps[0]
    assert "\n0.0005, 0.15, 5e-08, 0.025\n" in steps[1]
    assert "*NSET" not in steps[1]  # the sets are defined once, in the first step
    # ccx reads a number from a field of at most 20 characters
    fields = re.findall(r"[-+0-9.eE]+", "\n".join(ln for ln in text.splitlines()
                                                   if not ln.startswith("*")))
    assert max(len(f) for f in fields) <= 20


def _densities(text):
    return re.findall(r"\*DENSITY\n(.+)\n", text)


def test_mass_scale_only_in_the_dynamic_step(tmp_path):
    """mass_scale multiplies the deck's density; the static-only deck keeps the material's.
    ccx uses the density only for inertia (and gravity loads, which the crush deck has not),
    so the static step before the dynamic one is the same as without scaling."""
    plain, _ = _deck(tmp_path, QuasiStatic(start=0.25, speed=2e-3))
    scaled, _ = _deck(tmp_path, QuasiStatic(start=0.25, speed=2e-3, mass_scale=1e4))
    static, _ = _deck(tmp_path, None)
    assert _densities(static) == _densities(plain) == ["1000"]
    assert _densities(scaled) == ["10000000"]
    assert "GRAV" not in scaled and "CENTRIF" not in scaled
    # nothing else of the deck changes (the density's data line is the only difference)
    assert scaled.replace("*DENSITY\n10000000\n", "*DENSITY\n1000\n") == plain


def test_kinetic_energy_of_the_scaled_mass():
    """The energy of the scaled model: exactly mass_scale times the unscaled one (linear in
    the density), so the kinetic fraction is that of the model ccx integrated."""
    nodes = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    model = ShellModel(nodes, np.array([[0, 1, 2]]), 1e-3, Material(1e9, 0.3, density=1000.0))
    V = np.array([[1, 0.0, 0.0, -1e-3], [2, 0.0, 0.0, -1e-3], [3, 0.0, 0.0, -1e-3]])
    assert kinetic_energy(model, 1e4)(V) == pytest.approx(1e4 * kinetic_energy(model)(V),
                                                          rel=1e-12)


def test_static_only_and_dynamic_only_steps(tmp_path):
    text, _ = _deck(tmp_path, None)
    assert text.count("*STEP") == 1 and "*STATIC\n0.125, 1.0, 0.000125, 0.125\n" in text
    assert "AMPLITUDE" not in text
    text, _ = _deck(tmp_path, QuasiStatic(start=0.0, speed=1e-3))
    assert text.count("*STEP") == 1 and "*DYNAMIC" in text and "*NSET, NSET=NREF" in text
    assert "*AMPLITUDE, NAME=RAMP, TIME=TOTAL TIME\n0., 0., 0.4, 1.\n" in text


_DAT = """
 displacements (vx,vy,vz) for set NCORNER and time  0.5000000E+00

         1  1.000000E-06  0.000000E+00 -2.000000E-05
         2  0.000000E+00  0.000000E+00 -2.000000E-05
         3  0.000000E+00  0.000000E+00  0.000000E+00

 velocities (vx,vy,vz) for set NCORNER and time  0.5000000E+00

         1  0.000000E+00  0.000000E+00 -1.000000E-03
         2  0.000000E+00  0.000000E+00 -1.000000E-03
         3  0.000000E+00  0.000000E+00 -1.000000E-03

 displacements (vx,vy,vz) for set NREF and time  0.5000000E+00

        40  2.000000E-04  0.000000E+00  0.000000E+00

 forces (fx,fy,fz) for set NP0 and time  0.5000000E+00

        21  1.000000E+00  2.000000E+00 -3.000000E+02
        22  0.000000E+00 -2.000000E+00 -1.000000E+02
"""


def test_path_read_from_the_dat_format():
    platens = [(np.array([21, 22]), 2, -1.0, 40)]
    two = _DAT + _DAT.replace("0.5000000E+00", "0.6000000E+00").replace(
        "2.000000E-04", "2.400000E-04").replace("-3.000000E+02", "-5.000000E+02")
    nodes = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    model = ShellModel(nodes, np.array([[0, 1, 2]]), 1e-3, Material(1e9, 0.3, density=1000.0))
    path, disp = read_path(two, platens, kinetic_energy(model), dynamic_after=0.5)
    # travel from the reference node's dof 1; force sum s RF_z = -(-300 - 100) N
    assert path["travel"].tolist() == [2e-4, 2.4e-4]
    assert path["force"].tolist() == [400.0, 600.0]
    # work: the first row from 0 (0.5 F w), then the trapezoid: 0.04 + 500 * 4e-5 J
    assert path["work"].tolist() == pytest.approx([0.04, 0.06], rel=1e-12)
    # a uniform velocity v: 1/2 m v^2, m = rho t A = 1000 * 1e-3 * 0.5 kg (exact for the
    # linear triangle's consistent mass); the static row (time 0.5) has none
    assert np.isnan(path["kinetic"].iloc[0])
    assert path["kinetic"].iloc[1] == pytest.approx(0.5 * 0.5 * 1e-6, rel=1e-12)
    assert kinetic_fraction(path) == pytest.approx(0.5 * 0.5 * 1e-6 / 0.06)
    assert disp.shape == (3, 4) and disp[0, 3] == -2e-5


def test_bad_quasi_static_inputs():
    for bad in (dict(start=1.0), dict(start=-0.1), dict(speed=0.0), dict(alpha=0.1),
                dict(increment=0.0), dict(mass_scale=0.5), dict(mass_scale=float("inf")),
                dict(mass_scale=float("nan"))):
        with pytest.raises(InputError, match="QuasiStatic"):
            QuasiStatic(**bad)
    m = _tube()
    with pytest.raises(InputError, match="backend='calculix'"):
        crush(m, 4e-4, quasi_static=QuasiStatic())
    no_mass = _tube(density=0.0)
    with pytest.raises(InputError, match="density"):
        crush(no_mass, 4e-4, backend="calculix", quasi_static=QuasiStatic())


def test_message_flags_a_path_that_is_not_quasi_static():
    """The message states the kinetic fraction up to the peak and flags it above
    KINETIC_LIMIT (then the located peak is a dynamic one, not the quasi-static crush's)."""
    import pandas as pd

    from pdemesh.shell.calculix.crush import KINETIC_LIMIT, _message
    from pdemesh.shell.options import Section

    q = QuasiStatic(start=0.5, mass_scale=1e4)
    for ke, flagged in ((0.5 * KINETIC_LIMIT, False), (2 * KINETIC_LIMIT, True)):
        # the peak in the second row; the kinetic energy after it does not count
        path = pd.DataFrame({"travel": [1.0, 2.0, 3.0], "force": [1.0, 2.0, 1.0],
                             "work": [0.5, 2.0, 3.5], "kinetic": [np.nan, 2.0 * ke, 100.0]})
        msg = _message(Section(layers=4), q, path, 1.0, True, [])
        assert f"density x 1e+04 (kinetic energy / platen work up to the peak {ke:.2g}" in msg
        assert ("NOT quasi-static" in msg) == flagged


@pytest.mark.ccx
def test_mass_scaled_tube_keeps_its_peak(ccx):
    """The short plastic tube crushed in ccx, static to 0.1 mm then dynamic at 1 mm/s to
    0.4 mm (its plastic peak near 0.195 mm in the dynamic step): density x 100 gives the
    unscaled peak, density x 1e6 does not and is flagged.

    Tolerance: the platen's extra work in the scaled run is the extra kinetic energy it
    stores, so the force differs by about dKE/dw <= KE_max / dw over the dynamic travel dw:
    the kinetic fraction (1.1e-6 measured at x 100) times W / (F dw) (about 1.5 here) is
    below 1e-5 of the peak; ccx's increments near the peak are the same with and without
    scaling (measured 0.005 %, 9350.6 against 9351.1 N). 1e-3 keeps margin for ccx's
    increment control and still fails by far at x 1e6 (measured +5.6 %, kinetic fraction
    6.3e-3)."""
    m = _tube()

    def run(scale):
        q = QuasiStatic(0.25, 1e-3, increment=8e-6, mass_scale=scale)
        return crush(m, 4e-4, backend="calculix", ccx=ccx, load_steps=16, layers=2,
                     quasi_static=q)

    ref, scaled = run(1.0), run(1e2)
    assert ref.travel_at_peak > 1e-4  # the peak lies in the dynamic step
    assert abs(scaled.peak_force / ref.peak_force - 1) < 1e-3
    assert kinetic_fraction(scaled.result.path) < 1e-5
    assert "NOT quasi-static" not in scaled.message
    with pytest.warns(UserWarning, match="NOT quasi-static"):
        over = run(1e6)
    assert over.peak_force > (1 + 1e-2) * ref.peak_force
    assert "NOT quasi-static" in over.message
