"""``antibacklash bag``: exit statuses, reports, plots and topic overrides."""

from __future__ import annotations

import json

import pytest
from bag_support import DATA, GOLDEN_CONFIG

from antibacklash_ros.bag.run import simulate_to_bag
from antibacklash_ros.bag.scenario import scenario_from_mapping
from antibacklash_ros.bag.topics import BagTopics, resolve
from antibacklash_ros.cli.main import main
from antibacklash_ros.config import load_config

CFG = ['--config', str(GOLDEN_CONFIG)]


def test_replay_writes_a_bag(tmp_path, capsys):
    out = tmp_path / 'replayed'
    assert main(['bag', 'replay', str(DATA / 'offline_sqlite3'), '--out', str(out), '--storage', 'mcap', *CFG]) == 0
    assert (out / 'metadata.yaml').exists() and (out / 'replayed.mcap').exists()
    assert 'commands applied' in capsys.readouterr().out


def test_compare_passes_with_json_and_plot(tmp_path, capsys):
    plot = tmp_path / 'cmp.png'
    assert main(['bag', 'compare', str(DATA / 'offline_mcap'), '--json', '--plot', str(plot), *CFG]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report['passed'] and len(report['signals']) == 5
    assert plot.stat().st_size > 10_000


def test_compare_of_two_bags(tmp_path, capsys):
    assert main(['bag', 'compare', str(DATA / 'offline_sqlite3'), str(DATA / 'offline_mcap'), *CFG]) == 0
    assert capsys.readouterr().out.strip().endswith('PASS')


def test_compare_fails_with_exit_1_when_the_physics_differs(capsys):
    status = main(['bag', 'compare', str(DATA / 'offline_mcap'), *CFG, '--set', 'stiffness.rack_pinion.mean=5.8e8'])
    out = capsys.readouterr().out
    assert status == 1 and out.strip().endswith('FAIL')


def test_loose_tolerances_pass(capsys):
    status = main(['bag', 'compare', str(DATA / 'offline_mcap'), *CFG, '--set', 'stiffness.rack_pinion.mean=5.8e8',
                   '--max-dte', '1e-6', '--rms-dte', '1e-6', '--max-rack', '1e-6', '--rms-rack', '1e-6',
                   '--max-angle', '1e-3', '--rms-angle', '1e-3'])
    assert status == 0, capsys.readouterr().out


def test_topics_under_other_names(tmp_path, capsys):
    config = load_config(GOLDEN_CONFIG)
    topics = BagTopics.from_config(config, '/machine', {'torque': '/motor/torque'})
    assert topics.torque == '/motor/torque' and topics.joint_states == '/machine/joint_states'
    scenario = scenario_from_mapping({'duration': 0.05, 'rate': 200, 'torque': [
        {'type': 'step', 'time': 0.01, 'value': 5.0}]})
    bag = simulate_to_bag(scenario, tmp_path / 'machine', config, topics).path
    assert main(['bag', 'replay', str(bag), '--out', str(tmp_path / 'a'), *CFG]) == 2
    assert 'none of the topics /torque' in capsys.readouterr().err
    assert main(['bag', 'compare', str(bag), *CFG, '--namespace', 'machine', '--topic', 'torque=/motor/torque']) == 0


@pytest.mark.parametrize(('name', 'namespace', 'expected'), [
    ('dte', '', '/dte'), ('dte', 'twin', '/twin/dte'), ('dte', '/a/b/', '/a/b/dte'), ('/x/dte', '/twin', '/x/dte'),
])
def test_resolve(name, namespace, expected):
    assert resolve(name, namespace) == expected


def test_bad_option_exits_2(capsys):
    assert main(['bag', 'replay', str(DATA / 'offline_mcap'), '--origin', 'yesterday']) == 2
    assert '--origin' in capsys.readouterr().err
