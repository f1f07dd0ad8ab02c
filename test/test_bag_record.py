"""``antibacklash bag record`` on real DDS: the live node recorded, replayed, compared.

The recorder and the twin run as child processes in this run's private ROS
domain (``conftest.py``); a probe publishes a torque step. Stopping is by
SIGINT, as Ctrl-C; the bag must then be complete and readable.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from bag_support import GOLDEN_CONFIG, REPO, record_live, steady_te

from antibacklash_ros.bag.compare import Tolerance, Tolerances, compare
from antibacklash_ros.bag.reader import read_bag
from antibacklash_ros.bag.replay import resolve_origin
from antibacklash_ros.bag.run import replay_bag
from antibacklash_ros.bag.topics import BagTopics, Role
from antibacklash_ros.cli.main import main
from antibacklash_ros.config import load_config


@pytest.fixture(scope='module')
def live_bag(tmp_path_factory):
    """A bag recorded in MCAP from the live node: torque 0 -> 24 N m."""
    tmp = tmp_path_factory.mktemp('live')
    record_live(tmp / 'live', 'mcap', torques=(24.0,), ticks_between=40)
    return tmp / 'live'


@pytest.fixture(scope='module')
def config():
    return load_config(GOLDEN_CONFIG)


def test_recorded_bag_is_complete(live_bag, config):
    topics = BagTopics.from_config(config)
    bag = read_bag(live_bag, topics)
    assert bag.storage == 'mcap'
    assert [c.value for c in bag.commands] == [24.0]
    for role in (Role.JOINT_STATES, Role.DTE, Role.MESH_STATES, Role.CONTACT, Role.SIM_TIME):
        assert bag.counts[topics.name(role)] >= 20, (role, bag.counts)
    # The inputs at start, then the step: what the node applied, whether or not the recorder
    # matched before its first tick (applied_commands is latched).
    assert [row[0] for row in bag.applied.inputs] == [0.0, 24.0]
    assert not list(live_bag.parent.glob('.live.partial-*'))
    assert bag.dte.values[-1] == pytest.approx(steady_te(24.0), rel=1e-3)


def test_replay_reproduces_the_node(live_bag, config, tmp_path):
    """The node says what it applied and at which step (applied_commands, sim_time): the replay
    takes each input at its step, every sample compared. Bit for bit when the recorder heard the
    node's first tick (as in the golden live bag); when discovery lagged and the recording starts
    later, the integrator's tables of the unrecorded start may differ: rounding level."""
    topics = BagTopics.from_config(config)
    recorded = read_bag(live_bag, topics)
    assert recorded.has_timebase
    out = replay_bag(live_bag, tmp_path / 'replayed', config, topics).path
    # A first tick takes at most node.max_backlog of simulated time.
    from_start = recorded.sim_time.values[0] <= config.node.max_backlog * 1e9
    tol = Tolerances(*(Tolerance(0.0, 0.0),) * 3) if from_start else Tolerances(
        Tolerance(1e-10, 1e-10), Tolerance(1e-12, 1e-12), Tolerance(1e-13, 1e-13))
    result = compare(recorded, read_bag(out, topics), resolve_origin(recorded, 'auto'), tol)
    assert result.passed and result.time_axis == 'sim_time', result.report()
    # Each topic's subscription matches on its own: the first ticks of the recording may lack
    # their sim_time (their joint states cannot be placed; the coverage shows it).
    assert all(s.samples >= s.recorded_samples - 3 for s in result.signals), result.report()


def test_bag_compare_passes_at_default_tolerances(live_bag, config, capsys):
    status = main(['bag', 'compare', str(live_bag), '--config', str(GOLDEN_CONFIG)])
    out = capsys.readouterr().out
    assert status == 0, out


def test_duration_stops_cleanly_without_publishers(tmp_path):
    out = tmp_path / 'empty'
    proc = subprocess.run([sys.executable, '-m', 'antibacklash_ros.cli.main', 'bag', 'record', str(out),
                           '--duration', '0.5', '--namespace', 'nobody'],
                          cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    bag = read_bag(out, BagTopics.from_config(load_config(None), 'nobody'))
    assert bag.commands == () and bag.topics_found['/nobody/joint_states'] == 'sensor_msgs/msg/JointState'


def test_existing_target_exits_2(tmp_path):
    (tmp_path / 'bag').mkdir()
    proc = subprocess.run([sys.executable, '-m', 'antibacklash_ros.cli.main', 'bag', 'record', str(tmp_path / 'bag'),
                           '--duration', '0.1'], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and 'exists already' in proc.stderr


def test_second_ctrl_c_while_finishing_keeps_the_bag(tmp_path, monkeypatch):
    """Ctrl-C stopped the recording; another one while the bag is being finished (here sent from
    inside the finishing) must not discard what was recorded."""
    import os
    import signal
    import time

    from antibacklash_ros.bag.record import record
    from antibacklash_ros.bag.writer import BagWriter

    real_close = BagWriter.close
    notes = []

    def close(self):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)  # the signal is handled here, inside the finishing
        real_close(self)

    monkeypatch.setattr(BagWriter, 'close', close)
    result = record(tmp_path / 'bag', BagTopics(), duration=0.3, roles=(Role.DTE,), log=notes.append)
    assert result.path.exists() and not list(tmp_path.glob('.bag.partial-*'))
    assert read_bag(result.path, BagTopics(), (Role.DTE,)).topics_found == {'/dte': 'std_msgs/msg/Float64'}
    assert any('what was recorded is kept' in note for note in notes)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def _record_a_counting_stream(tmp_path, monkeypatch, pause: float):
    """Record ``/dte`` while a probe publishes 0, 1, 2, ... at about 1 kHz (reliable), each round
    of the recorder waiting ``pause`` [s] once messages flow, so that rounds hold several; stopped
    by whatever the caller made interrupt it (30 s at most). Returns the RecordResult."""
    import threading
    import time

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from antibacklash_ros.bag.record import BagRecorder, record

    real_take = BagRecorder.take

    def take(self, timeout):
        if sum(self.counts.values()):  # messages flow: let a few queue up for the next round
            time.sleep(pause)
        real_take(self, timeout)

    monkeypatch.setattr(BagRecorder, 'take', take)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bag_record_probe', context=context)
    pub = node.create_publisher(Float64, '/dte', QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    stop = threading.Event()

    def publish() -> None:
        k = 0
        while not stop.is_set():
            pub.publish(Float64(data=float(k)))
            k += 1
            time.sleep(0.001)

    thread = threading.Thread(target=publish)
    thread.start()
    try:
        return record(tmp_path / 'bag', BagTopics(), duration=30.0, roles=(Role.DTE,))
    finally:
        stop.set()
        thread.join()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_messages_taken_when_ctrl_c_comes_are_written(tmp_path, monkeypatch):
    """The recorder takes a round of messages from DDS and then writes them; a Ctrl-C in between
    (here raised as the first round of five messages or more is about to be written) stops the recording,
    and the messages already taken are in the bag, each once, at their receive times (strictly
    increasing, with the values in the order published)."""
    import numpy as np

    from antibacklash_ros.bag.record import BagRecorder

    real = BagRecorder.write_taken
    interrupted = []

    def write_taken(self):
        if len(self._taken) >= 5 and not interrupted:
            interrupted.append(len(self._taken))
            raise KeyboardInterrupt
        real(self)

    monkeypatch.setattr(BagRecorder, 'write_taken', write_taken)
    result = _record_a_counting_stream(tmp_path, monkeypatch, 0.05)
    assert interrupted and result.duration < 30.0  # stopped by the interrupt
    bag = read_bag(result.path, BagTopics(), (Role.DTE,))
    assert len(bag.dte) == result.counts['/dte'] >= interrupted[0] >= 5
    assert np.all(np.diff(bag.dte.times) > 0) and np.all(np.diff(bag.dte.values) == 1.0)


def test_ctrl_c_while_a_round_is_written_loses_and_repeats_nothing(tmp_path, monkeypatch):
    """A real SIGINT that arrives while the recorder writes a round of messages (here sent from
    inside the write, before the rows go in) stops the recording; the round is in the bag whole,
    each message once: the values published 0, 1, 2, ... are recorded without a gap, and the
    bag's metadata counts what its messages table holds."""
    import os
    import signal
    import sqlite3
    import time

    import numpy as np

    from antibacklash_ros.bag.writer import BagWriter

    real_write_many = BagWriter.write_many
    signalled = []

    def write_many(self, entries):
        if len(entries) >= 5 and not signalled:
            signalled.append(len(entries))
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the signal is handled here, in the middle of the round's write
        real_write_many(self, entries)

    monkeypatch.setattr(BagWriter, 'write_many', write_many)
    result = _record_a_counting_stream(tmp_path, monkeypatch, 0.02)
    assert signalled and result.duration < 30.0  # stopped by the signal
    bag = read_bag(result.path, BagTopics(), (Role.DTE,))
    assert len(bag.dte) == result.counts['/dte'] >= signalled[0] >= 5
    assert np.all(np.diff(bag.dte.values) == 1.0) and np.all(np.diff(bag.dte.times) > 0)
    with sqlite3.connect(next(result.path.glob('*.db3'))) as db:
        rows = db.execute('SELECT COUNT(*) FROM messages').fetchone()[0]
    assert rows == len(bag.dte) and signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.parametrize(('argv', 'words'), [
    (['--namespace', '/1abc'], "token '1abc' starts with a digit"),
    (['--topic', 'torque=bad-name'], "token 'bad-name'"),
    (['--topic', 'torque=/a//b'], 'empty token'),
    (['--topic', 'torque=/'], 'no name after /'),
    (['--topic', 'torque=/x', '--topic', 'preload=/x'], 'topics torque and preload are both /x'),
    (['--roles', 'torque,torque'], 'torque given twice'),
])
def test_record_refuses_bad_names_in_one_line(argv, words, tmp_path, capsys):
    """Each ended in rclpy's or rosbags' traceback (exit 1)."""
    assert main(['bag', 'record', str(tmp_path / 'out'), '--duration', '0.2', *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('antibacklash bag: error: ') and words in err[0], err
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('remap', ['dte=/joint_states', 'sim_time=/dte', 'mesh_states=/joint_states', 'dte=/torque',
                                   'dte=/1abc'])
def test_replay_refuses_a_topic_for_two_roles_or_an_invalid_one(remap, tmp_path, capsys):
    """dte=/joint_states wrote two /joint_states connections of two types (exit 0), mesh_states on
    it a traceback, dte=/torque outputs on a command topic, /1abc a name ROS refuses."""
    from bag_support import DATA

    assert main(['bag', 'replay', str(DATA / 'offline_mcap'), '--config', str(GOLDEN_CONFIG), '--out',
                 str(tmp_path / 'out'), '--topic', remap]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ('both' in err[0] or 'not a valid ROS 2 topic name' in err[0]), err
    assert not (tmp_path / 'out').exists()
