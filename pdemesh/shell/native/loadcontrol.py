"""Load control for the geometrically nonlinear shell: increments, Newton-Raphson, cut-back.

One job: follow the equilibrium path of a ``nonlinear.NonlinearProblem`` (or any object with
its interface) from lambda = 0 to 1 in load increments, each solved by full Newton-Raphson
with the consistent tangent, and build the ShellResult of :func:`solve_nonlinear`. The step
logic is that of ``static``: initial increment
1 / load_steps, halved on failure (at most ``max_cutbacks`` times below the initial size),
grown by 1.5 (capped at the initial size) after an increment of at most 6 iterations (an
increment that would end within a fifth of itself from lambda = 1 is stretched to 1);
convergence |r| <= tol |lambda f| on the free dofs. An increment fails on a non-finite
residual, a failed linear solve, ``max_iterations``, a residual larger than three iterations
before, or a converged state in which an element's deformational rotation exceeds
``MAX_DEFORMATIONAL_ROTATION`` (1 rad: the corotated small-strain element no longer
represents the curvature: refine the mesh). Linear solves: the symmetric tangent by
``linsolve.SPDSolver``, unless the model carries nodal moments (``problem.symmetric``
False): then the exact non-symmetric tangent by SciPy's SuperLU (the symmetric part would
make Newton converge linearly). Load control cannot pass a limit or bifurcation point (the
tangent stops being positive definite there, and beyond a limit point there is no
equilibrium at a higher load); the message then says so. With large increments Newton may
also jump to a remote branch past a snap-through: load control does not follow such a path.
docs/theory.md, "Load control".
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse.linalg as spla

from pdemesh.errors import ShellConvergenceError

from .. import path as lpath
from ..model import ShellModel, ShellResult
from .element import DEFAULT_MEMBRANE
from .linsolve import NotPositiveDefinite, SPDSolver
from .nonlinear import NonlinearProblem, State

MAX_DEFORMATIONAL_ROTATION = 1.0  # rad: beyond, elements are too coarse for the curvature
GROW_BELOW = 6  # iterations at or below which the next increment may grow
GROWTH = 1.5


@dataclass
class Increment:
    """A converged increment: load factor, Newton iterations, |r| / |lambda f| before each
    iteration (the last entry the converged one), and the norm of each Newton correction
    |du| (m and rad together)."""

    load_factor: float
    iterations: int
    residuals: list[float] = field(default_factory=list)
    corrections: list[float] = field(default_factory=list)


@dataclass
class LoadPath:
    """Outcome of :func:`load_control`: the last converged state and load factor, every
    converged increment, whether lambda = 1 was reached, a message, totals."""

    state: State
    load_factor: float
    increments: list[Increment]
    rows: list[dict]
    converged: bool
    message: str
    iterations: int
    cutbacks: int


class TangentSolver:
    """du = K^-1 r for a problem's tangent: symmetric SPD (``SPDSolver``, pattern reused) or,
    for problems whose exact tangent is not symmetric, SuperLU on the exact tangent."""

    def __init__(self, problem):
        self.problem = problem
        self.spd = SPDSolver() if problem.symmetric else None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.spd is not None:
            self.spd.close()

    def solve(self, state, r: np.ndarray) -> np.ndarray:
        p = self.problem
        if self.spd is not None:
            return self.spd.solve(p.tangent_upper(state), p.full(r).ravel())[p.free]
        try:
            x = spla.splu(p.tangent(state, symmetric=False)).solve(r)
        except RuntimeError as exc:  # SuperLU: exactly singular
            raise np.linalg.LinAlgError(f"SuperLU: {exc}") from exc
        if not np.all(np.isfinite(x)):
            raise np.linalg.LinAlgError("singular tangent (non-finite solution)")
        return x


def newton(problem, state, lam, tol, max_iterations, lin, corrections=None):
    """Newton-Raphson at load factor ``lam`` from ``state``.

    Returns (state, linear solves, converged, message, residual history |r| / |lam f|); the
    norms |du| of the corrections are appended to ``corrections`` if given.
    """
    ref = max(float(np.linalg.norm(lam * problem.f_ref)), 1e-300)
    hist: list[float] = []
    indefinite = False
    for it in range(max_iterations + 1):
        r = problem.residual(state, lam)
        rn = float(np.linalg.norm(r))
        hist.append(rn / ref)
        if not np.isfinite(rn):
            return state, it, False, "non-finite residual", hist
        if rn <= tol * ref:
            rot = problem.max_deformational_rotation(state)
            if rot > MAX_DEFORMATIONAL_ROTATION:
                msg = (f"an element's deformational rotation reached {rot:.2f} rad (limit "
                       f"{MAX_DEFORMATIONAL_ROTATION:g}): elements too large for the curvature")
                return state, it, False, msg, hist
            return state, it, True, "converged", hist
        if it == max_iterations or (it >= 4 and rn > hist[-4] * ref):
            msg = f"no convergence (|r|/|f| = {rn / ref:.2e})"
            if indefinite:
                msg += "; the tangent is not positive definite (r . K^-1 r < 0)"
            return state, it, False, msg, hist
        try:
            du = -lin.solve(state, r)
        except NotPositiveDefinite:
            return state, it, False, "the tangent stiffness is not positive definite", hist
        except (RuntimeError, np.linalg.LinAlgError) as exc:
            return state, it, False, f"tangent solve failed ({exc})", hist
        indefinite |= float(r @ du) > 0  # r . K^-1 r < 0
        if corrections is not None:
            corrections.append(float(np.linalg.norm(du)))
        state = problem.update(state, du)
    raise AssertionError("unreachable")


def load_control(
    problem,
    *,
    load_steps: int = 10,
    tol: float = 1e-6,
    max_iterations: int = 25,
    max_cutbacks: int = 10,
    track=(),
    state: State | None = None,
) -> LoadPath:
    """Follow the path from lambda = 0 (``state``, default undeformed) to 1 by load control.

    Each increment starts from the last converged state (a secant extrapolation of the last
    increment was tried: no fewer iterations on the cup, cut-backs on the roll-up).
    """
    if load_steps < 1:
        raise ValueError(f"load_steps must be >= 1, got {load_steps}")
    state = problem.initial_state() if state is None else state
    lam, dlam0 = 0.0, 1.0 / load_steps
    dlam = dlam0
    incs: list[Increment] = []
    rows: list[dict] = []
    iterations, cutbacks, ok_all, message = 0, 0, True, "converged"
    quiet = np.errstate(over="ignore", invalid="ignore", divide="ignore")
    with quiet, TangentSolver(problem) as lin:
        while lam < 1.0 - 1e-12:
            lam_t = lam + dlam
            if lam_t > 1.0 - 0.2 * dlam:  # no sliver of an increment before lambda = 1
                lam_t = 1.0
            steps: list[float] = []
            st, it, ok, msg, hist = newton(problem, state, lam_t, tol, max_iterations, lin, steps)
            iterations += it
            if ok:
                problem.commit(st)
                state, lam = st, lam_t
                incs.append(Increment(lam, it, hist, steps))
                rows.append(lpath.row(lam, state.displacement, track, it))
                if it <= GROW_BELOW:
                    dlam = min(dlam0, GROWTH * dlam)
                continue
            cutbacks += 1
            if dlam * 0.5 < dlam0 * 0.5**max_cutbacks:
                ok_all = False
                message = (
                    f"load control stopped at load factor {lam:.4g} (step cut-back limit, last "
                    f"attempt: {msg}); a limit or bifurcation point of the path lies ahead, "
                    "which load control cannot pass (an arc-length method can)"
                )
                break
            dlam *= 0.5
    return LoadPath(state, lam, incs, rows, ok_all, message, iterations, cutbacks)


def solve_nonlinear(
    model: ShellModel,
    *,
    load_steps: int = 1,
    layers: int = 8,
    tol: float = 1e-6,
    max_iterations: int = 25,
    max_cutbacks: int = 10,
    raise_on_failure: bool = False,
    thickness_rule: str = "corrected",
    membrane: str = DEFAULT_MEMBRANE,
    bending: str = "dkt",
    track=(),
) -> ShellResult:
    """Geometrically nonlinear native solve by load control; see ``pdemesh.shell.solve``."""
    t0 = time.perf_counter()
    track = lpath.check_track(track, model.n_nodes)
    problem = NonlinearProblem(
        model, layers=layers, thickness_rule=thickness_rule, membrane=membrane, bending=bending
    )
    lp = load_control(
        problem,
        load_steps=load_steps,
        tol=tol,
        max_iterations=max_iterations,
        max_cutbacks=max_cutbacks,
        track=track,
    )
    frame = lpath.frame(lp.rows, track)
    res = problem.result(
        lp.state,
        lp.load_factor,
        converged=lp.converged,
        iterations=lp.iterations,
        message=lp.message,
        path=frame,
        limit_load_factor=lpath.limit_load_factor(frame["load_factor"]),
    )
    res.seconds = time.perf_counter() - t0
    if not lp.converged and raise_on_failure:
        raise ShellConvergenceError(lp.message, res)
    return res
