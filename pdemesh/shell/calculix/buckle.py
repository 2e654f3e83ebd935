"""CalculiX linear buckling (``*BUCKLE``, S6) with the reference load rescaled to find the lowest
factors.

One job: the CalculiX backend of :func:`pdemesh.shell.buckling.buckle`. The model is written
by :func:`.deck.write_deck` (same mesh, supports, consistent line loads as the static
reference) and its ``*STATIC`` step replaced by a ``*BUCKLE`` step. ccx 2.20 solves it by
shift-invert Lanczos with the shift fixed at 1 and keeps the eigenvalues nu = lambda /
(lambda - 1) of largest magnitude: factors below 1/2 (|nu| < 1) are never returned, and
factors in (1/2, 1) are interleaved with those above 1. Only when every factor exceeds 1 are
the returned ones the lowest, in order. So the reference load is rescaled: each run's lowest
factor lambda' is moved to ``target`` (default 5) by multiplying the load by lambda' / target,
until a run returns its lowest factor near the target (within target (1 +- window)): then
every factor of that run exceeds 1, none is missed above about 1/2, i.e. none of the original
load in (about lambda_1 / (2 target), lambda_1), and the factors are scaled back. ccx's
Lanczos never reaches negative factors (nu in (0, 1)): ``n_negative`` is 0 for this backend.
Mode shapes are the corner-node translations (ccx prints no shell rotations: 0). See
docs/theory.md, "Linear buckling".
"""

from __future__ import annotations

import re
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from pdemesh.errors import CalculixError

from ..model import DOF_PER_NODE, BucklingResult, ShellModel, normalise_modes
from .deck import write_deck
from .run import find_ccx, run_job

_JOB = "buckle"
_FACTORS = re.compile(r"B U C K L I N G\s+F A C T O R\s+O U T P U T")
_MODE = re.compile(r"E I G E N V A L U E\s+N U M B E R\s+(\d+)")
_DISP = re.compile(r"displacements \(vx,vy,vz\) for set NCORNER")
_NUMBER = re.compile(r"^\s*(\d+)\s+(\S+)\s*$")


def buckle_deck(model: ShellModel, path, *, n_modes: int, accuracy: float) -> None:
    """Write ``model`` as a ccx deck with one ``*BUCKLE`` step of ``n_modes`` factors."""
    refs = write_deck(model, path)["platen_refs"]
    text = Path(path).read_text()
    head, step = text.split("*STEP", 1)
    lines = step.splitlines()
    cload: list[str] = []
    if "*CLOAD" in lines:  # the step's *CLOAD block: up to the next keyword line
        i = lines.index("*CLOAD")
        j = next(k for k in range(i + 1, len(lines)) if lines[k].startswith("*"))
        cload = lines[i:j]
    cload = cload or (["*CLOAD"] if refs else [])
    # a moving platen carries its reference force (``_scaled``: the travel field holds it)
    cload += [f"{ref}, 1, {p.travel:.12g}" for p, (*_, ref) in zip(model.platens, refs,
                                                                     strict=True) if p.travel > 0]
    n = model.n_nodes
    ncv = max(4 * n_modes, 2 * n_modes + 10)
    body = [
        "*STEP",
        "*BUCKLE",
        f"{n_modes}, {accuracy:.3g}, {ncv}, 1000",
        *cload,
        "*NSET, NSET=NCORNER, GENERATE",
        f"1, {n}, 1",
        "*NODE PRINT, NSET=NCORNER",
        "U",
        "*END STEP",
    ]
    Path(path).write_text(head + "\n".join(body) + "\n")


def parse_buckle(text: str, n_nodes: int):
    """Factors (k,) and corner translations (k, n, 3) of the ``*BUCKLE`` step of a .dat file."""
    mt = _FACTORS.search(text)
    if mt is None:
        raise ValueError("no buckling factor output")
    factors = []
    after = text[mt.end():]
    first_mode = _MODE.search(after)
    table = after[: first_mode.start() if first_mode else len(after)]
    for line in table.splitlines():
        mm = _NUMBER.match(line)
        if mm:
            factors.append(float(mm.group(2)))
    modes = np.zeros((len(factors), n_nodes, 3))
    marks = list(_MODE.finditer(after))
    for k, mk in enumerate(marks):
        end = marks[k + 1].start() if k + 1 < len(marks) else len(after)
        block = after[mk.end():end]
        md = _DISP.search(block)
        if md is None:
            raise ValueError(f"no displacements for mode {mk.group(1)}")
        rows = [r.split() for r in block[md.end():].splitlines()[1:] if r.strip()]
        arr = np.array([r[:4] for r in rows if len(r) >= 4], dtype=float)
        idx = int(mk.group(1)) - 1
        if idx < len(factors):
            modes[idx, arr[:, 0].astype(np.int64) - 1] = arr[:, 1:4]
    return np.array(factors), modes


def _run(exe, folder: Path, threads, timeout) -> str:
    """Run ccx on ``folder/buckle.inp``; the .dat text, or CalculixError."""
    run_job(exe, folder, _JOB, what="*BUCKLE", threads=threads, timeout=timeout)
    return (folder / f"{_JOB}.dat").read_text()


def run_buckle(model: ShellModel, folder, *, n_modes: int = 6, accuracy: float = 1e-6,
               ccx: str | None = None, threads: int | None = None, timeout: float = 3600.0):
    """One plain ccx ``*BUCKLE`` run at the model's own load, no rescaling: the factors ccx
    returns (in its order) and the corner translations (k, n, 3). ``folder`` keeps the files.

    What ccx alone gives: the factors of largest |lambda / (lambda - 1)|, not necessarily the
    lowest (see the module doc).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    buckle_deck(model, folder / f"{_JOB}.inp", n_modes=int(n_modes), accuracy=accuracy)
    text = _run(find_ccx(ccx), folder, threads, timeout)
    try:
        return parse_buckle(text, model.n_nodes)
    except (ValueError, IndexError) as exc:
        raise CalculixError(f"could not read ccx buckling output ({exc}); files kept in "
                            f"{folder}", str(folder)) from exc


def _scaled(model: ShellModel, base: np.ndarray, scale: float) -> ShellModel:
    """The model under ``scale`` times the reference load: its loads ``base`` and, on every
    moving platen, a force of ``scale`` N (carried to ``buckle_deck`` in the travel field)."""
    platens = tuple(replace(p, travel=scale) if p.travel > 0 else p for p in model.platens)
    return replace(model, loads=scale * base, platens=platens, fixed=model.fixed.copy())


def buckle_calculix(
    model: ShellModel,
    *,
    n_modes: int = 6,
    reverse: bool = False,
    target: float = 5.0,
    window: float = 0.2,
    max_runs: int = 8,
    accuracy: float = 1e-6,
    estimate: float | None = None,
    keep_dir=None,
    ccx: str | None = None,
    threads: int | None = None,
    timeout: float = 3600.0,
) -> BucklingResult:
    """Lowest ``n_modes`` buckling factors by ccx ``*BUCKLE`` with rescaled reference loads.

    target, window: a run is accepted when its lowest factor lies within target (1 +- window)
    (> 1, so that every returned factor exceeds ccx's shift; see the module doc), else the
    load is rescaled to put that factor at the target and ccx runs again, at most
    ``max_runs`` times (then CalculixError). accuracy: ccx's Lanczos tolerance (ccx's default
    0.01 is coarse on the transformed eigenvalues near 1). estimate: a guess of the lowest
    factor (e.g. from the native backend) for the first run's scale; it saves a run when the
    guess is within the window (the acceptance test is the same). keep_dir: folder for the
    files of every run (run_<k>/), kept; default a temporary folder, removed on success.
    threads: ccx threads (1). Seconds are wall clock of all runs.
    """
    if int(n_modes) != n_modes or n_modes < 1:
        raise ValueError(f"n_modes must be an integer >= 1, got {n_modes}")
    if not (0 <= window < 1 and target * (1 - window) > 1.0):
        raise ValueError(f"need 0 <= window < 1 and target (1 - window) > 1 (ccx's shift), got "
                         f"target {target}, window {window}")
    if estimate is not None and not estimate > 0:
        raise ValueError(f"estimate must be > 0, got {estimate}")
    base = -model.loads if reverse else model.loads
    if not np.any(base) and not any(p.travel > 0 for p in model.platens):
        raise ValueError("buckle: the model has no load (model.loads is zero)")
    find_ccx(ccx)
    t0 = time.perf_counter()
    tmp = keep_dir is None
    folder = Path(tempfile.mkdtemp(prefix="pdemesh_bk_")) if tmp else Path(keep_dir)
    scale = 1.0 if estimate is None else estimate / target
    runs, accepted = [], False
    for k in range(max_runs):
        lam, modes = run_buckle(_scaled(model, base, scale), folder / f"run_{k}",
                                n_modes=n_modes, accuracy=accuracy, ccx=ccx, threads=threads,
                                timeout=timeout)
        runs.append({"scale": scale, "factors": (lam * scale).tolist()})
        if not (lam > 0).any():
            break  # no positive factor at all: nothing to rescale
        low = float(lam[lam > 0].min())
        if abs(low / target - 1.0) <= window:
            accepted = True
            break
        scale *= low / target  # move the lowest factor found to the target
    info = {"runs": runs, "target": target, "window": window, "scale": scale}
    if not (lam > 0).any():
        if tmp:
            shutil.rmtree(folder, ignore_errors=True)
        return BucklingResult(
            np.zeros(0), np.zeros((0, model.n_nodes, DOF_PER_NODE)), time.perf_counter() - t0,
            backend="calculix", reverse=reverse, info=info,
            message="ccx *BUCKLE returned no positive buckling factor (no compression under "
            f"this load?); buckle(model, reverse={not reverse}) gives those of the reversed load")
    if not accepted:
        raise CalculixError(
            f"ccx buckling: the lowest factor did not settle near the target {target} in "
            f"{max_runs} runs (scales {[r['scale'] for r in runs]}); files kept in {folder}",
            str(folder))
    order = np.argsort(lam)
    keep = order[lam[order] > 0][:n_modes]
    full = np.zeros((len(keep), model.n_nodes, DOF_PER_NODE))
    full[:, :, :3] = modes[keep]
    if tmp:
        shutil.rmtree(folder, ignore_errors=True)
    return BucklingResult(
        load_factors=lam[keep] * scale,
        modes=normalise_modes(full),
        seconds=time.perf_counter() - t0,
        backend="calculix",
        message=f"ccx *BUCKLE S6, {len(runs)} run(s), load scaled by {scale:.6g}: lowest "
        f"factor {low:.4g} of the scaled load (shift 1); rotations not output (0)",
        n_negative=0,
        reverse=reverse,
        info=info,
    )
