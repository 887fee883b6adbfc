"""Values as strict JSON holds them (the summaries the checker, simulate and analyze write)."""
from __future__ import annotations

import math
from typing import Any

import numpy as np


def json_ready(value: Any) -> Any:
    """``value`` with every NaN or infinity as None and numpy scalars as Python numbers,
    through dicts, lists and tuples (strict JSON has no NaN, Infinity or numpy types)."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value
