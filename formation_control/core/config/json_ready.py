"""Values as strict JSON holds them (the summaries the checker, simulate and analyze write), and
JSON files written whole or not at all."""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Optional, Union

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


def write_json(path: Union[str, Path], value: Any, indent: Optional[int] = 2) -> Optional[str]:
    """Write ``value`` as strict JSON (:func:`json_ready`) to ``path``, whole or not at all:
    through ``<path>.part`` renamed into place, so a reader never sees half of it (a missing
    parent directory is made). The error in words, or None."""
    target = Path(path)
    part = target.with_name(target.name + '.part')
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        part.write_text(json.dumps(json_ready(value), indent=indent) + '\n')
        os.replace(part, target)
    except OSError as exc:
        part.unlink(missing_ok=True)
        return str(exc.strerror or exc)
    return None
