"""The arc-length solve of the native shell in either geometry.

One job: run ``pathfollow.arc_length`` on the small-displacement shell
(``linearproblem.LinearShellProblem``, re-exported here) or the corotational one
(``nonlinear.NonlinearProblem``) for ``pdemesh.shell.solve(model, path="arc-length")``
(:func:`solve_arc_length`). Perfectly
plastic collapse is a limit point of the load factor that load control cannot pass; the
path follower passes it or, when the collapse is a plateau, stops at the step budget with
the limit read off the path. Free dofs are those of ``model.fixed_dofs`` complemented; units
SI. See docs/theory.md, "Arc-length path following" and "Layered J2 plasticity".
"""

from __future__ import annotations

import time

import numpy as np

from pdemesh.errors import ShellConvergenceError
from pdemesh.shell.model import ShellModel, ShellResult
from pdemesh.shell.native.analysis.linearproblem import LinearShellProblem, ShellState
from pdemesh.shell.native.analysis.pathfollow import arc_length
from pdemesh.shell.options import ArcLength, Newton, Section, gather

__all__ = ["LinearShellProblem", "ShellState", "solve_arc_length"]


def solve_arc_length(model: ShellModel, section: Section | None = None,
                     newton: Newton | None = None, arc: ArcLength | None = None, *,
                     geometry: str = "linear", track=(), raise_on_failure: bool = False,
                     **keywords) -> ShellResult:
    """Arc-length solve of the native shell (``solve(model, path="arc-length")``).

    ``geometry`` "linear": the small-displacement shell (``LinearShellProblem``); "nonlinear":
    the corotational shell (``nonlinear.NonlinearProblem``, large rotations, J2 in the
    corotated frames), whose snap-through and snap-back paths the follower passes.
    ``section``, ``newton``, ``arc``: the options (``pdemesh.shell.options``), or their fields
    as the old keywords.

    The first arc is that of the load increment 1/load_steps along the elastic tangent; see
    :func:`pathfollow.arc_length` for the follower's settings (``ArcLength``) and track,
    :func:`pdemesh.shell.solve.solve` for the rest. ``converged`` means the path reached the
    full load (load factor exactly 1); otherwise (step budget, cut-back limit) the result is
    the last converged point (``load_factor`` < 1 after a collapse) and ``limit_load_factor``
    the first maximum of the load factor (on a perfectly plastic collapse plateau the largest
    load factor reached), or None if the path only rose. ``path`` holds one row per
    converged point (row 0 the unloaded state).
    """
    t0 = time.perf_counter()
    section, newton, arc = gather(keywords, section, newton, arc)
    if keywords:
        raise TypeError(f"solve_arc_length: unknown options {', '.join(keywords)}")
    if geometry == "nonlinear":
        from pdemesh.shell.native.analysis.nonlinear import NonlinearProblem

        problem = NonlinearProblem(model, section)
    elif geometry == "linear":
        problem = LinearShellProblem(model, section)
    else:
        raise ValueError(f"unknown geometry {geometry!r}; valid: linear, nonlinear")
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        out = arc_length(problem, newton, arc, track=track)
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
