"""Adjoint sensitivities of linear elastic shell outputs: the driver.

One job: for outputs J(u, X, t) of the linear state K(X, t) u = f(X) (``stress.StressKS``,
``buckling.BucklingKS``), one factorisation of the free-dof K and one solve K lambda = dJ/du
per output, then dJ/dX = dJ/dX|_u - lambda^T (d(K u)/dX|_u - df/dX) and the same for the
thickness, the explicit and residual parts as per-element functionals differentiated by
``elements`` and the load part by ``loads``. Returns one :class:`ShellGradient` per output
(docs/theory.md, "Design sensitivities: the shell").
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from pdemesh.shell.model import ShellModel
from pdemesh.shell.native.algebra.spares import release
from pdemesh.shell.native.analysis.discretisation import Discretisation
from pdemesh.shell.native.analysis.prebuckling import _factor, _upper_free
from pdemesh.shell.options import Section
from pdemesh.shell.sensitivity import ShellGradient
from pdemesh.shell.sensitivity.elements import element_derivatives
from pdemesh.shell.sensitivity.loads import LineLoad


def _residual_term(explicit, adjoint: str):
    def functional(ctx):
        return explicit(ctx) - ctx.stiffness_form(adjoint, "u")

    return functional


def shell_gradients(model: ShellModel, outputs: dict, *, section: Section | None = None,
                    u: np.ndarray | None = None, load: LineLoad | None = None
                    ) -> dict[str, ShellGradient]:
    """{name: ShellGradient} of ``outputs`` (name -> StressKS | BucklingKS) of a linear
    elastic model. ``section``: the one the state was computed with (membrane, layers);
    ``u`` (n, 6): the state (default: solved here); ``load``: how ``model.loads`` depends on
    the node positions (None: it does not). On one BLAS thread, as the eigensolver: the
    element products are thin and batched, and threads on the shared machine cost 5x."""
    with threadpool_limits(limits=1, user_api="blas"):
        return _gradients(model, outputs, section, u, load)


def _gradients(model, outputs, section, u, load):
    if model.material.plastic:
        raise ValueError("shell sensitivities: linear elastic models only")
    section = Section() if section is None else section
    d = Discretisation(model, section)
    F = _factor(_upper_free(d.asm, d.el.stiffness(d.sec.S0), d.free))
    try:
        if u is None:
            u = np.zeros(d.ndof)
            u[d.free] = F.solve(d.f_full[d.free])
        u = np.asarray(u, float).reshape(-1)
        prepared = {name: out.prepare(d, u) for name, out in outputs.items()}
        adjoints = {}
        for name, p in prepared.items():
            adjoints[name] = np.zeros(d.ndof)
            adjoints[name][d.free] = F.solve(p.rhs[d.free])
    finally:
        release(F)
    vectors = {"u": u}
    functionals = []
    for name, p in prepared.items():
        vectors.update(p.vectors)
        vectors[f"adjoint:{name}"] = adjoints[name]
        functionals.append(_residual_term(p.explicit, f"adjoint:{name}"))
    ed = element_derivatives(model, section, vectors, functionals)
    out = {}
    for i, (name, p) in enumerate(prepared.items()):
        nodes = ed.node_gradient(i, model.triangles, model.n_nodes)
        if load is not None:
            nodes += load.gradient(model.nodes, adjoints[name])
        out[name] = ShellGradient(float(p.value), nodes, ed.thickness[i].copy())
    return out
