"""The crush test in CalculiX: an NLGEOM step driving the platens, force against travel.

One job: the CalculiX side of ``pdemesh.shell.crush``. The deck is that of ``deck.write_deck``
(S6 shells, the platens as reference nodes tied by ``*EQUATION``, their travel ramped over
the step) with its print requests replaced by the path's: the platen nodes' RF and the corner
displacements after every increment (ccx applies one print frequency to all requests, so the
element stresses, which would be printed as often, are not requested: the result's stress
fields are NaN). The platen force is sum s RF_k over its nodes (``deck._platen_lines``), the
travel the step time times the platen's travel. See docs/theory.md, "Rigid platens".
"""

from __future__ import annotations

import re
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from pdemesh.errors import CalculixError

from ..model import DOF_PER_NODE, ShellModel, ShellResult
from ..options import Newton, Section
from .deck import write_deck
from .parse import parse_sta
from .run import _JOB, _execute, find_ccx

_FORCES = re.compile(r"^\s*forces \(fx,fy,fz\) for set (\S+) and time\s+(\S+)")
_DISP = re.compile(r"^\s*displacements \(vx,vy,vz\) for set NCORNER and time\s+(\S+)")


def _path_outputs(deck: Path, n: int, platens: list) -> None:
    """Replace the deck's print requests by the per-increment path outputs."""
    text = deck.read_text()
    head = text[: text.index("*NSET, NSET=NCORNER, GENERATE")]
    lines = ["*NSET, NSET=NCORNER, GENERATE", f"1, {n}, 1",
             "*NODE PRINT, NSET=NCORNER, FREQUENCY=1", "U"]
    for i, (ids, *_) in enumerate(platens):
        lines += [f"*NSET, NSET=NP{i}"] + [f"{v}," for v in ids]
        lines += [f"*NODE PRINT, NSET=NP{i}, FREQUENCY=1", "RF"]
    deck.write_text(head + "\n".join(lines + ["*END STEP"]) + "\n")


def read_path(text: str, platens: list, travel: float):
    """(path DataFrame: travel (m), force (N), force_1, ...; last corner displacements (k, 4)
    with ccx node ids) from the ``.dat`` text of a crush run."""
    forces: dict = {}
    disp, cur, rows = None, None, []

    def close():
        if cur is None:
            return
        a = np.array(" ".join(" ".join(r.split()[:4]) for r in rows).split(),
                     dtype=float).reshape(-1, 4)
        if cur[0] == "U":
            return a
        i = int(cur[0][2:])
        _, k, s, _ = platens[i]
        forces.setdefault(cur[1], {})[i] = s * a[:, 1 + k].sum()
        return None

    for line in text.splitlines() + ["forces (fx,fy,fz) for set END and time 0"]:
        mf, md = _FORCES.match(line), _DISP.match(line)
        if mf or md:
            got = close()
            disp = got if got is not None else disp
            cur = ("U", float(md.group(1))) if md else (mf.group(1), float(mf.group(2)))
            cur = None if cur[0] == "END" else cur
            rows = []
        elif cur is not None and line.strip():
            rows.append(line)
    times = sorted(forces)
    cols = {"travel": [t * travel for t in times]}
    for i in range(len(platens)):
        cols["force" if i == 0 else f"force_{i}"] = [forces[t].get(i, np.nan) for t in times]
    return pd.DataFrame(cols), disp


def crush_calculix(model: ShellModel, section: Section, newton: Newton, *,
                   ccx: str | None = None, threads: int | None = None,
                   timeout: float = 3600.0, keep_dir=None) -> ShellResult:
    """The NLGEOM crush of ``model`` (its platens' travel over one step, ``newton.load_steps``
    initial increments, ``section.layers`` layers): a ShellResult whose ``path`` has the
    columns travel and force (one row per converged increment), NaN stresses."""
    exe = find_ccx(ccx)
    t0 = time.perf_counter()
    folder = Path(keep_dir if keep_dir is not None else tempfile.mkdtemp(prefix="pdemesh_ccx_"))
    folder.mkdir(parents=True, exist_ok=True)
    deck = folder / f"{_JOB}.inp"
    info = write_deck(model, deck, load_steps=newton.load_steps, layers=section.layers,
                      geometry="nonlinear")
    _path_outputs(deck, model.n_nodes, info["platen_refs"])
    proc, log, errors = _execute(exe, folder, threads, timeout)
    sta, dat = folder / f"{_JOB}.sta", folder / f"{_JOB}.dat"
    iterations, total = parse_sta(sta.read_text()) if sta.exists() else (0, 0.0)
    if not dat.exists() or total <= 0:
        raise CalculixError(f"ccx crush failed (exit {proc.returncode}): "
                            f"{errors[0] if errors else log.strip()[-200:]}; files in {folder}",
                            str(folder))
    path, U = read_path(dat.read_text(), info["platen_refs"], model.platens[0].travel)
    converged = "Job finished" in log and proc.returncode == 0 and total >= 1.0 - 1e-9
    disp = np.full((model.n_nodes, DOF_PER_NODE), np.nan)
    if U is not None:
        disp[:, 3:] = 0.0
        disp[U[:, 0].astype(np.int64) - 1, :3] = U[:, 1:4]
    nan = np.full(model.n_elements, np.nan)
    msg = (f"ccx S6 NLGEOM crush, {section.layers} layer(s), reached travel fraction "
           f"{total:.4g}" + ("" if converged else "; NOT converged: " + "; ".join(errors[:2])))
    if keep_dir is None and converged:
        shutil.rmtree(folder, ignore_errors=True)
    return ShellResult(disp, np.zeros_like(disp), nan, nan.copy(), nan.copy(), converged,
                       iterations, time.perf_counter() - t0, backend="calculix", message=msg,
                       load_factor=min(total, 1.0), path=path,
                       platen_forces=path.iloc[-1, 1:].to_numpy(float) if len(path) else None)
