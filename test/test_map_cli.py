"""``antibacklash map`` on bad input: one line on stderr, exit status 2, nothing run; and its axes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from antibacklash_ros.cli.main import main
from antibacklash_ros.mapping.axes import grid_points, latin_hypercube_points, parse_vary
from antibacklash_ros.mapping.evaluate import gap_errors_supported


@pytest.mark.parametrize('extra, message', [
    (['--vary', 'input.torq=0:48:13'], 'input.torq: no such configuration field'),
    (['--vary', 'input.torque=0:48:0'], 'empty range'),
    (['--vary', 'input.torque=48:0:13'], 'empty range'),
    (['--vary', 'input.torque=5:5:3'], 'empty range'),
    (['--vary', 'input.torque=,'], 'empty range'),
    (['--vary', 'input.torque=0:48:2.5'], 'empty range'),
    (['--vary', 'input.torque=a:48:13'], "'a' is not a number"),
    (['--vary', 'input.torque=0:nan:3'], 'not a finite number'),
    (['--vary', 'input.torque'], 'expected FIELD=START:STOP:N'),
    (['--vary', 'input.torque=0:48'], 'expected START:STOP:N'),
    (['--vary', 'load.mode=0:1:2'], 'not a number field (text)'),
    (['--vary', 'travel.limits=0,1'], 'not a number field (true/false)'),
    (['--vary', 'input.torque=0:2e4:3'], 'out of range'),
    (['--vary', 'input.torque=0:2000:3'], 'above input.max_torque'),
    (['--vary', 'pinion.teeth=20:30:4'], 'whole numbers'),
    (['--vary', 'stiffness.phases=0:0.5:3'], 'name one element'),
    (['--vary', 'stiffness.phases[4]=0:0.5:3'], 'index out of range'),
    (['--vary', 'input.torque[0]=0:1:2'], 'is not a list'),
    (['--vary', 'input.torque=0,1', '--vary', 'input.torque=2,3'], 'varied twice'),
    (['--vary', 'input.torque=0,0'], 'appears twice'),
    # Fields the points do not read, where it matters.
    (['--vary', 'node.publish_rate=100:1000:3'], 'no map point reads it'),
    (['--vary', 'input.max_torque=100:200:2'], 'no map point reads it'),
    (['--vary', 'preload.delta1=1e-6:3e-6:3'], 'the min-preload bisection sets it'),
    (['--vary', 'simulation.duration=0.02:0.05:2'], 'only the DTE run reads it'),
    pytest.param(['--vary', 'errors.runout[0]=0:2e-6:3'], 'does not take gap errors yet',
                 marks=pytest.mark.skipif(gap_errors_supported(), reason='the integrator takes gap errors')),
    # Sampling and the rest of the options.
    (['--vary', 'input.torque=0:48:13', '--sample', 'lhs:10'], 'takes a range LOW:HIGH'),
    (['--vary', 'input.torque=48:0', '--sample', 'lhs:10'], 'empty range'),
    (['--sample', 'lhs:10'], 'needs at least one --vary'),
    (['--vary', 'input.torque=0:48:3', '--sample', 'lhs'], 'expected grid or lhs:N'),
    (['--vary', 'input.torque=0:48:3', '--compute', 'stress'], '--compute'),
    (['--vary', 'input.torque=0:48:3', '--tolerance', '0'], '--tolerance'),
    (['--vary', 'input.torque=0:48:3', '--workers', '0'], '--workers'),
    (['--error', 'errors.centre_distance=gauss:0:1e-6'], "unknown distribution 'gauss'"),
    (['--error', 'errors.centre_distance=normal:0'], 'normal takes MEAN:STD'),
    (['--error', 'errors.centre_distance=normal:0:-1e-6'], 'must not be negative'),
    (['--error', 'errors.centre_distance=uniform:1e-6:0'], 'empty interval'),
    (['--error', 'errors.centre_distance=normal:0:x'], 'must be numbers'),
    (['--error', 'errors.centre_distance=normal:0:1e-3', '--samples', '50'], 'out of range'),
    (['--error', 'errors.centre_distance[0]=normal:0:1e-6', '--samples', 'many'], '--samples'),
    (['--error', 'errors.spacing_seed=uniform:0:5'], 'whole numbers'),
])
def test_bad_specs_one_line_exit_2(extra: list[str], message: str, tmp_path: Path, capsys) -> None:
    status = main(['map', *extra, '--out', str(tmp_path / 'm.parquet')])
    err = capsys.readouterr().err
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('antibacklash map: error: '), err
    assert message in lines[0]
    assert not any(tmp_path.iterdir())  # nothing written, not even a journal


def test_bad_table_name(tmp_path: Path, capsys) -> None:
    assert main(['map', '--vary', 'input.torque=0,1', '--out', str(tmp_path / 'm.xlsx')]) == 2
    assert 'must be .parquet or .csv' in capsys.readouterr().err


def test_grid_axes_and_order() -> None:
    torque = parse_vary('input.torque=0:48:13')
    np.testing.assert_allclose(torque.values, np.arange(0, 49, 4.0))
    assert parse_vary('initial.speed=50:300:11').values[1] == 75.0
    points = grid_points([parse_vary('input.torque=0,1'), parse_vary('stiffness.phases[2]=0,0.25,0.5')])
    assert [(p['input.torque'], p['stiffness.phases[2]']) for p in points] == [
        (0.0, 0.0), (0.0, 0.25), (0.0, 0.5), (1.0, 0.0), (1.0, 0.25), (1.0, 0.5)]
    assert parse_vary('pinion.teeth=20:30:6').values == (20, 22, 24, 26, 28, 30)


def test_latin_hypercube_one_point_per_stratum() -> None:
    axes = [parse_vary('input.torque=0:48', 'lhs'), parse_vary('initial.speed=50:300', 'lhs')]
    n = 20
    points = latin_hypercube_points(axes, n, seed=3)
    assert points == latin_hypercube_points(axes, n, seed=3)
    for axis, (lo, hi) in zip(('input.torque', 'initial.speed'), ((0, 48), (50, 300))):
        values = np.array([p[axis] for p in points])
        strata = np.floor((values - lo) / (hi - lo) * n).astype(int)
        assert sorted(strata) == list(range(n))  # each of the n slices holds exactly one point


def test_a_csv_map_with_units(tmp_path: Path, capsys) -> None:
    out = tmp_path / 'm.csv'
    status = main(['map', '--set', 'integrator.method=rk4', '--vary', 'input.torque=0,3', '--vary',
                   'stiffness.phases[2]=0,0.5', '--scheduler', 'serial', '--out', str(out),
                   '--plot', str(tmp_path / 'm.png')])
    assert status == 0, capsys.readouterr().err
    header = out.read_text().splitlines()[0].split(',')
    assert header[:3] == ['point', 'input.torque [N*m]', 'stiffness.phases[2]']
    assert 'min_preload [m]' in header and 'min_preload_runs' in header
    rows = np.loadtxt(out, delimiter=',', skiprows=1)
    assert rows.shape == (4, len(header))
    assert (tmp_path / 'm.png').stat().st_size > 1000


def test_a_large_map_says_what_it_prepares_before_its_progress(tmp_path: Path, capsys, monkeypatch) -> None:
    """A map of 10^5 points was silent for a minute and a half before its first progress line."""
    from antibacklash_ros.cli import map as map_cli

    argv = ['map', '--set', 'integrator.method=rk4', '--vary', 'input.torque=0,3', '--scheduler', 'serial',
            '--compute', 'dte', '--set', 'simulation.duration=0.02', '--out', str(tmp_path / 'm.csv')]
    assert main(argv) == 0
    assert 'preparing' not in capsys.readouterr().err
    monkeypatch.setattr(map_cli, 'LARGE_MAP', 2)
    assert main([*argv, '--fresh']) == 0
    assert 'map: 2 points: preparing their runs' in capsys.readouterr().err


@pytest.mark.parametrize(('vary', 'extra'), [
    ('mechanism.split_pinion.preload_torque=10,20', []),   # another mechanism.kind's field
    ('sensor.delay=0,0.001', []),                          # the points apply no sensor model
    ('errors.layout_angle=0.5,1', []),                     # an error that is off (no runout, no spacing)
    ('stiffness.pinion_pinion.ratio=1.2,1.6', ['--set', 'stiffness.pinion_pinion.model=constant']),
])
def test_a_field_the_points_never_read_is_refused(vary: str, extra: list[str], tmp_path: Path, capsys) -> None:
    """Each gave a table of identical rows: the mechanism the points build is the same at both ends."""
    status = main(['map', '--vary', vary, '--compute', 'dte', '--scheduler', 'serial', *extra,
                   '--out', str(tmp_path / 'm.csv')])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and 'no map point reads it here' in err[0], err
    assert not (tmp_path / 'm.csv').exists()


def test_a_field_of_the_points_mechanism_is_taken(tmp_path: Path) -> None:
    """The same field under the wave model it shapes is a map axis (not refused by the check)."""
    from antibacklash_ros.cli.map import check_mechanism_effect
    from antibacklash_ros.config import load_config
    from antibacklash_ros.mapping.axes import parse_vary

    axis = parse_vary('stiffness.pinion_pinion.ratio=1.2,1.6', 'grid')
    check_mechanism_effect(axis, load_config(), {axis.ref.name: axis.ref})
