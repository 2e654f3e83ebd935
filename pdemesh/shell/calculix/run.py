"""Running CalculiX: find ``ccx``, write the deck, run it, read the results back.

One job: the CalculiX backend of :func:`pdemesh.shell.solve.solve`. The deck
(:mod:`.deck`) is run by ``ccx`` in a temporary folder (kept on failure or with
``keep_dir``), on ``threads`` threads (default 1), and the output (:mod:`.parse`) becomes a
:class:`~pdemesh.shell.model.ShellResult` with ``backend="calculix"``. ccx prints results at
the end of the step only: a step that does not converge gives ``converged=False``, the last
converged load factor (from the ``.sta`` file) and NaN fields. A converged result out of force
equilibrium (ccx solves an under-supported model silently) raises :class:`CalculixError`.
Seconds are wall clock of the whole call. ``geometry="nonlinear"``: an NLGEOM step (large
rotations; finite-strain J2 for plastic materials), load-controlled (ccx has no arc-length
method); its ``path`` has one row, the end of the step (ccx prints only there). See
docs/theory.md, "CalculiX reference model".
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from pdemesh.errors import CalculixError, CalculixNotFound, ShellConvergenceError

from .. import path as lpath
from ..model import DOF_PER_NODE, ShellModel, ShellResult
from ..options import Newton, Section, gather
from .deck import write_deck
from .parse import element_fields, parse_dat, parse_sta, reactions

_JOB = "shell"


def find_ccx(ccx: str | None = None) -> str:
    """Path of the ccx executable (argument, $CCX, or ``ccx`` on PATH); CalculixNotFound if none."""
    name = ccx or os.environ.get("CCX") or "ccx"
    path = shutil.which(name)
    if path is None:
        raise CalculixNotFound(
            f"CalculiX executable {name!r} not found; install it (apt-get install calculix-ccx) "
            "or pass ccx=/path/to/ccx"
        )
    return path


def _environment(threads: int | None) -> dict:
    """ccx's environment: this process's, with ccx's solver threads set (default 1)."""
    env = dict(os.environ)
    env["OMP_NUM_THREADS"] = str(threads or 1)
    env["CCX_NPROC_EQUATION_SOLVER"] = str(threads or 1)
    return env


def run_job(exe: str, folder: Path, job: str, *, what: str, threads: int | None = None,
            timeout: float = 3600.0) -> str:
    """Run ``ccx -i job`` in ``folder`` on ``threads`` threads (default 1) and return its log
    (also written to ``folder/ccx.log``). A timeout, a non-zero exit, an ``*ERROR`` line or a
    log without "Job finished" raise CalculixError naming ``what`` and the kept folder."""
    try:
        proc = subprocess.run([exe, "-i", job], cwd=folder, env=_environment(threads),
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        raise CalculixError(f"ccx timed out after {timeout} s; deck kept in {folder}",
                            str(folder)) from exc
    log = proc.stdout + proc.stderr
    (folder / "ccx.log").write_text(log)
    errors = [ln.strip() for ln in log.splitlines() if "*ERROR" in ln]
    if proc.returncode != 0 or errors or "Job finished" not in log:
        first = errors[0] if errors else (log.strip().splitlines() or ["(no output)"])[-1]
        raise CalculixError(f"ccx {what} failed (exit {proc.returncode}): {first}; deck and "
                            f"log kept in {folder}", str(folder))
    return log


def solve_calculix(
    model: ShellModel,
    section: Section | None = None,
    newton: Newton | None = None,
    *,
    element: str = "S6",
    keep_dir=None,
    line_loads: bool = True,
    stress: str = "3d",
    ccx: str | None = None,
    timeout: float = 3600.0,
    threads: int | None = None,
    geometry: str = "linear",
    track=(),
    **options,
) -> ShellResult:
    """Solve ``model`` with CalculiX and return a ShellResult (backend "calculix").

    section, newton: the analysis options (``pdemesh.shell.options``; or their fields as the
    old keywords ``layers=``, ``load_steps=``): CalculiX takes the layers (its through-thickness
    integration of a plastic shell) and the initial number of load increments; the native
    element operators and Newton tolerances do not apply to it.

    keep_dir: folder to write the deck and ccx output into and keep (default: a temporary
    folder, removed on success and kept on failure). line_loads: redistribute boundary line
    loads onto the quadratic edges (see ``deck._edge_line_loads``). stress: "3d" (default) von
    Mises and Tresca of the full ccx stress tensor, the measure ccx's own plasticity uses; or
    "plane", shell theory's plane-stress measures of the in-plane components (sigma_3 = 0).
    They differ only where ccx's expanded solid carries through-thickness stress, chiefly at
    clamped edges (Poisson-thickness locking of the C3D15: up to 16 % on a coarse mesh).
    timeout in seconds. threads: number of solver threads (OMP_NUM_THREADS, default 1).
    geometry: "linear" or "nonlinear" (NLGEOM). track: (node, dof) pairs recorded in the
    one-row ``path`` (translations; ccx prints no shell rotations: 0).
    raise_on_failure: raise ShellConvergenceError when the step does not converge. Other
    ``options`` (native-only keywords) are accepted and ignored.
    """
    if stress not in ("3d", "plane"):
        raise ValueError(f"stress must be '3d' or 'plane', got {stress!r}")
    section, newton, _ = gather(options, section, newton)
    load_steps, layers = newton.load_steps, section.layers
    track = lpath.check_track(track, model.n_nodes)
    exe = find_ccx(ccx)
    t0 = time.perf_counter()
    raise_on_failure = bool(options.pop("raise_on_failure", False))
    if keep_dir is not None:
        folder = Path(keep_dir)
    else:
        folder = Path(tempfile.mkdtemp(prefix="pdemesh_ccx_"))
    folder.mkdir(parents=True, exist_ok=True)
    keep = keep_dir is not None
    deck = folder / f"{_JOB}.inp"
    info = write_deck(
        model, deck, load_steps=load_steps, layers=layers, element=element,
        line_loads=line_loads, geometry=geometry,
    )
    proc, log, errors = _execute(exe, folder, threads, timeout)
    dat, sta = folder / f"{_JOB}.dat", folder / f"{_JOB}.sta"
    iterations, total = parse_sta(sta.read_text()) if sta.exists() else (0, 0.0)
    finished = "Job finished" in log and proc.returncode == 0 and not errors
    data = parse_dat(dat.read_text()) if dat.exists() else {}
    if finished and "U" not in data or not finished and total <= 0:
        tail = log.strip().splitlines()
        first = errors[0] if errors else (tail[-1] if tail else "(no output)")
        raise CalculixError(
            f"ccx failed (exit {proc.returncode}): {first}; deck and log kept in {folder}",
            str(folder),
        )
    disp, reac, fields = _read_results(model, data, info, layers, stress, folder)
    converged = finished and total >= 1.0 - 1e-9
    if converged:
        _check_equilibrium(model, reac, folder)
    msg = _message(info, element, geometry, layers)
    if not converged:
        msg += (
            f"; NOT converged: reached load factor {total:.4g} (ccx printed no results: "
            "fields are NaN); " + "; ".join(errors[:2])
        )
        keep = True
        msg += f"; files kept in {folder}"
    elif keep:
        msg += f"; files in {folder}"
    layer = fields.get("layers")
    result = ShellResult(
        displacement=disp,
        reactions=reac,
        von_mises=fields["von_mises"],
        max_shear=fields["max_shear"],
        plastic_strain=fields["plastic_strain"],
        converged=converged,
        iterations=iterations,
        seconds=time.perf_counter() - t0,
        backend="calculix",
        message=msg,
        layer_von_mises=None if layer is None else layer[0],
        layer_max_shear=None if layer is None else layer[1],
        layer_plastic_strain=None if layer is None else layer[2],
        platen_forces=fields.get("platen_forces"),
        load_factor=min(total, 1.0),
        path=lpath.frame([lpath.row(min(total, 1.0), disp, track, iterations)] if "U" in data
                         else [], track),
    )
    if not keep:
        shutil.rmtree(folder, ignore_errors=True)
    if not converged and raise_on_failure:
        raise ShellConvergenceError(result.message, result)
    return result


def _execute(exe: str, folder: Path, threads: int | None, timeout: float):
    """Run the job in ``folder``: (completed process, its log, the log's *ERROR lines, each
    with the line after it). The log is also written to ``folder/ccx.log``."""
    try:
        proc = subprocess.run([exe, "-i", _JOB], cwd=folder, env=_environment(threads),
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        raise CalculixError(
            f"ccx timed out after {timeout} s; deck and log kept in {folder}", str(folder)
        ) from exc
    log = proc.stdout + proc.stderr
    (folder / "ccx.log").write_text(log)
    loglines = log.splitlines()
    errors = [
        " ".join(x.strip() for x in loglines[i : i + 2])
        for i, ln in enumerate(loglines)
        if "*ERROR" in ln
    ]
    return proc, log, errors


def _read_results(model: ShellModel, data: dict, info: dict, layers: int, stress: str,
                  folder: Path):
    """(displacements (n, 6), reactions (n, 6), element fields) from ccx's printed output;
    NaN where ccx printed none (a failed step prints nothing)."""
    try:
        n = model.n_nodes
        disp = np.zeros((n, DOF_PER_NODE))
        platen = (_platen_forces(data, info["platen_refs"], n + info["n_mid"])
                  if info["platen_refs"] else None)
        if "U" in data:
            U = data["U"]
            disp[U[:, 0].astype(np.int64) - 1, :3] = U[:, 1:4]
        else:  # ccx prints at the end of the step only: a failed step leaves no output
            disp[:] = np.nan
        reac = reactions(model, data.get("RF"), info["applied"], info["held"])
        if "RF" not in data:
            reac[:] = np.nan
        if "S" in data:
            fields = element_fields(model, data["S"], data.get("PEEQ"), layers, stress)
        else:
            nan = np.full(model.n_elements, np.nan)
            fields = {"von_mises": nan, "max_shear": nan.copy(), "plastic_strain": nan.copy()}
        fields["platen_forces"] = platen
    except (KeyError, ValueError, IndexError) as exc:
        raise CalculixError(
            f"could not read ccx results ({exc}); files kept in {folder}", str(folder)
        ) from exc
    return disp, reac, fields


def _platen_forces(data: dict, platens: list, n_ccx: int) -> np.ndarray:
    """(k,) the platens' forces along their directions (N): sum s RF_k over each platen's
    nodes (``deck._platen_lines``); the reference nodes' rows (ids above ``n_ccx``) are taken
    out of ``data["RF"]``."""
    RF = data.get("RF")
    if RF is None:
        return np.full(len(platens), np.nan)
    ids = RF[:, 0].astype(np.int64)
    out = np.array([s * RF[np.isin(ids, nodes), 1 + k].sum() for nodes, k, s, _ in platens])
    data["RF"] = RF[ids <= n_ccx]
    return out


def _check_equilibrium(model: ShellModel, reac: np.ndarray, folder: Path) -> None:
    """ccx solves a singular (under-supported) model silently: the reactions must balance the
    applied forces."""
    applied = model.loads[:, :3]
    scale = np.abs(applied).sum()
    imbalance = np.abs(reac[:, :3].sum(axis=0) + applied.sum(axis=0)).max()
    if scale > 0 and not imbalance <= 1e-3 * scale:  # ccx plastic residual tol 5e-3
        raise CalculixError(
            f"ccx result out of equilibrium (|sum reactions + loads| = {imbalance:.3g} N of "
            f"{scale:.3g} N applied): the model is not supported against rigid-body motion "
            f"or the supports are ignored by ccx; deck and log kept in {folder}",
            str(folder),
        )


def _message(info: dict, element: str, geometry: str, layers: int) -> str:
    """The result's message: what ccx ran, and the supports it had to drop or approximate."""
    msg = (
        f"ccx {element}{' NLGEOM' if geometry == 'nonlinear' else ''}, {info['n_mid']} "
        "mid-side nodes, "
        f"{layers} layer(s); rotations not output (0)"
    )
    if info["dropped"]:
        msg += f"; {info['dropped']} drilling-like rotational constraints dropped"
    if info["approximated"]:
        msg += f"; {info['approximated']} rotational constraints approximated (oblique plane)"
    return msg
