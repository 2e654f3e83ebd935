"""The crush test in CalculiX: NLGEOM steps driving the platens, force against travel.

One job: the CalculiX side of ``pdemesh.shell.crush``: write the deck (``deck.write_deck``:
S6 shells, material, supports) with the crush's steps (``crushdeck.crush_steps``: every
node of a moving platen driven by its travel, the platen's reference node kept only to
print the travel), run ccx and read the path back. ``quasi_static=None`` (default): one
``*STATIC`` step over the travel. On the thin imperfect cone wall it ends just before the
force peak, where the static path under travel control has a singular tangent (ccx's
Newton cycles there whatever the increment, the iteration limits and the minimum
increment; ccx's own first buckling modes differ from the native one that seeds the
imperfection). ``QuasiStatic(...)``: a
``*STATIC`` step to a fraction of the travel, then an implicit ``*DYNAMIC`` step at a
constant platen speed through the rest, which the wall's inertia carries through a snap;
ccx 2.20 converges it only in sub-micrometre increments on the plastic wall, so it is meant
for a short travel window around the peak (docs/theory.md, "Rigid platens"; its
``mass_scale`` scales the density, with the kinetic fraction flagged above KINETIC_LIMIT).
The path has travel (m, the first platen's reference node), force (N, sum s RF_k over the
platen's nodes, ``deck._platen_lines``), force_1 ... for further platens, work (J, the first
platen's force integrated over its travel) and kinetic (J, of the printed corner velocities,
``kinetic_energy``; NaN in the static step). The result's stress fields are NaN (no stresses
printed per increment).
"""

from __future__ import annotations

import re
import shutil
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from pdemesh.errors import CalculixError, InputError

from ..model import DOF_PER_NODE, ShellModel, ShellResult
from ..options import Newton, Section
from .crushdeck import QuasiStatic, crush_steps
from .deck import write_deck
from .parse import parse_sta
from .run import _JOB, _execute, find_ccx

KINETIC_LIMIT = 1e-3  # kinetic energy / platen work above which a path is not quasi-static
_HEADER = re.compile(r"^\s*(.+?)\s+(?:\(\S+\)\s+)?for set (\S+) and time\s+(\S+)")


def _blocks(text: str):
    """(quantity, set, time, rows) of each print block of a ``.dat`` text, in order."""
    cur, rows = None, []
    for line in text.splitlines():
        m = _HEADER.match(line)
        if m:
            if cur is not None:
                yield (*cur, rows)
            cur, rows = (m.group(1), m.group(2), float(m.group(3))), []
        elif cur is not None and line.strip():
            rows.append(line.split())
    if cur is not None:
        yield (*cur, rows)


def kinetic_energy(model: ShellModel, mass_scale: float = 1.0):
    """A function of ccx's printed corner velocities (k, 4: id, vx, vy, vz) giving the
    kinetic energy (J) of the velocity field interpolated linearly on the facets:
    1/2 sum_e rho t_e A_e / 12 (sum_a |v_a|^2 + |sum_a v_a|^2), the linear triangle's
    consistent mass (ccx's S6 mass sits mostly on the mid-side nodes, not printed), with
    rho the density times ``mass_scale`` (the deck's: the energy of the scaled model)."""
    p = model.nodes[model.triangles]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    m_e = mass_scale * model.material.density * model.element_thickness() * area / 12.0

    def energy(V: np.ndarray) -> float:
        v = np.zeros((model.n_nodes, 3))
        v[V[:, 0].astype(np.int64) - 1] = V[:, 1:4]
        ve = v[model.triangles]
        return 0.5 * float(m_e @ ((ve ** 2).sum((1, 2)) + (ve.sum(1) ** 2).sum(1)))

    return energy


def read_path(text: str, platens: list, kinetic=None, dynamic_after: float = 0.0):
    """(path DataFrame: travel (m), force (N), force_1, ..., work (J, of the first platen:
    the trapezoidal integral of its force over its travel), kinetic (J, ``kinetic`` of the
    printed corner velocities at total times after ``dynamic_after``, the start of the
    dynamic step; NaN before: a static step's velocities are ccx's pseudo rates)
    and the last corner displacements (k, 4) with ccx node ids, from the ``.dat`` text of a
    crush run. A row per increment, started
    by the reference nodes' displacements."""
    rows, disp, energy = [], None, np.nan
    for what, name, t, data in _blocks(text):
        # per increment ccx prints the corner nodes, then the reference nodes, then RF
        if name == "NREF":
            # dof 1 of the first platen's reference node is its travel (lowest id first)
            rows.append({"travel": float(data[0][1]),
                         "kinetic": energy if t > dynamic_after else np.nan})
            energy = np.nan
        elif name == "NCORNER" and what.startswith("displacements"):
            disp = np.array([r[:4] for r in data], dtype=float)
        elif name == "NCORNER" and what.startswith("velocities") and kinetic is not None:
            energy = kinetic(np.array([r[:4] for r in data], dtype=float))
        elif name.startswith("NP") and rows:
            i = int(name[2:])
            _, k, s, _ = platens[i]
            key = "force" if i == 0 else f"force_{i}"
            rows[-1][key] = s * sum(float(r[1 + k]) for r in data)
    cols = ["travel"] + ["force" if i == 0 else f"force_{i}" for i in range(len(platens))]
    frame = pd.DataFrame(rows, columns=cols + ["kinetic"])
    w, f = frame["travel"].to_numpy(), frame["force"].to_numpy()
    frame["work"] = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(w))]) \
        + (0.5 * f[0] * w[0] if len(w) else 0.0)
    return frame[cols + ["work", "kinetic"]], disp


def crush_calculix(model: ShellModel, section: Section, newton: Newton, *,
                   quasi_static: QuasiStatic | None = None, ccx: str | None = None,
                   threads: int | None = None, timeout: float = 3600.0,
                   keep_dir=None) -> ShellResult:
    """The NLGEOM crush of ``model`` (its platens' travel; ``newton.load_steps`` initial
    increments over the whole travel, ``section.layers`` layers; ``quasi_static`` as in the
    module docstring): a ShellResult whose ``path`` has one row per converged increment,
    NaN stresses; ``converged`` when the full travel was reached."""
    if quasi_static is not None and not model.material.density > 0:
        raise InputError("crush: the quasi-static dynamic CalculiX crush needs the material's "
                         "density (> 0 kg/m^3), or quasi_static=None (static only)")
    exe = find_ccx(ccx)
    t0 = time.perf_counter()
    folder = Path(keep_dir if keep_dir is not None else tempfile.mkdtemp(prefix="pdemesh_ccx_"))
    folder.mkdir(parents=True, exist_ok=True)
    deck = folder / f"{_JOB}.inp"
    info = write_deck(model, deck, load_steps=newton.load_steps, layers=section.layers,
                      geometry="nonlinear")
    travel = model.platens[0].travel
    deck.write_text(crush_steps(deck.read_text(), model.n_nodes, info["platen_refs"],
                                newton.load_steps, quasi_static, travel))
    proc, log, errors = _execute(exe, folder, threads, timeout)
    sta, dat = folder / f"{_JOB}.sta", folder / f"{_JOB}.dat"
    iterations = parse_sta(sta.read_text())[0] if sta.exists() else 0
    after = 1.0 if quasi_static is not None and quasi_static.start > 0 else 0.0
    scale = 1.0 if quasi_static is None else quasi_static.mass_scale
    path, U = (read_path(dat.read_text(), info["platen_refs"], kinetic_energy(model, scale),
                         after)
               if dat.exists() else (None, None))
    if path is None or not len(path):
        raise CalculixError(f"ccx crush failed (exit {proc.returncode}): "
                            f"{errors[0] if errors else log.strip()[-200:]}; files in {folder}",
                            str(folder))
    reached = float(path["travel"].iloc[-1]) / travel
    converged = ("Job finished" in log and proc.returncode == 0 and not errors
                 and reached >= 1.0 - 1e-6)
    disp = np.full((model.n_nodes, DOF_PER_NODE), np.nan)
    if U is not None:
        disp[:, 3:] = 0.0
        disp[U[:, 0].astype(np.int64) - 1, :3] = U[:, 1:4]
    nan = np.full(model.n_elements, np.nan)
    msg = _message(section, quasi_static, path, reached, converged, errors)
    if "NOT quasi-static" in msg:
        warnings.warn(msg, UserWarning, stacklevel=3)
    if keep_dir is None and converged:
        shutil.rmtree(folder, ignore_errors=True)
    return ShellResult(disp, np.zeros_like(disp), nan, nan.copy(), nan.copy(), converged,
                       iterations, time.perf_counter() - t0, backend="calculix", message=msg,
                       load_factor=min(reached, 1.0), path=path,
                       platen_forces=path.filter(like="force").iloc[-1].to_numpy(float))


def kinetic_fraction(path: pd.DataFrame) -> float:
    """The largest kinetic energy / platen work of the dynamic rows up to the force peak
    (NaN without them): how quasi-static the path stayed before the peak."""
    k = int(np.argmax(path["force"].to_numpy()))
    head = path.iloc[: k + 1]
    ratio = head["kinetic"] / head["work"]
    return float(ratio.max()) if ratio.notna().any() else float("nan")


def _dynamic_part(quasi_static: QuasiStatic, path) -> str:
    """How the dynamic step ran and how quasi-static it stayed (flagged above
    ``KINETIC_LIMIT``: the peak is then that of a dynamic, not a quasi-static, crush)."""
    q, ke = quasi_static, kinetic_fraction(path)
    scaled = f", density x {q.mass_scale:.3g}" if q.mass_scale != 1.0 else ""
    flag = (f"; NOT quasi-static: above {KINETIC_LIMIT:g}, lower mass_scale or speed"
            if ke > KINETIC_LIMIT else "")
    return (f"static to {q.start:.3g} of the travel, then dynamic at {1e3 * q.speed:.3g} mm/s"
            f"{scaled} (kinetic energy / platen work up to the peak {ke:.2g}{flag})")


def _message(section: Section, quasi_static, path, reached: float, converged: bool,
             errors) -> str:
    how = "static" if quasi_static is None else _dynamic_part(quasi_static, path)
    msg = (f"ccx S6 NLGEOM crush ({how}), {section.layers} layer(s), reached travel "
           f"fraction {reached:.4g}")
    return msg + ("" if converged else "; NOT converged: " + "; ".join(errors[:2]))
