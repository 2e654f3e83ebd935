"""Thin-shell finite elements: native elasto-plastic solver and CalculiX backend."""

from .buckling import buckle, imperfect
from .crush import CrushResult, crush
from .model import (
    BucklingResult,
    Material,
    Platen,
    ShellConvergenceError,
    ShellModel,
    ShellResult,
    hydrostatic_pressure,
    line_load,
)
from .solve import solve

__all__ = [
    "BucklingResult",
    "CrushResult",
    "Material",
    "Platen",
    "ShellModel",
    "ShellResult",
    "ShellConvergenceError",
    "buckle",
    "crush",
    "hydrostatic_pressure",
    "imperfect",
    "line_load",
    "solve",
]
