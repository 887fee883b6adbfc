"""A node spun apart (runtime.SpunApart: an events executor and a thread of its own, as the
formation process spins the virtual leader beside the checker and the recorder) keeps its
timer's rate while the other nodes' executor is flooded, and closes cleanly."""
import threading
import time

import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.task import Future

from formation_control.nodes.plumbing.runtime import SpunApart
from ros_helpers import new_context


def _flooded_and_ticking(ctx, apart):
    """Timer ticks of a 100 Hz node in 1.5 s while another node's 100 Hz timer takes 30 ms a
    call (its executor has three times more work than time)."""
    busy = rclpy.create_node('busy', context=ctx)
    ticker = rclpy.create_node('ticker', context=ctx)
    ticks = []
    busy.create_timer(0.01, lambda: time.sleep(0.03))
    ticker.create_timer(0.01, lambda: ticks.append(time.monotonic()))
    main = EventsExecutor(context=ctx)
    main.add_node(busy)
    side = SpunApart([ticker], context=ctx) if apart else None
    if side is None:
        main.add_node(ticker)
    else:
        side.thread.start()
    done = Future()
    stop = threading.Timer(1.5, lambda: (done.set_result(True), main.wake()))
    try:
        stop.start()        # a flooded events executor returns once the future is done
        main.spin_until_future_complete(done, timeout_sec=10.0)
    finally:
        stop.cancel()
        if side is not None:
            side.close()
            assert not side.thread.is_alive()
        main.shutdown(timeout_sec=1.0)
        for node in (busy, ticker):
            try:            # out of the executor first (runtime._teardown does the same)
                main.remove_node(node)
            except Exception:  # noqa: BLE001 - not in it
                pass
            node.destroy_node()
    return len(ticks)


def test_a_node_spun_apart_keeps_its_rate_beside_a_flooded_executor():
    ctx = new_context()
    try:
        shared = _flooded_and_ticking(ctx, apart=False)
        apart = _flooded_and_ticking(ctx, apart=True)
    finally:
        rclpy.shutdown(context=ctx)
    assert shared < 60, shared          # behind the busy node's callbacks
    assert apart > 100, apart           # of 150 ticks in 1.5 s


def test_a_ground_station_spins_its_leader_apart_and_a_single_process_does_not(ctx, config):
    """formation: realtime, the leader beside the checker or the recorder and no follower (a
    ground station) goes apart; not with followers in the process, not in lockstep, not
    alone, not on a Python executor."""
    from formation_control.nodes.leader.virtual_leader import VirtualLeader
    from formation_control.nodes.one_process.all_nodes import _apart, FormationOptions
    from ros_helpers import overrides

    def options(**extra):
        extra = {'time_mode': 'realtime', **extra}
        return FormationOptions(context=ctx, parameter_overrides=overrides(config, **extra))
    leader = VirtualLeader(context=ctx,
                           parameter_overrides=overrides(config, time_mode='realtime'))
    other = rclpy.create_node('checker', context=ctx)
    station = options(host_followers='none')
    nodes = [station, other, leader]
    try:
        assert _apart(nodes) == [leader]
        assert _apart([options(), other, leader]) == []
        assert _apart([options(host_followers='none', time_mode='lockstep'), other,
                       leader]) == []
        assert _apart([station, leader]) == []
        assert _apart([options(host_followers='none', executor='single'), other,
                       leader]) == []
    finally:
        for node in (station, other, leader):
            node.destroy_node()
