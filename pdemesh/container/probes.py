"""What the finite-difference probes of a container design reuse from their base point: its
buckling modes (Rayleigh-Ritz factors) and its factorised stiffness (the probes' linear
solves by iterative refinement). See docs/theory.md, "The container problem".

A probe evaluated in a process that did not evaluate its base point recomputes both the way
the base point's own evaluation computes them, so a probe's value does not depend on which
process evaluated what (the same bits).
"""

from __future__ import annotations

import numpy as np

MODE_CACHE = 8  # base points whose buckling modes are kept


class ProbeBases:
    """Buckling modes of recent base points (up to ``MODE_CACHE``) and the factorised
    stiffness of the latest one (one at a time: a gradient's probes share their base).

    ``shell_model(x)`` builds the shell model of design x (the container model's own path);
    ``n_modes`` and ``membrane`` are the study's buckling settings.
    """

    def __init__(self, shell_model, n_modes: int, membrane: str):
        self._shell_model, self.n_modes, self.membrane = shell_model, n_modes, membrane
        self.modes_by_design: dict = {}  # design bytes -> (k, n, 6) modes
        self._stiffness = None  # (design bytes, BaseStiffness)

    def remember(self, x: np.ndarray, modes: np.ndarray, stiffness=None) -> None:
        """Keep base point x's modes and, if given, its factorised stiffness."""
        key = x.tobytes()
        self.modes_by_design.pop(key, None)
        self.modes_by_design[key] = modes
        while len(self.modes_by_design) > MODE_CACHE:
            self.modes_by_design.pop(next(iter(self.modes_by_design)))
        if stiffness is not None:
            self.keep_stiffness(x, stiffness)

    def keep_stiffness(self, x: np.ndarray, stiffness) -> None:
        """Keep base point x's factorised stiffness (None: drop it), closing the one before."""
        if self._stiffness is not None:
            self._stiffness[1].close()
        self._stiffness = None if stiffness is None else (x.tobytes(), stiffness)

    def modes(self, base: np.ndarray) -> np.ndarray:
        """The buckling modes of design ``base``: kept, else computed as its evaluation
        computes them (its stiffness is then kept too)."""
        modes = self.modes_by_design.get(base.tobytes())
        if modes is None:
            from pdemesh.shell import buckle

            b = buckle(self._shell_model(base), n_modes=self.n_modes, backend="native",
                       membrane=self.membrane, count_negative=False, keep_stiffness=True)
            modes = b.modes
            self.remember(base, modes, b.stiffness)
        return modes

    def stiffness(self, base: np.ndarray):
        """The factorised stiffness of design ``base`` (``native.buckling.BaseStiffness``):
        the one its own evaluation kept, else factorised now (the same matrix on the same
        ordering, so the same numbers)."""
        from pdemesh.shell.native.buckling import BaseStiffness

        if self._stiffness is None or self._stiffness[0] != base.tobytes():
            self.keep_stiffness(base, BaseStiffness(self._shell_model(base), self.membrane))
        return self._stiffness[1]
