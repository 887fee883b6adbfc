"""A topic that several processes write, logged by header stamp, written in one order.

In lockstep a bag's log times are the messages' header stamps. Every robot and the leader
write /tf, six messages of each stamp, and every follower writes its odom frame on /tf_static
at start-up: they reach the recorder in whatever order the processes' writes arrived, which
differed from run to run, and so did the bag. :class:`StampOrder` holds one such topic's
messages for ``window`` [ns] of stamp time past the newest stamp seen and hands them out sorted
by (stamp, bytes): the same order on every run. A message later than the window is handed out
with the next batch, after messages with later stamps (MCAP allows any order; readers sort by
log time). Topics with one writer need none of it: their order is their writer's.
"""
from __future__ import annotations

from bisect import bisect_left
from typing import List, Tuple

#: (log time [ns], CDR bytes)
Held = Tuple[int, bytes]

#: Stamp time a message is held past the newest stamp [ns]: five lockstep steps of 10 ms.
ORDER_WINDOW_NS = 50_000_000
#: Messages taken before the held ones are sorted and those out of the window handed out.
ORDER_BATCH = 32
#: At most this many held, whatever their stamps (a foreign publisher with one stamp forever
#: would otherwise be held to the end): the oldest beyond it are handed out.
MAX_HELD = 4096


class StampOrder:
    """Holds one topic's messages for ``window`` [ns] of stamp time (at most ``most`` of
    them), hands them out in (stamp, bytes) order, checked every ``batch`` messages taken."""

    def __init__(self, window: int = ORDER_WINDOW_NS, batch: int = ORDER_BATCH,
                 most: int = MAX_HELD) -> None:
        self.window = window
        self.batch = batch
        self.most = most
        self.held: List[Held] = []
        self.newest = -1
        self.taken = 0                  # messages taken since the held ones were last sorted

    def offer(self, stamp: int, data: bytes) -> List[Held]:
        """Take one message (``stamp`` [ns]); the messages now out of the window, in order
        (none until a batch is full)."""
        self.held.append((stamp, data))
        if stamp > self.newest:
            self.newest = stamp
        self.taken += 1
        if self.taken < self.batch:
            return []
        self.taken = 0
        self.held.sort()
        cut = max(bisect_left(self.held, (self.newest - self.window,)),
                  len(self.held) - self.most)
        out, self.held = self.held[:cut], self.held[cut:]
        return out

    def drain(self) -> List[Held]:
        """Every message still held, in order (the end of the recording)."""
        out, self.held, self.taken = sorted(self.held), [], 0
        return out
