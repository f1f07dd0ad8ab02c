"""The bag tools for every mechanism kind (issue 12): layouts, exact replay, static DTE, refusals.

For each kind, ``antibacklash simulate --scenario ... --bag`` (sqlite3 and mcap) writes a bag
whose ``joint_states`` / ``mesh_states`` / ``contact`` carry the kind's names (written out
here, as in test_node_mechanisms.py, from MODEL.md, not read from the code), read with
rosbags directly; ``bag replay`` of it gives the same output messages byte for byte (an offline
replay of an offline bag is exact: same commands, same steps) and ``bag compare`` passes; the
steady DTE of the torque step is the kind's closed-form static DTE (constant stiffness, heavy
damping; the closed forms of test_node_mechanisms.py). A bag of one kind replayed or compared
with a configuration of another kind is refused in one line (``antibacklash.mechanism`` in its
metadata), and ``joint_commands`` naming a joint of another kind are rejected in replay, as the
node rejects them, while those of the kind's actuated joints drive it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader
from test_node_mechanisms import FOREIGN, JOINTS, KINDS, MESHES, T_B, static_te

from antibacklash_ros.bag.messages import deserialize, joint_state, serialize
from antibacklash_ros.bag.reader import read_bag
from antibacklash_ros.bag.run import replay_bag
from antibacklash_ros.bag.topics import BagTopics, MsgType
from antibacklash_ros.bag.writer import BagWriter, Storage
from antibacklash_ros.cli.main import main
from antibacklash_ros.config import load_config
from antibacklash_ros.model.mechanisms.registry import build_mechanism

DATA = Path(__file__).resolve().parent / 'data' / 'bags'
TORQUE = 12.0  # [N m]: below the split pinion's T_p = 36 and twice the dual pinion's T_b = 18
STEP_AT = 0.005  # [s]
DURATION = 0.04  # [s]: heavy damping settles a step within a few ms
COMMON = ('stiffness.pinion_pinion.model=constant', 'stiffness.rack_pinion.model=constant',
          'integrator.method=rk4', 'input.torque=0.0', 'node.publish_rate=500.0',
          'damping.pinion_pinion_ratio=0.5', 'damping.rack_pinion_ratio=0.5',
          'mechanism.split_pinion.spring_damping_ratio=0.5')
OUTPUT_TOPICS = ('/joint_states', '/mesh_states', '/contact', '/dte', '/sim_time')


def sets(kind: str) -> list[str]:
    """``--set`` options of the case for a kind."""
    return [arg for item in (*COMMON, f'mechanism.kind={kind}') for arg in ('--set', item)]


def config_of(kind: str):
    return load_config(None, [*COMMON, f'mechanism.kind={kind}'])


@pytest.fixture(scope='module')
def scenario(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp('scenario') / 'step.yaml'
    path.write_text(yaml.safe_dump({'duration': DURATION,
                                    'torque': [{'type': 'step', 'time': STEP_AT, 'value': TORQUE}]}))
    return path


@pytest.fixture(scope='module')
def bags(tmp_path_factory, scenario) -> dict[tuple[str, str], Path]:
    """A bag of the scenario per (kind, storage), written by the command line."""
    out = {}
    root = tmp_path_factory.mktemp('bags')
    for kind in KINDS:
        for storage in ('sqlite3', 'mcap'):
            path = root / f'{kind}_{storage}'
            assert main(['simulate', '--scenario', str(scenario), '--bag', str(path), '--storage', storage,
                         *sets(kind)]) == 0
            out[kind, storage] = path
    return out


def messages(path: Path, topics: tuple[str, ...] = OUTPUT_TOPICS) -> list[tuple[str, int, bytes]]:
    """(topic, bag time, bytes) of the messages of some topics, in bag order (rosbags directly)."""
    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        return [(c.topic, t, bytes(d)) for c, t, d in reader.messages(connections=conns)]


def last(path: Path, topic: str, msgtype: MsgType):
    return deserialize(messages(path, (topic,))[-1][2], msgtype)


CASES = [(kind, storage) for kind in KINDS for storage in ('sqlite3', 'mcap')]


@pytest.mark.parametrize(('kind', 'storage'), CASES)
def test_bag_carries_the_kinds_names(bags, kind, storage):
    path = bags[kind, storage]
    js = last(path, '/joint_states', MsgType.JOINT_STATE)
    ms = last(path, '/mesh_states', MsgType.JOINT_STATE)
    contact = last(path, '/contact', MsgType.INT8_MULTI_ARRAY)
    assert tuple(js.name) == JOINTS[kind] and len(js.position) == len(js.velocity) == len(js.effort) == len(JOINTS[kind])
    assert tuple(ms.name) == MESHES[kind] and len(ms.position) == len(MESHES[kind])
    assert contact.layout.dim[0].label == ','.join(MESHES[kind]) and len(contact.data) == len(MESHES[kind])
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['custom_data']['antibacklash.mechanism'] == kind


@pytest.mark.parametrize(('kind', 'storage'), CASES)
def test_replay_is_bit_for_bit_and_compare_passes(bags, kind, storage, tmp_path, capsys):
    path = bags[kind, storage]
    out = tmp_path / 'replayed'
    assert main(['bag', 'replay', str(path), '--out', str(out), '--storage', storage, *sets(kind)]) == 0
    recorded, replayed = messages(path), messages(out)
    assert len(recorded) > 50 and replayed == recorded
    assert main(['bag', 'compare', str(path), *sets(kind)]) == 0, capsys.readouterr()


@pytest.mark.parametrize('kind', KINDS)
def test_steady_dte_is_the_kinds_static_closed_form(bags, kind):
    expected = static_te(kind, TORQUE)
    dte = [deserialize(d, MsgType.FLOAT64).data for _, _, d in messages(bags[kind, 'sqlite3'], ('/dte',))]
    assert dte[-1] == pytest.approx(expected, rel=0.01)
    assert dte[-1] == pytest.approx(dte[-5], rel=1e-3)  # settled
    assert abs(dte[0]) < 0.2 * abs(expected) or kind == 'dual_pinion'  # before the step (the bias loads dual)


def refusal(argv: list[str], capsys) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


@pytest.mark.parametrize(('kind', 'other'), [('single_pinion', 'three_pinion'), ('dual_pinion', 'split_pinion'),
                                             ('three_pinion', 'single_pinion')])
def test_a_bag_of_another_kind_is_refused_in_one_line(bags, kind, other, tmp_path, capsys):
    path = bags[kind, 'mcap']
    for argv in (['bag', 'replay', str(path), '--out', str(tmp_path / 'x'), *sets(other)],
                 ['bag', 'compare', str(path), *sets(other)],
                 ['bag', 'compare', str(bags[other, 'mcap']), str(path), *sets(other)]):  # REPLAYED of another kind
        line = refusal(argv, capsys)
        assert line.startswith('antibacklash bag: error: ') and f'mechanism.kind {kind}' in line \
            and f'mechanism.kind {other}' in line, line
    assert not (tmp_path / 'x').exists()


def _without_the_key(source: Path, target: Path) -> Path:
    """The bag copied by rosbags' own writer, which writes no ``custom_data`` (the key's absence
    checked: the golden bags written by the bag tools carry it since their regeneration)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from antibacklash_ros.bag.messages import typestore

    with Reader(source) as reader:
        connections = list(reader.connections)
        messages = [(conn.topic, t, bytes(data)) for conn, t, data in reader.messages()]
    writer = Writer(target, version=9, storage_plugin=StoragePlugin.MCAP)
    with writer:
        conns = {c.topic: writer.add_connection(c.topic, c.msgtype, typestore=typestore()) for c in connections}
        for topic, t, data in messages:
            writer.write(conns[topic], t, data)
    info = yaml.safe_load((target / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert 'antibacklash.mechanism' not in (info.get('custom_data') or {})
    return target


@pytest.mark.parametrize('bag', ['offline_mcap', 'live_sqlite3'])
def test_a_bag_without_the_key_is_judged_by_its_joint_names(tmp_path, capsys, bag):
    """Bags without ``antibacklash.mechanism`` (another program's, the node's recordings) that
    name the three-pinion joints: a configuration of another kind is refused in one line."""
    path = _without_the_key(DATA / bag, tmp_path / 'keyless')
    for argv in (['bag', 'replay', str(path), '--out', str(tmp_path / 'x'), '--set', 'mechanism.kind=dual_pinion'],
                 ['bag', 'compare', str(path), '--set', 'mechanism.kind=single_pinion']):
        line = refusal(argv, capsys)
        assert line.startswith('antibacklash bag: error: ') and 'mechanism.kind three_pinion' in line and \
            'pinion3_joint' in line and f'mechanism.kind {argv[-1].split("=")[1]}' in line, line


def drive(kind: str, torque: float) -> tuple[list[str], list[float]]:
    """A ``joint_commands`` message that drives a kind at a torque demand (its actuated joints)."""
    if kind == 'dual_pinion':  # T = T1 + T2, T_b = (T1 - T2) / 2
        return ['pinion1_joint', 'pinion2_joint'], [torque / 2 + T_B, torque / 2 - T_B]
    return [JOINTS[kind][0]], [torque]


@pytest.mark.parametrize('kind', KINDS)
def test_joint_commands_of_another_kind_are_rejected_in_replay(kind, tmp_path):
    """A message naming a joint of another kind is refused whole (it would have doubled the torque);
    one of the kind's actuated joints drives it to its static DTE."""
    path = tmp_path / 'commands'
    with BagWriter(path, Storage.SQLITE3) as bag:
        conn = bag.add_topic('/joint_commands', MsgType.JOINT_STATE)
        names, efforts = drive(kind, TORQUE)
        bag.write(conn, 0, serialize(joint_state(0, (), [], [], []), MsgType.JOINT_STATE))  # sets nothing
        bag.write(conn, 1_000_000, serialize(joint_state(0, tuple(names), [], [], efforts), MsgType.JOINT_STATE))
        bad_names, bad_efforts = drive(kind, 2 * TORQUE)
        bag.write(conn, 2_000_000, serialize(joint_state(0, (*bad_names, FOREIGN[kind]), [], [],
                                                         [*bad_efforts, 1.0]), MsgType.JOINT_STATE))
    config = config_of(kind)
    contents = read_bag(path, BagTopics(), mechanism=build_mechanism(config))
    reasons = [r.reason for r in contents.rejected]
    assert len(reasons) == 2 and FOREIGN[kind] in reasons[1], reasons  # the empty one: no drivable joint
    result = replay_bag(path, tmp_path / 'out', config, BagTopics(), tail=0.03)
    assert result.summary.commands == 1 and result.summary.rejected == 2
    dte = [deserialize(d, MsgType.FLOAT64).data for _, _, d in messages(result.path, ('/dte',))]
    assert dte[-1] == pytest.approx(static_te(kind, TORQUE), rel=0.01)


def test_the_reader_takes_joint_commands_by_the_configured_kind(tmp_path):
    """``pinion_joint`` drives the single pinion; for the three-pinion reader it is a foreign joint."""
    path = tmp_path / 'single'
    with BagWriter(path, Storage.MCAP) as bag:
        conn = bag.add_topic('/joint_commands', MsgType.JOINT_STATE)
        bag.write(conn, 0, serialize(joint_state(0, ('pinion_joint',), [], [], [5.0]), MsgType.JOINT_STATE))
    single = read_bag(path, BagTopics(), mechanism=build_mechanism(config_of('single_pinion')))
    assert [(c.kind.value, c.value) for c in single.commands] == [('torque', 5.0)] and not single.rejected
    three = read_bag(path, BagTopics())
    assert not three.commands and 'pinion_joint' in three.rejected[0].reason


def test_a_preload_profile_is_refused_for_a_kind_without_preload(tmp_path, capsys):
    path = tmp_path / 'preload.yaml'
    path.write_text(yaml.safe_dump({'duration': 0.01, 'preload': [{'type': 'step', 'time': 0.0, 'value': 1.0}]}))
    line = refusal(['simulate', '--scenario', str(path), '--bag', str(tmp_path / 'b'), *sets('single_pinion')],
                   capsys)
    assert 'no preload channel' in line and not (tmp_path / 'b').exists()


def test_a_split_pinion_preload_profile_acts_on_its_spring(tmp_path):
    """The preload topic of the split pinion is its spring torque T_p [N m]: a step to 30 N m replays
    (the preload command in the bag is in N m, accepted by the node's bound [0, max_torque])."""
    path = tmp_path / 'preload.yaml'
    path.write_text(yaml.safe_dump({'duration': 0.03, 'torque': [{'type': 'step', 'time': 0.0, 'value': TORQUE}],
                                    'preload': [{'type': 'step', 'time': 0.002, 'value': 30.0}]}))
    out = tmp_path / 'b'
    assert main(['simulate', '--scenario', str(path), '--bag', str(out), *sets('split_pinion')]) == 0
    values = [deserialize(d, MsgType.FLOAT64).data for _, _, d in messages(out, ('/preload',))]
    assert values[-1] == 30.0
    ms = last(out, '/mesh_states', MsgType.JOINT_STATE)
    # MODEL.md (split pinion, clamped): F_a - F_b = T/R whatever T_p; F_a + F_b shifts with T_p.
    from test_node_mechanisms import split_clamped

    expected = split_clamped(TORQUE, 30.0)
    np.testing.assert_allclose(list(ms.effort), [expected['F_a'], expected['F_b']], rtol=0.01)
