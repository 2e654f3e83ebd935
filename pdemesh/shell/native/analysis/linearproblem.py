"""The geometrically linear (small-displacement) elasto-plastic shell as a path problem.

One job: the equations f_int(u) = lambda f_ext of the small-displacement shell (f_int(u) the
assembled B^T s(B u), the section forces s integrated from the committed plastic history) with
the interface that load control (``loadcontrol``) and the arc-length follower (``pathfollow``)
both drive: ``residual``, ``tangent`` / ``tangent_upper``, ``update``, ``commit``. See
docs/theory.md, "Layered J2 plasticity" and "Arc-length path following".
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from pdemesh.shell.model import DOF_PER_NODE, ShellModel
from pdemesh.shell.native.analysis.discretisation import Discretisation
from pdemesh.shell.native.material.section import element_fields
from pdemesh.shell.options import Section, section_from


@dataclass(frozen=True)
class ShellState:
    """Total displacement u (ndof,) and the plastic history (eps_p, alpha) it is integrated
    from (that of the last committed point); ``cache`` holds the evaluation at u (filled on
    first use): section forces, tangent, updated history, point stresses, internal force.
    ``converged``: for a committed state, the evaluation that converged at u (its stresses
    are the state's result)."""

    u: np.ndarray
    eps_p: np.ndarray
    alpha: np.ndarray
    cache: dict = field(default_factory=dict, compare=False, repr=False)
    converged: dict | None = field(default=None, compare=False, repr=False)


class LinearShellProblem:
    """The small-displacement shell of ``model`` as a path problem.

    ``f_ref`` the free-dof loads of ``model.loads``; ``residual``, ``tangent`` (the consistent
    elasto-plastic tangent from the committed history), ``update`` (u + du on the free dofs,
    history kept), ``commit`` (the updated history becomes the committed one), ``displacement``
    (n, 6). ``keep_tangent``: after a commit, the next residual and tangent are those of the
    converged point (arc-length: its predictor takes that tangent); False: they are evaluated
    afresh from the committed history, as load control does in either geometry.
    """

    symmetric = True  # the small-displacement tangent is symmetric

    def __init__(self, model: ShellModel, section: Section | None = None, *,
                 keep_tangent: bool = True, **keywords):
        section = section_from(section, keywords, "LinearShellProblem")  # the old keywords work too
        self.d = d = Discretisation(model, section, allow_split=not keep_tangent)
        self.model, self.el, self.asm, self.sec = model, d.el, d.asm, d.sec
        self.free, self.ndof, self.f_full = d.free, d.ndof, d.f_full
        self.f_ref = d.ref_load()
        self.reduced = d.reduction is not None  # platens: the unknowns are q of u = T q + lam g
        self.keep_tangent = keep_tangent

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
        return self.d.restrict(self._eval(st)["fint"]) - lam * self.f_ref

    def tangent(self, st: ShellState):
        Ke = self.el.stiffness(self._eval(st)["S"])
        return self.asm.full(Ke) if not self.reduced else \
            self.d.reduction.reduce(self.asm.upper(Ke)).tocsc()

    def tangent_upper(self, st: ShellState):
        """Upper triangle (CSR) of the tangent on all dofs, fixed dofs as identity rows (with
        platens: that of the reduced tangent T^T K T)."""
        U = self.asm.upper(self.el.stiffness(self._eval(st)["S"]))
        return U if not self.reduced else self.d.reduce_upper(U)

    def full(self, r: np.ndarray) -> np.ndarray:
        """(n, 6) nodal values from a free-dof vector (zero at the fixed dofs)."""
        return self.d.extend(r).reshape(-1, DOF_PER_NODE)

    def at_load(self, st: ShellState, lam: float, lin) -> ShellState:
        """The predictor of displacement control to load factor lam: the travel moved there
        and the unknowns by the tangent of ``st`` (``platen_predictor``)."""
        U = self.asm.upper(self.el.stiffness(self._eval(st)["S"]))
        du = platen_predictor(self.d, st, st.u, lam, U, lin)
        return st if du is None else ShellState(st.u + du, st.eps_p, st.alpha)

    def force_scale(self, st: ShellState, lam: float) -> float:
        """Newton's force scale: |lam f| and, with platens, the support forces."""
        f = float(np.linalg.norm(lam * self.f_ref))
        if not self.reduced:
            return f
        return max(f, self.d.reduction.force_scale(self._eval(st)["fint"] - lam * self.f_full))

    def path_columns(self, st: ShellState, lam: float) -> dict:
        """The platens' columns of a path row (``platen_columns``)."""
        forces = self.d.platen_forces(self._eval(st)["fint"], lam)
        return platen_columns(self.model.platens, forces, lam)

    def max_deformational_rotation(self, st: ShellState) -> float:
        return 0.0  # small displacements: no corotated frame to outgrow

    def update(self, st: ShellState, du: np.ndarray) -> ShellState:
        if self.reduced:
            return ShellState(st.u + self.d.extend(du), st.eps_p, st.alpha)
        u = st.u.copy()
        u[self.free] += du
        return ShellState(u, st.eps_p, st.alpha)

    def commit(self, st: ShellState) -> ShellState:
        c = self._eval(st)
        if self.el.split:  # the higher-order membrane forces continue from the converged u
            commit_higher(self.el, self.sec, st.u, st.eps_p, st.alpha)
        return ShellState(st.u, c["ep"], c["al"], dict(c) if self.keep_tangent else {},
                          converged=c)

    def displacement(self, st: ShellState) -> np.ndarray:
        return st.u.reshape(-1, DOF_PER_NODE)

    def fields(self, st: ShellState, lam: float) -> dict:
        """ShellResult fields of a committed state at load factor lam: displacement,
        reactions (f_int - lam f_ext at the fixed dofs) and the element stress fields."""
        c = st.converged if st.converged is not None else self._eval(st)
        sig = c["sig"]
        if self.el.split:  # points that never yielded: add the elastic higher-order stress
            sh = (self.el.op.higher_stress(self.el.element_dofs(st.u))
                  / self.el.t[:, None, None])[:, :, None]
            sig = np.where((c["al"] > 0)[..., None], sig, sig + sh)
        return dict(displacement=st.u.reshape(-1, DOF_PER_NODE).copy(),
                    reactions=self.d.reactions(c["fint"], lam),
                    platen_forces=self.d.platen_forces(c["fint"], lam),
                    **element_fields(self.sec, sig, c["al"]))


def platen_predictor(d: Discretisation, st, u: np.ndarray, lam: float, U, lin):
    """(ndof,) the displacement-control predictor from the state ``st`` (dofs u, tangent
    with upper triangle U on all dofs) to load factor lam: the travel step dlam g and the
    unknowns' response -K_qq^-1 T^T K g dlam by ``lin`` (the Newton's tangent solver, on the
    tangent of ``st``); None when lam is that of u. Newton then starts where a linear
    response to the travel step lands, not with the platen's nodes jumped alone (their
    first row of elements would yield in the trial state)."""
    R = d.reduction
    step = lam - R.load_factor(u)
    if step == 0:
        return None
    dg = step * R.g
    Kg = U @ dg + sp.triu(U, k=1).T @ dg
    return dg - R.extend(lin.solve(st, R.restrict(Kg)))


def platen_columns(platens, forces, lam: float) -> dict:
    """Path columns of the platens (empty without): ``travel`` (m, the first platen's, lam
    times its travel), ``force`` (N, the first platen's), ``force_1``, ... the others'."""
    if forces is None:
        return {}
    out = {"travel": lam * platens[0].travel, "force": float(forces[0])}
    out.update({f"force_{i}": float(f) for i, f in enumerate(forces[1:], start=1)})
    return out


def commit_higher(el, sec, u, ep, al) -> None:
    """After a converged increment to u (from the committed state ep, al): the higher-order
    membrane forces continue from their value at u with the section's membrane tangent there,
    N_h = N_h(u) + S_mm (e_h - e_h(u)) (``el.Ch``, ``el.h0`` updated in place).

    Elastic sections give S_mm = t C, so below first yield N_h = t C e_h (OPT's energy); in a
    yielded section the higher-order part softens with it instead of carrying stress the
    material cannot (docs/theory.md, "Elasto-plastic accuracy per element").
    """
    S = sec.evaluate(el.strains(u), ep, al)[1]
    Smm = np.broadcast_to(S[..., :3, :3] if S.ndim == 4 else S[:, None, :3, :3], el.Ch.shape)
    ue = el.element_dofs(u)
    nh = el.op.higher_stress(ue)
    el.Ch[...] = Smm
    el.h0[...] = nh - np.einsum("mgab,mgbj,mj->mga", el.Ch, el.higher, ue)
