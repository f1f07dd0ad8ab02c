"""Bad bags: a clear one-line error, a non-zero exit, and nothing half-written left behind."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from bag_support import DATA, GOLDEN_CONFIG

from antibacklash_ros.bag.errors import BagError
from antibacklash_ros.bag.messages import float64, joint_state, serialize
from antibacklash_ros.bag.reader import read_bag
from antibacklash_ros.bag.run import replay_bag
from antibacklash_ros.bag.topics import BagTopics, MsgType
from antibacklash_ros.bag.writer import BagWriter, Storage
from antibacklash_ros.cli.main import main
from antibacklash_ros.config import load_config

TOPICS = BagTopics()


def write_bag(path, entries, storage=Storage.SQLITE3):
    """Write (topic, msgtype, timestamp, data) entries."""
    with BagWriter(path, storage) as bag:
        conns = {}
        for topic, msgtype, timestamp, data in entries:
            if topic not in conns:
                conns[topic] = bag.add_topic(topic, msgtype)
            bag.write(conns[topic], timestamp, data)
    return path


def torque(t_ns, value=1.0):
    return ('/torque', MsgType.FLOAT64, t_ns, serialize(float64(value), MsgType.FLOAT64))


def joint_command(t_ns, stamp_ns):
    msg = joint_state(stamp_ns, ('pinion1_joint',), np.zeros(0), np.zeros(0), np.array([1.0]))
    return ('/joint_commands', MsgType.JOINT_STATE, t_ns, serialize(msg, MsgType.JOINT_STATE))


def truncated_db3(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(DATA / 'offline_sqlite3', bag)
    db = bag / 'offline_sqlite3.db3'
    db.write_bytes(db.read_bytes()[: db.stat().st_size // 3])
    return bag


def corrupt_mcap(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(DATA / 'offline_mcap', bag)
    mcap = bag / 'offline_mcap.mcap'
    data = bytearray(mcap.read_bytes())
    data[200:4000] = b'\xff' * 3800
    mcap.write_bytes(bytes(data[: len(data) // 2]))
    return bag


def no_metadata(tmp_path):
    bag = tmp_path / 'bag'
    shutil.copytree(DATA / 'offline_sqlite3', bag)
    (bag / 'metadata.yaml').unlink()
    return bag


def not_a_bag(tmp_path):
    path = tmp_path / 'notes.txt'
    path.write_text('hello')
    return path


def other_topics(tmp_path):
    return write_bag(tmp_path / 'bag', [('/chatter', MsgType.FLOAT64, 1, serialize(float64(1), MsgType.FLOAT64))])


def wrong_type(tmp_path):
    msg = joint_state(0, ('a',), np.zeros(1), np.zeros(1), np.zeros(1))
    return write_bag(tmp_path / 'bag', [('/torque', MsgType.JOINT_STATE, 1, serialize(msg, MsgType.JOINT_STATE))])


def stamps_backwards(tmp_path):
    return write_bag(tmp_path / 'bag', [joint_command(10, 5_000), joint_command(20, 4_000)], Storage.MCAP)


CASES = {
    'missing': (lambda tmp_path: tmp_path / 'nothing', 'no such bag'),
    'not a bag': (not_a_bag, 'cannot read bag'),
    'no metadata': (no_metadata, 'cannot read bag'),
    'truncated db3': (truncated_db3, 'cannot read bag'),
    'corrupt mcap': (corrupt_mcap, 'cannot read bag'),
    'no expected topics': (other_topics, 'none of the topics'),
    'wrong type': (wrong_type, 'has type sensor_msgs/msg/JointState, expected std_msgs/msg/Float64'),
    'stamps backwards': (stamps_backwards, 'go back in time on /joint_commands'),
}


@pytest.mark.parametrize('case', CASES)
def test_bad_bag_is_a_clear_error(tmp_path, case):
    make, text = CASES[case]
    with pytest.raises(BagError, match=text) as info:
        replay_bag(make(tmp_path), tmp_path / 'out', load_config(None), TOPICS)
    assert '\n' not in str(info.value)
    assert not (tmp_path / 'out').exists()
    assert not list(tmp_path.glob('.out.partial-*'))


@pytest.mark.parametrize('case', CASES)
def test_bad_bag_exits_2_with_one_line(tmp_path, case, capsys):
    make, text = CASES[case]
    status = main(['bag', 'replay', str(make(tmp_path)), '--out', str(tmp_path / 'out')])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert err.startswith('antibacklash bag: error:') and text in err and '\n' not in err
    assert not (tmp_path / 'out').exists()


def test_compare_without_recorded_outputs_exits_2(tmp_path, capsys):
    bag = write_bag(tmp_path / 'bag', [torque(10), torque(2_000_000)])
    assert main(['bag', 'compare', str(bag)]) == 2
    assert 'no topic /joint_states' in capsys.readouterr().err


def test_existing_target_is_not_overwritten(tmp_path):
    (tmp_path / 'out').mkdir()
    (tmp_path / 'out' / 'keep').write_text('x')
    with pytest.raises(BagError, match='exists already'):
        replay_bag(DATA / 'offline_mcap', tmp_path / 'out', load_config(GOLDEN_CONFIG), TOPICS)
    assert (tmp_path / 'out' / 'keep').read_text() == 'x'


@pytest.mark.parametrize('storage', list(Storage))
def test_failure_while_writing_leaves_nothing(tmp_path, storage):
    with pytest.raises(RuntimeError), BagWriter(tmp_path / 'out', storage) as bag:
        conn = bag.add_topic('/dte', MsgType.FLOAT64)
        bag.write(conn, 1, serialize(float64(1.0), MsgType.FLOAT64))
        raise RuntimeError('simulated failure')
    assert list(tmp_path.iterdir()) == []


def test_divergence_leaves_nothing(tmp_path, capsys):
    """RK4 at 0.1 ms is far beyond the stability limit of the 10-19 kHz mesh modes."""
    status = main(['bag', 'replay', str(DATA / 'offline_mcap'), '--out', str(tmp_path / 'out'),
                   '--config', str(GOLDEN_CONFIG), '--set', 'integrator.method=rk4',
                   '--set', 'integrator.time_step=1e-4', '--set', 'simulation.output_interval=1e-4'])
    last = capsys.readouterr().err.strip().splitlines()[-1]  # after any progress line
    assert status == 2 and last.startswith('antibacklash bag: error:') and 'non-finite' in last
    assert 'integrator.time_step does not resolve' in last
    assert list(tmp_path.iterdir()) == []


def test_non_finite_command_is_rejected_as_the_node_does(tmp_path):
    """The node refuses a NaN torque and keeps running on the last accepted one; so does the replay."""
    bag = write_bag(tmp_path / 'bag', [torque(10, 5.0), torque(20, float('nan'))])
    result = replay_bag(bag, tmp_path / 'out', load_config(None), TOPICS, tail=0.01)
    assert (result.summary.commands, result.summary.rejected) == (1, 1)


@pytest.mark.parametrize('storage', list(Storage))
def test_bag_written_reads_back(tmp_path, storage):
    bag = write_bag(tmp_path / 'bag', [torque(10), torque(30, 2.0)], storage)
    contents = read_bag(bag, TOPICS)
    assert [(c.timestamp, c.value) for c in contents.commands] == [(10, 1.0), (30, 2.0)]
    assert contents.storage == storage.value
