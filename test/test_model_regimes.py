"""The integrator in every regime against the independent reference (DOP853, rtol 1e-10, events).

Each regime (full contact, tooth separation at three preloads, torque reversals with no
preload, the back flank, external load with viscous and Coulomb friction, the end stop,
sharp stiffness switches, runout and tooth-spacing gap errors) is run for a window with events
in it; the transmission error must stay within 1 nm of the reference, and every contact loss and
regain must happen within 10 ns of the reference's (for crossings faster than 1e-4 m/s), mesh by
mesh; with gap errors, plus the bound of holding them over a step (:func:`held_gap_error`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from antibacklash_ros.config import load_config
from antibacklash_ros.model.preload_search import min_preload_search
from antibacklash_ros.model.reference import reference_solution
from antibacklash_ros.model.simulator import Simulator
from antibacklash_ros.model.system import Contact, ElementKind

REGIMES = {
    'full contact': (['preload.delta1=4e-6'], None),
    'paper, step transient': ([], None),
    'separation, delta1 1 um': (['preload.delta1=1e-6'], None),
    'separation, delta1 0.5 um': (['preload.delta1=0.5e-6'], None),
    'floating branch, delta1 0': (['preload.delta1=0'], None),
    'reversals, delta1 0': (['preload.delta1=0'], 'reversal'),
    'back flank, 400 N m': (['input.torque=400'], None),
    'end stop': (['load.mode=external', 'initial.speed=0', 'travel.limits=true', 'initial.position=0.0745',
                  'load.viscous=20'], None),
    'sharp switches': (['stiffness.pinion_pinion.transition=0', 'stiffness.rack_pinion.transition=0'], None),
    'external load, viscous and Coulomb': (['load.mode=external', 'initial.speed=0', 'load.force=-900',
                                            'load.viscous=50', 'load.coulomb=50'], None),
    'gap errors: runout and tooth spacing, delta1 1 um': (
        ['preload.delta1=1e-6', 'errors.runout=[1.5e-6, 0, 1.0e-6]', 'errors.spacing_sigma=[0.5e-6, 0.5e-6, 0]',
         'errors.spacing_seed=3'], None),
}
WINDOW = 0.006
"""Simulated window [s]: several mesh cycles, tens of contact events."""


def _profile(kind: str | None, steps: int, h: float) -> np.ndarray | None:
    if kind == 'reversal':  # +-24 N m square wave, reversing every 1.5 ms
        return np.where((np.arange(steps) // round(1.5e-3 / h)) % 2 == 0, 24.0, -24.0)
    return None


def _run(name: str) -> tuple[Simulator, object, object]:
    overrides, kind = REGIMES[name]
    sim = Simulator.from_config(load_config(overrides=overrides))
    sim.clear_events(100000)
    y0 = sim.y.copy()
    steps = round(WINDOW / sim.time_step)
    prof = _profile(kind, steps, sim.time_step)
    traj = sim.run(WINDOW, sim.time_step, torque_profile=None if prof is None else (lambda t: prof[: t.size]))
    if prof is not None:
        switch = np.flatnonzero(np.diff(np.r_[np.nan, prof]) != 0)
        torque = (list(switch * sim.time_step), list(prof[switch]))
    else:
        torque = sim.torque
    ref = reference_solution(sim.mechanism, y0, traj.time, torque=torque, rack_force=sim.rack_force,
                             delta1=sim.delta1)
    return sim, traj, ref


@pytest.mark.parametrize('name', list(REGIMES))
def test_transmission_error_within_one_nanometre(name: str) -> None:
    """max |TE - TE_ref| < 1 nm in every regime."""
    sim, traj, ref = _run(name)
    assert np.abs(traj.te - ref.te).max() < 1e-9
    if name != 'full contact':
        assert len(ref.events) > 0  # the regime does change contact in the window


@pytest.mark.parametrize('name', [n for n in REGIMES if 'Coulomb' not in n])
def test_contact_changes_within_ten_nanoseconds(name: str) -> None:
    """Each contact loss and regain of the reference has its twin within 10 ns (rates >= 1e-4 m/s).

    (Inside the smoothed Coulomb band the Runge-Kutta sub-steps judge contact at their ends:
    that regime is excluded here and its TE checked above.)
    """
    sim, _, ref = _run(name)
    ours = sim.events
    # Starting exactly on a boundary (delta1 = 0: every gap is 0 at t = 0) is not a crossing:
    # the reference flags it at t = 0; the twin leaves the boundary when the gap is
    # kernel.HYSTERESIS past it, 1e-15 m at the start's ~1e4 m/s^2: 0.5-1.2 ns.
    start = 1e-8
    ours = ours[(ours[:, 1] >= 0) & (ours[:, 0] > start)]
    events = [e for e in ref.events if e.time > start]
    assert len(ours) == len(events)
    for event in events:
        mine = ours[ours[:, 1] == event.element]
        assert mine.size, f'no event of element {event.element}'
        nearest = np.abs(mine[:, 0] - event.time).min()
        if abs(event.rate) >= 1e-4:
            assert nearest < 10e-9 + held_gap_error(sim, event.element) / abs(event.rate), (event, nearest)


def held_gap_error(sim: Simulator, element: int) -> float:
    """Largest error of holding a mesh's gap error over a step at its mid-step value [m].

    The kernel holds each input over a step (zero-order hold), the gap errors too, taken at the
    roll of the step's middle; the reference follows e(roll) exactly. Within a step the held value
    is off by at most max|de/dt| h/2, which moves a crossing by that over the gap's rate. (A runout
    of 1.5 um at the paper's speed: 1.6 nm per step, 0.8 nm held: 17 ns at 0.05 m/s.) Zero without
    gap errors.
    """
    system = sim.system
    if not system.gap_errors or system.gap_errors[element] is None:
        return 0.0
    u = np.linspace(0.0, float(system.gap_error_cycles), 400001)  # one revolution [mesh cycles]
    slope = np.abs(np.gradient(system.gap_error(u)[:, element], u)).max()  # [m per mesh cycle]
    roll_rate = abs(float(system.roll(sim.y[system.bodies:])))  # [mesh cycles/s], constant speed
    return slope * roll_rate * sim.time_step / 2.0


def test_grazing_minimum_gap_within_one_picometre() -> None:
    """At the minimum preload a gap only grazes zero: its smallest value agrees with the reference's
    to 1 pm (judged inside the steps, not at their ends)."""
    config = load_config(overrides=['stiffness.pinion_pinion.model=constant', 'stiffness.rack_pinion.model=constant'])
    found = min_preload_search(config, 24.0, criterion='step', duration=0.004, tol=1e-10)
    delta1 = found.bracket[1] + 2e-12
    sim = Simulator.from_config(load_config(overrides=[
        'stiffness.pinion_pinion.model=constant', 'stiffness.rack_pinion.model=constant', f'preload.delta1={delta1}']))
    y0 = sim.y.copy()
    traj = sim.run(0.004, sim.time_step)
    ref = reference_solution(sim.mechanism, y0, traj.time, torque=sim.torque, delta1=sim.delta1)
    lowest = int(np.argmin(ref.gap_minimum[:4]))
    assert 0.0 < ref.gap_minimum[lowest] < 1e-10  # it does graze
    assert abs(sim.min_gap[lowest] - ref.gap_minimum[lowest]) < 1e-12


def test_energy_balance_through_repeated_separations() -> None:
    """Undamped, constant stiffness, delta1 = 1 um: KE + PE + (T/R) TE is conserved while the
    unloaded branch separates and recloses again and again (the work of T and of the paper's
    rack force -T/R is -(T/R) dTE)."""
    sim = Simulator.from_config(load_config(overrides=[
        'preload.delta1=1e-6', 'stiffness.pinion_pinion.model=constant', 'stiffness.rack_pinion.model=constant',
        'damping.pinion_pinion_ratio=0', 'damping.rack_pinion_ratio=0']))
    mech = sim.mechanism
    traj = sim.run(0.02, sim.time_step)
    assert sim.counters['events'] > 50
    mass = np.array([*mech.inertias, mech.rack_mass])
    kinetic = 0.5 * (traj.state[:, 4:] ** 2 * mass).sum(axis=1)
    gap = traj.mesh + mech.preloads(sim.delta1)
    spring = np.where(gap > 0, gap, np.where(gap <= -np.array(mech.backlash), gap + np.array(mech.backlash), 0))
    potential = 0.5 * (np.array(mech.mean_stiffness) * spring**2).sum(axis=1)
    total = kinetic + potential + sim.torque / mech.radii[0] * traj.te
    # rigid kinetic energy dominates: compare the change with the elastic energy's scale
    scale = potential.max()
    assert np.abs(total - total[0]).max() < 1e-7 * scale


def test_regime_change_inside_a_tick_is_chunk_invariant() -> None:
    """A preload drop that separates teeth, applied between ticks of 1 ms advanced in odd chunks,
    gives the same state bit for bit as the same commands in whole calls (what the node does)."""
    def make() -> Simulator:
        return Simulator.from_config(load_config())

    whole, ticks = make(), make()
    whole.advance_steps(300)
    whole.delta1 = 0.5e-6
    whole.advance_steps(700)
    rng = np.random.default_rng(3)
    done = 0
    while done < 1000:
        if done == 300:
            ticks.delta1 = 0.5e-6
        n = min(int(rng.integers(1, 137)), (300 - done) if done < 300 else 1000 - done)
        ticks.advance_steps(n)
        done += n
    assert ticks.counters['events'] > 0
    assert np.array_equal(whole.y, ticks.y)
    assert math.isfinite(float(whole.y.sum()))


@pytest.mark.parametrize('name', ['back flank, 400 N m', 'separation, delta1 0.5 um',
                                  'gap errors: runout and tooth spacing, delta1 1 um'])
def test_snapshot_contact_is_that_of_the_system(name: str) -> None:
    """Snapshot.contact (1 drive, 0 backlash, -1 back flank) is System.contact_of of the meshes' gaps
    delta + e + P q, sample by sample through drive, backlash and back-flank states."""
    overrides, _ = REGIMES[name]
    sim = Simulator.from_config(load_config(overrides=overrides))
    system = sim.system
    meshes = np.flatnonzero(system.kind == ElementKind.MESH)
    n = system.bodies
    nw = system.force_inputs.shape[1]
    seen = set()
    for _ in range(300):
        sim.advance_steps(7)
        snap = sim.snapshot()
        offsets = sim._input_vector(np.array([sim.torque]))[0][nw:]
        q = snap.state[:n]
        gap = q @ system.projection.T + system.offset_inputs @ offsets + system.gap_error(system.roll(q))
        expected = system.contact_of(gap)[meshes]
        sign = {int(Contact.DRIVE): 1, int(Contact.FREE): 0, int(Contact.BACK): -1}
        assert snap.contact.tolist() == [sign[int(c)] for c in expected]
        seen.update(snap.contact.tolist())
    assert len(seen) >= 2  # the run does change contact


@pytest.mark.parametrize('kind', ['three_pinion', 'single_pinion', 'split_pinion', 'dual_pinion'])
def test_snapshot_is_the_recorded_outputs_bit_for_bit(kind: str) -> None:
    """The node publishes Snapshot (one compiled call); the replay publishes what the recorded
    samples give (Trajectory: numpy products over rows). The same state must give the same
    mesh deflections, rates and transmission error to the last bit, or the live round trip
    could not be exact. Random states of every size, all four kinds."""
    sim = Simulator.from_config(load_config(overrides=[f'mechanism.kind={kind}']))
    system = sim.system
    n = system.bodies
    meshes = np.flatnonzero(system.kind == ElementKind.MESH)
    rng = np.random.default_rng(11)
    for _ in range(2000):
        sim.y = rng.normal(size=2 * n) * 10.0 ** rng.integers(-9, 2, size=2 * n)
        snap = sim.snapshot()
        rows = sim.y[None, :]
        assert np.array_equal(snap.mesh, (rows[:, :n] @ system.projection[meshes].T)[0])
        assert np.array_equal(snap.mesh_rate, (rows[:, n:] @ system.projection[meshes].T)[0])
        assert snap.te == (rows[:, :n] @ system.transmission_error)[0]


def test_a_long_run_keeps_its_lattice_of_exact_steps():
    """At a constant speed the rigid roll advances speed h / pitch per step, so the lattice of
    exact steps built at the start serves the whole run. The roll is recomputed from the
    positions at every call, and those drift off the lattice by rounding: 1e-6 of a step after
    about 30 s at the paper's speed. A run of 60 one-second calls must keep its one lattice;
    with the 1e-6 tolerance it used to have, the run built six. The roll must also stay
    within a thousandth of a step of the lattice, which bounds the stiffness phase error the
    nearest site makes (4e-6 of a mesh cycle)."""
    from antibacklash_ros.model.simulator import _SITE_TOLERANCE, TableMode

    sim = Simulator.from_config(load_config())
    sets = set()
    worst = 0.0
    for _ in range(60):
        sim.advance(1.0)
        tables = sim._tables
        assert tables.mode == TableMode.LATTICE
        sets.add(id(tables))
        roll = float(sim.y[:sim.system.bodies] @ sim.system.rigid_weights) / sim.system.pitch
        position = (roll - tables.origin) / (tables.speed * tables.h / sim.system.pitch)
        worst = max(worst, abs(position - round(position)))
    assert len(sets) == 1
    assert 1e-7 < worst < _SITE_TOLERANCE  # drifted (the test sees it), and within the tolerance


@pytest.mark.parametrize('delta1', [0.0, 1e-9])
def test_teeth_resting_on_their_flanks_do_not_chatter(delta1: float) -> None:
    """No torque and no (or a 1 nm) preload: every mesh rests on its boundary, the exact solution
    stays at rest relative to the rigid roll (TE 0, gaps delta1). Contact states must not flip
    with the rounding of the gaps (they did 2.6 million times a simulated second at delta1 0:
    /contact flickered and the node published 3 outputs a second), and the steps stay exact
    (fast) rather than walked. Limit case: TE and gap deviations at rounding level."""
    sim = Simulator.from_config(load_config(overrides=['input.torque=0', f'preload.delta1={delta1}']))
    sim.clear_events(100_000)
    sim.reset_min_gap()
    traj = sim.run(0.05, sim.time_step)
    assert len(sim.events) <= 8, sim.events[:10]  # at most a settling change per mesh, not a stream
    assert np.abs(traj.te).max() < 1e-13
    delta2 = delta1 * 4.48e8 / 5.68e8  # force balance of the mean stiffnesses (README: preload)
    np.testing.assert_allclose(sim.min_gap, [delta1, delta1, delta2, delta2], rtol=0, atol=1e-13)
    counters = sim.counters
    assert counters['fast'] >= 0.95 * (counters['fast'] + counters['walked']), counters
