"""The package's one pose type: (x [m], y [m], theta [rad]) in a named frame's plane; theta is
the continuous heading unless a function says it is wrapped."""
from __future__ import annotations

from typing import Tuple

#: (x [m], y [m], theta [rad])
Pose = Tuple[float, float, float]
