"""Design sensitivities of the native linear elastic shell: derivatives of scalar outputs with
respect to the node coordinates and the element thicknesses, at a fixed mesh topology, by
adjoints (docs/theory.md, "Design sensitivities: the shell").

Modules, one job each:
- ``elements``: element-level derivatives of per-element functionals (semi-analytic central
  differences in the element geometry, all elements at once; exact stencils in thickness);
- ``loads``: the derivative of a line load's nodal forces with respect to the node positions;
- ``stress``: the KS aggregate of element stresses (max shear or von Mises) as a functional;
- ``buckling``: the KS bound over linear buckling factors as a functional (eigenvalue
  derivatives, the pre-buckling adjoint term, clusters);
- ``adjoint``: the driver: one factorisation of K, one adjoint solve per aggregate, the
  element derivatives summed to :class:`ShellGradient`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ShellGradient:
    """One output's value and its derivatives.

    value      the output's value (its own unit)
    nodes      (n_nodes, 3) d value / d node coordinates (unit per m), ShellModel.nodes order
    thickness  (n_elements,) d value / d element thickness (unit per m)
    """

    value: float
    nodes: np.ndarray
    thickness: np.ndarray


@dataclass(frozen=True)
class Prepared:
    """An output at the design: its value, the adjoint right-hand side d J / d u (ndof,), the
    extra global vectors its functional reads (name -> (ndof,)) and the functional of its
    explicit dependence on the element geometry and thickness (u held fixed)."""

    value: float
    rhs: np.ndarray
    vectors: dict
    explicit: object


__all__ = ["Prepared", "ShellGradient"]
