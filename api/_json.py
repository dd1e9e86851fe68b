"""JSON output shared by the commands: one cleaning rule for every document."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np


def json_clean(obj: object) -> object:
    """JSON-ready copy of `obj`: numpy scalars and arrays to Python, paths to str,
    non-finite floats to None (JSON has no NaN).

    Examples
    --------
    >>> json_clean({"a": np.float64(1.5), "b": [np.nan, np.arange(2)], "c": Path("x")})
    {'a': 1.5, 'b': [None, [0, 1]], 'c': 'x'}
    """
    if isinstance(obj, Mapping):
        return {str(k): json_clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [json_clean(v) for v in obj.tolist()]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps(doc: object) -> str:
    """`doc` cleaned and serialized with indentation (strict JSON: no NaN)."""
    return json.dumps(json_clean(doc), indent=2, allow_nan=False)
