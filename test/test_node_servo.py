"""A servo stack's view on real DDS: the command timeout, stamped commands, applied_commands.

The twin runs paced (real time, 200 Hz) with ``input.command_timeout`` 0.3 s. Times are
compared on the twin's own stamps (ROS time), never on this process's clock.
"""

from __future__ import annotations

import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from node_support import CONSTANT_STIFFNESS, Probe, TwinProcess
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

NS = '/servo'
NODE = f'{NS}/antibacklash_twin'
TIMEOUT_NS = 300_000_000
SLACK_NS = 50_000_000  # ten ticks at 200 Hz
SAFE = [0.0, 0.0, 2e-6]
LATCHED = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
TIMEOUT_LINE = 'no torque or rack force command for 0.3 s'


def ns(t: Time) -> int:
    return t.sec * 1_000_000_000 + t.nanosec


@pytest.fixture(scope='module')
def servo(tmp_path_factory):
    probe = Probe()
    rec = {
        'applied': probe.record(JointState, f'{NS}/applied_commands', keep=200, qos=LATCHED),
        'sim_time': probe.record(TimeReference, f'{NS}/sim_time', keep=200),
        'diag': probe.record(DiagnosticArray, '/diagnostics', keep=20),
    }
    proc = TwinProcess([*CONSTANT_STIFFNESS, '-r', f'__ns:={NS}', '-p', 'node.publish_rate:=200.0',
                        '-p', 'node.status_period:=0.0', '-p', 'node.diagnostics_period:=0.1',
                        '-p', 'input.command_timeout:=0.3'],
                       tmp_path_factory.mktemp('servo') / 'twin.log')
    try:
        assert probe.spin_until(lambda: rec['sim_time'].count > 5 and rec['applied'].count > 0
                                or not proc.alive(), 60.0), proc.log()
        yield proc, probe, rec
    finally:
        probe.close()
        assert proc.stop() == 0, proc.log()


def now_ns(rec) -> int:
    """The twin's latest stamp: its ROS time."""
    return ns(rec['sim_time'].last.header.stamp)


def status(rec):
    msg = rec['diag'].last
    return None if msg is None else next((s for s in msg.status if s.name == f'{NODE}: simulation'), None)


def wait_safe(probe, rec, after: int) -> JointState:
    """Wait for the safe command on applied_commands after message count ``after``; return it."""
    assert probe.spin_until(lambda: any(list(m.effort) == SAFE for m in rec['applied'].since(after)), 5.0)
    return next(m for m in rec['applied'].since(after) if list(m.effort) == SAFE)


def test_the_initial_command_times_out_too(servo):
    proc, probe, rec = servo
    first = rec['applied'].messages[0]
    assert list(first.effort) == [24.0, 0.0, 2e-6]
    safe = wait_safe(probe, rec, 0)
    assert ns(safe.header.stamp) - ns(first.header.stamp) > TIMEOUT_NS  # not before the timeout
    assert probe.spin_until(lambda: status(rec) is not None and 'command timeout' in status(rec).message, 5.0)
    # said once in the log, however long it lasts
    start = now_ns(rec)
    assert probe.spin_until(lambda: now_ns(rec) > start + 3 * TIMEOUT_NS, 10.0)
    assert proc.log().count(TIMEOUT_LINE) == 1, proc.log()


def test_a_command_holds_for_the_timeout_then_the_safe_command(servo):
    proc, probe, rec = servo
    count = rec['applied'].count
    probe.publish(Float64, f'{NS}/torque', Float64(data=10.0),
                  until=lambda: any(m.effort[0] == 10.0 for m in rec['applied'].since(count)))
    commanded = next(m for m in rec['applied'].since(count) if m.effort[0] == 10.0)
    safe = wait_safe(probe, rec, count)
    # the hold runs from the command's receipt, a tick (more when the machine is loaded) before the
    # tick that applied it
    assert ns(safe.header.stamp) - ns(commanded.header.stamp) > TIMEOUT_NS - SLACK_NS
    assert 'command timeout cleared' in proc.log()


def test_a_command_stream_does_not_time_out(servo):
    _, probe, rec = servo
    count = rec['applied'].count
    probe.publish(Float64, f'{NS}/torque', Float64(data=12.0),
                  until=lambda: any(m.effort[0] == 12.0 for m in rec['applied'].since(count)))
    start = now_ns(rec)
    while now_ns(rec) < start + 4 * TIMEOUT_NS:  # 1.2 s of twin time, a command every 0.1 s
        probe.publish(Float64, f'{NS}/torque', Float64(data=12.0))
        probe.spin_until(lambda: False, 0.1)
    assert all(list(m.effort) != SAFE for m in rec['applied'].since(count))
    wait_safe(probe, rec, count)  # and it stops when the stream does


def test_stamped_commands(servo):
    _, probe, rec = servo
    wait_safe(probe, rec, 0)
    count = rec['applied'].count

    def command(torque: float, stamp_ns: int) -> JointState:
        msg = JointState(name=['pinion1_joint'], effort=[torque])
        msg.header.stamp = Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
        return msg

    def rejected() -> int:
        return int(next(kv.value for kv in status(rec).values if kv.key == 'rejected joint_commands'))

    assert probe.spin_until(lambda: status(rec) is not None, 5.0)
    before = rejected()
    now = now_ns(rec)
    # older than the timeout: stale, rejected and counted; the twin stays safe
    probe.publish(JointState, f'{NS}/joint_commands', command(5.0, now - 10 * TIMEOUT_NS),
                  until=lambda: rejected() > before, every=1.0)
    assert all(m.effort[0] != 5.0 for m in rec['applied'].since(count))
    # fresh: applied, and it holds from its stamp
    probe.publish(JointState, f'{NS}/joint_commands', command(6.0, now_ns(rec)),
                  until=lambda: any(m.effort[0] == 6.0 for m in rec['applied'].since(count)))
    applied = next(m for m in rec['applied'].since(count) if m.effort[0] == 6.0)
    safe = wait_safe(probe, rec, count + rec['applied'].since(count).index(applied) + 1)
    assert ns(safe.header.stamp) - ns(applied.header.stamp) <= TIMEOUT_NS + 200_000_000  # from its stamp
    # stamped in the future (another clock): it cannot extend its hold beyond the timeout
    count = rec['applied'].count
    probe.publish(JointState, f'{NS}/joint_commands', command(7.0, now_ns(rec) + 100 * TIMEOUT_NS),
                  until=lambda: any(m.effort[0] == 7.0 for m in rec['applied'].since(count)))
    wait_safe(probe, rec, count)


def test_parameters_and_reset_restart_the_timeout(servo):
    _, probe, rec = servo
    wait_safe(probe, rec, 0)
    count = rec['applied'].count
    (result,) = probe.set_parameters(NODE, input__torque=8.0)
    assert result.successful, result.reason
    assert probe.spin_until(lambda: any(m.effort[0] == 8.0 for m in rec['applied'].since(count)), 5.0)
    wait_safe(probe, rec, count)
    count = rec['applied'].count
    assert probe.call(Trigger, f'{NODE}/reset', Trigger.Request()).success
    assert probe.spin_until(lambda: any(m.header.frame_id == 'reset' for m in rec['applied'].since(count)), 5.0)
    reset = next(m for m in rec['applied'].since(count) if m.header.frame_id == 'reset')
    assert reset.effort[0] == 8.0  # the parameter's command, holding anew
    safe = wait_safe(probe, rec, count)
    assert ns(safe.header.stamp) - ns(reset.header.stamp) > TIMEOUT_NS  # from the reset tick's stamp
    (result,) = probe.set_parameters(NODE, input__torque=24.0)
    assert result.successful


def test_the_timeout_can_be_switched_off(servo):
    """Off while it has fired: the diagnostics say off at once (not 'expired' for good), the
    safe command holds until the next command, and that command holds for good."""
    _, probe, rec = servo
    count = rec['applied'].count
    (result,) = probe.set_parameters(NODE, input__torque=5.0)
    assert result.successful
    assert probe.spin_until(lambda: any(m.effort[0] == 5.0 for m in rec['applied'].since(count)), 5.0)
    wait_safe(probe, rec, count)
    assert probe.spin_until(lambda: status(rec) is not None and 'command timeout' in status(rec).message, 5.0)
    (result,) = probe.set_parameters(NODE, input__command_timeout=0.0)
    assert result.successful

    def off() -> bool:
        st = status(rec)
        values = {} if st is None else {v.key: v.value for v in st.values}
        return values.get('command timeout') == 'off' and 'command timeout' not in st.message

    assert probe.spin_until(off, 5.0), status(rec)
    assert list(rec['applied'].last.effort) == SAFE
    count = rec['applied'].count
    probe.publish(Float64, f'{NS}/torque', Float64(data=3.0),
                  until=lambda: any(m.effort[0] == 3.0 for m in rec['applied'].since(count)))
    start = now_ns(rec)
    assert probe.spin_until(lambda: now_ns(rec) > start + 3 * TIMEOUT_NS, 10.0)
    assert rec['applied'].last.effort[0] == 3.0


def test_a_clock_that_jumps_back_does_not_stretch_the_hold(tmp_path):
    """use_sim_time with a /clock that jumps back 50 s after a torque command: the hold counts
    from the jump, so the safe command comes one timeout after it (said in the log), not 50 s
    later when the clock is past the command again."""
    from rosgraph_msgs.msg import Clock

    ns_ = '/jump'
    probe = Probe()
    applied = probe.record(JointState, f'{ns_}/applied_commands', keep=200, qos=LATCHED)
    sim_time = probe.record(TimeReference, f'{ns_}/sim_time', keep=200)
    clock_pub = probe.node.create_publisher(Clock, '/clock', 10)
    clock = {'t': 100_000_000_000}  # 100 s of someone else's simulated time [ns]

    def tick_clock() -> None:
        clock['t'] += 5_000_000  # a clock at wall speed: 5 ms every 5 ms
        t = clock['t']
        clock_pub.publish(Clock(clock=Time(sec=t // 10**9, nanosec=t % 10**9)))

    probe.node.create_timer(0.005, tick_clock)
    proc = TwinProcess([*CONSTANT_STIFFNESS, '-r', f'__ns:={ns_}', '-p', 'use_sim_time:=true',
                        '-p', 'node.publish_rate:=200.0', '-p', 'node.status_period:=0.0',
                        '-p', 'input.command_timeout:=0.3'], tmp_path / 'twin.log')
    try:
        assert probe.spin_until(lambda: sim_time.count > 5 and applied.count > 0 or not proc.alive(), 60.0), \
            proc.log()
        count = applied.count
        probe.publish(Float64, f'{ns_}/torque', Float64(data=10.0),
                      until=lambda: any(m.effort[0] == 10.0 for m in applied.since(count)))
        clock['t'] -= 50_000_000_000  # the clock restarts 50 s earlier
        jumped = clock['t']
        count = applied.count
        assert probe.spin_until(lambda: any(list(m.effort) == SAFE for m in applied.since(count)), 5.0), proc.log()
        safe = next(m for m in applied.since(count) if list(m.effort) == SAFE)
        assert jumped < ns(safe.header.stamp) <= jumped + TIMEOUT_NS + SLACK_NS
        assert 'ROS time went back' in proc.log() and TIMEOUT_LINE in proc.log()
    finally:
        probe.close()
        assert proc.stop() == 0, proc.log()


def test_use_sim_time_without_a_clock_is_said_in_the_diagnostics(tmp_path):
    """use_sim_time with no /clock holds ROS time at 0: the stamps are 0 and the command timeout
    cannot expire, while the twin ticks on. The diagnostics said 'running' (OK); they now warn,
    the log says it once, and the warning goes once a /clock runs."""
    from rosgraph_msgs.msg import Clock

    ns_ = '/noclock'
    name = f'{ns_}/antibacklash_twin: simulation'
    probe = Probe()
    diag = probe.record(DiagnosticArray, '/diagnostics', keep=20)
    proc = TwinProcess([*CONSTANT_STIFFNESS, '-r', f'__ns:={ns_}', '-p', 'use_sim_time:=true',
                        '-p', 'node.publish_rate:=200.0', '-p', 'node.status_period:=0.0',
                        '-p', 'node.diagnostics_period:=0.1', '-p', 'input.command_timeout:=0.3'],
                       tmp_path / 'twin.log')

    def mine():
        return [s for m in diag.since(0) for s in m.status if s.name == name]

    try:
        assert probe.spin_until(lambda: len(mine()) > 3 or not proc.alive(), 60.0), proc.log()
        last = mine()[-1]
        assert last.level == last.WARN and 'no /clock received' in last.message, last.message
        assert 'command timeout cannot expire' in last.message
        clock_pub = probe.node.create_publisher(Clock, '/clock', 10)
        clock = {'t': 7_000_000_000}

        def tick_clock() -> None:
            clock['t'] += 5_000_000
            clock_pub.publish(Clock(clock=Time(sec=clock['t'] // 10**9, nanosec=clock['t'] % 10**9)))

        probe.node.create_timer(0.005, tick_clock)
        assert probe.spin_until(lambda: '/clock' not in mine()[-1].message, 10.0), mine()[-1].message
        assert proc.log().count('no /clock received') == 1, proc.log()
    finally:
        probe.close()
        assert proc.stop() == 0, proc.log()
