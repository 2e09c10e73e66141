"""The input reorder buffer: watermark order, equal stamps, flush, time jumps, epoch floor."""

from __future__ import annotations

from dmv_sched.protocol.reorder import Input, InputKind, Pushed, ReorderBuffer

GT, ODOM, MEAS = InputKind.GROUND_TRUTH, InputKind.ODOMETRY, InputKind.MEASUREMENTS
S = 1_000_000_000  # ns per s
MS = 1_000_000


def buffer(clock, reorder_ms=100, jump_s=2.0, idle_s=1.0):
    return ReorderBuffer(
        clock, reorder_ns=reorder_ms * MS, jump_ns=int(jump_s * S), idle_flush_s=idle_s
    )


def drain(buf, flush=False):
    out = []
    while (item := buf.pop_due(flush)) is not None:
        out.append(item)
    return out


def test_an_input_waits_until_odometry_is_the_window_past_it(clock):
    buf = buffer(clock)
    assert buf.push(10 * S, MEAS, 'm') == Pushed(True)
    assert drain(buf) == []  # no odometry yet
    buf.push(10 * S + 50 * MS, ODOM, 'o1')
    assert drain(buf) == []  # odometry 50 ms past it: inside the 100 ms window
    buf.push(10 * S + 100 * MS, ODOM, 'o2')
    # odometry exactly 100 ms past the measurement releases it, and the odometry before
    assert drain(buf) == [Input(10 * S, MEAS, 'm')]
    assert buf.processed_ns == 10 * S
    assert buf.watermark == 10 * S + 100 * MS
    buf.push(10 * S + 150 * MS, ODOM, 'o3')
    assert drain(buf) == [Input(10 * S + 50 * MS, ODOM, 'o1')]
    assert len(buf) == 2


def test_equal_stamps_go_ground_truth_odometry_measurements(clock):
    buf = buffer(clock, reorder_ms=0)
    buf.push(5 * S, MEAS, 'm')
    buf.push(5 * S, ODOM, 'o')
    buf.push(5 * S, GT, 'g')
    assert [i.kind for i in drain(buf)] == [GT, ODOM, MEAS]
    # the same kind at one stamp: arrival order
    buf.push(6 * S, MEAS, 'a')
    buf.push(6 * S, MEAS, 'b')
    buf.push(6 * S, ODOM, 'o')
    assert [i.payload for i in drain(buf)] == ['o', 'a', 'b']


def test_zero_and_negative_stamps_are_rejected(clock):
    buf = buffer(clock)
    assert buf.push(0, ODOM, None) == Pushed(False, 'rejected_zero_stamp')
    assert buf.push(-5, MEAS, None) == Pushed(False, 'rejected_zero_stamp')
    assert len(buf) == 0 and buf.watermark == 0


def test_flush_releases_everything_and_idle_needs_the_idle_time(clock):
    buf = buffer(clock, idle_s=1.0)
    buf.push(3 * S, MEAS, 'm1')
    buf.push(4 * S, MEAS, 'm2')
    assert not buf.idle(clock())
    assert not buf.idle(clock.advance(1.0))  # exactly idle_flush_s: not yet
    assert not buf.idle(clock.advance(0.001))  # past it: armed, confirmed at the next tick
    assert buf.idle(clock.advance(0.02))
    assert [i.t_ns for i in drain(buf, flush=True)] == [3 * S, 4 * S]
    assert not buf.idle(clock.advance(10.0))  # nothing waits: not idle
    assert buf.processed_ns == 4 * S


def test_an_older_input_within_the_threshold_is_late_not_a_jump(clock):
    buf = buffer(clock, reorder_ms=0, jump_s=2.0)
    buf.push(5 * S, ODOM, 'o')
    drain(buf)
    r = buf.push(4 * S, MEAS, 'm')  # 1 s before what was processed, 2 s threshold
    assert r == Pushed(True, late=True)
    assert buf.waiting_before(4 * S + 1) and not buf.waiting_before(4 * S)


def test_a_time_jump_back_resets_the_buffer_and_reports_the_newest_stamp(clock):
    buf = buffer(clock, jump_s=2.0)
    buf.push(100 * S, ODOM, 'o1')
    buf.push(100 * S + 50 * MS, MEAS, 'm1')
    buf.push(101 * S, ODOM, 'o2')
    drain(buf)
    assert buf.processed_ns == 100 * S + 50 * MS
    # odometry 2 s before the newest odometry: still the same epoch (threshold is strict)
    assert buf.push(99 * S, ODOM, 'o0').jumped_from is None
    r = buf.push(10 * S, ODOM, 'new')  # 91 s back: the bag restarted
    assert r == Pushed(True, jumped_from=101 * S)
    assert len(buf) == 1  # only the input after the jump waits
    assert (buf.watermark, buf.processed_ns, buf.newest_ns) == (10 * S, 0, 10 * S)


def test_a_backlog_after_a_cpu_stall_is_not_flushed(clock):
    # the process was not scheduled for 3 s: the tick runs first and sees 3 s of silence;
    # the backlog taken right after disarms the flush, so the order is kept
    buf = buffer(clock, idle_s=1.0)
    buf.push(3 * S, MEAS, 'm')
    assert not buf.idle(clock.advance(3.0))
    buf.push(3 * S + 10 * MS, ODOM, 'o')  # the backlog
    assert not buf.idle(clock.advance(0.02))
    assert drain(buf) == []  # the measurement still waits for odometry 100 ms past it


def test_the_epoch_floor_drops_the_old_backlog_until_its_topic_jumps_too(clock):
    buf = buffer(clock, jump_s=2.0)
    buf.push(100 * S, MEAS, 'm_old')
    buf.push(100 * S, ODOM, 'o_old')
    buf.push(10 * S, ODOM, 'o_new')  # jump back to 10 s
    # measurements from before the jump still arriving on their topic: dropped, however
    # long they take (a loaded machine): the rule counts messages, not wall time
    assert buf.push(100 * S + 1, MEAS, 'late_m') == Pushed(False, 'dropped_after_time_jump')
    clock.advance(30.0)
    assert buf.push(100 * S + 2, MEAS, 'still_old').reason == 'dropped_after_time_jump'
    # its stream steps back: the new epoch
    assert buf.push(12 * S, MEAS, 'm_new') == Pushed(True)
    # from then on that topic is in the new epoch: a sparse topic's later input is kept
    buf.push(20 * S, ODOM, 'o_new2')
    assert buf.push(25 * S, MEAS, 'm_later') == Pushed(True)
    assert [i.payload for i in drain(buf, flush=True)] == ['o_new', 'm_new', 'o_new2', 'm_later']


def test_a_topic_unseen_before_the_jump_is_not_held_back(clock):
    buf = buffer(clock, jump_s=2.0)
    buf.push(100 * S, ODOM, 'o_old')
    buf.push(10 * S, ODOM, 'o_new')  # jump; no measurement was seen before it
    assert buf.push(30 * S, MEAS, 'm') == Pushed(True)


def test_a_quiet_topic_joins_the_new_epoch_near_its_newest_input(clock):
    # ground truth was last heard at the old epoch's start (the agent stops listening once
    # initialized); after the jump it comes from a fresh subscription, no backlog
    buf = buffer(clock, jump_s=2.0)
    buf.push(5 * S, GT, 'g_old')
    buf.push(100 * S, ODOM, 'o_old')
    buf.push(5 * S, ODOM, 'o_new')  # jump back to 5 s
    assert buf.push(60 * S, GT, 'g_far').reason == 'dropped_after_time_jump'
    # not a step back, but within 2 s of the newest input since the jump: the new epoch
    assert buf.push(6 * S, GT, 'g_new') == Pushed(True)


def test_a_backlog_that_the_new_epoch_catches_up_with_is_still_dropped(clock):
    # the bug of the two-loop replay: a topic's backlog from before the jump, still arriving
    # when the new epoch's newest input has come within the threshold of its stamps, was
    # taken as that topic's new epoch; its own first input of the new epoch then showed a
    # second jump back
    buf = buffer(clock, jump_s=2.0)
    buf.push(30 * S, MEAS, 'm_old')  # measurements lag behind odometry
    buf.push(60 * S, ODOM, 'o_old')
    buf.push(1 * S, ODOM, 'o_new')  # jump back to 1 s
    assert buf.push(40 * S, MEAS, 'm_backlog').reason == 'dropped_after_time_jump'
    buf.push(45 * S, ODOM, 'o_new2')  # the new epoch reaches the backlog's stamps
    assert buf.push(46 * S, MEAS, 'm_backlog2').reason == 'dropped_after_time_jump'
    assert buf.push(60 * S, MEAS, 'm_backlog_last').reason == 'dropped_after_time_jump'
    r = buf.push(1 * S + 500 * MS, MEAS, 'm_new')  # its stream steps back: its new epoch
    assert r == Pushed(True)  # no second jump
    assert [i.payload for i in drain(buf, flush=True)] == ['o_new', 'm_new', 'o_new2']


def test_a_jump_seen_on_measurements_first_waits_for_the_odometry_backlog(clock):
    # a loaded machine: odometry (the busiest topic) still delivers the old epoch when the
    # first measurement of the new one arrives; that epoch is processed to its end first
    buf = buffer(clock, reorder_ms=100, jump_s=2.0)
    buf.push(50 * S, ODOM, 'o50')
    buf.push(60 * S, MEAS, 'm60')
    r = buf.push(1 * S, MEAS, 'm_new')  # the bag looped: a jump back on measurements
    assert r == Pushed(True, parked=True, seen_from=60 * S)
    assert buf.jump_waiting and buf.parked == 1 and len(buf) == 2
    assert buf.push(2 * S, MEAS, 'm_new2') == Pushed(True, parked=True)
    buf.push(55 * S, ODOM, 'o55')  # odometry's backlog: still the old epoch
    buf.push(60 * S + 100 * MS, ODOM, 'o_last')
    assert [i.payload for i in drain(buf)] == ['o50', 'o55', 'm60']
    assert buf.processed_ns == 60 * S
    # odometry jumps back too: the new epoch begins, with the parked measurements
    r = buf.push(1 * S - 100 * MS, ODOM, 'o_new')
    assert r == Pushed(True, jumped_from=60 * S + 100 * MS)
    assert not buf.jump_waiting and buf.parked == 0
    assert (buf.watermark, buf.processed_ns, buf.newest_ns) == (S - 100 * MS, 0, 2 * S)
    buf.push(2 * S + 100 * MS, ODOM, 'o_new2')
    assert [i.payload for i in drain(buf)] == ['o_new', 'm_new', 'm_new2']


def test_input_stopping_before_odometry_jumps_begins_the_new_epoch(clock):
    buf = buffer(clock, jump_s=2.0, idle_s=1.0)
    buf.push(60 * S, ODOM, 'o60')
    buf.push(60 * S, MEAS, 'm60')
    buf.push(1 * S, MEAS, 'm_new')
    drain(buf, flush=True)
    assert not buf.idle(clock.advance(1.5))  # armed
    assert buf.idle(clock.advance(0.02))  # confirmed: nothing queued, but a jump waits
    assert buf.end_epoch() == (60 * S, 1 * S)
    assert [i.payload for i in drain(buf, flush=True)] == ['m_new']
    assert buf.end_epoch() is None
