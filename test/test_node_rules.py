"""The node's ROS-free rules: one command rule, the command timeout, start-up helpers."""

from __future__ import annotations

import contextlib
import math
import sys

import pytest

from antibacklash_ros.config import ConfigError, load_config
from antibacklash_ros.config.schema import InputConfig, check_command
from antibacklash_ros.node import startup
from antibacklash_ros.node.commands import (
    CommandError,
    CommandLimits,
    CommandTimeout,
    Inputs,
    check_preload,
    check_rack_force,
    check_torque,
    inputs_in_force,
)

LIMITS = CommandLimits(max_torque=1000.0, max_preload=1e-4, max_rack_force=1e5)
TOPIC_CHECKS = {'torque': check_torque, 'preload': check_preload, 'rack_force': check_rack_force}
PARAMETER = {'torque': 'input.torque', 'preload': 'preload.delta1', 'rack_force': 'load.force'}


@pytest.mark.parametrize(('kind', 'value'), [
    ('torque', 1000.0), ('torque', 1000.5), ('torque', -1001.0), ('torque', math.nan),
    ('preload', 1e-4), ('preload', 1.0001e-4), ('preload', 5e-4), ('preload', -1e-12), ('preload', 0.0),
    ('rack_force', 1e5), ('rack_force', -1.5e5), ('rack_force', math.inf),
])
def test_topics_parameters_and_files_share_one_rule(kind, value):
    """The issue: preload.delta1 = 5e-4 was accepted as a parameter and refused on /preload.

    The expected verdict is the bound itself (independent of the code): |T| <= 1000 N m,
    0 <= delta1 <= 1e-4 m, |F| <= 1e5 N, finite.
    """
    bound = {'torque': lambda v: abs(v) <= 1000.0, 'preload': lambda v: 0.0 <= v <= 1e-4,
             'rack_force': lambda v: abs(v) <= 1e5}[kind]
    accepted = math.isfinite(value) and bound(value)
    with contextlib.nullcontext() if accepted else pytest.raises(CommandError):
        assert TOPIC_CHECKS[kind](value, LIMITS) == value
    with contextlib.nullcontext() if accepted else pytest.raises(ConfigError):
        check_command(kind, value, InputConfig(), PARAMETER[kind])
    if not math.isfinite(value):
        return  # the field's range refuses it already
    overrides = [f'{PARAMETER[kind]}={value!r}']
    if accepted:
        config = load_config(overrides=overrides)
        assert Inputs.from_config(config).as_tuple()[('torque', 'rack_force', 'preload').index(kind)] == value
    else:
        with pytest.raises(ConfigError, match=PARAMETER[kind].replace('.', r'\.')):
            load_config(overrides=overrides)


def test_bounds_follow_the_configured_limits():
    tight = InputConfig(max_preload=1e-6)
    with pytest.raises(ConfigError, match=r'allowed \[0, 1e-06\] m \(input.max_preload\)'):
        check_command('preload', 2e-6, tight, 'preload.delta1')
    with pytest.raises(ConfigError, match='preload.delta1'):
        load_config(overrides=['input.max_preload=1e-6'])  # the default delta1 = 2 um is above it


def test_timeout_rule():
    rule = CommandTimeout(100_000_000)  # 0.1 s
    assert not rule.expired(0, 100_000_000) and rule.expired(0, 100_000_001)
    assert not CommandTimeout(0).expired(0, 10**18)  # off
    # stamped: from the stamp, never later than the receipt; unstamped (0): from the receipt
    assert rule.command_time(stamp_ns=5_000, received_ns=9_000) == 5_000
    assert rule.command_time(stamp_ns=50_000, received_ns=9_000) == 9_000
    assert rule.command_time(stamp_ns=0, received_ns=9_000) == 9_000
    assert rule.stale(stamp_ns=1, received_ns=100_000_002) and not rule.stale(1, 100_000_001)
    assert not rule.stale(0, 10**18) and not CommandTimeout(0).stale(1, 10**18)


def test_inputs_in_force_go_safe_on_expiry_and_keep_the_preload():
    commanded = Inputs(torque=24.0, rack_force=-500.0, preload=3e-6)
    rule = CommandTimeout(10)
    assert inputs_in_force(commanded, last_ns=100, now_ns=110, rule=rule) == commanded
    assert inputs_in_force(commanded, 100, 111, rule) == Inputs(0.0, 0.0, 3e-6)
    assert commanded.as_tuple() == (24.0, -500.0, 3e-6)  # the order of applied_commands


def test_timeout_from_the_configuration():
    config = load_config(overrides=['input.command_timeout=0.25'])
    assert CommandTimeout.from_config(config).timeout_ns == 250_000_000
    assert Inputs.from_config(config) == Inputs(24.0, 0.0, 2e-6)


@pytest.mark.parametrize(('step', 'ok'), [(1e-5, True), (2.5e-6, True), (1e-9, True), (1.5e-9, False),
                                           (1e-5 / 3, False)])
def test_time_step_is_whole_nanoseconds(step, ok):
    overrides = [f'integrator.time_step={step!r}', 'simulation.output_interval=1e-4']
    if ok:
        assert load_config(overrides=overrides).integrator.time_step_ns == round(step * 1e9)
    else:
        with pytest.raises(ConfigError, match='whole number of nanoseconds'):
            load_config(overrides=overrides)


@pytest.mark.parametrize(('period', 'ok'), [(0.0, True), (0.1, True), (2.0, True), (1e-9, False), (0.09, False)])
def test_status_period_is_off_or_at_least_a_tenth_of_a_second(period, ok):
    overrides = [f'node.status_period={period!r}']
    if ok:
        load_config(overrides=overrides)
    else:
        with pytest.raises(ConfigError, match='node.status_period'):
            load_config(overrides=overrides)


def test_command_line_parameters():
    args = ['prog', '-p', 'not.ros:=1', '--ros-args', '-p', 'pinion.mass:=heavy', '--params-file', 'f.yaml',
            '-r', '__ns:=/a', '--param', 'twin:node.publish_rate:=200', '--', 'x', '-p', 'after:=2',
            '--ros-args', '-p', 'topics.torque:=bad name']
    assert startup.command_line_parameters(args) == [
        ('pinion.mass', 'heavy'), ('twin:node.publish_rate', '200'), ('topics.torque', 'bad name')]


def test_compile_notice_follows_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(tmp_path))
    monkeypatch.setattr(startup, '__file__', str(tmp_path / 'pkg' / 'node' / 'startup.py'))
    assert not startup.integrator_cached()
    assert f'about {startup.COMPILE_SECONDS} s' in startup.warm_up_notice(False)
    (tmp_path / 'deep' / 'path').mkdir(parents=True)
    tag = f'py{sys.version_info.major}{sys.version_info.minor}'
    (tmp_path / 'deep' / 'path' / f'kernel.run-323.{tag}.nbi').write_bytes(b'')
    assert startup.integrator_cached()
    assert 'cached' in startup.warm_up_notice(True)
    assert len(startup.warm_up_notice(False).splitlines()) == len(startup.warm_up_notice(True).splitlines()) == 1



def test_serve_raises_the_tick_threads_failure_and_ends_with_ros(monkeypatch):
    """The twin's executor takes no guard condition: serve() looks at the tick thread's failure
    between waits and raises it there (run() then exits 1), and returns when ROS shuts down."""
    from antibacklash_ros.node import twin_node

    class Node:
        failure = None
        context = None

    node, waits, up = Node(), [], [True]

    class Executor:
        def spin_once(self, timeout_sec):
            waits.append(timeout_sec)
            if len(waits) == 3:
                node.failure = RuntimeError('tick failed')

    monkeypatch.setattr(twin_node.rclpy, 'ok', lambda context=None: up[0])
    with pytest.raises(RuntimeError, match='tick failed'):
        twin_node.serve(Executor(), node)
    assert waits == [twin_node.FAILURE_POLL] * 3
    node.failure, waits[:] = None, []
    up[0] = False
    twin_node.serve(Executor(), node)  # ROS is down: nothing to serve
    assert waits == []
