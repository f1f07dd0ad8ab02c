"""``antibacklash calibrate`` on synthetic "real machines": bags made by the twin with parameters
perturbed by 20 %, the sensor model on with noise (another seed than the twin's), fitted back.

Independent references: the perturbed values the bags were made with (the fit never sees them),
the noise level (normalised residual 1 by construction of the sensor model's error), and the
physics of the mechanism for identifiability (a backlash is felt only at a back flank, which the
preloaded teeth never reach at 12 N*m: static minimum preload T/(2 R k_p) = 0.56 um < 2 um).
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from antibacklash_ros.bag.run import simulate_to_bag
from antibacklash_ros.bag.scenario import scenario_from_mapping
from antibacklash_ros.bag.topics import BagTopics
from antibacklash_ros.calibration.fit import CalibrationError, calibrate, load_recording
from antibacklash_ros.cli.main import main
from antibacklash_ros.config import Config, load_config, replace_fields

R = 0.024
I_DISC = 0.222 * R**2 / 2  # derived pinion inertia m R^2 / 2 [kg m^2] (MODEL.md: a disc of the pitch diameter)
SENSOR = {'sensor.enabled': True, 'sensor.angle_noise': 2e-7, 'sensor.rack_noise': 5e-9}
CONSTANT = {'stiffness.pinion_pinion.model': 'constant', 'stiffness.rack_pinion.model': 'constant',
            'input.torque': 0.0}
CASES = {
    # teeth always in contact (preload 2 um, +-12 N*m): stiffness, damping, inertia
    'contact': ({**CONSTANT, **SENSOR}, 12.0, 0.1,
                {'stiffness.pinion_pinion.mean': 4.48e8 * 1.2, 'damping.pinion_pinion_ratio': 0.05 * 0.8,
                 'pinion.inertia': I_DISC * 0.8}),
    # preload off, backlash 1 um, +-24 N*m steps: the unloaded branch reaches its back flanks (slow to
    # integrate: about 0.9 s CPU per replay of these 0.04 s, the meshes sit at their contact boundary)
    'backlash': ({**CONSTANT, **SENSOR, 'preload.delta1': 0.0, 'backlash.pinion_pinion': 1e-6,
                  'backlash.rack_pinion': 1e-6}, 24.0, 0.04,
                 {'stiffness.pinion_pinion.mean': 4.48e8 * 1.2, 'backlash.rack_pinion': 1e-6 * 1.2}),
}


def _sets(values: dict) -> list[str]:
    out = []
    for k, v in values.items():
        out += ['--set', f'{k}={str(v).lower() if isinstance(v, bool) else v}']
    return out


@pytest.fixture(scope='module')
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """Bag per case, made by the perturbed twin with its own noise seed (7; the twin's is 0)."""
    out = {}
    for name, (common, torque, duration, truth) in CASES.items():
        machine = replace_fields(Config(), {**common, **truth, 'sensor.seed': 7})
        scenario = scenario_from_mapping({'duration': duration, 'rate': 5000.0, 'torque': {'initial': 0.0, 'segments': [
            {'type': 'step', 'time': 0.005, 'value': torque}, {'type': 'step', 'time': duration * 0.3, 'value': -torque},
            {'type': 'step', 'time': duration * 0.5, 'value': torque}, {'type': 'step', 'time': duration * 0.7,
                                                                         'value': 0.0}]}})
        path = tmp_path_factory.mktemp(name) / 'machine'
        simulate_to_bag(scenario, path, machine, BagTopics.from_config(machine))
        out[name] = path
    return out


def _nominal(case: str):
    return replace_fields(Config(), CASES[case][0])


@pytest.fixture(scope='module')
def fitted_contact(bags, tmp_path_factory) -> tuple[int, str, object]:
    """calibrate on the contact bag: three parameters plus the backlash, skipped as unidentifiable."""
    out = tmp_path_factory.mktemp('fit') / 'calibrated.yaml'
    common, _, _, truth = CASES['contact']
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        status = main(['calibrate', str(bags['contact']), '--fit', ','.join(truth), '--fit', 'backlash.rack_pinion',
                       '--skip-unidentifiable', '--out', str(out), '--quiet', *_sets(common)])
    return status, buf.getvalue(), out


def test_recovers_stiffness_damping_and_inertia_within_two_standard_errors(fitted_contact) -> None:
    status, report, out = fitted_contact
    assert status == 0, report
    truth = CASES['contact'][3]
    calibrated = load_config(out)  # the parameter file the node (--params-file) and the CLI read
    for name, value in truth.items():
        line = next(ln for ln in report.splitlines() if ln.startswith(name))
        start, estimate, stderr = (float(x) for x in line.split()[1:4])
        assert abs(estimate - value) <= 2 * stderr, line
        assert stderr < 0.1 * value  # a real determination, not a wide error bar
        got = functools.reduce(getattr, name.split('.'), calibrated)
        assert got == pytest.approx(estimate, rel=1e-4)
        assert abs(start - value) > 0.15 * value  # it did move from the 20 % error


def test_residual_falls_to_the_noise_level(fitted_contact) -> None:
    _, report, _ = fitted_contact
    line = next(ln for ln in report.splitlines() if ln.startswith('normalised RMS'))
    before, after = (float(x) for x in line.split(':')[1].split('(')[0].split('->'))
    assert before > 3.0
    assert 0.9 < after < 1.1  # 1 = the measurement error of the recording's sensors


def test_backlash_with_teeth_always_in_contact_is_reported_not_identifiable(fitted_contact, bags, capsys) -> None:
    _, report, out = fitted_contact
    assert 'backlash.rack_pinion' in report and 'NOT IDENTIFIABLE' in report
    assert 'not identifiable: backlash.rack_pinion: no effect on this bag' in report
    assert 'back flank' in report  # the excitation that would show it
    assert load_config(out).backlash.rack_pinion == Config().backlash.rack_pinion  # kept
    # without --skip-unidentifiable: refused, one line, exit 2
    status = main(['calibrate', str(bags['contact']), '--fit', 'backlash.rack_pinion,stiffness.pinion_pinion.mean',
                   '--quiet', '--out', str(out.with_name('x.yaml')), *_sets(CASES['contact'][0])])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1
    assert err[0].startswith('antibacklash calibrate: error: backlash.rack_pinion: no effect on this bag')


def test_calibrated_twin_passes_compare_at_sensor_tolerances_and_uncalibrated_fails(fitted_contact, bags,
                                                                                    capsys) -> None:
    _, _, out = fitted_contact
    common = CASES['contact'][0]
    capsys.readouterr()
    assert main(['bag', 'compare', str(bags['contact']), '--config', str(out), '--sensor']) == 0
    text = capsys.readouterr().out
    assert 'tolerances: from the sensor model' in text and 'PASS' in text
    assert main(['bag', 'compare', str(bags['contact']), '--sensor', *_sets(common)]) == 1
    assert 'FAIL' in capsys.readouterr().out
    # the twin-against-twin defaults fail even the calibrated twin: they do not fit hardware
    assert main(['bag', 'compare', str(bags['contact']), '--config', str(out)]) == 1
    assert 'tolerances: defaults (twin against twin)' in capsys.readouterr().out


def test_recovers_backlash_when_the_teeth_cross_it(bags) -> None:
    common, _, _, truth = CASES['backlash']
    config = _nominal('backlash')
    result = calibrate(load_recording(bags['backlash'], BagTopics.from_config(config)), config, list(truth))
    for e in result.estimates:
        assert e.identifiable
        assert abs(e.value - truth[e.name]) <= 2 * e.stderr, (e.name, e.value, truth[e.name], e.stderr)
    assert result.after.rms < 1.1 < 3 < result.before.rms


def test_same_bag_same_seed_same_result(bags) -> None:
    config = _nominal('contact')
    rec = load_recording(bags['contact'], BagTopics.from_config(config))
    names = ['stiffness.pinion_pinion.mean', 'pinion.inertia']
    a = calibrate(rec, config, names, max_evaluations=4)
    b = calibrate(load_recording(bags['contact'], BagTopics.from_config(config)), config, names, max_evaluations=4)
    assert [(e.value, e.stderr) for e in a.estimates] == [(e.value, e.stderr) for e in b.estimates]
    assert np.array_equal(a.correlation, b.correlation) and a.after.rms == b.after.rms


@pytest.mark.parametrize(('fit', 'message'), [
    (',', 'nothing to fit'),
    ('pinion.mas', '--fit pinion.mas: no such configuration field'),
    ('pinion.teeth', 'not a real-valued field'),
    ('input.torque', 'not a parameter of the mechanism'),
    ('stiffness.pinion_pinion.mean,stiffness.pinion_pinion.mean', 'given twice'),
])
def test_ill_posed_fits_end_with_one_line(bags, capsys, fit: str, message: str) -> None:
    status = main(['calibrate', str(bags['contact']), '--fit', fit, '--quiet', *_sets(CASES['contact'][0])])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and err[0].startswith('antibacklash calibrate: error: ')
    assert message in err[0]


def test_bad_bags_end_with_one_line(tmp_path, capsys) -> None:
    (tmp_path / 'empty').mkdir()
    for path in (tmp_path / 'missing', tmp_path / 'empty'):
        status = main(['calibrate', str(path), '--fit', 'stiffness.pinion_pinion.mean', '--quiet'])
        err = capsys.readouterr().err.strip().splitlines()
        assert status == 2 and len(err) == 1 and err[0].startswith('antibacklash calibrate: error: ')


def test_zero_start_needs_a_value() -> None:
    from antibacklash_ros.calibration.fit import fit_parameters

    with pytest.raises(CalibrationError, match='starts at 0'):
        fit_parameters(Config(), ['pinion.bore_diameter'])
    # pinion.inertia 0 means the derived disc: the fit starts from it
    assert fit_parameters(Config(), ['pinion.inertia'])[0].start == pytest.approx(I_DISC)
    assert math.isclose(I_DISC, 6.3936e-5)


def test_identification_scenarios_are_valid_and_have_their_parts() -> None:
    """scenarios/identification*.yaml (the README's recommendation) load, stay within the default
    bounds; the main one keeps the preload and holds steps and a sweep about zero below 24 N*m (no
    tooth lifts off at 2 um), the backlash one releases the preload and reverses by +-24 N*m steps."""
    from pathlib import Path

    from antibacklash_ros.bag.reader import CommandKind
    from antibacklash_ros.bag.scenario import load_scenario

    folder = Path(__file__).resolve().parents[1] / 'scenarios'
    commands = load_scenario(folder / 'identification.yaml').commands(Config(), BagTopics())
    torque = [(c.timestamp * 1e-9, c.value) for c in commands if c.kind is CommandKind.TORQUE]
    assert not [c for c in commands if c.kind is CommandKind.PRELOAD]
    assert {v for t, v in torque if t < 0.3} == {0.0, 8.0, 16.0}
    sweep = [v for t, v in torque if 0.3 <= t < 0.75]
    assert min(sweep) < -11.0 and max(sweep) > 11.0 and len(sweep) > 300  # a sine about zero
    assert max(abs(v) for _, v in torque) < 24.0 and torque[-1][1] == 0.0
    commands = load_scenario(folder / 'identification_backlash.yaml').commands(Config(), BagTopics())
    torque = [c.value for c in commands if c.kind is CommandKind.TORQUE]
    preload = [(c.timestamp * 1e-9, c.value) for c in commands if c.kind is CommandKind.PRELOAD]
    assert preload[0] == (0.0, 0.0) and preload[-1][1] == 2e-6
    assert max(torque) == 24.0 and min(torque) == -24.0 and torque[-1] == 0.0


def test_a_fit_that_cannot_follow_the_recording_fails(bags, tmp_path, capsys) -> None:
    """A configuration at half the recording's speed: the replay stays far from the bag whatever the
    stiffness, yet calibrate exited 0 with a 'calibrated configuration'. It now exits 1, says why,
    and marks the file as no calibration."""
    common = dict(CASES['contact'][0])
    common['initial.speed'] = 0.5 * Config().initial.speed
    out = tmp_path / 'cal.yaml'
    status = main(['calibrate', str(bags['contact']), '--fit', 'stiffness.pinion_pinion.mean', '--quiet',
                   '--max-iterations', '3', '--out', str(out), *_sets(common)])
    captured = capsys.readouterr()
    assert status == 1, captured.err
    assert 'times the noise from the recording' in captured.err and 'calibrated configuration' not in captured.out
    assert '# NOT A CALIBRATION' in out.read_text()


def test_the_file_says_the_value_it_keeps_for_an_unidentifiable_field(fitted_contact) -> None:
    """The header gave the fit's value of a field the file keeps at its start."""
    _, _, out = fitted_contact
    line = next(x for x in out.read_text().splitlines() if x.startswith('# backlash.rack_pinion'))
    assert line.startswith(f'# backlash.rack_pinion: {Config().backlash.rack_pinion:.9g} m kept at the start'), line
