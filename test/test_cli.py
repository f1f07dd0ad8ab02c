"""The ``antibacklash`` command line: outputs, figures and one-line errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from antibacklash_ros.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
R, KP, KR = 0.024, 4.48e8, 5.68e8
CONSTANT = ['--set', 'stiffness.pinion_pinion.model=constant', '--set', 'stiffness.rack_pinion.model=constant']


def test_simulate_writes_si_csv_and_plot(tmp_path: Path) -> None:
    """The CSV has the documented columns; with strong damping its last TE is the closed form."""
    csv, png = tmp_path / 'run.csv', tmp_path / 'te.png'
    code = main(['simulate', *CONSTANT, '--set', 'damping.pinion_pinion_ratio=0.5', '--set',
                 'damping.rack_pinion_ratio=0.5', '--preload', '5e-6', '--duration', '0.01', '--torque', '12',
                 '--out', str(csv), '--plot', str(png)])
    assert code == 0
    header = csv.read_text().splitlines()[0]
    assert header == 't,theta1,theta2,theta3,x,x12,x13,x24,x34,te'
    data = np.loadtxt(csv, delimiter=',', skiprows=1)
    assert data[-1, 0] == pytest.approx(0.01)
    assert data[-1, 9] == pytest.approx(-12 / (2 * R) * (1 / KP + 1 / KR), rel=1e-5)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b'\x89PNG'


def test_simulate_rise_time_ramps_the_torque(tmp_path: Path) -> None:
    """With a 5 ms ramp the TE at 1 ms is about a fifth of the step's steady value."""
    csv = tmp_path / 'ramp.csv'
    main(['simulate', *CONSTANT, '--set', 'damping.pinion_pinion_ratio=0.5', '--set', 'damping.rack_pinion_ratio=0.5',
          '--rise-time', '0.005', '--duration', '0.002', '--out', str(csv)])
    data = np.loadtxt(csv, delimiter=',', skiprows=1)
    te_1ms = data[np.argmin(np.abs(data[:, 0] - 0.001)), 9]
    assert te_1ms == pytest.approx(0.2 * -24 / (2 * R) * (1 / KP + 1 / KR), rel=0.05)


def test_min_preload_static_is_the_closed_form(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """min-preload --methods static prints and writes |T| / (2 R k12) for each torque."""
    out = tmp_path / 'mp.csv'
    assert main(['min-preload', *CONSTANT, '--torque', '0:24:12', '--methods', 'static', '--out', str(out)]) == 0
    data = np.loadtxt(out, delimiter=',', skiprows=1)
    np.testing.assert_allclose(data[:, 2], data[:, 0] / (2 * R * KP), rtol=1e-9, atol=1e-15)
    assert '1.1161' in capsys.readouterr().out


def test_stiffness_csv_and_plot(tmp_path: Path) -> None:
    """stiffness writes one row per sample over the cycles with the model's mean."""
    csv, png = tmp_path / 'k.csv', tmp_path / 'k.png'
    assert main(['stiffness', '--cycles', '1', '--samples', '400', '--out', str(csv), '--plot', str(png)]) == 0
    data = np.genfromtxt(csv, delimiter=',', names=True)
    assert data.size == 401
    assert np.mean(data['k_pinion_pinion'][:-1]) == pytest.approx(4.48e8, rel=1e-3)
    assert data['roll_angle'][-1] == pytest.approx(2 * np.pi / 24)
    assert png.exists()


@pytest.mark.parametrize(
    'argv',
    [
        ['simulate', '--preload', '-1'],
        ['simulate', '--set', 'nonsense'],
        ['simulate', '--config', '/no/such/file.yaml'],
        ['min-preload', '--torque', 'lots'],
        ['min-preload', '--methods', 'guess'],
        ['stiffness', '--set', 'stiffness.rack_pinion.model=table'],
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    """Bad input ends with one error line on stderr and status 2."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'error:' in err[0]


@pytest.mark.parametrize('field', ['pinion.mass=1e-30', 'rack.mass=1e-30', 'pinion.module=1e-30'])
def test_valid_values_the_step_cannot_follow_are_one_line_and_exit_2(field: str, tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    """Values inside their ranges but absurd (a body of 1e-30 kg, a module of 1e-30 m: modes far
    beyond what a 10 us step follows) make the state non-finite: one error line saying the model
    diverged (not a traceback), status 2, and no CSV left behind."""
    out = tmp_path / 'out.csv'
    assert main(['simulate', '--duration', '0.005', '--set', field, '--out', str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('antibacklash simulate: error:') and 'diverged' in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_console_script_prints_no_traceback() -> None:
    """The real entry point, in a process of its own, fails cleanly."""
    proc = subprocess.run([sys.executable, '-m', 'antibacklash_ros.cli.main', 'simulate', '--torque', 'inf'],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2
    assert 'Traceback' not in proc.stderr and 'input.torque' in proc.stderr


def test_geometry_warnings_once_each_as_one_line() -> None:
    """The undercut and interference warnings of the paper's gears (raised from several call
    sites while the mechanism is built) reach the user once each, one line, without Python's
    file-and-line form."""
    proc = subprocess.run([sys.executable, '-m', 'antibacklash_ros.cli.main', 'stiffness', '--no-geometry',
                           '--config', str(ROOT / 'config' / 'paper_geometry.yaml')],
                          capture_output=True, text=True, timeout=300, cwd=ROOT, check=False)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 3 and len(set(lines)) == 3
    assert all(line.startswith('antibacklash stiffness: warning: ') for line in lines)
    assert any('undercut' in line for line in lines) and sum('interference' in line for line in lines) == 2
    assert 'GeometryWarning' not in proc.stderr and '.py:' not in proc.stderr


def test_every_subcommand_has_help() -> None:
    """--help of each subcommand exits 0."""
    for command in ('simulate', 'stiffness', 'min-preload', 'paper', 'bag'):
        with pytest.raises(SystemExit) as done:
            main([command, '--help'])
        assert done.value.code == 0


def test_progress_time_left_is_the_speed_since_the_first_report(monkeypatch: pytest.MonkeyPatch,
                                                                capsys: pytest.CaptureFixture[str]) -> None:
    """10 s of set-up, then 1 % a second: 98 s left at 2 % (not the 539 s that counting the
    set-up as progress gives), none claimed before there is a speed, 0 at the end."""
    from antibacklash_ros.cli import common

    clock = [100.0]
    monkeypatch.setattr(common.time, 'monotonic', lambda: clock[0])
    progress = common.Progress('replaying')
    for now, fraction in ((110.0, 0.01), (111.0, 0.02), (209.0, 1.0)):
        clock[0] = now
        progress(fraction)
    progress.done()
    lines = capsys.readouterr().err.strip('\n').split('\r')[1:]
    assert lines == ['replaying:   1.0 %    10.0 s elapsed,    ... s left ',
                     'replaying:   2.0 %    11.0 s elapsed,   98.0 s left ',
                     'replaying: 100.0 %   109.0 s elapsed,    0.0 s left ']
