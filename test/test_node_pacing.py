"""The node's ROS-free helpers: real-time pacing (fake clock), command checks, parameter descriptors."""

from __future__ import annotations

import math

import pytest

from antibacklash_ros.config import field_info, iter_fields, load_config
from antibacklash_ros.model.mechanisms.registry import build_mechanism
from antibacklash_ros.node.commands import (
    CommandError,
    CommandLimits,
    check_preload,
    check_rack_force,
    check_torque,
    parse_joint_command,
)
from antibacklash_ros.node.pacing import BUDGET_FRACTION, MAX_CHUNK_PERIODS, Pacer
from antibacklash_ros.node.parameters import coerce, descriptor

LIMITS = CommandLimits(max_torque=1000.0, max_preload=1e-4, max_rack_force=1e5)


@pytest.fixture(scope='module')
def three():
    """The paper's mechanism (constant stiffness: built at once)."""
    return build_mechanism(load_config(overrides=['stiffness.pinion_pinion.model=constant',
                                                  'stiffness.rack_pinion.model=constant']))


class FakeClock:
    """A steady clock the test moves by hand; integrating may take time too."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def make(real_time_factor: float = 1.0, period: float = 1e-3, backlog: float = 0.05):
    clock = FakeClock()
    pacer = Pacer(period, real_time_factor, backlog, clock=clock)
    pacer.start()
    return clock, pacer


@pytest.mark.parametrize('factor', [0.5, 1.0, 3.0])
def test_a_tick_integrates_the_elapsed_time_times_the_factor(factor):
    clock, pacer = make(factor)
    done = []
    for interval in (1e-3, 1.3e-3, 0.7e-3, 2e-3):
        clock.now += interval
        pacer.tick(done.append)
    assert sum(done) == pytest.approx(5e-3 * factor)
    assert pacer.total_overruns == 0


def test_a_late_tick_catches_up_at_most_the_backlog_and_counts_an_overrun():
    clock, pacer = make(backlog=0.05)
    done = []
    clock.now += 0.2
    pacer.tick(done.append)
    assert sum(done) == pytest.approx(0.05, rel=1e-12)
    assert max(done) == pytest.approx(MAX_CHUNK_PERIODS * 1e-3)  # in calls of at most 8 periods
    assert pacer.total_overruns == 1
    assert pacer.total_dropped == pytest.approx(0.15)
    window = pacer.window()
    assert window.overruns == 1 and window.sim_time == pytest.approx(0.05)


@pytest.mark.parametrize('factor', [0.0, 1.0, 4.0])
def test_a_stop_ends_a_long_tick_after_its_current_call(factor):
    """A slow tick (here 0.2 s simulated owed, a second or more of wall time where each step is
    walked) ends after the call it is in when the node stops: SIGTERM waited for all of it."""
    clock, pacer = make(factor, backlog=0.2)
    calls = []

    def advance(duration):
        calls.append(duration)
        clock.now += 2e-4  # integrating takes time (the budget of RTF 0 lasts several calls)

    clock.now += 0.2
    done = pacer.tick(advance, stop=lambda: len(calls) >= 2)
    assert len(calls) == 2 and done == pytest.approx(sum(calls))
    clock.now += 0.2
    calls.clear()
    pacer.tick(advance, stop=lambda: False)
    assert len(calls) > 2  # not stopped: the whole tick


def test_a_usual_tick_is_one_call():
    clock, pacer = make(1.0)
    calls = []
    for _ in range(5):
        clock.now += 1.1e-3
        pacer.tick(calls.append, stop=lambda: True)
    assert calls == pytest.approx([1.1e-3] * 5)


def test_a_restart_owes_nothing_for_the_pause():
    clock, pacer = make()
    clock.now += 10.0
    pacer.start()
    clock.now += 1e-3
    assert pacer.tick(lambda d: None) == pytest.approx(1e-3)
    assert pacer.total_overruns == 0


def test_as_fast_as_possible_fills_the_tick_budget_in_chunks_sized_by_their_speed():
    """A first chunk of one period, then what the rest of the budget holds at the speed the last
    chunk showed: here 1 ms of simulated time costs 0.25 ms of wall time, so after the first
    chunk the remaining 0.75 ms of the period's budget hold 3 ms, and the tick ends there."""
    clock, pacer = make(real_time_factor=0.0, period=1e-3, backlog=0.05)

    def advance(duration):  # each ms of simulated time costs 0.25 ms of wall time
        clock.now += 0.25 * duration
        chunks.append(duration)

    chunks = []
    pacer.tick(advance)
    assert BUDGET_FRACTION == 1.0
    assert chunks == pytest.approx([1e-3, 3e-3])
    assert clock.now - 0.0 == pytest.approx(1e-3)  # the tick spent its budget, no more
    assert pacer.total_overruns == 0


def test_as_fast_as_possible_chunks_stay_between_one_and_the_most_periods():
    """A chunk never exceeds MAX_CHUNK_PERIODS periods however cheap the last one was, and never
    falls below one period however slow: three calls of 1 us (the next would hold a second of
    simulated time: capped), then calls of 0.9 ms (the rest of the budget holds 0.86 ms: one
    period), and the budget is spent."""
    assert MAX_CHUNK_PERIODS == 8
    clock, pacer = make(real_time_factor=0.0, period=1e-3, backlog=0.05)
    costs = iter([1e-6] * 3 + [0.9e-3] * 50)  # wall time of each call: cheap, then slow

    def advance(duration):
        clock.now += next(costs)
        chunks.append(duration)

    chunks = []
    pacer.tick(advance)
    assert chunks == pytest.approx([1e-3, 8e-3, 8e-3, 8e-3, 1e-3])


def test_as_fast_as_possible_stops_at_the_backlog():
    clock, pacer = make(real_time_factor=0.0, period=1e-3, backlog=2.5e-3)
    chunks = []
    pacer.tick(chunks.append)  # integrating takes no time on this clock
    assert sum(chunks) == pytest.approx(2.5e-3)


def test_window_reports_rate_jitter_and_achieved_factor():
    clock, pacer = make()
    for interval in (1e-3, 1e-3, 3e-3, 1e-3):
        clock.now += interval
        pacer.tick(lambda d: None)
    window = pacer.window()
    assert window.ticks == 4
    assert window.mean_interval == pytest.approx(1.5e-3)
    assert window.max_interval == pytest.approx(3e-3)
    assert window.jitter == pytest.approx(math.sqrt(0.75) * 1e-3)
    assert window.real_time_factor == pytest.approx(1.0)


@pytest.mark.parametrize(('check', 'value'), [
    (check_torque, math.nan), (check_torque, math.inf), (check_torque, -1001.0),
    (check_preload, -1e-9), (check_preload, 2e-4), (check_preload, math.nan),
    (check_rack_force, 1e6), (check_rack_force, -math.inf),
])
def test_bad_commands_raise(check, value):
    with pytest.raises(CommandError):
        check(value, LIMITS)


@pytest.mark.parametrize(('check', 'value'), [
    (check_torque, -1000.0), (check_preload, 0.0), (check_preload, 1e-4), (check_rack_force, 5e4),
])
def test_commands_within_bounds_pass(check, value):
    assert check(value, LIMITS) == value


def test_joint_command_efforts(three):
    cmd = parse_joint_command(['rack_joint', 'pinion2_joint', 'pinion1_joint'], [5.0, 1.0, -3.0], LIMITS, three)
    assert (cmd.torque, cmd.rack_force, cmd.preload) == (-3.0, 5.0, None)
    assert parse_joint_command(['pinion1_joint'], [2.0], LIMITS, three).rack_force is None


@pytest.mark.parametrize(('names', 'efforts'), [
    (['pinion1_joint'], []),
    (['pinion1_joint', 'pinion1_joint'], [1.0, 2.0]),
    (['pinion2_joint'], [1.0]),
    (['pinion1_joint'], [math.nan]),
    (['pinion1_joint', 'pinion_a_joint'], [1.0, 2.0]),  # a joint of the split pinion
])
def test_bad_joint_commands_raise(names, efforts, three):
    with pytest.raises(CommandError):
        parse_joint_command(names, efforts, LIMITS, three)


def test_every_field_has_a_descriptor_with_its_unit_and_range():
    for info in iter_fields():
        desc = descriptor(info)
        assert desc.description and desc.read_only == (not info.spec.runtime)
        if info.spec.unit not in ('', 'bool', 'text'):
            assert f'[{info.spec.unit}]' in desc.description
        if info.kind is float and info.spec.low is not None and info.spec.high is not None:
            assert desc.floating_point_range[0].from_value == info.spec.low


@pytest.mark.parametrize(('name', 'raw', 'expected'), [
    ('node.real_time_factor', 0, 0.0),
    ('preload.delta1', '1.5e-6', 1.5e-6),
    ('preload.delta1', 'tight', 'tight'),
    ('pinion.teeth', 24, 24),
])
def test_coercion_of_parameter_values(name, raw, expected):
    value = coerce(field_info(name), raw)
    assert value == expected and type(value) is type(expected)


def test_the_diagnostics_warn_of_slow_or_thin_windows() -> None:
    """A window that kept up says nothing; one behind in simulated time says its real-time
    factor; one whose ticks thinned to a third (each integrating the time it took: the real-time
    factor held, and it was reported OK) or stalled in one tick says its tick rate; at real-time
    factor 0 (as fast as possible) neither applies."""
    from antibacklash_ros.node.pacing import PacingWindow, pacing_notes

    def window(ticks: int, wall: float, sim: float) -> PacingWindow:
        return PacingWindow(ticks, wall, sim, sim / wall, wall / max(ticks, 1), 0.0, wall, 0, 0.0, wall)

    assert pacing_notes(window(1000, 1.0, 1.0), 1.0, 1000.0) == []
    assert pacing_notes(window(990, 1.0, 0.5), 1.0, 1000.0) == ['real-time factor 0.50 of 1']
    assert pacing_notes(window(336, 1.0, 1.0), 1.0, 1000.0) == ['336 ticks/s of node.publish_rate 1000 Hz']
    assert pacing_notes(window(1, 3.0, 3.0), 1.0, 1000.0) == ['0 ticks/s of node.publish_rate 1000 Hz']
    assert pacing_notes(window(600, 1.0, 1.0), 1.0, 1000.0) == []  # above half the rate: load, not a fault
    assert pacing_notes(window(10, 1.0, 0.1), 0.0, 1000.0) == []
