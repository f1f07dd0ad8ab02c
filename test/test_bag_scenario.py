"""Scenario files: profiles, sampling into commands, validation, and bags of a run."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from bag_support import GOLDEN_CONFIG, SCENARIO, steady_te

from antibacklash_ros.bag.reader import CommandKind, read_bag
from antibacklash_ros.bag.run import replay_bag, simulate_to_bag
from antibacklash_ros.bag.scenario import ScenarioError, load_scenario, scenario_from_mapping
from antibacklash_ros.bag.topics import BagTopics
from antibacklash_ros.bag.writer import Storage
from antibacklash_ros.cli.main import main
from antibacklash_ros.config import load_config


@pytest.fixture(scope='module')
def config():
    return load_config(GOLDEN_CONFIG)


def torque_at(data, times, default=0.0):
    scenario = scenario_from_mapping({'duration': 1.0, 'torque': data})
    return scenario.profiles[CommandKind.TORQUE].evaluate(np.asarray(times, float), default)


def test_step_holds_its_value():
    np.testing.assert_allclose(torque_at([{'type': 'step', 'time': 0.1, 'value': 5.0}], [0.0, 0.1, 0.9]),
                               [0.0, 5.0, 5.0])


def test_ramp_starts_from_the_held_value_and_reverses():
    data = {'initial': 24.0, 'segments': [{'type': 'ramp', 'start': 0.2, 'end': 0.4, 'to': -24.0}]}
    np.testing.assert_allclose(torque_at(data, [0.1, 0.2, 0.3, 0.4, 0.5]), [24, 24, 0, -24, -24],
                               atol=1e-12)


def test_sine_about_zero_reverses_and_holds_its_last_value():
    seg = {'type': 'sine', 'start': 0.0, 'end': 0.3, 'amplitude': 2.0, 'frequency': 5.0}
    values = torque_at([seg], [0.05, 0.15, 0.3, 0.6])
    np.testing.assert_allclose(values, [2.0, -2.0, 2 * math.sin(2 * math.pi * 1.5), 2 * math.sin(2 * math.pi * 1.5)],
                               atol=1e-12)


def test_commands_are_sent_where_the_value_changes(config):
    scenario = scenario_from_mapping({'duration': 0.1, 'rate': 100,
                                      'torque': [{'type': 'step', 'time': 0.05, 'value': 3.0}]})
    commands = scenario.commands(config, BagTopics())
    assert [(c.timestamp, c.value, c.topic) for c in commands] == [(0, 0.0, '/torque'),
                                                                   (50_000_000, 3.0, '/torque')]


BAD = [
    ({}, 'duration: missing'),
    ({'duration': 1}, 'no profile'),
    ({'duration': -1, 'torque': []}, 'duration = -1'),
    ({'duration': 1, 'speed': []}, 'speed: unknown field'),
    ({'duration': 1, 'torque': [{'type': 'jump'}]}, "torque.segments[0].type = 'jump'"),
    ({'duration': 1, 'torque': [{'type': 'step', 'time': 0.1}]}, 'step needs value'),
    ({'duration': 1, 'torque': [{'type': 'ramp', 'start': 0.5, 'end': 0.2, 'to': 1}]}, 'need 0 <= start < end'),
    ({'duration': 1, 'torque': [{'type': 'sine', 'start': 0, 'end': 1, 'amplitude': 1, 'frequency': 0}]},
     'frequency = 0'),
    ({'duration': 1, 'preload': [{'type': 'step', 'time': 0.1, 'value': 'big'}]}, "value = 'big'"),
    ({'duration': 1, 'torque': [{'type': 'ramp', 'start': 0, 'end': 0.5, 'to': 1},
                                {'type': 'step', 'time': 0.4, 'value': 2}]}, 'before the previous segment ends'),
    ({'duration': 1, 'torque': [{'type': 'step', 'time': 0.1, 'value': 1, 'speed': 2}]},
     'segments[0].speed: unknown field'),
]


@pytest.mark.parametrize(('data', 'message'), BAD)
def test_invalid_scenarios_are_named(data, message):
    with pytest.raises(ScenarioError, match=None) as info:
        scenario_from_mapping(data)
    assert message in str(info.value)


def test_out_of_bounds_profile_is_rejected(config):
    scenario = scenario_from_mapping({'duration': 0.1, 'torque': [{'type': 'step', 'time': 0, 'value': 5000.0}]})
    with pytest.raises(ScenarioError, match='out of the configured bounds'):
        scenario.commands(config, BagTopics())


def test_bad_file_names_the_file(tmp_path):
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump({'duration': 1}))
    with pytest.raises(ScenarioError, match=f'{path}: no profile'):
        load_scenario(path)
    with pytest.raises(ScenarioError, match='cannot read scenario'):
        load_scenario(tmp_path / 'missing.yaml')


@pytest.mark.parametrize('storage', list(Storage))
def test_a_run_bag_replays_to_itself(tmp_path, storage, config):
    """The bag of a run holds the commands that drove it: its replay is the same bytes."""
    topics = BagTopics.from_config(config)
    scenario = scenario_from_mapping({'duration': 0.12, 'rate': 500, 'torque': {'initial': 0.0, 'segments': [
        {'type': 'step', 'time': 0.01, 'value': 12.0}]}})
    run = simulate_to_bag(scenario, tmp_path / 'run', config, topics, storage=storage)
    again = replay_bag(run.path, tmp_path / 'again', config, topics, storage=storage)
    a, b = read_bag(run.path, topics), read_bag(again.path, topics)
    np.testing.assert_array_equal(a.joint_states.values, b.joint_states.values)
    np.testing.assert_array_equal(a.dte.values, b.dte.values)
    np.testing.assert_array_equal(a.dte.times, b.dte.times)
    assert a.dte.values[-1] == pytest.approx(steady_te(12.0), rel=1e-3)


def test_simulate_hook_writes_a_bag(tmp_path, capsys):
    argv = ['simulate', '--scenario', str(SCENARIO), '--bag', str(tmp_path / 'run'), '--storage', 'mcap',
            '--config', str(GOLDEN_CONFIG)]
    assert main(argv) == 0
    assert (tmp_path / 'run' / 'run.mcap').exists()
    assert 'samples' in capsys.readouterr().out


TORQUE_ONLY = {'duration': 0.06, 'rate': 400, 'torque': {'initial': 0.0, 'segments': [
    {'type': 'step', 'time': 0.005, 'value': 20.0},
    {'type': 'sine', 'start': 0.02, 'end': 0.05, 'amplitude': 16.0, 'frequency': 50.0}]}}


def _csv(path):
    return np.genfromtxt(path, delimiter=',', names=True)


def test_the_csv_run_of_a_scenario_is_the_run_its_bag_holds(tmp_path, config):
    """``simulate --scenario`` without ``--bag`` runs the scenario's duration (it ran
    simulation.duration) on its commands, sampled at its rate and held from the step a replay
    applies them at (it evaluated the profile at every step): its TE is the bag's DTE at the
    bag's sample times, and its last row the scenario's end."""
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump(TORQUE_ONLY))
    common = ['--config', str(GOLDEN_CONFIG), '--scenario', str(path)]
    assert main(['simulate', *common, '--out', str(tmp_path / 'run.csv'), '--interval', '2.5e-3']) == 0
    assert main(['simulate', *common, '--bag', str(tmp_path / 'bag')]) == 0
    rows = _csv(tmp_path / 'run.csv')
    assert rows['t'][-1] == pytest.approx(0.06, abs=1e-12)
    dte = read_bag(tmp_path / 'bag', BagTopics.from_config(config)).dte
    t_bag = (dte.times - dte.times[0]) / 1e9
    np.testing.assert_allclose(t_bag, rows['t'], atol=1e-12)
    np.testing.assert_allclose(dte.values, rows['te'], rtol=0, atol=1e-15)
    # not vacuous: the torque moved the TE through the run
    assert np.ptp(rows['te']) > 1e-6


def test_the_duration_option_shortens_a_scenario_run_and_its_bag(tmp_path, config):
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump(TORQUE_ONLY))
    common = ['--config', str(GOLDEN_CONFIG), '--scenario', str(path), '--duration', '0.05']
    assert main(['simulate', *common, '--out', str(tmp_path / 'run.csv')]) == 0
    assert main(['simulate', *common, '--bag', str(tmp_path / 'bag')]) == 0
    assert _csv(tmp_path / 'run.csv')['t'][-1] == pytest.approx(0.05, abs=1e-12)
    dte = read_bag(tmp_path / 'bag', BagTopics.from_config(config)).dte
    assert (dte.times[-1] - dte.times[0]) / 1e9 == pytest.approx(0.05, abs=1e-9)


@pytest.mark.parametrize(('extra', 'named'), [
    (['--bag', 'B', '--out', 'x.csv'], ['--out']),
    (['--bag', 'B', '--plot', 'x.png', '--interval', '1e-3'], ['--plot', '--interval']),
    (['--rise-time', '0.01'], ['--rise-time']),
    (['--torque', '5'], ['--torque', 'torque.initial']),  # scenario.yaml sets torque.initial
    (['--storage', 'mcap'], ['--storage', '--bag']),
])
def test_options_a_scenario_run_would_ignore_are_refused(extra, named, tmp_path, capsys, monkeypatch):
    """Each was ignored without a word: the bag run wrote no CSV or plot, the profile replaced the
    rise time, torque.initial the --torque."""
    monkeypatch.chdir(tmp_path)
    scenario = [] if extra[0] == '--storage' else ['--scenario', str(SCENARIO)]
    assert main(['simulate', *scenario, *extra, '--config', str(GOLDEN_CONFIG)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('antibacklash simulate: error: '), err
    for word in named:
        assert word in err[0]
    assert not list(tmp_path.iterdir())  # nothing written


def test_a_torque_is_the_start_of_a_scenario_without_an_initial_value(tmp_path, config):
    """Without torque.initial, --torque is the torque until the first segment (not refused)."""
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump({'duration': 0.03, 'torque': [{'type': 'step', 'time': 0.02, 'value': 0.0}]}))
    assert main(['simulate', '--config', str(GOLDEN_CONFIG), '--scenario', str(path), '--torque', '12',
                 '--out', str(tmp_path / 'r.csv'), '--interval', '1e-3']) == 0
    rows = _csv(tmp_path / 'r.csv')
    assert rows['te'][rows['t'] == pytest.approx(0.019)] == pytest.approx(steady_te(12.0), rel=0.05)


def test_exponents_without_a_dot_are_numbers(tmp_path):
    """``value: 3e-6`` and ``duration: 5e-1`` are numbers, as in the configuration files (they
    were refused as 'expected a finite number': YAML 1.1 text)."""
    path = tmp_path / 's.yaml'
    path.write_text('duration: 5e-1\nrate: 2e2\npreload:\n  - {type: step, time: 1e-1, value: 3e-6}\n')
    scenario = load_scenario(path)
    assert (scenario.duration, scenario.rate) == (0.5, 200.0)
    (profile,) = scenario.profiles.values()
    np.testing.assert_array_equal(profile.evaluate(np.array([0.05, 0.2]), 2e-6), [2e-6, 3e-6])


def test_a_sine_above_half_the_rate_is_refused(config):
    """A 100 Hz sine sampled at 50 Hz became commands of about 1e-14 N m (aliased to nothing)."""
    scenario = scenario_from_mapping({'duration': 0.2, 'rate': 50, 'torque': [
        {'type': 'sine', 'start': 0.0, 'end': 0.2, 'amplitude': 10.0, 'frequency': 100.0}]})
    with pytest.raises(ScenarioError, match=r'torque.segments\[0\]: a sine of 100 Hz sampled at 50 Hz.*25 Hz'):
        scenario.commands(config, BagTopics.from_config(config))
    ok = scenario_from_mapping({'duration': 0.2, 'rate': 250, 'torque': [
        {'type': 'sine', 'start': 0.0, 'end': 0.2, 'amplitude': 10.0, 'frequency': 100.0}]})
    assert max(abs(c.value) for c in ok.commands(config, BagTopics.from_config(config))) > 5.0


def test_a_segment_after_the_end_is_refused():
    """A step at 5 s in a scenario of 0.1 s was dropped without a word."""
    with pytest.raises(ScenarioError, match=r'torque.segments\[1\]: starts at 5 s, at or after the end'):
        scenario_from_mapping({'duration': 0.1, 'torque': [{'type': 'step', 'time': 0.05, 'value': 1.0},
                                                           {'type': 'step', 'time': 5.0, 'value': 2.0}]})
