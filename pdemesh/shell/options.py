"""The options of a shell analysis, declared once (docs/architecture.md, "Modules, one job each").

Three frozen dataclasses, accepted by ``pdemesh.shell.solve``, ``pdemesh.shell.buckle`` and the
native and CalculiX drivers:

- :class:`Section`: how the wall is discretised: the membrane and bending operators and the
  through-thickness integration of a plastic section;
- :class:`Newton`: the Newton-Raphson iteration and its load increments;
- :class:`ArcLength`: the arc-length path follower's own settings.

The keywords these replace (``layers=``, ``membrane=``, ``tol=``, ``load_steps=``, ...) keep
working: :func:`gather` folds them into the objects, and refuses a keyword that contradicts an
object given beside it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

DEFAULT_MEMBRANE = "opt"  # Felippa's ANDES OPT: agrees with CalculiX on cup buckling
MEMBRANE_NAMES = ("allman", "opt")
BENDING_NAMES = ("dkt", "dkmt")
THICKNESS_RULES = ("corrected", "midpoint")
HIGHER_ORDER = ("section", "split")


@dataclass(frozen=True)
class Section:
    """The element operators and the through-thickness integration of the wall.

    membrane        "opt" (ANDES OPT, the default) or "allman" (Allman + drilling penalty)
    bending         "dkt" (Kirchhoff, the default) or "dkmt" (with transverse shear)
    layers          through-thickness integration layers of a plastic section
    thickness_rule  "corrected" (layer mid-planes, weights making the elastic stiffness and
                    the fully plastic moment exact) or "midpoint" (the plain midpoint rule)
    higher_order    how an elasto-plastic small-displacement solve treats the membrane's
                    higher-order strains (OPT's beta0 part): "section" (the default: OPT's
                    full assumed strain goes through the layered return map) or "split" (the
                    return map sees the basic strain + z kappa; the higher-order part acts
                    outside it, elastic below first yield and continued with the section's
                    membrane tangent after every increment; docs/theory.md, "Elasto-plastic
                    accuracy per element"). Elastic models and Allman's membrane are not
                    affected.
    """

    membrane: str = DEFAULT_MEMBRANE
    bending: str = "dkt"
    layers: int = 8
    thickness_rule: str = "corrected"
    higher_order: str = "section"

    def __post_init__(self):
        _one_of("membrane", self.membrane, MEMBRANE_NAMES)
        _one_of("bending", self.bending, BENDING_NAMES)
        _one_of("thickness_rule", self.thickness_rule, THICKNESS_RULES)
        _one_of("higher_order", self.higher_order, HIGHER_ORDER)
        if not (isinstance(self.layers, int) and self.layers >= 1):
            raise ValueError(f"layers must be an integer >= 1, got {self.layers!r}")


@dataclass(frozen=True)
class Newton:
    """Newton-Raphson with load increments (load control, and the arc-length corrector).

    tol             convergence: |residual| <= tol |lambda f_ext| on the free dofs
    max_iterations  per increment
    load_steps      initial number of equal load increments (the first arc of arc-length)
    max_cutbacks    halvings of an increment below its initial size before giving up
    """

    tol: float = 1e-6
    max_iterations: int = 25
    load_steps: int = 1
    max_cutbacks: int = 10

    def __post_init__(self):
        if not self.tol > 0:
            raise ValueError(f"tol must be > 0, got {self.tol!r}")
        for name in ("max_iterations", "load_steps"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if not (isinstance(self.max_cutbacks, int) and self.max_cutbacks >= 0):
            raise ValueError(f"max_cutbacks must be >= 0, got {self.max_cutbacks!r}")


@dataclass(frozen=True)
class ArcLength:
    """The arc-length follower (``path="arc-length"``; see ``native.pathfollow.arc_length``).

    max_steps           budget of increments
    desired_iterations  corrector iterations the arc is adapted to
    max_arc             largest arc, as a multiple of the first
    psi                 load weight of the constraint (0: cylindrical)
    plateau             stiffness ratio below which the path is on a collapse plateau
    stop_at_plateau     stop there instead of running on to the step budget
    refine_limits       locate each extremum of the load factor on its arc (regula falsi)
    """

    max_steps: int = 200
    desired_iterations: int = 5
    max_arc: float = 10.0
    psi: float = 0.0
    plateau: float = 1e-3
    stop_at_plateau: bool = False
    refine_limits: bool = True

    def __post_init__(self):
        for name in ("max_steps", "desired_iterations"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if not (self.max_arc >= 1.0 and self.psi >= 0.0):
            raise ValueError(f"need max_arc >= 1 and psi >= 0, got {self.max_arc!r}, "
                             f"{self.psi!r}")


OPTION_TYPES = (Section, Newton, ArcLength)


def _one_of(name, value, valid):
    if value not in valid:
        raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(valid)}")


def _fold(cls, given, keywords: dict):
    """``given`` (or the defaults) with the fields named in ``keywords`` taken out of it."""
    names = {f.name for f in fields(cls)}
    mine = {k: keywords.pop(k) for k in list(keywords) if k in names}
    if given is None:
        return cls(**mine)
    if not isinstance(given, cls):
        raise TypeError(f"expected a {cls.__name__}, got {type(given).__name__}")
    clash = [k for k, v in mine.items() if getattr(given, k) != v]
    if clash:
        raise ValueError(f"{', '.join(clash)} given both in {cls.__name__}(...) and as a keyword")
    return replace(given, **mine) if mine else given


def gather(keywords: dict, section=None, newton=None, arc_length=None):
    """(Section, Newton, ArcLength) from option objects and the old keywords in ``keywords``.

    The keywords used are removed from ``keywords`` (what remains is backend-specific).
    """
    return (_fold(Section, section, keywords), _fold(Newton, newton, keywords),
            _fold(ArcLength, arc_length, keywords))


def section_from(section: Section | None, keywords: dict, where: str) -> Section:
    """The Section of ``section`` and the old keywords (layers, thickness_rule, membrane,
    bending); any other keyword is a TypeError naming ``where``."""
    section = _fold(Section, section, keywords)
    if keywords:
        raise TypeError(f"{where}: unknown options {', '.join(keywords)}")
    return section
