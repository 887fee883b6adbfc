"""bag.stamp_order: a topic's messages of one stamp, arriving in any order, come out in one
order."""
from __future__ import annotations

import random

from formation_control.bag.stamp_order import StampOrder

MS = 1_000_000


def _run(arrivals, window=5 * MS, batch=8):
    order = StampOrder(window, batch)
    out = []
    for stamp, data in arrivals:
        out += order.offer(stamp, data)
    return out, order.drain()


def test_any_arrival_order_within_the_window_gives_the_same_messages_in_the_same_order():
    """Six writers a 1 ms step (TF of the leader and five robots), shuffled within each step
    and with a step's message now and then among the next step's."""
    steps = [[(k * MS, bytes([p, k % 256])) for p in range(6)] for k in range(40)]
    orders = set()
    for seed in range(5):
        rng = random.Random(seed)
        arrivals = []
        for messages in steps:
            messages = list(messages)
            rng.shuffle(messages)
            arrivals += messages
        for i in range(0, len(arrivals) - 7, 11):
            arrivals[i], arrivals[i + 7] = arrivals[i + 7], arrivals[i]
        written, drained = _run(arrivals)
        assert written and drained                  # handed out as it goes, the rest at the end
        everything = written + drained
        assert sorted(everything) == sorted(m for step in steps for m in step)
        orders.add(tuple(everything))
    assert len(orders) == 1
    (only,) = orders
    assert list(only) == sorted(only)               # (stamp, bytes)


def test_messages_are_held_for_the_window_past_the_newest_stamp():
    order = StampOrder(window=5 * MS, batch=1)
    assert order.offer(0, b'') == []                # newest 0: 0 is not out of the window
    assert order.offer(4 * MS, b'') == []
    assert order.offer(5 * MS, b'') == []           # 5 ms past it: still held
    assert order.offer(6 * MS, b'') == [(0, b'')]
    assert order.offer(20 * MS, b'b') == [(4 * MS, b''), (5 * MS, b''), (6 * MS, b'')]
    # later than the window: out with the next batch, after a later stamp already written
    assert order.offer(1 * MS, b'late') == [(1 * MS, b'late')]
    assert order.drain() == [(20 * MS, b'b')] and order.drain() == []


def test_the_held_ones_are_sorted_once_a_batch_is_taken():
    order = StampOrder(window=0, batch=3)
    assert order.offer(2, b'') == [] and order.offer(1, b'') == []
    assert order.offer(3, b'') == [(1, b''), (2, b'')]
    assert order.held == [(3, b'')]
    assert order.offer(5, b'') == [] and order.offer(4, b'') == []    # two taken since
    assert order.offer(6, b'') == [(3, b''), (4, b''), (5, b'')]


def test_a_stamp_that_never_moves_is_not_held_without_bound():
    """A foreign TF publisher with one stamp forever: at most ``most`` messages stay held."""
    order = StampOrder(window=5 * MS, batch=4, most=10)
    out = []
    for k in range(1000):
        out += order.offer(7 * MS, bytes([k % 256, k // 256]))
        assert len(order.held) <= 10 + 4
    assert len(out) + len(order.drain()) == 1000
