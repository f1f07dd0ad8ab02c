"""The twin node on real DDS: outputs, commands, parameters, services, bad input.

One twin process (constant mesh stiffness, as fast as possible) serves the
module; an autouse fixture returns it to its initial state between tests.
"""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from node_support import CONSTANT_STIFFNESS, FAST, K_PP, K_RP, Probe, R, TwinProcess, steady_te
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from antibacklash_ros.node.commands import JOINT_NAMES, MESH_NAMES

NODE = '/antibacklash_twin'
T0 = 24.0  # input.torque of the default configuration [N m]


@pytest.fixture(scope='module')
def twin(tmp_path_factory):
    """The twin process and a probe recording its outputs."""
    proc = TwinProcess([*CONSTANT_STIFFNESS, *FAST], tmp_path_factory.mktemp('twin') / 'twin.log')
    probe = Probe()
    try:
        rec = probe.record_outputs(proc, 60.0, keep_joints=200)
        yield proc, probe, rec
    finally:
        probe.close()
        status = proc.stop()
        assert status == 0, proc.log()


@pytest.fixture(autouse=True)
def initial_state(twin):
    """Start each test from the initial state with the default commands, running."""
    proc, probe, rec = twin
    yield
    assert proc.alive(), proc.log()
    probe.call(SetBool, f'{NODE}/pause', SetBool.Request(data=False))
    results = probe.set_parameters(NODE, input__torque=T0, preload__delta1=2e-6)
    assert all(r.successful for r in results), [r.reason for r in results]
    assert probe.call(Trigger, f'{NODE}/reset', Trigger.Request()).success


def wait_reset(probe, rec) -> JointState:
    """Call ~/reset; return the applied_commands of the tick that starts from it (a new 'reset')."""
    count = rec['applied'].count
    assert probe.call(Trigger, f'{NODE}/reset', Trigger.Request()).success
    assert probe.spin_until(lambda: any(m.header.frame_id == 'reset' for m in rec['applied'].since(count)), 5.0)
    return next(m for m in rec['applied'].since(count) if m.header.frame_id == 'reset')


def status_of(rec) -> DiagnosticStatus | None:
    """The twin's latest diagnostic status."""
    msg = rec['diag'].last
    if msg is None:
        return None
    return next(s for s in msg.status if s.name == f'{NODE}: simulation')


def value(status: DiagnosticStatus, key: str) -> str:
    return next(kv.value for kv in status.values if kv.key == key)


def rejected_total(rec) -> int:
    status = status_of(rec)
    return -1 if status is None else int(value(status, 'rejected inputs total'))


def test_outputs_are_well_formed(twin):
    _, probe, rec = twin
    start = rec['joints'].count
    assert probe.spin_until(lambda: rec['joints'].count >= start + 30 and rec['contact'].count > 0
                            and rec['mesh'].count > 0, 20.0)
    joints = list(rec['joints'].messages)[-30:]
    for msg in joints:
        assert tuple(msg.name) == JOINT_NAMES
        assert len(msg.position) == len(msg.velocity) == len(msg.effort) == 4
        assert all(math.isfinite(v) for v in [*msg.position, *msg.velocity, *msg.effort])
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in joints]
    assert all(b > a for a, b in zip(stamps, stamps[1:])), 'stamps must increase'
    last = joints[-1]
    assert last.effort[0] == T0 and last.effort[1] == last.effort[2] == 0.0
    assert last.effort[3] == pytest.approx(-T0 / R)  # constant-speed load F = -T/R
    # Rigid motion in each pinion's kinematic sense: R1 theta1 = R2 theta2 = x (within the TE).
    assert last.position[1] == pytest.approx(last.position[0], rel=1e-4)
    assert last.position[3] == pytest.approx(R * last.position[0], rel=1e-4)
    mesh = rec['mesh'].last
    assert tuple(mesh.name) == MESH_NAMES and len(mesh.position) == len(mesh.effort) == 4
    contact = rec['contact'].last
    assert list(contact.data) == [1, 1, 1, 1] and contact.layout.dim[0].size == 4


def test_torque_step_gives_the_closed_form_te(twin):
    _, probe, rec = twin
    probe.publish(Float64, '/torque', Float64(data=10.0), until=lambda: rec['joints'].last.effort[0] == 10.0)
    assert probe.wait_settled(rec['dte'], steady_te(10.0), rel=0.01), rec['dte'].last
    x12, x13, x24, x34 = rec['mesh'].last.position
    assert x12 == pytest.approx(-10.0 / (2 * R * K_PP), rel=0.02)
    assert x34 == pytest.approx(10.0 / (2 * R * K_RP), rel=0.02)
    assert rec['joints'].last.effort[0] == 10.0


@pytest.mark.parametrize('reliability', [ReliabilityPolicy.BEST_EFFORT, ReliabilityPolicy.RELIABLE],
                         ids=['best_effort', 'reliable'])
def test_commands_from_best_effort_and_reliable_publishers(twin, reliability):
    """Controllers often publish best effort; ros2 topic pub publishes reliable: both match."""
    _, probe, rec = twin
    qos = QoSProfile(depth=10, reliability=reliability)
    torque = 11.0 if reliability == ReliabilityPolicy.BEST_EFFORT else 13.0
    probe.publish(Float64, '/torque', Float64(data=torque), qos=qos,
                  until=lambda: rec['applied'].last.effort[0] == torque)
    command = JointState(name=['pinion1_joint'], effort=[-torque])
    probe.publish(JointState, '/joint_commands', command, qos=qos,
                  until=lambda: rec['applied'].last.effort[0] == -torque)
    assert probe.spin_until(lambda: rec['joints'].last.effort[0] == -torque, 5.0)


def test_joint_command_efforts_drive_the_torque(twin):
    _, probe, rec = twin
    command = JointState(name=['pinion1_joint', 'rack_joint'], effort=[-12.0, 0.0])
    probe.publish(JointState, '/joint_commands', command, until=lambda: rec['joints'].last.effort[0] == -12.0)
    assert probe.wait_settled(rec['dte'], steady_te(-12.0), rel=0.01), rec['dte'].last


def separated_te(torque: float, delta1: float) -> float:
    """Steady DTE when the lightly loaded branch 1-2-rack has separated [m]."""
    return -torque / R * (1 / K_PP + 1 / K_RP) + delta1 * (1 + K_PP / K_RP)


@pytest.mark.parametrize('how', ['topic', 'parameter'])
def test_preload_changes_take_effect(twin, how):
    _, probe, rec = twin
    assert probe.wait_settled(rec['dte'], steady_te(T0), rel=0.01)
    delta1 = 0.5e-6  # below the static minimum T / (2 R k_pp) = 1.12 um: branch 1-2 separates
    if how == 'topic':
        probe.publish(Float64, '/preload', Float64(data=delta1),
                      until=lambda: rec['applied'].last.effort[2] == delta1)
    else:
        (result,) = probe.set_parameters(NODE, preload__delta1=delta1)
        assert result.successful, result.reason
        assert probe.get_parameter(NODE, 'preload.delta1') == delta1
    assert probe.wait_settled(rec['dte'], separated_te(T0, delta1), rel=0.02), rec['dte'].last
    assert probe.spin_until(lambda: list(rec['contact'].last.data)[1::2] == [1, 1]
                            and 0 in list(rec['contact'].last.data)[0::2], 5.0)
    assert probe.spin_until(lambda: 'separation' in status_of(rec).message, 5.0)


BAD_COMMANDS = [
    ('/torque', Float64(data=math.nan)),
    ('/torque', Float64(data=math.inf)),
    ('/torque', Float64(data=1e6)),
    ('/preload', Float64(data=-1e-6)),
    ('/preload', Float64(data=0.5)),
    ('/rack_force', Float64(data=-math.inf)),
    ('/joint_commands', JointState(name=['pinion1_joint'], effort=[math.nan])),
    ('/joint_commands', JointState(name=['pinion1_joint', 'rack_joint'], effort=[1.0])),
    ('/joint_commands', JointState(name=['other_joint'], effort=[1.0])),
]


@pytest.mark.parametrize(('topic', 'msg'), BAD_COMMANDS, ids=lambda v: str(v)[:40])
def test_bad_commands_are_rejected_and_counted(twin, topic, msg):
    proc, probe, rec = twin
    assert probe.spin_until(lambda: rejected_total(rec) >= 0, 10.0)
    before = rejected_total(rec)
    sent = probe.publish(type(msg), topic, msg, until=lambda: rejected_total(rec) > before, every=1.0)
    # each one received is counted once (a best-effort send may be lost while discovery completes)
    assert before + 1 <= rejected_total(rec) <= before + sent
    count = rec['joints'].count
    assert probe.spin_until(lambda: rec['joints'].count > count + 5, 10.0)
    assert proc.alive()
    last = rec['joints'].last
    assert last.effort[0] == T0 and all(math.isfinite(v) for v in last.position)
    assert rec['dte'].last.data == pytest.approx(steady_te(T0), rel=0.01)
    assert 'rejected' in proc.log()


@pytest.mark.parametrize(('values', 'expected'), [
    ({'preload__delta1': -1e-6}, 'preload.delta1'),
    ({'input__max_torque': 0.0}, 'input.max_torque'),
    ({'input__torque': 2000.0}, 'input.torque'),
    ({'load__mode': 'sideways'}, 'load.mode'),
    ({'integrator__time_step': 1e-6}, 'read-only'),
    ({'pinion__teeth': 30}, 'read-only'),
    ({'preload__delta1': 'tight'}, 'type'),
    ({'preload__delta1': 5e-4}, 'input.max_preload'),  # within the field's [0, 1e-3], above the command bound
    ({'load__force': 2e5}, 'input.max_rack_force'),
    ({'input__max_preload': 1e-6}, 'preload.delta1'),  # would put the current preload out of bounds
    ({'node__status_period': 1e-9}, 'node.status_period'),
])
def test_invalid_parameters_are_rejected_with_a_reason(twin, values, expected):
    _, probe, rec = twin
    (result,) = probe.set_parameters(NODE, **values)
    assert not result.successful
    assert expected in result.reason
    assert probe.get_parameter(NODE, 'preload.delta1') == 2e-6


def test_integer_and_text_values_of_double_parameters_are_accepted(twin):
    _, probe, _ = twin
    results = probe.set_parameters(NODE, node__real_time_factor=0, preload__delta1='2.5e-6')
    assert [r.successful for r in results] == [True, True], [r.reason for r in results]
    assert probe.get_parameter(NODE, 'preload.delta1') == 2.5e-6


def test_reset_returns_to_the_initial_state(twin):
    _, probe, rec = twin
    probe.publish(Float64, '/torque', Float64(data=10.0), until=lambda: rec['joints'].last.effort[0] == 10.0)
    assert probe.spin_until(lambda: rec['joints'].last.position[3] > 0.05, 20.0)
    before = rec['joints'].last
    reset = wait_reset(probe, rec)
    assert probe.spin_until(lambda: any(m.header.stamp == reset.header.stamp for m in rec['joints'].messages),
                            5.0)
    after = next(m for m in rec['joints'].messages if m.header.stamp == reset.header.stamp)
    stamp = lambda m: m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec  # noqa: E731
    assert stamp(after) > stamp(before)
    assert after.position[3] < before.position[3]
    assert after.effort[0] == reset.effort[0] == T0  # the command of the input.torque parameter again


def test_pause_and_resume(twin):
    _, probe, rec = twin
    assert probe.call(SetBool, f'{NODE}/pause', SetBool.Request(data=True)).message == 'paused'
    assert probe.spin_until(lambda: status_of(rec).message == 'paused', 5.0)
    count, diag = rec['joints'].count, rec['diag'].count
    assert probe.spin_until(lambda: rec['diag'].count >= diag + 2, 5.0)
    assert rec['joints'].count == count
    assert probe.call(SetBool, f'{NODE}/pause', SetBool.Request(data=False)).message == 'running'
    assert probe.spin_until(lambda: rec['joints'].count > count + 5, 5.0)


def test_parameters_are_the_commands_at_start_and_after_reset(twin):
    """Topic commands leave the parameters alone; setting a parameter commands it; reset uses them."""
    _, probe, rec = twin
    probe.publish(Float64, '/torque', Float64(data=10.0), until=lambda: rec['applied'].last.effort[0] == 10.0)
    assert probe.get_parameter(NODE, 'input.torque') == T0
    assert list(wait_reset(probe, rec).effort) == [T0, 0.0, 2e-6]
    (result,) = probe.set_parameters(NODE, input__torque=5.0)
    assert result.successful, result.reason
    assert probe.spin_until(lambda: rec['applied'].last.effort[0] == 5.0, 5.0)  # at once, as a command
    probe.publish(Float64, '/torque', Float64(data=-7.0), until=lambda: rec['applied'].last.effort[0] == -7.0)
    assert wait_reset(probe, rec).effort[0] == 5.0


def test_a_burst_of_reset_calls_is_answered(twin):
    _, probe, rec = twin
    client = probe.node.create_client(Trigger, f'{NODE}/reset', qos_profile=QoSProfile(depth=1000))
    try:
        assert probe.spin_until(client.service_is_ready, 10.0)
        futures = [client.call_async(Trigger.Request()) for _ in range(300)]
        assert probe.spin_until(lambda: all(f.done() for f in futures), 60.0), \
            f'{sum(f.done() for f in futures)} of 300 answered'
        assert all(f.result().success for f in futures)
    finally:
        probe.node.destroy_client(client)
    count = rec['joints'].count
    assert probe.spin_until(lambda: rec['joints'].count > count + 5, 10.0)  # and it runs on


def test_a_bound_below_the_command_in_force_is_refused(twin):
    """input.max_torque 25 while 30 N m from /torque holds: refused, naming the command in
    force (it was taken and the 30 went on); once the command is inside, the same bound is taken."""
    _, probe, rec = twin
    probe.publish(Float64, '/torque', Float64(data=30.0), until=lambda: rec['joints'].last.effort[0] == 30.0)
    (result,) = probe.set_parameters(NODE, input__max_torque=25.0)
    assert not result.successful and 'torque in force, 30' in result.reason, result.reason
    assert probe.get_parameter(NODE, 'input.max_torque') == 1000.0
    probe.publish(Float64, '/torque', Float64(data=10.0), until=lambda: rec['joints'].last.effort[0] == 10.0)
    try:
        (result,) = probe.set_parameters(NODE, input__max_torque=25.0)
        assert result.successful, result.reason
    finally:
        (result,) = probe.set_parameters(NODE, input__max_torque=1000.0)
        assert result.successful, result.reason
