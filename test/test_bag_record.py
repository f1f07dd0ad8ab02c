"""``antibacklash bag record`` on real DDS: the live node recorded, replayed, compared.

The recorder and the twin run as child processes in this run's private ROS
domain (``conftest.py``); a probe publishes a torque step. Stopping is by
SIGINT, as Ctrl-C; the bag must then be complete and readable.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from bag_support import GOLDEN_CONFIG, REPO, record_live, steady_te

from antibacklash_ros.bag.compare import Tolerance, Tolerances, compare
from antibacklash_ros.bag.reader import read_bag
from antibacklash_ros.bag.replay import CommandTiming, resolve_origin
from antibacklash_ros.bag.run import replay_bag
from antibacklash_ros.bag.topics import BagTopics, Role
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
    for role in (Role.JOINT_STATES, Role.DTE, Role.MESH_STATES, Role.CONTACT):
        assert bag.counts[topics.name(role)] >= 20, (role, bag.counts)
    assert not list(live_bag.parent.glob('.live.partial-*'))
    assert bag.dte.values[-1] == pytest.approx(steady_te(24.0), rel=1e-3)


def test_replay_at_tick_boundaries_reproduces_the_node(live_bag, config, tmp_path):
    """Bit for bit, unless the command's delivery raced a tick (then one tick off: at most one
    sample differs by up to the step, and the state agrees again once the transient decays)."""
    topics = BagTopics.from_config(config)
    recorded = read_bag(live_bag, topics)
    out = replay_bag(live_bag, tmp_path / 'replayed', config, topics, timing=CommandTiming.TICKS).path
    result = compare(recorded, read_bag(out, topics), resolve_origin(recorded, 'auto'),
                     Tolerances(*(Tolerance(1e-12, 1e-12),) * 3))
    assert all(s.samples >= 20 for s in result.signals)
    dte = next(a for a in result.aligned if a.name == 'dte')
    error = np.abs(dte.recorded - dte.replayed)
    assert result.passed or (np.count_nonzero(error > 1e-9) <= 1
                             and error.max() <= 1.05 * abs(steady_te(24.0))), result.report()


def test_replay_at_recorded_times_is_within_one_tick(live_bag, config, tmp_path):
    """Up to one tick late: only the samples around the step may differ, by at most the step."""
    topics = BagTopics.from_config(config)
    recorded = read_bag(live_bag, topics)
    out = replay_bag(live_bag, tmp_path / 'replayed', config, topics).path
    result = compare(recorded, read_bag(out, topics), resolve_origin(recorded, 'auto'))
    dte = next(a for a in result.aligned if a.name == 'dte')
    error = np.abs(dte.recorded - dte.replayed)
    assert error.max() <= 1.05 * abs(steady_te(24.0))
    assert np.count_nonzero(error > 1e-9) <= 3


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
