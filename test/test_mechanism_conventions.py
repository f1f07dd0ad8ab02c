"""Each mechanism kind's conventions, defined once: names, channels, signs, TE, enums; the paper's kind unchanged."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from mechanism_support import R, simulator

from antibacklash_ros.config import ConfigError, field_info, load_config
from antibacklash_ros.config.choices import (
    BiasSchedule,
    LoadMode,
    MechanismKind,
    PreloadBalance,
    StiffnessModelKind,
    choices_of,
    parse_choice,
)
from antibacklash_ros.config.schema import LOAD_MODES, MECHANISM_KINDS, PRELOAD_BALANCES, STIFFNESS_MODELS
from antibacklash_ros.model import mechanism as three
from antibacklash_ros.model.mechanisms.base import SIMULATOR_ATTRIBUTES, Input
from antibacklash_ros.model.mechanisms.registry import BUILDERS, KINDS, build_mechanism, preload_channel
from antibacklash_ros.model.mechanisms.single_pinion import SinglePinion
from antibacklash_ros.model.simulator import Simulator, Trajectory
from antibacklash_ros.model.system import ElementKind

GOLDEN = Path(__file__).parent / 'data' / 'mechanisms'
ALL = [k.value for k in MechanismKind]


def test_every_kind_has_one_class_and_builder() -> None:
    """The registry covers the enum, and each class says which kind it is."""
    assert set(KINDS) == set(BUILDERS) == set(MechanismKind)
    for kind, cls in KINDS.items():
        assert cls.kind is kind
        assert BUILDERS[kind] == cls.from_config
    assert MECHANISM_KINDS == tuple(ALL)


@pytest.mark.parametrize('kind', ALL)
def test_names_follow_the_system(kind: str) -> None:
    """Joint names are the bodies, mesh names the mesh elements, CSV columns one per coordinate."""
    mech = build_mechanism(load_config(overrides=[f'mechanism.kind={kind}']))
    system = mech.system
    assert mech.kind.value == kind
    assert system.body_names == mech.joint_names
    meshes = tuple(n for n, k in zip(system.element_names, system.kind, strict=True) if k == ElementKind.MESH)
    assert meshes == mech.mesh_names
    assert len(mech.coordinate_names) == system.bodies and len(mech.mesh_symbols) == len(meshes)
    assert mech.csv_columns == ('t', *mech.coordinate_names, *mech.mesh_symbols, 'te')
    assert mech.joint_names[-1] == 'rack_joint'  # the rack is the last body everywhere
    assert len(set(mech.joint_names)) == len(mech.joint_names) and len(set(mech.mesh_names)) == len(meshes)
    assert set(mech.actuated_joints) <= set(mech.joint_names)


def test_the_paper_kind_keeps_its_names_for_every_layer() -> None:
    """The module constants that the node and the bag tools import are the three-pinion kind's."""
    from antibacklash_ros.bag import topics
    from antibacklash_ros.node import commands

    assert three.Mechanism.joint_names is three.JOINT_NAMES is commands.JOINT_NAMES is topics.JOINT_NAMES
    assert three.Mechanism.mesh_names is three.MESH_NAMES is commands.MESH_NAMES is topics.MESH_NAMES
    assert three.JOINT_NAMES == ('pinion1_joint', 'pinion2_joint', 'pinion3_joint', 'rack_joint')
    assert three.MESH_NAMES == ('mesh_12', 'mesh_13', 'mesh_24', 'mesh_34')
    assert build_mechanism(load_config()).csv_columns == Trajectory.CSV_COLUMNS


@pytest.mark.parametrize('mode', ['constant_speed', 'external'])
@pytest.mark.parametrize('kind', ALL)
def test_every_input_has_a_command_and_every_channel_an_input(kind: str, mode: str) -> None:
    """The simulator fills each System input from a channel (or the constant, or friction), and back."""
    overrides = [f'mechanism.kind={kind}', f'load.mode={mode}', 'load.coulomb=1', 'load.coulomb_velocity=0.1']
    mech = build_mechanism(load_config(overrides=overrides))
    inputs = set(mech.system.force_input_names) | set(mech.system.offset_input_names)
    channels = {c.name.value for c in mech.channels}
    assert inputs - channels == {'one', 'friction'} if mode == 'external' else {'one'}
    assert channels <= inputs
    assert ('rack_force' in channels) is (mode == 'external')
    for channel in mech.channels:
        field_info(channel.config_field)  # a configuration field holds its initial value
        assert channel.joint is None or channel.joint in mech.actuated_joints
    if mech.preload is not None:
        assert mech.preload in mech.channels and mech.preload is preload_channel(kind)
        extra = set(mech.initial_commands)
        assert extra == ({mech.preload.name.value} - {i.value for i in SIMULATOR_ATTRIBUTES})


@pytest.mark.parametrize(('kind', 'effort'), [
    ('three_pinion', [24.0, 0.0, 0.0, -24.0 / R]),
    ('single_pinion', [24.0, -24.0 / R]),
    ('split_pinion', [24.0, 0.0, -24.0 / R]),
    ('dual_pinion', [12.0 + 18.0, 12.0 - 18.0, -24.0 / R]),
])
def test_efforts_are_the_external_load_on_each_joint(kind: str, effort: list[float]) -> None:
    """effort: the motor torque on an actuated pinion, 0 on an idler, the load's force on the rack (-T/R)."""
    snap = simulator(kind, 'input.torque=24').snapshot()
    np.testing.assert_allclose(snap.effort, effort, rtol=1e-15)
    assert snap.applied_rack_force == pytest.approx(-24.0 / R)


@pytest.mark.parametrize('kind', ALL)
def test_te_is_the_rack_against_the_driven_pinion(kind: str) -> None:
    """TE = x - R theta of the driven pinion (body 0), for every kind (Eq. 6 for the paper's)."""
    sim = simulator(kind, 'input.torque=24', 'preload.delta1=1e-6')
    traj = sim.run(0.003, 1e-4)
    x, theta = traj.state[:, sim.system.bodies - 1], traj.state[:, 0]
    np.testing.assert_allclose(traj.te, x - R * theta, rtol=1e-9, atol=1e-18)
    assert traj.te[-1] < 0  # a forward torque puts the rack behind the pinion
    assert sim.mechanism.drive_radius == R


@pytest.mark.parametrize('kind', ALL)
def test_joint_efforts_map_to_commands(kind: str) -> None:
    """The driven pinion's effort is the torque, the rack's the rack force; unknown joints raise."""
    mech = build_mechanism(load_config(overrides=[f'mechanism.kind={kind}']))
    drive = mech.joint_names[0]
    if kind == 'dual_pinion':
        assert mech.commands_from_efforts({drive: 7.0, 'pinion2_joint': 3.0}) == {'torque': 10.0, 'bias': 2.0}
    else:
        assert mech.commands_from_efforts({drive: 7.0}) == {'torque': 7.0}
    assert mech.commands_from_efforts({'rack_joint': -5.0}) == {'rack_force': -5.0}
    with pytest.raises(ValueError, match='not a joint'):
        mech.commands_from_efforts({'pinion9_joint': 1.0})
    idlers = [j for j in mech.joint_names if j not in mech.actuated_joints]
    if idlers:
        with pytest.raises(ValueError, match='none of the actuated'):
            mech.commands_from_efforts({idlers[0]: 1.0})


def test_config_choices_are_their_enums() -> None:
    """The schema's choices are the enums' values: one definition each."""
    assert STIFFNESS_MODELS == choices_of(StiffnessModelKind)
    assert LOAD_MODES == choices_of(LoadMode)
    assert PRELOAD_BALANCES == choices_of(PreloadBalance)
    assert field_info('mechanism.dual_pinion.bias_schedule').spec.choices == choices_of(BiasSchedule)
    assert three.LoadMode is LoadMode


@pytest.mark.parametrize('override', ['mechanism.kind=quad_pinion', 'mechanism.dual_pinion.bias_schedule=off',
                                      'stiffness.rack_pinion.model=geometri', 'load.mode=free'])
def test_unknown_choices_are_refused_at_the_schema(override: str) -> None:
    """A value outside the enum is a one-line configuration error naming the field."""
    with pytest.raises(ConfigError, match=override.split('=')[0]):
        load_config(overrides=[override])


@pytest.mark.parametrize(('section', 'field', 'value'), [
    ('mechanism', 'kind', 'quad_pinion'),
    ('load', 'mode', 'free'),
    ('preload', 'balance', 'Force'),
])
def test_unknown_choices_raise_in_the_model_too(section: str, field: str, value: str) -> None:
    """A configuration that skipped validation raises where the text becomes an enum: nothing falls through."""
    config = load_config()
    bad = dataclasses.replace(config, **{section: dataclasses.replace(getattr(config, section), **{field: value})})
    with pytest.raises(ConfigError, match=f'{section}.{field}'):
        build_mechanism(bad)


@pytest.mark.parametrize('kind', ['three_pinion', 'split_pinion'])
def test_an_unknown_stiffness_model_raises_and_is_not_geometry(kind: str) -> None:
    """stiffness.*.model outside the enum raises (it used to become 'geometry')."""
    config = load_config(overrides=[f'mechanism.kind={kind}'])
    mesh = dataclasses.replace(config.stiffness.rack_pinion, model='geometri')
    bad = dataclasses.replace(config, stiffness=dataclasses.replace(config.stiffness, rack_pinion=mesh))
    with pytest.raises(ConfigError, match='stiffness.rack_pinion.model'):
        build_mechanism(bad)


def test_unknown_bias_schedule_raises_in_the_model() -> None:
    config = load_config(overrides=['mechanism.kind=dual_pinion'])
    dual = dataclasses.replace(config.mechanism.dual_pinion, bias_schedule='sometimes')
    bad = dataclasses.replace(config, mechanism=dataclasses.replace(config.mechanism, dual_pinion=dual))
    with pytest.raises(ConfigError, match='bias_schedule'):
        build_mechanism(bad)
    with pytest.raises(ConfigError, match="'sometimes'"):
        parse_choice(BiasSchedule, 'x', 'sometimes')


def test_an_input_without_a_command_raises() -> None:
    """A System input that no command fills is an error, not a silent 0."""

    class Odd(SinglePinion):
        @property
        def system(self):  # noqa: ANN202
            base = SinglePinion.system.func(self)
            return dataclasses.replace(base, offset_inputs=np.zeros((1, 2)), offset_input_names=('mystery', 'one'))

    mech = Odd.from_config(load_config(overrides=['mechanism.kind=single_pinion']))
    with pytest.raises(KeyError, match='mystery'):
        Simulator(mech, 1e-5)


def test_commands_start_from_the_configuration_and_reset_to_it() -> None:
    """sim.commands holds the kind's extra channels; reset restores them."""
    sim = simulator('split_pinion', 'mechanism.split_pinion.preload_torque=20')
    assert sim.commands == {'preload_torque': 20.0}
    sim.commands['preload_torque'] = 5.0
    sim.reset()
    assert sim.commands == {'preload_torque': 20.0}
    assert simulator('three_pinion').commands == {}
    assert Input.DELTA1 in SIMULATOR_ATTRIBUTES


def test_three_pinion_results_are_unchanged_bit_for_bit() -> None:
    """The paper's kind gives exactly what it gave before the kinds existed (main at 5f3eb92),
    regenerated twice since: for the integrator's K-step blocks (constant-speed cases only: they
    moved by rounding, TE by 7e-18 m, mesh deflections by 2e-17 m, forces by 2e-12 of their size),
    and for the crossing hysteresis (kernel.HYSTERESIS, 2026-12-25: the cases with contact changes
    moved by rounding, TE by at most 2.6e-16 m, mesh deflections by 2.9e-16 m, forces by 1.3e-11
    of their size, the smallest gaps by 1.7e-16 m; events are located 1e-15 m past a boundary).

    Five cases (paper stiffness, separation, external load with friction, end stops, RK4):
    trajectories, snapshot and smallest gaps, compared for equality. Regenerate with
    test/data/mechanisms/make_three_pinion_golden.py only when a change is meant to move them.
    """
    import importlib.util

    spec = importlib.util.spec_from_file_location('make_golden', GOLDEN / 'make_three_pinion_golden.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    now = module.record()
    with np.load(GOLDEN / 'three_pinion_golden.npz') as golden:
        assert set(golden.files) == set(now)
        different = [k for k in golden.files if not np.array_equal(golden[k], now[k])]
    assert different == []


@pytest.mark.parametrize('kind', ['three_pinion', 'single_pinion'])
def test_end_stops_stop_the_rack_at_constant_speed_too(kind: str) -> None:
    """With travel limits the rigid speed is not invariant: the rack stays at the stop (DOP853 reference).

    The three-pinion System once claimed an invariant speed here, and the rack ran 3 mm
    through a stop at 1 mm.
    """
    from antibacklash_ros.model.reference import reference_solution

    sim = simulator(kind, 'travel.limits=true', 'travel.maximum=0.001', 'stiffness.pinion_pinion.model=constant',
                    'stiffness.rack_pinion.model=constant')
    assert not sim.system.invariant_speed
    y0 = sim.y.copy()
    traj = sim.run(0.002, 1e-5)
    ref = reference_solution(sim.system, y0, traj.time, torque=sim.torque, delta1=sim.delta1)
    rack = sim.system.bodies - 1
    assert traj.state[:, rack].max() < 0.0015  # 2.5 m/s into a 1e8 N/m stop: v sqrt(m/k) < 0.3 mm deep
    assert np.abs(traj.state[:, rack] - ref.state[:, rack]).max() < 1e-9
    assert np.abs(traj.te - ref.te).max() < 1e-9


def test_the_three_pinion_model_refuses_another_kind() -> None:
    """Mechanism.from_config (the analyses' model) does not silently model a split pinion as three pinions."""
    with pytest.raises(ConfigError, match="mechanism.kind = 'split_pinion'"):
        three.Mechanism.from_config(load_config(overrides=['mechanism.kind=split_pinion']))
