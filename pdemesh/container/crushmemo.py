"""The crushes of the last few designs, kept in this process: a content-keyed memo of the
top_load case (docs/architecture.md, "Modules, one job each").

A crush is minutes a design, and ``pdemesh run`` asks for the optimum's twice: the
certificate's study-mesh row and the report's figures analyse the same design on the same
mesh. The key is the crush's whole input, by content: the platen model's nodes, triangles,
thickness, material, supports and platens, the case and the shell backend's options. The
same key gives the same crush (the native solver is deterministic with its threads pinned:
tests/test_shell_reproducible.py), so a hit returns the stored outputs and force-travel
paths instead of recomputing them. ``MEMO_SIZE`` entries are kept, the oldest dropped first.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict

import numpy as np

MEMO_SIZE = 4  # crushes kept (a few kB of paths each)
_MEMO: OrderedDict = OrderedDict()


def _bytes(a) -> bytes:
    """An array's (or a number's) bytes; None: a marker no array has."""
    return b"-" if a is None else np.ascontiguousarray(np.asarray(a)).tobytes()


def key(case, model, backend: dict) -> str:
    """The crush's input by content: platen ``model`` (a ShellModel), ``case`` (a frozen
    LoadCase) and the ``backend`` options."""
    h = hashlib.sha256()
    for a in (model.nodes, model.triangles, model.thickness, model.fixed, model.loads,
              model.midside, model.pressure):
        h.update(_bytes(a) + b"|")
    h.update(repr((model.material, model.pressure_follows, case, sorted(backend.items())))
             .encode())
    for p in model.platens:
        h.update(_bytes(p.nodes))
        h.update(repr((p.direction, p.travel, p.lateral)).encode())
    return h.hexdigest()


def get(k: str):
    """(outputs dict, paths DataFrame or None), copies, or None."""
    hit = _MEMO.get(k)
    if hit is None:
        return None
    _MEMO.move_to_end(k)
    out, paths = hit
    return dict(out), None if paths is None else paths.copy()


def put(k: str, out: dict, paths) -> None:
    _MEMO[k] = (dict(out), None if paths is None else paths.copy())
    _MEMO.move_to_end(k)
    while len(_MEMO) > MEMO_SIZE:
        _MEMO.popitem(last=False)


def clear() -> None:
    _MEMO.clear()
