"""The node's layouts for every mechanism kind, without ROS graph: messages, joint commands, preload, URDF.

The expected names are written out here from MODEL.md and the issue (not read from the
code): a renamed joint or a message filled with another kind's layout fails.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Int8MultiArray

from antibacklash_ros.config import load_config
from antibacklash_ros.model.mechanisms.registry import build_mechanism
from antibacklash_ros.model.simulator import Simulator
from antibacklash_ros.node.commands import (
    CommandError,
    CommandLimits,
    Inputs,
    check_preload_command,
    parse_joint_command,
)
from antibacklash_ros.node.layout import THREE_PINION_LAYOUT, NodeLayout, urdf_joint_names
from antibacklash_ros.node.messages import OutputMessages, status_line

URDF = Path(__file__).resolve().parents[1] / 'urdf' / 'antibacklash.urdf'
LIMITS = CommandLimits(max_torque=1000.0, max_preload=1e-4, max_rack_force=1e5)
CONSTANT = ['stiffness.pinion_pinion.model=constant', 'stiffness.rack_pinion.model=constant']

EXPECTED = {
    'three_pinion': {
        'joints': ('pinion1_joint', 'pinion2_joint', 'pinion3_joint', 'rack_joint'),
        'meshes': ('mesh_12', 'mesh_13', 'mesh_24', 'mesh_34'),
        'applied': ('pinion1_joint', 'rack_joint', 'preload'),
    },
    'single_pinion': {
        'joints': ('pinion_joint', 'rack_joint'),
        'meshes': ('mesh_pinion',),
        'applied': ('pinion_joint', 'rack_joint'),
    },
    'split_pinion': {
        'joints': ('pinion_a_joint', 'pinion_b_joint', 'rack_joint'),
        'meshes': ('mesh_a', 'mesh_b'),
        'applied': ('pinion_a_joint', 'rack_joint', 'preload'),
    },
    'dual_pinion': {
        'joints': ('pinion1_joint', 'pinion2_joint', 'rack_joint'),
        'meshes': ('mesh_1', 'mesh_2'),
        'applied': ('torque', 'rack_joint', 'preload'),
    },
}
KINDS = tuple(EXPECTED)


def mechanism(kind: str, *overrides: str):  # noqa: ANN201
    return build_mechanism(load_config(overrides=[f'mechanism.kind={kind}', *CONSTANT, *overrides]))


def foreign_joint(kind: str) -> str:
    """A joint of another kind that this kind does not have."""
    others = sorted({j for k, e in EXPECTED.items() if k != kind for j in e['joints']} - set(EXPECTED[kind]['joints']))
    return others[0]


@pytest.mark.parametrize('kind', KINDS)
def test_layout_is_the_mechanisms_definition(kind: str) -> None:
    layout = NodeLayout.of(mechanism(kind))
    assert layout.joint_names == EXPECTED[kind]['joints']
    assert layout.mesh_names == EXPECTED[kind]['meshes']
    assert layout.applied_names == EXPECTED[kind]['applied']
    assert layout.contact_label == ','.join(EXPECTED[kind]['meshes'])
    assert layout.rack_joint == 'rack_joint'
    if kind == 'three_pinion':
        assert layout == THREE_PINION_LAYOUT


@pytest.mark.parametrize('kind', KINDS)
def test_messages_carry_a_snapshot_of_every_kind(kind: str) -> None:
    """A real snapshot of the kind, after some motion: every number in its field, the sizes the kind's."""
    sim = Simulator.from_config(load_config(overrides=[f'mechanism.kind={kind}', *CONSTANT, 'input.torque=10',
                                                       'integrator.method=rk4']))
    sim.advance(0.002)
    snap = sim.snapshot()
    layout = NodeLayout.of(sim.mechanism)
    n, m = len(EXPECTED[kind]['joints']), len(EXPECTED[kind]['meshes'])
    out = OutputMessages('/twin', layout)
    out.fill(snap, 123, 456)
    js = deserialize_message(out.joint_states.encode(), JointState)
    assert tuple(js.name) == EXPECTED[kind]['joints']
    assert list(js.position) == list(snap.state[:n]) and list(js.velocity) == list(snap.state[n:])
    assert len(js.velocity) == n and list(js.effort) == list(snap.effort)
    assert js.effort[-1] == pytest.approx(-10 / 0.024)  # constant speed: the load -T/R on the rack
    ms = deserialize_message(out.mesh_states.encode(), JointState)
    assert tuple(ms.name) == EXPECTED[kind]['meshes'] and len(ms.position) == m
    assert list(ms.position) == list(snap.mesh) and list(ms.velocity) == list(snap.mesh_rate)
    assert list(ms.effort) == list(snap.force)
    contact = deserialize_message(out.contact.encode(), Int8MultiArray)
    assert list(contact.data) == list(snap.contact) and len(contact.data) == m
    assert contact.layout.dim[0].label == ','.join(EXPECTED[kind]['meshes']) and contact.layout.dim[0].size == m
    applied = deserialize_message(out.applied_commands(Inputs(7.5, -3.0, 1.25), False, 123), JointState)
    assert tuple(applied.name) == EXPECTED[kind]['applied']
    assert list(applied.effort) == [7.5, -3.0, 1.25][: len(EXPECTED[kind]['applied'])]
    line = status_line(snap, 1.0, False, layout, 1.25)
    assert line.count('+') + line.count('-') + line.count(' o') >= m and 'DTE=' in line


@pytest.mark.parametrize('kind', KINDS)
def test_joint_commands_of_another_mechanism_are_rejected(kind: str) -> None:
    mech = mechanism(kind)
    torque_joint = 'pinion1_joint' if kind == 'dual_pinion' else EXPECTED[kind]['applied'][0]
    with pytest.raises(CommandError, match=f"'{foreign_joint(kind)}': not a joint of this mechanism"):
        parse_joint_command([torque_joint, foreign_joint(kind)], [1.0, 1.0], LIMITS, mech)
    with pytest.raises(CommandError, match='not a finite number'):
        parse_joint_command(['rack_joint'], [math.inf], LIMITS, mech)
    assert parse_joint_command(['rack_joint'], [-50.0], LIMITS, mech).rack_force == -50.0


@pytest.mark.parametrize('kind', ['three_pinion', 'single_pinion', 'split_pinion'])
def test_joint_commands_drive_the_torque_joint(kind: str) -> None:
    mech = mechanism(kind)
    joint = EXPECTED[kind]['joints'][0]
    cmd = parse_joint_command([joint], [12.0], LIMITS, mech)
    assert (cmd.torque, cmd.rack_force, cmd.preload) == (12.0, None, None)
    idler = EXPECTED[kind]['joints'][1]
    if idler != 'rack_joint':  # an idler (or split half b) alone drives nothing
        with pytest.raises(CommandError, match='none of the actuated joints'):
            parse_joint_command([idler], [1.0], LIMITS, mech)


def test_dual_pinion_joint_commands_are_the_two_motor_torques() -> None:
    """T1, T2 -> demand T = T1 + T2 and bias T_b = (T1 - T2) / 2 (MODEL.md: T1 = T/2 + T_b, T2 = T/2 - T_b)."""
    mech = mechanism('dual_pinion')
    cmd = parse_joint_command(['pinion2_joint', 'pinion1_joint'], [-4.0, 20.0], LIMITS, mech)
    assert (cmd.torque, cmd.preload) == (16.0, 12.0)
    with pytest.raises(CommandError, match='give both motor torques'):
        parse_joint_command(['pinion1_joint'], [20.0], LIMITS, mech)
    with pytest.raises(CommandError, match=r'allowed \[0, 1000\] N\*m'):  # T2 > T1: a negative bias
        parse_joint_command(['pinion1_joint', 'pinion2_joint'], [-4.0, 20.0], LIMITS, mech)
    fade = mechanism('dual_pinion', 'mechanism.dual_pinion.bias_schedule=fade')
    with pytest.raises(CommandError, match="bias_schedule 'constant'"):
        parse_joint_command(['pinion1_joint', 'pinion2_joint'], [20.0, -4.0], LIMITS, fade)


def test_preload_commands_by_the_kinds_channel() -> None:
    assert check_preload_command(mechanism('three_pinion').preload, 2e-6, LIMITS) == 2e-6
    with pytest.raises(CommandError, match='input.max_preload'):
        check_preload_command(mechanism('three_pinion').preload, 1.0, LIMITS)  # 1 m: not a torque
    split = mechanism('split_pinion').preload
    assert check_preload_command(split, 30.0, LIMITS) == 30.0
    for bad in (-1.0, 1001.0, math.nan):
        with pytest.raises(CommandError, match='preload_torque'):
            check_preload_command(split, bad, LIMITS)
    assert check_preload_command(mechanism('dual_pinion').preload, 18.0, LIMITS) == 18.0
    layout = NodeLayout.of(mechanism('single_pinion'))
    with pytest.raises(CommandError, match='single_pinion has no preload channel'):
        check_preload_command(layout.preload, 1e-6, LIMITS, layout.no_preload_reason())


@pytest.mark.parametrize('kind', KINDS)
def test_initial_preload_is_the_kinds_own_field(kind: str) -> None:
    config = load_config(overrides=[f'mechanism.kind={kind}', 'mechanism.split_pinion.preload_torque=30',
                                    'mechanism.dual_pinion.bias_torque=15', 'preload.delta1=3e-6'])
    preload = NodeLayout.of(mechanism(kind)).preload
    inputs = Inputs.from_config(config, None if preload is None else preload.config_field)
    assert inputs.preload == {'three_pinion': 3e-6, 'single_pinion': 0.0, 'split_pinion': 30.0,
                              'dual_pinion': 15.0}[kind]


@pytest.mark.parametrize('kind', KINDS)
def test_the_urdf_describes_the_three_pinion_kind_only(kind: str) -> None:
    warning = NodeLayout.of(mechanism(kind)).urdf_warning(urdf_joint_names(URDF))
    if kind == 'three_pinion':
        assert warning is None
    else:
        assert warning is not None and 'three_pinion mechanism only' in warning
        missing = set(EXPECTED[kind]['joints']) - set(EXPECTED['three_pinion']['joints'])
        assert all(j in warning for j in missing) and 'robot_state_publisher:=false' in warning
    assert NodeLayout.of(mechanism('three_pinion')).urdf_warning(['pinion1_joint', 'rack_joint']) is not None


def test_layout_applies_the_preload_to_the_kinds_input() -> None:
    for kind, attribute in (('three_pinion', 'delta1'), ('split_pinion', 'preload_torque'), ('dual_pinion', 'bias')):
        sim = Simulator.from_config(load_config(overrides=[f'mechanism.kind={kind}', *CONSTANT]))
        layout = NodeLayout.of(sim.mechanism)
        layout.apply(sim, 5.0, -2.0, 3.5e-6 if kind == 'three_pinion' else 20.0)
        value = sim.delta1 if attribute == 'delta1' else sim.commands[attribute]
        assert (sim.torque, sim.rack_force, value) == (5.0, -2.0, 3.5e-6 if kind == 'three_pinion' else 20.0)
    sim = Simulator.from_config(load_config(overrides=['mechanism.kind=single_pinion', *CONSTANT]))
    NodeLayout.of(sim.mechanism).apply(sim, 5.0, 0.0, 123.0)  # no preload: the value goes nowhere
    assert sim.commands == {} and np.isfinite(sim.snapshot().te)


@pytest.mark.parametrize(('kind', 'extra'), [(kind, ()) for kind in KINDS] + [
    ('three_pinion', ('preload.delta1=0.0',)),  # the unloaded branch floats: contact 0 on two meshes
    ('three_pinion', ('input.torque=-400',)),  # the back flank: contact -1
])
def test_messages_filled_from_the_simulator_are_those_of_its_snapshot(kind: str, extra: tuple[str, ...]) -> None:
    """The node writes the simulator's outputs straight into its messages (``fill_from``): byte for
    byte what ``fill`` writes from ``snapshot()`` (checked field by field above), every tick of a run
    whose contacts change; a field written into another's place fails."""
    sim = Simulator.from_config(load_config(overrides=[f'mechanism.kind={kind}', 'input.torque=10', *extra]))
    layout = NodeLayout.of(sim.mechanism)
    direct, from_snapshot = OutputMessages('/twin', layout), OutputMessages('/twin', layout)
    seen = set()
    for tick in range(40):
        sim.advance(0.00037)
        direct.fill_from(sim, 1000 + tick, 2000 + tick)
        snap = sim.snapshot()
        from_snapshot.fill(snap, 1000 + tick, 2000 + tick)
        seen.update(int(c) for c in snap.contact)
        for name in ('joint_states', 'mesh_states', 'contact', 'dte', 'clock', 'sim_time'):
            assert getattr(direct, name).encode() == getattr(from_snapshot, name).encode(), (tick, name)
    assert np.abs(snap.mesh).min() > 0 and np.abs(snap.force).max() > 0 and snap.te != 0  # numbers, not zeros
    if extra:
        assert seen & {0, -1}, f'contacts seen: {seen}'
