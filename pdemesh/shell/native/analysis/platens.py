"""Rigid platens as a master-slave reduction of the native shell's dofs.

One job: the map u = T q + lam g from the reduced unknowns q to all dofs u of a model with
``ShellModel.platens`` (docs/theory.md, "Rigid platens"). The translation of a platen node n
is u_n = w d + a1 b1 + a2 b2: d the platen's direction, w its travel (shared by its nodes),
b1, b2 an orthonormal basis of its plane and a1, a2 the node's own sliding (lateral "free";
none when "held"). Every other dof that is not fixed is its own column of T.

Two controls:
- "travel" (static solves, the travel ramped as the load factor: displacement control): w is
  prescribed, w = lam travel, in g (ndof,); q holds no w.
- "force" (linear buckling): a platen with travel > 0 has w in q and carries a unit force
  along d (``f_unit``): the reference load of ``buckle``; a platen with travel 0 stays put.

Then the reduced equations are T^T (f_int(u) - lam f) = 0 and the tangent T^T K T; the
platen force is sum over its nodes of d . (f_int - lam f)_n (N), the force the platen exerts
on the part. T^T g = 0 (g lies along d at the platen nodes, which no column of q moves along
d), so the load factor of any u is (g . u) / (g . g): :meth:`Reduction.prescribe` moves u to
a new load factor without carrying it in the state.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from pdemesh.shell.model import DOF_PER_NODE, ShellModel

CONTROLS = ("travel", "force")


def plane_basis(d: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal vectors perpendicular to the unit vector d (global axes when d is
    one, so that T stays a 0/1 matrix for axis-aligned platens)."""
    k = int(np.argmax(np.abs(d)))
    if abs(abs(d[k]) - 1.0) < 1e-14:
        return np.eye(3)[[i for i in range(3) if i != k]]
    a = np.eye(3)[int(np.argmin(np.abs(d)))]
    b1 = np.cross(d, a)
    b1 /= np.linalg.norm(b1)
    return np.stack([b1, np.cross(d, b1)])


class Reduction:
    """u = T q + lam g for the platens of a model (see the module docstring).

    ``T`` CSC (ndof, nq), ``Tt`` its transpose (CSR); ``g`` (ndof,); ``f_unit`` (nq,) the
    unit platen forces ("force" control; zeros otherwise); ``nq``; ``platen_dofs`` (k, 3 n_k)
    per platen the translation dofs of its nodes; ``prescribed`` the dofs whose residual is a
    support force (fixed dofs and platen translations), for Newton's force scale.
    """

    def __init__(self, model: ShellModel, fixed: np.ndarray, control: str = "travel"):
        if control not in CONTROLS:
            raise ValueError(f"unknown platen control {control!r}; valid: {', '.join(CONTROLS)}")
        ndof = DOF_PER_NODE * model.n_nodes
        slave = np.zeros(ndof, dtype=bool)
        for p in model.platens:
            slave[(DOF_PER_NODE * np.asarray(p.nodes))[:, None] + np.arange(3)] = True
        own = np.ones(ndof, dtype=bool)
        own[fixed] = False
        own &= ~slave
        rows, cols, vals = [np.flatnonzero(own)], [np.arange(own.sum())], [np.ones(own.sum())]
        nq = int(own.sum())
        self.g = np.zeros(ndof)
        self.directions = np.array([p.direction for p in model.platens]).reshape(-1, 3)
        units, self.platen_dofs = [], []
        for p, d in zip(model.platens, self.directions, strict=True):
            nodes = np.asarray(p.nodes)
            tdofs = (DOF_PER_NODE * nodes)[:, None] + np.arange(3)  # (n_p, 3)
            self.platen_dofs.append(tdofs)
            if p.lateral == "free":
                for b in plane_basis(d):
                    cn = nq + np.arange(len(nodes))
                    rows.append(tdofs.ravel())
                    cols.append(np.repeat(cn, 3))
                    vals.append(np.tile(b, len(nodes)))
                    nq += len(nodes)
            if control == "force" and p.travel > 0:
                rows.append(tdofs.ravel())
                cols.append(np.full(tdofs.size, nq))
                vals.append(np.tile(d, len(nodes)))
                units.append(nq)
                nq += 1
            elif control == "travel":
                self.g[tdofs] = p.travel * d
        keep = np.concatenate(vals) != 0.0
        self.T = sp.csc_matrix((np.concatenate(vals)[keep],
                                (np.concatenate(rows)[keep], np.concatenate(cols)[keep])),
                               shape=(ndof, nq))
        self.Tt = self.T.T.tocsr()
        self.nq, self.ndof = nq, ndof
        self.f_unit = np.zeros(nq)
        self.f_unit[units] = 1.0
        self.gg = float(self.g @ self.g)
        self.prescribed = np.union1d(fixed, np.flatnonzero(slave))

    def restrict(self, v: np.ndarray) -> np.ndarray:
        """T^T v (nq,) of a vector on all dofs (ndof,)."""
        return self.Tt @ v

    def extend(self, q: np.ndarray) -> np.ndarray:
        """T q (ndof,): the dofs of a reduced vector, without the prescribed travel."""
        return self.T @ q

    def reduce(self, U: sp.csr_matrix) -> sp.csr_matrix:
        """T^T K T (nq, nq, CSR, both triangles) from the upper triangle U of K on all dofs
        (fixed dofs as identity rows: T has no rows there, so they drop out)."""
        K = (U + sp.triu(U, k=1).T).tocsr()
        Kq = (self.Tt @ K @ self.T).tocsr()
        Kq.sort_indices()
        return Kq

    def reduce_upper(self, U: sp.csr_matrix) -> sp.csr_matrix:
        """Upper triangle (CSR, sorted) of T^T K T."""
        Uq = sp.triu(self.reduce(U)).tocsr()
        Uq.sort_indices()
        return Uq

    def load_factor(self, u: np.ndarray) -> float:
        """The load factor of the travel in u (ndof,): (g . u) / (g . g) (0 without travel)."""
        return float(self.g @ u) / self.gg if self.gg > 0 else 0.0

    def prescribe(self, u: np.ndarray, lam: float) -> np.ndarray:
        """u (ndof,) moved to the travel of load factor lam (a copy; u itself if unchanged)."""
        if self.gg == 0:
            return u
        step = lam - self.load_factor(u)
        return u + step * self.g if step != 0 else u

    def forces(self, r: np.ndarray) -> np.ndarray:
        """(k,) platen forces sum_n d . r_n (N) of the out-of-balance force r = f_int - lam f
        (ndof,): the force each platen exerts on the part along its direction."""
        return np.array([float(np.sum(r[dofs] @ d))
                         for dofs, d in zip(self.platen_dofs, self.directions, strict=True)])

    def force_scale(self, r: np.ndarray) -> float:
        """|r| on the prescribed dofs (N): the support forces, the scale of Newton's
        convergence test when the travel, not a force, drives the model."""
        return float(np.linalg.norm(r[self.prescribed]))
