"""The steps of the CalculiX crush deck: the NLGEOM deck of ``deck.write_deck`` with its step
replaced by the crush's step(s) and per-increment outputs.

One job: rewrite the deck's step section. Two procedures, the same model part (S6 shells,
material, platens tied by ``*EQUATION``, supports):

- ``quasi_static=None``: one ``*STATIC`` NLGEOM step ramping the platens' travel (and any
  loads) over step time 1, ``load_steps`` initial increments. It stops where the static path
  ends under travel control (a bifurcation or snap-back: ccx's Newton cycles and the increment
  is cut below the minimum).
- ``QuasiStatic(start=0)``: the dynamic step alone, from rest.
- ``QuasiStatic(start, speed, alpha)``: a ``*STATIC`` NLGEOM step to the fraction ``start`` of
  the travel, then an implicit ``*DYNAMIC`` NLGEOM step (Hilber-Hughes-Taylor, ccx's ALPHA)
  driving the platens on at the constant ``speed`` (m/s) to the full travel. The inertia of
  the material's density carries the wall through the snap that ends the static path; the
  kinetic energy, printed per increment with the internal energy, states how quasi-static
  the path stayed. Travel and loads follow one ``*AMPLITUDE`` in total time over both steps.
  ``mass_scale`` multiplies the deck's density (the only mass; the static step has none).

The platens' nodes are driven by ``*BOUNDARY`` u_k = s w directly (the deck's ``*EQUATION``
ties to the reference node removed: the same kinematics for a travel-driven platen, without
ccx's nonlinear shell-knot MPCs cascading into the linear ties); the reference node keeps
its prescribed travel and is printed for it.

Printed after every increment: U of the corner nodes and of the platens' reference nodes, RF
of each platen's nodes (its force) and, with a dynamic step, the corner velocities V (ccx's
own energies ELKE and ELSE are not usable here: after a static step its kinetic energy
comes out near 1e51 J and its internal energy doubles; both are printed only because ccx
requires it) (ccx applies one print frequency to
all requests, so no stresses). See docs/theory.md, "Rigid platens".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pdemesh.errors import InputError

_LOADS = ("*BOUNDARY", "*CLOAD", "*DLOAD")


@dataclass(frozen=True)
class QuasiStatic:
    """The quasi-static dynamic part of a CalculiX crush.

    start   fraction of the travel reached by the static step (0 < start < 1); the dynamic
            step covers the rest
    speed   platen speed of the dynamic step (m/s; 1e-3 = 60 mm/min, a top-load test speed)
    alpha   ccx's HHT parameter in [-1/3, 0] (its default -0.05: slight damping of the
            highest frequencies)
    increment  the dynamic step's initial travel increment (m; None: the static one,
            travel / load_steps); ccx grows it up to the static one where Newton converges
    mass_scale  factor (>= 1) on the material's density in the deck (mass scaling): only the
            dynamic step has inertia (the crush deck has no gravity loads), so the static
            step is unchanged. The inertia M / dt^2 that lets Newton pass the snap grows with
            it; the response stays quasi-static while the kinetic energy (which grows with
            mass_scale x speed^2) stays a small fraction of the platen's work up to the peak:
            the result's message states that fraction (``crush.kinetic_fraction``), flagged
            above 1e-3. Necessary, not sufficient: on the imperfect cone wall the inertia
            delays the snap and raises the peak first (x10 +0.14 %, x100 +0.9 % at fractions
            1.5e-8 and 1.5e-7; docs/theory.md, "Rigid platens"): check a scaled peak
            against a less scaled run
    """

    start: float = 0.25
    speed: float = 1e-3
    alpha: float = -0.05
    increment: float | None = None
    mass_scale: float = 1.0

    def __post_init__(self):
        if not 0.0 <= self.start < 1.0:
            raise InputError(f"QuasiStatic: start must be in [0, 1), got {self.start!r}")
        if not (np.isfinite(self.speed) and self.speed > 0):
            raise InputError(f"QuasiStatic: speed must be > 0 (m/s), got {self.speed!r}")
        if not -1.0 / 3.0 <= self.alpha <= 0.0:
            raise InputError(f"QuasiStatic: alpha must be in [-1/3, 0], got {self.alpha!r}")
        if self.increment is not None and not (np.isfinite(self.increment)
                                               and self.increment > 0):
            raise InputError(f"QuasiStatic: increment must be > 0 (m), got {self.increment!r}")
        if not (np.isfinite(self.mass_scale) and self.mass_scale >= 1.0):
            raise InputError(f"QuasiStatic: mass_scale must be >= 1 (finite), "
                             f"got {self.mass_scale!r}")


def _g(x: float) -> str:
    return f"{x:.10g}"  # ccx reads numbers from fields of 20 characters


def _step_loads(step: str) -> list[str]:
    """The load and boundary cards of the deck's step (keyword lines and their data)."""
    out, keep = [], False
    for line in step.splitlines():
        if line.startswith("*"):
            keep = line.split(",")[0].strip().upper() in _LOADS
        if keep:
            out.append(line)
    return out


def _without_equations(model: str) -> str:
    """The model part without its ``*EQUATION`` blocks (only the platens write them)."""
    out, skip = [], False
    for line in model.splitlines():
        if line.startswith("*"):
            skip = line.split(",")[0].strip().upper() == "*EQUATION"
        if not skip:
            out.append(line)
    return "\n".join(out) + "\n"


def _scaled_density(model: str, factor: float) -> str:
    """The model part with the data line of each ``*DENSITY`` card multiplied by ``factor``."""
    lines = model.splitlines()
    for i in range(1, len(lines)):
        if lines[i - 1].split(",")[0].strip().upper() == "*DENSITY":
            lines[i] = _g(float(lines[i].split(",")[0]) * factor)
    return "\n".join(lines) + "\n"


def _driven_nodes(cards: list[str], platens: list) -> list[str]:
    """The step's cards with every node of a moving platen driven by its travel directly
    (``*BOUNDARY`` u_k = s w after the reference node's line ``ref, 1, 1, w``)."""
    refs = {str(ref): (ids, k, s) for ids, k, s, ref in platens}
    out = []
    for line in cards:
        out.append(line)
        parts = [p.strip() for p in line.split(",")]
        if len(parts) == 4 and parts[0] in refs and parts[1:3] == ["1", "1"]:
            ids, k, s = refs[parts[0]]
            w = float(parts[3])
            out += [f"{v}, {k + 1}, {k + 1}, {_g(s * w)}" for v in ids]
    return out


def _with_amplitude(cards: list[str]) -> list[str]:
    return [ln + ", AMPLITUDE=RAMP" if ln.startswith("*") else ln for ln in cards]


def _outputs(n: int, platens: list, first: bool, dynamic: bool) -> list[str]:
    """The per-increment print requests (the node sets defined in the first step only). With
    a dynamic step, in every step, the corner velocities and the total internal energy:
    ccx stops a nonlinear run whose dynamic step wants energies that the first step did
    not print ("energy output must be selected in the first step")."""
    lines = ["*NSET, NSET=NCORNER, GENERATE", f"1, {n}, 1", "*NSET, NSET=NREF"]
    lines += [f"{ref}," for *_, ref in platens]
    for i, (ids, *_) in enumerate(platens):
        lines += [f"*NSET, NSET=NP{i}"] + [f"{v}," for v in ids]
    lines = lines if first else []
    lines += ["*NODE PRINT, NSET=NCORNER, FREQUENCY=1", "U" + (", V" if dynamic else ""),
              "*NODE PRINT, NSET=NREF, FREQUENCY=1", "U"]
    for i in range(len(platens)):
        lines += [f"*NODE PRINT, NSET=NP{i}, FREQUENCY=1", "RF"]
    if dynamic:  # ccx's energies: printed (and not used) so that ccx runs
        lines += ["*EL PRINT, ELSET=EALL, TOTALS=ONLY, FREQUENCY=1", "ELSE, ELKE"]
    return lines


def crush_steps(text: str, n: int, platens: list, load_steps: int,
                quasi_static: QuasiStatic | None, travel: float) -> str:
    """The deck ``text`` (``write_deck(..., geometry="nonlinear")``) with its step replaced
    by the crush's: ``n`` corner nodes, ``platens`` the deck's platen bookkeeping (ids, k, s,
    reference node), ``travel`` (m) the first platen's, ``load_steps`` the increments over
    the whole travel (each the same travel in both steps)."""
    model, step = text.split("*STEP", 1)
    model = _without_equations(model)
    cards = _driven_nodes(_step_loads(step), platens)
    head = "*STEP, NLGEOM, INC=100000"
    if quasi_static is None:
        dt = 1.0 / load_steps
        lines = [head, "*STATIC", f"{_g(dt)}, 1.0, {_g(dt * 1e-3)}, {_g(dt)}", *cards,
                 *_outputs(n, platens, True, False), "*END STEP"]
        return model + "\n".join(lines) + "\n"
    q = quasi_static
    if q.mass_scale != 1.0:
        model = _scaled_density(model, q.mass_scale)
    period = (1.0 - q.start) * travel / q.speed  # s
    lines = ["*AMPLITUDE, NAME=RAMP, TIME=TOTAL TIME"]
    if q.start > 0:
        dt = 1.0 / max(1.0, q.start * load_steps)
        lines += [f"0., 0., 1., {_g(q.start)}, {_g(1.0 + period)}, 1.",
                  head, "*STATIC", f"{_g(dt)}, 1.0, {_g(dt * 1e-3)}, {_g(dt)}",
                  *_with_amplitude(cards), *_outputs(n, platens, True, True), "*END STEP"]
    else:
        lines += [f"0., 0., {_g(period)}, 1."]
    dmax = travel / load_steps / q.speed  # s: the static travel increment
    dd = dmax if q.increment is None else min(dmax, q.increment / q.speed)
    lines += [head, f"*DYNAMIC, ALPHA={_g(q.alpha)}",
              f"{_g(dd)}, {_g(period)}, {_g(dd * 1e-4)}, {_g(dmax)}",
              *_with_amplitude(cards), *_outputs(n, platens, q.start == 0, True), "*END STEP"]
    return model + "\n".join(lines) + "\n"
