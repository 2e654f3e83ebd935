"""The one JSON writer of the command line: Python values as the study log stores them
(:func:`pdemesh.study.log.plain`: numpy scalars and arrays as Python values), with NaN and inf
as null, since JSON has neither. Every ``--json`` output goes through :func:`dumps`."""

from __future__ import annotations

import json
import math

from pdemesh.study.log import plain

__all__ = ["jsonable", "dumps"]


def _finite(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _finite(w) for k, w in v.items()}
    if isinstance(v, list):
        return [_finite(w) for w in v]
    return v


def jsonable(v):
    """``v`` as plain Python values, non-finite floats as None."""
    return _finite(plain(v))


def dumps(obj) -> str:
    return json.dumps(jsonable(obj))
