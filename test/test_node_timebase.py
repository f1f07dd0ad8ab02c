"""The time base of the twin on real DDS (TIMEBASE.md): ROS-time stamps, sim_time, applied_commands.

Independent references: the wall clock of this process (stamps are ROS time, i.e. wall
time without ``use_sim_time``), a /clock published by this probe (with ``use_sim_time``),
and the rigid motion of the paper's constant-speed case: the rack runs at R omega0 =
0.024 m * 1000 rpm = 2.513 m/s whatever the torque, so its position at a tick is
R omega0 times the simulated time since the last reset, to within the mesh deflections
(micrometres). An error in ``time_ref`` (an offset, a factor, a lost step) moves it by more.
"""

from __future__ import annotations

import math
import re
import time

import pytest
from builtin_interfaces.msg import Time
from node_support import CONSTANT_STIFFNESS, Probe, R, TwinProcess
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64, Int8MultiArray
from std_srvs.srv import Trigger

NS = '/timebase'
NODE = f'{NS}/antibacklash_twin'
V0 = R * 1000 * 2 * math.pi / 60  # rack speed of the default initial state [m/s]
STEP_NS = 10_000  # default integrator.time_step, 10 us
LATCHED = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
PACED = ('-p', 'node.publish_rate:=200.0', '-p', 'node.status_period:=0.0',
         '-p', 'node.diagnostics_period:=0.5')


def ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def start(tmp_path, ns: str, *args: str):
    """A twin in namespace ``ns`` (twins of other tests may still run) and a probe on its topics."""
    probe = Probe()  # listening before the twin starts: its first ticks are recorded too
    rec = {
        'joints': probe.record(JointState, f'{ns}/joint_states', keep=400),
        'mesh': probe.record(JointState, f'{ns}/mesh_states', keep=400),
        'contact': probe.record(Int8MultiArray, f'{ns}/contact', keep=400),
        'sim_time': probe.record(TimeReference, f'{ns}/sim_time', keep=400),
        'applied': probe.record(JointState, f'{ns}/applied_commands', keep=100, qos=LATCHED),
        'clock': probe.record(Clock, '/clock', keep=400),
    }
    arrivals: list[int] = []
    probe.node.create_subscription(JointState, f'{ns}/joint_states', lambda m: arrivals.append(time.time_ns()),
                                   50)
    proc = TwinProcess([*CONSTANT_STIFFNESS, *PACED, '-r', f'__ns:={ns}', *args], tmp_path / 'twin.log')
    ok = probe.spin_until(lambda: rec['sim_time'].count > 20 and rec['applied'].count > 0 and rec['joints'].count
                          or not proc.alive(), 60.0)
    assert ok and proc.alive(), proc.log()
    return proc, probe, rec, arrivals


@pytest.fixture(scope='module')
def paced(tmp_path_factory):
    proc, probe, rec, arrivals = start(tmp_path_factory.mktemp('paced'), NS, '-p', 'node.status_period:=0.1')
    yield proc, probe, rec, arrivals
    probe.close()
    assert proc.stop() == 0, proc.log()


def by_stamp(messages) -> dict[int, object]:
    return {ns(m.header.stamp): m for m in messages}


def test_stamps_are_ros_time_and_shared_by_the_tick(paced):
    _, probe, rec, arrivals = paced
    count = rec['joints'].count
    assert probe.spin_until(lambda: rec['joints'].count > count + 50, 10.0)
    joints = list(rec['joints'].messages)[-50:]
    received = arrivals[-50:]
    # Wall-clock ROS time: each stamp lies shortly before its arrival (not 1970, not sim time).
    lags = [r - ns(m.header.stamp) for m, r in zip(joints, received, strict=True)]
    assert all(-1e8 < lag < 1e9 for lag in lags), lags[:5]
    # Every stamped output of a tick carries the tick's one stamp.
    sim_times = by_stamp(rec['sim_time'].messages)
    meshes = by_stamp(rec['mesh'].messages)
    shared = [s for s in (ns(m.header.stamp) for m in joints) if s in sim_times and s in meshes]
    assert len(shared) >= 40
    stamps = [ns(m.header.stamp) for m in joints]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))


def test_sim_time_is_exact_steps_and_the_rack_position_follows_it(paced):
    _, probe, rec, _ = paced
    count = rec['sim_time'].count
    assert probe.spin_until(lambda: rec['sim_time'].count > count + 50, 10.0)
    refs = [m for m in rec['sim_time'].messages]
    assert {m.source for m in refs} == {NODE}
    values = [ns(m.time_ref) for m in refs]
    assert all(v % STEP_NS == 0 for v in values)
    assert all(b >= a for a, b in zip(values, values[1:]))
    # Paced at real time: simulated time advances as the stamps (wall clock) do, within jitter.
    span_sim = values[-1] - values[0]
    span_ros = ns(refs[-1].header.stamp) - ns(refs[0].header.stamp)
    assert abs(span_sim - span_ros) < 0.02 * span_ros + 20_000_000
    # The state of a tick is the state at its time_ref: x = R omega0 t (no reset before: t = time_ref).
    joints = by_stamp(rec['joints'].messages)
    pairs = [(joints[ns(m.header.stamp)], ns(m.time_ref)) for m in refs if ns(m.header.stamp) in joints]
    assert len(pairs) > 30
    for msg, t in pairs:
        assert msg.position[3] == pytest.approx(V0 * t * 1e-9, abs=1e-5)


def test_applied_commands_follow_the_inputs(paced):
    _, probe, rec, _ = paced
    first = rec['applied'].messages[0]
    assert tuple(first.name) == ('pinion1_joint', 'rack_joint', 'preload')
    assert list(first.effort) == [24.0, 0.0, 2e-6]  # input.torque, load.force, preload.delta1
    assert first.header.frame_id == '' and not first.position and not first.velocity
    # No change, no message: a window of ticks passes without one.
    count, ticks = rec['applied'].count, rec['sim_time'].count
    assert probe.spin_until(lambda: rec['sim_time'].count > ticks + 40, 10.0)
    assert rec['applied'].count == count
    probe.publish(Float64, f'{NS}/torque', Float64(data=7.5), until=lambda: rec['applied'].count > count)
    msg = rec['applied'].last
    assert list(msg.effort) == [7.5, 0.0, 2e-6] and msg.header.frame_id == ''
    assert probe.spin_until(lambda: ns(msg.header.stamp) in by_stamp(rec['sim_time'].messages), 5.0)
    # The joint states of that tick already show the torque it was held at.
    assert by_stamp(rec['joints'].messages)[ns(msg.header.stamp)].effort[0] == 7.5


def _status_times(log: str) -> list[float]:
    return [float(t) for t in re.findall(r'\bt=([0-9.]+) s rtf=', log)]


def test_reset_is_marked_and_simulated_time_goes_on(paced):
    proc, probe, rec, _ = paced
    count = rec['sim_time'].count
    assert probe.spin_until(lambda: rec['sim_time'].count > count + 5, 10.0)
    assert probe.call(Trigger, f'{NODE}/reset', Trigger.Request()).success
    assert probe.spin_until(lambda: rec['applied'].last.header.frame_id == 'reset', 5.0)
    reset = rec['applied'].last
    assert list(reset.effort) == [24.0, 0.0, 2e-6]  # the parameters' commands again
    stamp = ns(reset.header.stamp)
    assert probe.spin_until(lambda: stamp in by_stamp(rec['joints'].messages)
                            and any(ns(m.header.stamp) > stamp for m in rec['sim_time'].messages), 5.0)
    refs = list(rec['sim_time'].messages)
    index = next(i for i, m in enumerate(refs) if ns(m.header.stamp) == stamp)
    before, after = ns(refs[index - 1].time_ref), ns(refs[index].time_ref)
    assert after >= before  # never back
    # The reset tick integrated from the initial state over (before, after]: x = R omega0 (after - before).
    x = by_stamp(rec['joints'].messages)[stamp].position[3]
    assert x == pytest.approx(V0 * (after - before) * 1e-9, abs=1e-5)
    later = [m for m in rec['applied'].messages if ns(m.header.stamp) > stamp]
    assert all(m.header.frame_id == '' for m in later)
    # the status line's simulated time goes on too (it restarted at 0 with the simulator's)
    lines = len(_status_times(proc.log()))
    assert probe.spin_until(lambda: len(_status_times(proc.log())) > lines + 2, 10.0), proc.log()
    times = _status_times(proc.log())
    assert times == sorted(times) and times[-1] > after * 1e-9 - 0.01, times


def test_with_publish_clock_the_stamps_are_the_simulated_time(tmp_path):
    proc, probe, rec, _ = start(tmp_path, '/clocked', '-p', 'node.publish_clock:=true')
    try:
        count = rec['sim_time'].count
        assert probe.spin_until(lambda: rec['sim_time'].count > count + 30 and rec['clock'].count > 30, 10.0)
        refs = list(rec['sim_time'].messages)[-30:]
        assert all(m.header.stamp == m.time_ref for m in refs)
        # /clock of the same ticks (another topic: it may arrive a little later)
        assert probe.spin_until(lambda: {ns(m.time_ref) for m in refs} <= {ns(m.clock) for m in rec['clock'].messages},
                                5.0)
        joints = by_stamp(rec['joints'].messages)
        for m in refs:
            if ns(m.time_ref) in joints:
                assert joints[ns(m.time_ref)].position[3] == pytest.approx(V0 * ns(m.time_ref) * 1e-9, abs=1e-5)
    finally:
        probe.close()
        assert proc.stop() == 0, proc.log()


def test_with_use_sim_time_the_stamps_follow_the_clock_topic(tmp_path):
    probe = Probe()
    joints = probe.record(JointState, '/sim/joint_states', keep=400)
    clock_pub = probe.node.create_publisher(Clock, '/clock', 10)
    base = 1_000_000_000_000  # 1000 s of someone else's simulated time
    published: list[int] = []

    def tick_clock() -> None:
        t = base + 1_000_000 * len(published)
        published.append(t)
        clock_pub.publish(Clock(clock=Time(sec=t // 10**9, nanosec=t % 10**9)))

    probe.node.create_timer(0.01, tick_clock)
    proc = TwinProcess([*CONSTANT_STIFFNESS, *PACED, '-r', '__ns:=/sim', '-p', 'use_sim_time:=true'],
                       tmp_path / 'twin.log')
    try:
        assert probe.spin_until(lambda: joints.count > 50 or not proc.alive(), 60.0), proc.log()
        count = joints.count
        assert probe.spin_until(lambda: joints.count > count + 30, 10.0)
        stamps = [ns(m.header.stamp) for m in list(joints.messages)[-30:]]
        assert all(s in published for s in stamps)  # ROS time is the latest /clock received
    finally:
        probe.close()
        assert proc.stop() == 0, proc.log()


def test_a_late_subscriber_gets_the_inputs_in_force(paced):
    """applied_commands is latched: who subscribes after the last change still learns it."""
    _, probe, rec, _ = paced
    last = rec['applied'].last
    late = Probe()
    try:
        applied = late.record(JointState, f'{NS}/applied_commands', qos=LATCHED)
        # The history (up to 10) arrives; its newest message is the last change.
        assert late.spin_until(lambda: any(m.header.stamp == last.header.stamp for m in applied.messages), 10.0)
        newest = max(applied.messages, key=lambda m: ns(m.header.stamp))
        assert newest.header.stamp == last.header.stamp and list(newest.effort) == list(last.effort)
    finally:
        late.close()
