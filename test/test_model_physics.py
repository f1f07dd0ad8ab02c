"""Physics of the core against closed forms, limit cases and conservation laws."""

from __future__ import annotations

import numpy as np
import pytest

from antibacklash_ros.config import load_config
from antibacklash_ros.model.mechanism import Mechanism
from antibacklash_ros.model.simulator import Simulator

R = 0.024  # pitch radius [m], Table 1
KP, KR = 4.48e8, 5.68e8  # paper-implied mean stiffnesses [N/m], MODEL.md
CONSTANT = ['stiffness.pinion_pinion.model=constant', 'stiffness.rack_pinion.model=constant']
METHODS = ['exponential', 'rk4']


def simulator(*overrides: str, method: str = 'exponential') -> Simulator:
    """A simulator of the default configuration with overrides."""
    return Simulator.from_config(load_config(overrides=[*overrides, f'integrator.method={method}']))


@pytest.mark.parametrize('method', METHODS)
@pytest.mark.parametrize('torque', [24.0, -10.0])
def test_steady_state_matches_closed_form(method: str, torque: float) -> None:
    """Constant stiffness, constant-speed load: x_ij = -+T/(2 R k) and TE (MODEL.md)."""
    sim = simulator(*CONSTANT, 'damping.pinion_pinion_ratio=0.5', 'damping.rack_pinion_ratio=0.5',
                    f'input.torque={torque}', 'preload.delta1=5e-6', method=method)
    sim.advance(0.01)
    snap = sim.snapshot()
    expected = np.array([-1, 1, 0, 0]) * torque / (2 * R * KP) + np.array([0, 0, -1, 1]) * torque / (2 * R * KR)
    np.testing.assert_allclose(snap.mesh, expected, rtol=1e-6, atol=1e-15)
    assert snap.te == pytest.approx(-torque / (2 * R) * (1 / KP + 1 / KR), rel=1e-6)


@pytest.mark.parametrize('method', METHODS)
def test_rigid_teeth_give_zero_transmission_error(method: str) -> None:
    """TE scales as 1/k: with k -> 1e12 N/m it vanishes (the mechanism's key property)."""
    errors = []
    for k in (1e10, 1e12):
        sim = simulator(*CONSTANT, f'stiffness.pinion_pinion.mean={k}', f'stiffness.rack_pinion.mean={k}',
                        'damping.pinion_pinion_ratio=0.5', 'damping.rack_pinion_ratio=0.5',
                        'integrator.time_step=2e-7', 'integrator.fallback_step=1e-7', method=method)
        sim.advance(0.002)
        errors.append(sim.snapshot().te)
    assert abs(errors[1]) < 1.01e-9  # 1 nm at 1e12 N/m: TE -> 0 as k -> infinity
    assert errors[0] / errors[1] == pytest.approx(100.0, rel=1e-3)


@pytest.mark.parametrize('method', METHODS)
def test_zero_torque_with_force_balanced_preload_stays_at_rest(method: str) -> None:
    """T = 0 and delta2 = delta1 k12/k24: all mesh coordinates stay zero."""
    sim = simulator(*CONSTANT, 'input.torque=0', method=method)
    traj = sim.run(0.01, 1e-4)
    assert np.abs(traj.mesh).max() < 1e-15


def test_paper_printed_preload_formula_is_not_at_rest() -> None:
    """The paper's printed delta2 = delta1 k24/k12 leaves x != 0 at T = 0 (MODEL.md misprint)."""
    sim = simulator(*CONSTANT, 'input.torque=0', 'preload.balance=paper')
    traj = sim.run(0.005, 1e-4)
    assert np.abs(traj.mesh).max() > 1e-7


def energy(mech: Mechanism, sim: Simulator, traj) -> np.ndarray:
    """Kinetic plus dead-zone potential energy [J] along a trajectory (constant stiffness)."""
    inertia = np.array([*mech.inertias, mech.rack_mass])
    kinetic = 0.5 * np.sum(inertia * traj.state[:, 4:] ** 2, axis=1)
    zeta = mech.preloads(sim.delta1) + traj.mesh
    b = np.array(mech.backlash)
    f = np.where(zeta > 0, zeta, np.where(zeta > -b, 0.0, zeta + b))
    return kinetic + 0.5 * np.sum(np.array(mech.mean_stiffness) * f**2, axis=1)


@pytest.mark.parametrize('method', METHODS)
@pytest.mark.parametrize('kick', [0.02, 20.0])
def test_energy_is_conserved_without_damping(method: str, kick: float) -> None:
    """No damping, constant stiffness, no load: energy is constant, also through separation."""
    # The dead zone's kinks cost RK4 its order: the separating case needs finer steps.
    step, sub = ('1e-6', '1e-7') if kick < 1 else ('1e-7', '2e-8')
    sim = simulator(*CONSTANT, 'damping.pinion_pinion_ratio=0', 'damping.rack_pinion_ratio=0',
                    'input.torque=0', 'load.mode=external', 'initial.speed=0', 'backlash.pinion_pinion=2e-6',
                    'backlash.rack_pinion=2e-6', f'integrator.time_step={step}', f'integrator.fallback_step={sub}',
                    method=method)
    sim.y[5] += kick  # pinion 2 spins against the others [rad/s]
    traj = sim.run(0.003, 1e-5)
    e = energy(sim.mechanism, sim, traj)
    if kick == 20.0:
        assert (sim.mechanism.preloads(sim.delta1) + traj.mesh).min() < -2e-6  # through the dead zone
    # Each contact switch inside a step costs an O(h^2) energy error: allow more when switching.
    assert np.ptp(e) / e[0] < (1e-5 if kick < 1 else 1e-4)


def test_symmetry_of_the_torque_sign() -> None:
    """Reversing T mirrors the response in full contact: x(-T) = -x(T) about the preload."""
    runs = [simulator('preload.delta1=6e-6', f'input.torque={t}').run(0.01, 1e-4) for t in (20.0, -20.0)]
    np.testing.assert_allclose(runs[0].mesh, -runs[1].mesh, atol=1e-13)
    np.testing.assert_allclose(runs[0].te, -runs[1].te, atol=1e-13)


def test_chunked_advance_is_bit_identical() -> None:
    """1 ms in one call equals the same time in chunks of odd sizes (what the node does)."""
    whole = simulator('preload.delta1=1e-6')
    whole.advance(0.003)
    chunked = simulator('preload.delta1=1e-6')
    rng = np.random.default_rng(1)
    remaining = 0.003
    while remaining > 1e-12:
        dt = min(remaining, float(rng.uniform(1e-6, 3e-4)))
        chunked.advance(dt)
        remaining -= dt
    assert chunked.steps == whole.steps
    assert np.array_equal(chunked.y, whole.y)


REGIMES_OF_THE_LANE = [['preload.delta1=4e-6'], ['preload.delta1=0.5e-6'], ['preload.delta1=0']]
"""Full contact, separations and a floating branch: fast steps, blocks and walks."""


@pytest.mark.parametrize('overrides', REGIMES_OF_THE_LANE)
def test_records_do_not_change_the_steps_taken(overrides: list[str]) -> None:
    """A record after every step (inside the kernel's K-step blocks too) and a record every
    100 steps give the same bits at every common time and at the end: a record reads the state,
    it never decides how the run is stepped."""
    one_by_one = simulator(*overrides)
    h = one_by_one.time_step
    every = one_by_one.run(0.003, h)
    in_rows = simulator(*overrides)
    thinned = in_rows.run(0.003, 100 * h)
    assert in_rows.counters['fast'] > 0.9 * 300
    _, i, j = np.intersect1d(every.time, thinned.time, return_indices=True)
    assert len(j) == len(thinned.time) == 4
    assert np.array_equal(every.state[i], thinned.state[j])
    assert np.array_equal(one_by_one.y, in_rows.y)
    assert np.array_equal(one_by_one.min_gap, in_rows.min_gap)


@pytest.mark.parametrize('overrides', REGIMES_OF_THE_LANE)
def test_block_steps_are_the_products_of_single_steps(overrides: list[str], monkeypatch: pytest.MonkeyPatch) -> None:
    """The kernel's K-step blocks are the exact product of the K tabulated steps: a run with
    them follows the run without them (K = 1) to rounding over 5 ms (TE within 1e-15 m), through
    the same contact changes, and differs from it in the last bits (the blocks are taken: their
    products round otherwise). A near approach seen by a single step's check may pass a block's
    (or the reverse), so the walked steps may differ by one or two."""
    from antibacklash_ros.model import simulator as simulator_module

    with_blocks = simulator(*overrides)
    blocked = with_blocks.run(0.005, 1e-4)
    monkeypatch.setattr(simulator_module, 'BLOCK', 1)
    monkeypatch.setattr(simulator_module, '_TABLE_CACHE', {})
    single = simulator(*overrides)
    assert single._block_steps() == 1
    stepped = single.run(0.005, 1e-4)
    n = single.system.bodies
    assert np.abs(blocked.te - stepped.te).max() < 1e-15  # [m]; about 1e-17 measured
    assert np.abs(with_blocks.y[:n] - single.y[:n]).max() < 1e-13  # [m]: rack travel rounds at 1e-15
    assert np.abs(with_blocks.y[n:] - single.y[n:]).max() < 1e-10  # [m/s]: 7e-12 measured
    assert with_blocks.counters['events'] == single.counters['events']  # the same contact changes
    assert not np.array_equal(with_blocks.y, single.y)


def test_restarting_the_minima_between_chunks_changes_no_step() -> None:
    """The node restarts the minimum gaps, counters and events at each diagnostics message,
    between ticks of any length; chunks of odd sizes with such restarts between them end bit
    for bit where one call ends, and the minima after the last restart are those of its steps."""
    whole = simulator('preload.delta1=0.5e-6')
    whole.advance_steps(1000)
    chunked = simulator('preload.delta1=0.5e-6')
    rng = np.random.default_rng(7)
    done = 0
    while done < 1000:
        n = min(int(rng.integers(1, 97)), 1000 - done)
        chunked.advance_steps(n)
        done += n
        chunked.reset_min_gap()
        chunked.clear_events(10)
    assert np.array_equal(chunked.y, whole.y)
    chunked.advance_steps(400)
    whole.reset_min_gap()
    whole.advance_steps(400)
    assert np.array_equal(chunked.y, whole.y)
    assert np.array_equal(chunked.min_gap, whole.min_gap)
    # a restart between two multiples of the block (1403 steps): the counters and the event log
    # after it are those of the steps after it, however the calls are cut
    for sim in (chunked, whole):
        sim.advance_steps(3)
        sim.reset_min_gap()
        sim.clear_events(100)
    whole.advance_steps(3000)
    done = 0
    while done < 3000:
        n = min(int(rng.integers(1, 97)), 3000 - done)
        chunked.advance_steps(n)
        done += n
    assert np.array_equal(chunked.y, whole.y)
    # the 3 steps pending since the multiple at 1400 are taken again after the restart and count there
    assert np.array_equal(chunked.step_counts, whole.step_counts) and whole.step_counts.sum() == 3003
    assert chunked.counters == whole.counters
    assert len(whole.events) > 0 and np.array_equal(chunked.events, whole.events)


def test_tables_built_beside_the_run_change_no_step(monkeypatch) -> None:
    """A node builds the tables of neighbouring contact states beside the run
    (``prefetch_tables``) and before its first tick (``prepare_start_tables``); torque
    reversals with no preload then enter them without building them, and step bit for bit as
    a run that builds every table when it first needs it."""
    from antibacklash_ros.model import simulator as simulator_module

    def reversals(sim: Simulator) -> np.ndarray:
        states = []
        for k in range(60):
            sim.torque = 24.0 if (k // 3) % 2 == 0 else -24.0
            sim.advance(0.00037)
            states.append(sim.y.copy())
        return np.array(states)

    monkeypatch.setattr(simulator_module, '_TABLE_CACHE', {})
    on_demand = simulator('preload.delta1=0.0')
    expected = reversals(on_demand)
    built_on_demand = on_demand._tables.count  # noqa: SLF001
    assert built_on_demand > 3  # the reversals enter several contact states

    monkeypatch.setattr(simulator_module, '_TABLE_CACHE', {})
    beside = simulator('preload.delta1=0.0')
    beside.prefetch_tables = True
    beside.prepare_start_tables()
    tables = beside._tables  # noqa: SLF001
    start = int(beside.contact_state @ 3 ** np.arange(beside.contact_state.size))
    assert all(tables.slot_of[code] >= 0 for code in tables.neighbours(start))
    # every mesh in the backlash (0) or on its drive flank (1): the 16 codes of 0/1 digits
    drive_or_free = sorted(sum(((b >> e) & 1) * 3**e for e in range(4)) for b in range(16))
    assert sorted(tables.contact_combinations(start)) == drive_or_free
    assert sorted(tables.contact_combinations(2 + 2 * 27)) == drive_or_free  # back flanks dropped
    assert all(tables.slot_of[code] >= 0 for code in drive_or_free)
    on_demand_codes = set(np.flatnonzero(on_demand._tables.slot_of >= 0).tolist())  # noqa: SLF001
    assert on_demand_codes <= set(drive_or_free) | set(tables.neighbours(start))  # all there before the first step
    built_at_start = tables.count
    # codes: sum of state_e 3^e (0 in the backlash, 1 drive flank, 2 back flank) over the 4 meshes
    assert sorted(tables.neighbours(0)) == [1, 2, 3, 6, 9, 18, 27, 54]  # from the backlash: either flank
    assert sorted(tables.neighbours(40)) == [13, 31, 37, 39]  # from the drive flanks: into the backlash
    assert sorted(tables.neighbours(2 + 3)) == [2, 3, 5 + 9, 5 + 18, 5 + 27, 5 + 54]
    assert np.array_equal(reversals(beside), expected)
    assert tables.build_time > 0 and tables.count >= built_at_start >= built_on_demand


def test_a_node_starting_at_an_end_stop_finds_the_tables_of_its_impact(monkeypatch) -> None:
    """Started 0.5 mm before an end stop, the rack hits it at once and the impact unloads a mesh
    within a millisecond: two changes from the start state. ``prepare_start_tables`` builds the
    neighbours of the states where a stop next to the start is entered or left, so every state
    the first 5 ms enter has its tables before the first step."""
    from antibacklash_ros.model import simulator as simulator_module

    stop = ('load.mode=external', 'initial.speed=0.0', 'travel.limits=true', 'initial.position=0.0745',
            'load.viscous=20.0')
    monkeypatch.setattr(simulator_module, '_TABLE_CACHE', {})
    on_demand = simulator(*stop)
    on_demand.advance(0.005)
    visited = set(np.flatnonzero(on_demand._tables.slot_of >= 0).tolist())  # noqa: SLF001
    monkeypatch.setattr(simulator_module, '_TABLE_CACHE', {})
    ready = simulator(*stop)
    ready.prepare_start_tables()
    prepared = set(np.flatnonzero(ready._tables.slot_of >= 0).tolist())  # noqa: SLF001
    start = 1 + 3 + 9 + 27  # four meshes on their drive flanks, both stops (3^4, 3^5) off
    assert int(ready.contact_state @ 3 ** np.arange(6)) == start
    upper = start + 81  # (the rack travels towards the upper end: the stop of 3^4)
    assert upper in visited and any(code not in ready._tables.neighbours(start) for code in visited)  # noqa: SLF001
    assert set(ready._tables.neighbours(upper)) <= prepared  # noqa: SLF001
    assert visited <= prepared


def test_the_compiled_loop_is_called_with_one_signature() -> None:
    """Calls that end between two multiples of the block and change the torque hand the compiled
    loop C-ordered arrays only: another layout is another signature, compiled (or loaded from the
    cache, 80 ms) in the middle of a node's tick."""
    sim = simulator('preload.delta1=0.0')
    for k in range(12):
        sim.torque = 24.0 if k % 2 else -24.0
        sim.advance(0.00037)  # not a multiple of the block: the pending steps join the next call's
    signatures = sim._tables.compiled.run.signatures  # noqa: SLF001
    arrays = [t for signature in signatures for t in signature if hasattr(t, 'layout')]
    assert arrays and all(t.layout == 'C' for t in arrays), signatures


def test_rack_end_stop_holds_the_rack() -> None:
    """With travel limits, the rack driven by a load stops near the end instead of running away."""
    sim = simulator('load.mode=external', 'input.torque=0', 'load.force=200', 'initial.speed=0',
                    'travel.limits=true', 'travel.maximum=0.001', 'damping.pinion_pinion_ratio=0.3',
                    'damping.rack_pinion_ratio=0.3')
    sim.advance(0.1)
    x = sim.y[3]
    assert 0.001 < x < 0.001 + 2 * 200 / 1e8 + 1e-6
    assert abs(sim.y[7]) < 1e-3


def test_chunked_run_yields_the_same_samples() -> None:
    """iter_run in chunks gives run's samples; thinning chunks equals thinning the whole."""
    whole = simulator('input.torque=10').run(0.004, 1e-5)
    parts = list(simulator('input.torque=10').iter_run(0.004, 1e-5, chunk_rows=37))
    joined = type(whole).concatenate(parts)
    assert np.array_equal(joined.time, whole.time) and np.array_equal(joined.state, whole.state)
    offset, thinned = 0, []
    for part in parts:
        thinned.append(part.every(7, offset))
        offset += len(part)
    assert np.array_equal(type(whole).concatenate(thinned).te, whole.te[::7])
