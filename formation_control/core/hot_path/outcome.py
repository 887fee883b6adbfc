"""What a compiled hot path did with a message (:class:`Outcome`), as compiled code returns it,
and a message as the nodes pass one (:data:`NO_MESSAGE`, for the warm-ups)."""
from __future__ import annotations

from enum import IntEnum

import numpy as np


class Outcome(IntEnum):
    """What a compiled path did with a message."""

    DONE = 0           # handled: the output's bytes are written, the new state returned
    NOT_READ = 1       # not plain little-endian CDR of the type, or too short
    REFUSED = 2        # a field the input checks refuse (the Python path says which)
    NOT_PLAIN = 3      # not plainly the next of its stream (a jump, the same stamp again)


#: the outcomes as the plain ints compiled code returns (what the nodes compare with: on
#: Python 3.11 ``Outcome.DONE`` is a descriptor call, 60 ns each time)
DONE, NOT_READ, REFUSED, NOT_PLAIN = (int(outcome) for outcome in Outcome)
#: a message as the nodes pass it to a compiled path: a read-only view of its bytes
NO_MESSAGE = np.frombuffer(b'', np.uint8)
