"""The one JSON writer of the command line: numpy scalars and arrays become Python values,
NaN and inf become null (JSON has neither), so ``--json`` output always parses."""

from __future__ import annotations

import json
import math

import numpy as np

__all__ = ["jsonable", "dumps"]


def jsonable(v):
    """``v`` with numpy scalars/arrays as Python values and non-finite floats as None."""
    if isinstance(v, np.ndarray):
        v = v.tolist()
    elif isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: jsonable(w) for k, w in v.items()}
    if isinstance(v, list | tuple):
        return [jsonable(w) for w in v]
    return v


def dumps(obj) -> str:
    return json.dumps(jsonable(obj))
