"""JSON that is always strict: every number finite.

``json.dumps`` writes ``NaN`` and ``Infinity`` by default, which no strict JSON
reader accepts. Results here may hold a non-finite float where a quantity is
undefined (Mp of a clip where nothing moves, the clearance when no pair was
measured); on output it becomes ``null``, and the document's status says why.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def finite(obj: Any) -> Any:
    """``obj`` as plain JSON types, every non-finite float replaced by None (numpy scalars and arrays too)."""
    if isinstance(obj, dict):
        return {str(k): finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return finite(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if obj is None or isinstance(obj, str):
        return obj
    return str(obj)


def dumps(obj: Any, indent: int | None = 2) -> str:
    """Strict JSON text of ``obj`` (see :func:`finite`)."""
    return json.dumps(finite(obj), indent=indent, allow_nan=False)
