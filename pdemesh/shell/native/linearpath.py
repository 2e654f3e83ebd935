"""The geometrically linear elasto-plastic native shell as a path problem; its arc-length solve.

One job: adapt the shell of ``static`` (small displacements, layered J2 plasticity: f_int(u) =
assembled B^T s(B u) with the section forces s integrated from the committed plastic state)
to the interface of ``pathfollow`` (:class:`LinearShellProblem`), and run it for
``pdemesh.shell.solve(model, path="arc-length")`` (:func:`solve_arc_length`). Perfectly
plastic collapse is a limit point of the load factor that load control cannot pass; the
path follower passes it or, when the collapse is a plateau, stops at the step budget with
the limit read off the path. Free dofs are those of ``model.fixed_dofs`` complemented; units
SI. See docs/theory.md, "Arc-length path following" and "Layered J2 plasticity".
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from pdemesh.errors import ShellConvergenceError

from ..model import DOF_PER_NODE, ShellModel, ShellResult
from .assembly import Assembler
from .element import DEFAULT_MEMBRANE, ShellElements
from .frames import GAUSS_W
from .pathfollow import arc_length
from .section import LayeredSection, element_fields


@dataclass(frozen=True)
class ShellState:
    """Total displacement u (ndof,) and the plastic history (eps_p, alpha) it is integrated
    from (that of the last committed point); ``cache`` holds the evaluation at u (filled on
    first use): section forces, tangent, updated history, point stresses, internal force."""

    u: np.ndarray
    eps_p: np.ndarray
    alpha: np.ndarray
    cache: dict = field(default_factory=dict, compare=False, repr=False)


class LinearShellProblem:
    """The small-displacement shell of ``model`` with the interface of ``pathfollow``.

    ``f_ref`` the free-dof loads of ``model.loads``; ``residual``, ``tangent`` (the consistent
    elasto-plastic tangent from the committed history), ``update`` (u + du on the free dofs,
    history kept), ``commit`` (the updated history becomes the committed one; the tangent of
    the converged point is kept for the next predictor), ``displacement`` (n, 6).
    """

    def __init__(self, model: ShellModel, *, layers: int = 8, thickness_rule: str = "corrected",
                 membrane: str = DEFAULT_MEMBRANE, bending: str = "dkt"):
        self.model = model
        self.el = ShellElements(model, membrane, bending)
        ndof = DOF_PER_NODE * model.n_nodes
        mask = np.ones(ndof, dtype=bool)
        mask[model.fixed_dofs()] = False
        self.free = np.flatnonzero(mask)
        self.ndof = ndof
        self.asm = Assembler(self.el.dofs, self.free, ndof)
        self.sec = LayeredSection(model.material, self.el.t, len(GAUSS_W), layers,
                                  thickness_rule)
        self.f_full = model.loads.reshape(-1).copy()
        self.f_ref = self.f_full[self.free]

    def initial_state(self) -> ShellState:
        ep, al = self.sec.initial_state()
        cache = dict(S=self.sec.S0, ep=ep, al=al, sig=np.zeros(self.sec.shape + (3,)),
                     fint=np.zeros(self.ndof))
        return ShellState(np.zeros(self.ndof), ep, al, cache)

    def _eval(self, st: ShellState) -> dict:
        c = st.cache
        if not c:
            s, S, ep, al, sig, _ = self.sec.evaluate(self.el.strains(st.u), st.eps_p, st.alpha)
            c.update(S=S, ep=ep, al=al, sig=sig,
                     fint=self.asm.vector(self.el.internal_force(s, st.u)))
        return c

    def residual(self, st: ShellState, lam: float) -> np.ndarray:
        return self._eval(st)["fint"][self.free] - lam * self.f_ref

    def tangent(self, st: ShellState):
        return self.asm.full(self.el.stiffness(self._eval(st)["S"]))

    def update(self, st: ShellState, du: np.ndarray) -> ShellState:
        u = st.u.copy()
        u[self.free] += du
        return ShellState(u, st.eps_p, st.alpha)

    def commit(self, st: ShellState) -> ShellState:
        c = self._eval(st)
        return ShellState(st.u, c["ep"], c["al"], dict(c))

    def displacement(self, st: ShellState) -> np.ndarray:
        return st.u.reshape(-1, DOF_PER_NODE)

    def fields(self, st: ShellState, lam: float) -> dict:
        """ShellResult fields of a committed state at load factor lam: displacement,
        reactions (f_int - lam f_ext at the fixed dofs) and the element stress fields."""
        c = self._eval(st)
        reac = np.zeros(self.ndof)
        fixed = self.model.fixed_dofs()
        reac[fixed] = (c["fint"] - lam * self.f_full)[fixed]
        n = self.model.n_nodes
        return dict(displacement=st.u.reshape(n, DOF_PER_NODE).copy(),
                    reactions=reac.reshape(n, DOF_PER_NODE),
                    **element_fields(self.sec, c["sig"], c["al"]))


def solve_arc_length(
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
    max_steps: int = 200,
    track=(),
    desired_iterations: int = 5,
    max_arc: float = 10.0,
    psi: float = 0.0,
    plateau: float = 1e-3,
    stop_at_plateau: bool = False,
    geometry: str = "linear",
) -> ShellResult:
    """Arc-length solve of the native shell (``solve(model, path="arc-length")``).

    ``geometry`` "linear": the small-displacement shell of this module; "nonlinear": the
    corotational shell (``nonlinear.NonlinearProblem``, large rotations, J2 in the corotated
    frames), whose snap-through and snap-back paths the follower passes.

    The first arc is that of the load increment 1/load_steps along the elastic tangent; see
    :func:`pathfollow.arc_length` for max_steps, track, desired_iterations, max_arc, psi,
    plateau and stop_at_plateau,
    :func:`pdemesh.shell.solve.solve` for the rest. ``converged`` means the path reached the
    full load (load factor exactly 1); otherwise (step budget, cut-back limit) the result is
    the last converged point (``load_factor`` < 1 after a collapse) and ``limit_load_factor``
    the first maximum of the load factor (on a perfectly plastic collapse plateau the largest
    load factor reached), or None if the path only rose. ``path`` holds one row per
    converged point (row 0 the unloaded state).
    """
    t0 = time.perf_counter()
    if load_steps < 1:
        raise ValueError(f"load_steps must be >= 1, got {load_steps}")
    if geometry == "nonlinear":
        from .nonlinear import NonlinearProblem

        problem = NonlinearProblem(model, layers=layers, thickness_rule=thickness_rule,
                                   membrane=membrane, bending=bending)
    elif geometry == "linear":
        problem = LinearShellProblem(model, layers=layers, thickness_rule=thickness_rule,
                                     membrane=membrane, bending=bending)
    else:
        raise ValueError(f"unknown geometry {geometry!r}; valid: linear, nonlinear")
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        out = arc_length(problem, load_steps=load_steps, max_steps=max_steps, tol=tol,
                         max_iterations=max_iterations, desired_iterations=desired_iterations,
                         max_cutbacks=max_cutbacks, max_arc=max_arc, psi=psi, track=track,
                         plateau=plateau, stop_at_plateau=stop_at_plateau)
    run = dict(converged=out.converged, iterations=out.iterations, message=out.message,
               path=out.path, limit_load_factor=out.limit_load_factor)
    if geometry == "nonlinear":
        res = problem.result(out.state, out.load_factor, **run)
    else:
        res = ShellResult(backend="native", load_factor=out.load_factor, seconds=0.0, **run,
                          **problem.fields(out.state, out.load_factor))
    res.seconds = time.perf_counter() - t0
    if not out.converged and raise_on_failure:
        raise ShellConvergenceError(out.message, res)
    return res
