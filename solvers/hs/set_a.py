"""Hock-Schittkowski problems HS001-HS039 (Hock & Schittkowski 1981), as plain data.

Each function returns ``(f, eq, ge)`` in the book's convention: eq(x) = 0 and ge(x) >= 0
(``solvers.hs`` turns ge into the kit's ineq = -ge <= 0). Each entry of ``DATA``: the start
point x0, the bounds (None: none), the published optimum f* and x*, and tags.
"""

from __future__ import annotations

import numpy as np

INF = np.inf
S3 = np.sqrt(3.0)


def _rosen(x):
    return 100 * (x[1] - x[0] ** 2) ** 2 + (1 - x[0]) ** 2


def hs001(x):
    return _rosen(x), [], []


def hs002(x):
    return _rosen(x), [], []


def hs003(x):
    return x[1] + 1e-5 * (x[1] - x[0]) ** 2, [], []


def hs004(x):
    return (x[0] + 1) ** 3 / 3 + x[1], [], []


def hs005(x):
    return np.sin(x[0] + x[1]) + (x[0] - x[1]) ** 2 - 1.5 * x[0] + 2.5 * x[1] + 1, [], []


def hs006(x):
    return (1 - x[0]) ** 2, [10 * (x[1] - x[0] ** 2)], []


def hs007(x):
    return np.log(1 + x[0] ** 2) - x[1], [(1 + x[0] ** 2) ** 2 + x[1] ** 2 - 4], []


def hs008(x):
    return -1.0, [x[0] ** 2 + x[1] ** 2 - 25, x[0] * x[1] - 9], []


def hs009(x):
    return np.sin(np.pi * x[0] / 12) * np.cos(np.pi * x[1] / 16), [4 * x[0] - 3 * x[1]], []


def hs010(x):
    return x[0] - x[1], [], [-3 * x[0] ** 2 + 2 * x[0] * x[1] - x[1] ** 2 + 1]


def hs011(x):
    return (x[0] - 5) ** 2 + x[1] ** 2 - 25, [], [-x[0] ** 2 + x[1]]


def hs012(x):
    f = 0.5 * x[0] ** 2 + x[1] ** 2 - x[0] * x[1] - 7 * x[0] - 7 * x[1]
    return f, [], [25 - 4 * x[0] ** 2 - x[1] ** 2]


def hs014(x):
    return ((x[0] - 2) ** 2 + (x[1] - 1) ** 2, [x[0] - 2 * x[1] + 1],
            [-x[0] ** 2 / 4 - x[1] ** 2 + 1])


def hs015(x):
    return _rosen(x), [], [x[0] * x[1] - 1, x[0] + x[1] ** 2]


def hs016(x):
    return _rosen(x), [], [x[0] + x[1] ** 2, x[0] ** 2 + x[1]]


def hs017(x):
    return _rosen(x), [], [x[1] ** 2 - x[0], x[0] ** 2 - x[1]]


def hs018(x):
    return 0.01 * x[0] ** 2 + x[1] ** 2, [], [x[0] * x[1] - 25, x[0] ** 2 + x[1] ** 2 - 25]


def hs019(x):
    f = (x[0] - 10) ** 3 + (x[1] - 20) ** 3
    return f, [], [(x[0] - 5) ** 2 + (x[1] - 5) ** 2 - 100,
                   -(x[1] - 5) ** 2 - (x[0] - 6) ** 2 + 82.81]


def hs020(x):
    return _rosen(x), [], [x[0] + x[1] ** 2, x[0] ** 2 + x[1], x[0] ** 2 + x[1] ** 2 - 1]


def hs021(x):
    return 0.01 * x[0] ** 2 + x[1] ** 2 - 100, [], [10 * x[0] - x[1] - 10]


def hs022(x):
    return (x[0] - 2) ** 2 + (x[1] - 1) ** 2, [], [-x[0] - x[1] + 2, -x[0] ** 2 + x[1]]


def hs023(x):
    return x[0] ** 2 + x[1] ** 2, [], [x[0] + x[1] - 1, x[0] ** 2 + x[1] ** 2 - 1,
                                       9 * x[0] ** 2 + x[1] ** 2 - 9, x[0] ** 2 - x[1],
                                       x[1] ** 2 - x[0]]


def hs024(x):
    f = ((x[0] - 3) ** 2 - 9) * x[1] ** 3 / (27 * S3)
    return f, [], [x[0] / S3 - x[1], x[0] + S3 * x[1], -x[0] - S3 * x[1] + 6]


def hs026(x):
    return ((x[0] - x[1]) ** 2 + (x[1] - x[2]) ** 4,
            [(1 + x[1] ** 2) * x[0] + x[2] ** 4 - 3], [])


def hs027(x):
    return 0.01 * (x[0] - 1) ** 2 + (x[1] - x[0] ** 2) ** 2, [x[0] + x[2] ** 2 + 1], []


def hs028(x):
    return (x[0] + x[1]) ** 2 + (x[1] + x[2]) ** 2, [x[0] + 2 * x[1] + 3 * x[2] - 1], []


def hs029(x):
    return -x[0] * x[1] * x[2], [], [-x[0] ** 2 - 2 * x[1] ** 2 - 4 * x[2] ** 2 + 48]


def hs030(x):
    return x[0] ** 2 + x[1] ** 2 + x[2] ** 2, [], [x[0] ** 2 + x[1] ** 2 - 1]


def hs031(x):
    return 9 * x[0] ** 2 + x[1] ** 2 + 9 * x[2] ** 2, [], [x[0] * x[1] - 1]


def hs032(x):
    f = (x[0] + 3 * x[1] + x[2]) ** 2 + 4 * (x[0] - x[1]) ** 2
    return f, [1 - x[0] - x[1] - x[2]], [6 * x[1] + 4 * x[2] - x[0] ** 3 - 3]


def hs033(x):
    f = (x[0] - 1) * (x[0] - 2) * (x[0] - 3) + x[2]
    return f, [], [x[2] ** 2 - x[0] ** 2 - x[1] ** 2, x[0] ** 2 + x[1] ** 2 + x[2] ** 2 - 4]


def hs034(x):
    return -x[0], [], [x[1] - np.exp(x[0]), x[2] - np.exp(x[1])]


def hs035(x):
    f = (9 - 8 * x[0] - 6 * x[1] - 4 * x[2] + 2 * x[0] ** 2 + 2 * x[1] ** 2 + x[2] ** 2
         + 2 * x[0] * x[1] + 2 * x[0] * x[2])
    return f, [], [3 - x[0] - x[1] - 2 * x[2]]


def hs036(x):
    return -x[0] * x[1] * x[2], [], [72 - x[0] - 2 * x[1] - 2 * x[2]]


def hs037(x):
    return -x[0] * x[1] * x[2], [], [72 - x[0] - 2 * x[1] - 2 * x[2],
                                     x[0] + 2 * x[1] + 2 * x[2]]


def hs038(x):
    f = (100 * (x[1] - x[0] ** 2) ** 2 + (1 - x[0]) ** 2 + 90 * (x[3] - x[2] ** 2) ** 2
         + (1 - x[2]) ** 2 + 10.1 * ((x[1] - 1) ** 2 + (x[3] - 1) ** 2)
         + 19.8 * (x[1] - 1) * (x[3] - 1))
    return f, [], []


def hs039(x):
    return -x[0], [x[1] - x[0] ** 3 - x[2] ** 2, x[0] ** 2 - x[1] - x[3] ** 2], []


def _hs002_x1():
    # x2 = 1.5 on its bound; x1 the real root of d f / d x1 = 0: 400 x1^3 - 598 x1 - 2 = 0
    r = np.roots([400.0, 0.0, -598.0, -2.0])
    return float(max(r[np.isreal(r)].real))


def _hs011_x1():
    # on x2 = x1^2: d/dx1 [(x1 - 5)^2 + x1^4] = 0, i.e. 2 x1^3 + x1 - 5 = 0
    r = np.roots([2.0, 0.0, 1.0, -5.0])
    return float(r[np.isreal(r)].real[0])


_A = _hs002_x1()
_B = _hs011_x1()
_S7 = np.sqrt(7.0)

# name: (function, x0, lower, upper, f*, x*, tags); tags: "bounds" (only bounds),
# "eq" (equalities only), "unbounded" (f unbounded below without its constraints),
# "degenerate" (no strict complementarity / LICQ fails / constant objective), "revised"
# (a bound of the revised models, solvers/hs)
DATA = {
    "HS001": (hs001, [-2, 1], [-INF, -1.5], None, 0.0, [1, 1], ("bounds",)),
    # revised x1 >= 0 (the book: none)
    "HS002": (hs002, [-2, 1], [0, 1.5], None, _rosen([_A, 1.5]), [_A, 1.5], ("bounds", "revised")),
    "HS003": (hs003, [10, 1], [-INF, 0], None, 0.0, [0, 0], ("bounds",)),
    "HS004": (hs004, [1.125, 0.125], [1, 0], None, 8 / 3, [1, 0], ("bounds",)),
    "HS005": (hs005, [0, 0], [-1.5, -3], [4, 3], -np.sqrt(3) / 2 - np.pi / 3,
              [0.5 - np.pi / 3, -0.5 - np.pi / 3], ("bounds",)),
    "HS006": (hs006, [-1.2, 1], None, None, 0.0, [1, 1], ("eq",)),
    "HS007": (hs007, [2, 2], None, None, -S3, [0, S3], ("eq",)),
    "HS008": (hs008, [2, 1], None, None, -1.0,
              [(np.sqrt(43) + _S7) / 2, (np.sqrt(43) - _S7) / 2], ("eq", "degenerate")),
    "HS009": (hs009, [0, 0], None, None, -0.5, [-3, -4], ("eq", "unbounded")),
    "HS010": (hs010, [-10, 10], None, None, -1.0, [0, 1], ("unbounded",)),
    "HS011": (hs011, [4.9, 0.1], None, None, (_B - 5) ** 2 + _B ** 4 - 25, [_B, _B ** 2], ()),
    "HS012": (hs012, [0, 0], None, None, -30.0, [2, 3], ()),
    "HS014": (hs014, [2, 2], None, None, 9 - 2.875 * _S7, [(_S7 - 1) / 2, (_S7 + 1) / 4], ()),
    "HS015": (hs015, [-2, 1], None, [0.5, INF], 306.5, [0.5, 2], ()),
    # revised x1 >= 0 (the book: x1 >= -1/2)
    "HS016": (hs016, [-2, 1], [0, -INF], [0.5, 1], 0.25, [0.5, 0.25], ("revised",)),
    "HS017": (hs017, [-2, 1], [-0.5, -INF], [0.5, 1], 1.0, [0, 0], ("degenerate",)),
    "HS018": (hs018, [2, 2], [2, 0], [50, 50], 5.0, [np.sqrt(250), np.sqrt(2.5)], ()),
    "HS019": (hs019, [20.1, 5.84], [13, 0], [100, 100], -6961.81381,
              [14.095, 5 - np.sqrt(100 - 9.095 ** 2)], ("unbounded",)),
    # revised x1 >= 0 (the book: x1 >= -1/2)
    "HS020": (hs020, [-2, 1], [0, -INF], [0.5, INF], 81.5 - 25 * S3, [0.5, S3 / 2], ("revised",)),
    "HS021": (hs021, [-1, -1], [2, -50], [50, 50], -99.96, [2, 0], ()),
    "HS022": (hs022, [2, 2], None, None, 1.0, [1, 1], ()),
    "HS023": (hs023, [3, 1], [-50, -50], [50, 50], 2.0, [1, 1], ()),
    "HS024": (hs024, [1, 0.5], [0, 0], None, -1.0, [3, S3], ("unbounded",)),
    "HS026": (hs026, [-2.6, 2, 2], None, None, 0.0, [1, 1, 1], ("eq", "degenerate")),
    "HS027": (hs027, [2, 2, 2], None, None, 0.04, [-1, 1, 0], ("eq",)),
    "HS028": (hs028, [-4, 1, 1], None, None, 0.0, [0.5, -0.5, 0.5], ("eq",)),
    "HS029": (hs029, [1, 1, 1], None, None, -16 * np.sqrt(2), [4, 2 * np.sqrt(2), 2],
              ("unbounded",)),
    "HS030": (hs030, [1, 1, 1], [1, -10, -10], [10, 10, 10], 1.0, [1, 0, 0], ()),
    "HS031": (hs031, [1, 1, 1], [-10, 1, -10], [10, 10, 1], 6.0, [1 / S3, S3, 0], ()),
    "HS032": (hs032, [0.1, 0.7, 0.2], [0, 0, 0], None, 1.0, [0, 0, 1], ()),
    "HS033": (hs033, [0, 0, 3], [0, 0, 0], [INF, INF, 5], np.sqrt(2) - 6,
              [0, np.sqrt(2), np.sqrt(2)], ()),
    "HS034": (hs034, [0, 1.05, 2.9], [0, 0, 0], [100, 100, 10], -np.log(np.log(10)),
              [np.log(np.log(10)), np.log(10), 10], ()),
    "HS035": (hs035, [0.5, 0.5, 0.5], [0, 0, 0], None, 1 / 9, [4 / 3, 7 / 9, 4 / 9], ()),
    "HS036": (hs036, [10, 10, 10], [0, 0, 0], [20, 11, 42], -3300.0, [20, 11, 15], ()),
    "HS037": (hs037, [10, 10, 10], [0, 0, 0], [42, 42, 42], -3456.0, [24, 12, 12], ()),
    "HS038": (hs038, [-3, -1, -3, -1], [-10] * 4, [10] * 4, 0.0, [1, 1, 1, 1], ("bounds",)),
    "HS039": (hs039, [2, 2, 2, 2], None, None, -1.0, [1, 1, 0, 0], ("eq", "unbounded")),
}
