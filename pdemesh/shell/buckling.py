"""Linear buckling of a shell model and imperfect models from its modes.

``buckle(model, n_modes=6, backend="native" | "calculix") -> BucklingResult``: the lowest
positive multiples lambda of the reference load ``model.loads`` at which the linear
pre-buckling state bifurcates, (K + lambda K_g) phi = 0, and their modes.
``imperfect(model, mode, amplitude)``: the model with its nodes moved by amplitude times a mode,
for a knock-down (imperfection sensitivity) analysis. Negative factors (the structure buckles
under the reversed load) are never in ``load_factors``: their number below the largest returned
factor is ``n_negative``, and ``buckle(model, reverse=True)`` returns their magnitudes (the
factors of ``-model.loads``). See docs/theory.md, "Linear buckling".
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .model import BucklingResult, ShellModel
from .options import Section, section_from

# what finite-difference probes of a design reuse from its base point (native): its
# factorised stiffness (BaseStiffness) and its modes, by Rayleigh-Ritz (rayleigh_ritz, in two
# steps probe_state and ritz_factors); docs/theory.md, "Linear buckling". Loaded on first use,
# so that importing pdemesh.shell stays light.
PROBE_REUSE = ("BaseStiffness", "probe_state", "rayleigh_ritz", "ritz_factors")
__all__ = ["BACKENDS", "buckle", "imperfect", *PROBE_REUSE]


def __getattr__(name: str):
    if name in PROBE_REUSE:
        from .native.analysis import prebuckling

        return getattr(prebuckling, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

BACKENDS = ("native", "calculix")


def buckle(
    model: ShellModel,
    *,
    n_modes: int = 6,
    backend: str = "native",
    reverse: bool = False,
    section: Section | None = None,
    **options,
) -> BucklingResult:
    """Lowest ``n_modes`` positive buckling load factors of ``model.loads`` and their modes.

    Linear (eigenvalue) buckling about the linear elastic pre-buckling state (a yield stress
    of the material is ignored). ``reverse=True``: the factors of the reversed load
    ``-model.loads`` (the magnitudes of the negative factors of ``model.loads``).
    The result's ``load_factors`` are ascending and positive (empty, with a message, if the
    load causes no compression, e.g. pure tension); ``modes`` (k, n, 6) are scaled to a largest
    nodal translation of 1 with the largest translation component positive.

    backend   "native" (facet shell, shift-invert Lanczos) or "calculix" (ccx ``*BUCKLE``, S6)
    section   ``options.Section``: the native element operators (membrane, bending; a linear
              elastic pre-buckling state, so the layers play no part)
    options   native: ``sigma`` (shift, default from an estimate), ``tol`` (ARPACK, 1e-10),
              ``ncv``, ``count_negative`` (True), ``membrane`` ("opt"), ``bending``
              ("dkt", or "dkmt" with transverse shear);
              calculix: ``target`` (where the rescaling puts the lowest factor, 5.0) and
              ``window`` (0.2: a run is accepted with its lowest in target (1 +- window)),
              ``estimate`` (a guess of the lowest factor for the first load scale),
              ``max_runs`` (8), ``accuracy`` (1e-6), ``keep_dir``, ``ccx``, ``threads``,
              ``timeout``
    """
    if not isinstance(model, ShellModel):
        raise TypeError(f"buckle: model must be a ShellModel, got {type(model).__name__}")
    if backend == "native":
        from .native.buckling import buckle_native

        if section is not None:
            chosen = section_from(section, {k: options.pop(k) for k in ("membrane", "bending")
                                            if k in options}, "buckle")
            options.update(membrane=chosen.membrane, bending=chosen.bending)

        return buckle_native(model, n_modes=n_modes, reverse=reverse, **options)
    if backend == "calculix":
        from .calculix.buckle import buckle_calculix
        from .solve import _calculix_supports

        _calculix_supports(model, reverse)

        return buckle_calculix(model, n_modes=n_modes, reverse=reverse, **options)
    raise ValueError(f"unknown buckling backend {backend!r}; valid: {', '.join(BACKENDS)}")


def imperfect(model: ShellModel, mode: np.ndarray, amplitude: float) -> ShellModel:
    """A copy of ``model`` with its nodes moved by ``amplitude`` (m) times a mode's translations.

    mode (n, 6) or (n, 3), e.g. ``buckle(model).modes[0]``; it is rescaled to a largest nodal
    translation of 1, so ``amplitude`` is the largest node displacement (m; its sign flips
    the mode). Mid-side nodes (``model.midside``, for CalculiX S6) move by the mean of their
    edge's two end nodes, consistent with the native element's linear edges. Supports, loads,
    thickness and material are kept.
    """
    mode = np.asarray(mode, dtype=float)
    n = model.n_nodes
    if mode.ndim != 2 or mode.shape[0] != n or mode.shape[1] not in (3, 6):
        raise ValueError(f"imperfect: mode must be ({n}, 6) or ({n}, 3), got {mode.shape}")
    if not np.isfinite(amplitude):
        raise ValueError(f"imperfect: amplitude must be finite, got {amplitude}")
    d = mode[:, :3]
    size = np.linalg.norm(d, axis=1).max()
    if not size > 0 or not np.isfinite(size):
        raise ValueError("imperfect: the mode has no (finite) translation")
    d = (amplitude / size) * d
    midside = model.midside
    if midside is not None:
        tri = model.triangles
        midside = midside + 0.5 * (d[tri] + d[np.roll(tri, -1, axis=1)])
    return replace(model, nodes=model.nodes + d, midside=midside, fixed=model.fixed.copy(),
                   loads=model.loads.copy())
