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
        # values the other commands refuse were numbers here ('static nan', 'paper 0.0000'), and
        # a negative comparison torque ran as the positive one
        ['min-preload', '--torque', 'nan', '--methods', 'static,paper'],
        ['min-preload', '--torque', '24,inf', '--methods', 'static'],
        ['min-preload', '--torque', '5000', '--methods', 'static'],
        ['compare', '--no-search', '--torque=-24'],
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    """Bad input ends with one error line on stderr and status 2, naming the option."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'error:' in err[0]
    option = next((a for a in argv if a.startswith('--') and a not in ('--no-search', '--methods')), '')
    assert option.split('=')[0] in err[0] or option in ('--set', '--config', '--preload'), err[0]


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


def _cli(*argv: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'antibacklash_ros.cli.main', *argv], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_two_runs_writing_one_csv_leave_one_whole_file(tmp_path: Path) -> None:
    """Two simulations into the same --out at once: each writes its own partial file, so the
    CSV is one run's, whole (every row, times increasing, one torque), and nothing else is left."""
    out = tmp_path / 'same.csv'
    runs = [_cli('simulate', '--duration', '0.2', '--torque', str(t), *CONSTANT, '--out', str(out)) for t in (10, 20)]
    for run in runs:
        _, err = run.communicate(timeout=300)
        assert run.returncode == 0, err
    table = np.loadtxt(out, delimiter=',', skiprows=1)
    assert table.shape == (20001, 10)
    assert np.all(np.diff(table[:, 0]) > 0)
    te_end = table[-1, -1]
    assert any(abs(te_end - (-t / (2 * R) * (1 / KP + 1 / KR))) < 0.05 * t / (2 * R) * (1 / KP + 1 / KR)
               for t in (10, 20))  # the steady TE of one of the two torques
    assert sorted(p.name for p in tmp_path.iterdir()) == ['same.csv']


@pytest.mark.parametrize('argv', [
    ['stiffness', '--no-geometry', '--model', 'wave', '--cycles', '20000'],
    ['simulate', '--duration', '5'],
], ids=['stiffness', 'simulate'])
def test_sigterm_while_writing_leaves_no_file(tmp_path: Path, argv: list[str]) -> None:
    """SIGTERM once the output is being written: status 130, 'interrupted', neither the CSV
    nor its partial file left (the stiffness CSV was cut mid-row, simulate left its partial)."""
    import signal
    import time

    out = tmp_path / 'out.csv'
    run = _cli(*argv, '--out', str(out))
    deadline = time.monotonic() + 240
    while not any(p.name.startswith('.out.csv.partial-') and p.stat().st_size > 0 for p in tmp_path.iterdir()):
        assert run.poll() is None and time.monotonic() < deadline, run.communicate()
        time.sleep(0.02)
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 130 and 'interrupted' in err and 'Traceback' not in err, err
    assert list(tmp_path.iterdir()) == []


def test_min_preload_plot_joins_the_torques_in_order(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """Torques given as 24,-24,0: the static line runs -24, 0, 24 with its values (the closed
    form is |T|-symmetric: a V), not in the order given."""
    from antibacklash_ros.cli import plots

    figures = []
    monkeypatch.setattr(plots, 'save', lambda fig, path: figures.append(fig))
    assert main(['min-preload', '--torque', '24,-24,0', '--methods', 'static', '--plot', str(tmp_path / 'p.png'),
                 *CONSTANT]) == 0
    (line,) = figures[0].axes[0].lines
    x, y = line.get_xdata(), line.get_ydata()
    np.testing.assert_array_equal(x, [-24.0, 0.0, 24.0])
    assert y[1] == pytest.approx(0.0, abs=1e-9) and y[0] == pytest.approx(y[2]) and y[0] > 0


@pytest.mark.parametrize(('argv', 'words'), [
    (['simulate', '--plot', 'NAME'], ['--plot', 'NAME', 'extension', '.png']),
    (['simulate', '--plot', '{tmp}'], ['--plot', 'is a directory']),
    (['simulate', '--out', '{tmp}/no/such.csv'], ['--out', 'no such directory']),
    (['simulate', '--out='], ['--out', 'empty']),
    (['stiffness', '--plot', '{tmp}/f.nope'], ['--plot', 'extension']),
    (['bag', 'compare', 'x', '--plot', '{tmp}/f'], ['--plot', 'extension']),
    (['map', '--out', '{tmp}', '--vary', 'input.torque=0:1:2'], ['--out', 'is a directory']),
])
def test_output_paths_are_refused_before_any_work(argv: list[str], words: list[str], tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """An output that cannot be written as asked is refused when parsed (status 2, naming the
    option), not after the run (a directory), nor written elsewhere (NAME.png for NAME)."""
    argv = [a.replace('{tmp}', str(tmp_path)) for a in argv]
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert all(w in err for w in words), err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_plot_is_written_in_the_format_of_its_extension(tmp_path: Path) -> None:
    """--plot x.pdf is a PDF and x.svg an SVG, at exactly that name; no partial file left."""
    for name, magic in (('x.pdf', b'%PDF'), ('x.svg', b'<?xml')):
        assert main(['stiffness', '--cycles', '1', '--no-geometry', '--plot', str(tmp_path / name)]) == 0
        assert (tmp_path / name).read_bytes().startswith(magic)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['x.pdf', 'x.svg']


def test_a_runaway_rack_stops_where_the_step_no_longer_resolves_its_meshes(
        capsys: pytest.CaptureFixture[str]) -> None:
    """External load mode with no load: 24 N m accelerates the rack without bound (about 1000
    m/s^2). Past half a mesh cycle a step, 0.5 p / h = 314 m/s for the 6.28 mm pitch at 10 us,
    the stiffness aliases and contact states come out wrong (at 1500 m/s: a DTE of -520 um and
    then a non-finite state): one line naming the speed, status 2."""
    status = main(['simulate', '--set', 'load.mode=external', '--set', 'initial.speed=0', '--duration', '1'])
    err = [line for line in capsys.readouterr().err.strip().splitlines() if 'error:' in line]  # not progress
    assert status == 2 and len(err) == 1 and 'mesh cycles a step' in err[0], err
    speed = float(err[0].split('runs at ')[1].split(' m/s')[0])
    assert 0.5 * np.pi * 0.002 / 1e-5 < speed < 2 * 0.5 * np.pi * 0.002 / 1e-5
    assert 'masses' not in err[0]  # not the hint of a step too long for the modes


@pytest.mark.parametrize(('interval', 'nearest'), [('1.5e-5', '1e-05 or 2e-05 s'), ('1.0001e-3', '0.001 or 0.00101 s')])
def test_an_output_interval_between_steps_is_refused_naming_the_nearest(interval: str, nearest: str,
                                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """Samples come after whole steps of 10 us: --interval 1.5e-5 was written every 2e-5 s without a word."""
    assert main(['simulate', '--duration', '1e-2', '--interval', interval]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'simulation.output_interval' in err[0] and nearest in err[0], err


def test_an_output_interval_of_whole_steps_is_kept(tmp_path: Path) -> None:
    assert main(['simulate', '--duration', '1e-3', '--interval', '3e-5', '--out', str(tmp_path / 'r.csv')]) == 0
    t = np.genfromtxt(tmp_path / 'r.csv', delimiter=',', names=True)['t']
    np.testing.assert_allclose(np.diff(t), 3e-5, rtol=1e-9)


def test_min_preload_notes_a_result_the_preload_commands_cannot_reach(capsys: pytest.CaptureFixture[str]) -> None:
    """The static closed form at 48 N m is 2.23 um (twice its 1.12 um at 24 N m, MODEL.md): above an
    input.max_preload of 2 um, a command of it would be refused by the node; the table said nothing."""
    bound = ['--set', 'input.max_preload=2e-6', '--methods', 'static']
    assert main(['min-preload', '--torque', '24', *bound]) == 0
    assert 'note:' not in capsys.readouterr().out
    assert main(['min-preload', '--torque', '0,24,48', *bound]) == 0
    notes = [line for line in capsys.readouterr().out.splitlines() if line.startswith('note:')]
    assert len(notes) == 1 and 'static' in notes[0] and 'input.max_preload = 2 um' in notes[0], notes
    assert 'T = 48 N m' in notes[0] and '24' not in notes[0].split('(')[0]


def test_a_negative_number_in_exponent_form_is_a_value_not_an_option(capsys: pytest.CaptureFixture[str]) -> None:
    """argparse (3.11) read -1e-6 as an option: '--preload -1e-6' said 'expected one argument'."""
    assert main(['simulate', '--preload', '-1e-6', '--duration', '1e-3']) == 2
    err = capsys.readouterr().err
    assert 'preload.delta1 = -1e-06: out of range' in err and 'expected one argument' not in err, err
    assert main(['simulate', '--torque', '-2.4e1', '--duration', '1e-3']) == 0
    reverse = capsys.readouterr().out
    assert main(['simulate', '--torque=-24', '--duration', '1e-3']) == 0
    assert capsys.readouterr().out == reverse


def test_min_preload_harmonic_balance_is_converged_by_default(tmp_path: Path) -> None:
    """The full harmonic balance used the paper's m = 2 by default: 1.156 um at 24 N m where the
    nonlinear bisection finds 1.883 um. By default it is now converged (m = 64, as `paper` runs
    it) and within 1 % of the bisection; --harmonics still sets m for both."""
    out = tmp_path / 'mp.csv'
    assert main(['min-preload', '--methods', 'paper,harmonic,nonlinear', '--out', str(out)]) == 0
    row = np.genfromtxt(out, delimiter=',', names=True)
    assert float(row['harmonic']) == pytest.approx(float(row['nonlinear']), rel=0.01)
    assert float(row['paper']) < 0.7 * float(row['nonlinear'])  # Eq. 8 as printed (m = 2) stays the paper's
    assert main(['min-preload', '--methods', 'harmonic', '--harmonics', '2', '--out', str(out)]) == 0
    assert float(np.genfromtxt(out, delimiter=',', names=True)['harmonic']) < 0.7 * float(row['nonlinear'])


@pytest.mark.parametrize('argv', [['simulate', '--duration', '2e-3'], ['min-preload', '--methods', 'static']])
def test_two_outputs_at_one_path_are_refused(argv: list[str], tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """--out same.png --plot same.png wrote the CSV, then the plot over it, and said it wrote both."""
    same = tmp_path / 'same.png'
    assert main([*argv, '--out', str(same), '--plot', str(same)]) == 2
    err = capsys.readouterr().err
    assert '--out and --plot both write' in err and not same.exists(), err


def test_the_simulate_summary_says_what_was_simulated_and_sampled(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    """--duration 0.01 --interval 0.004 said 'simulated 0.008 s' (the last sample): it simulated
    0.01 s and sampled 3 times; the TE range is the samples', the gap minima every step's."""
    assert main(['simulate', '--duration', '0.01', '--interval', '0.004']) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith('simulated 0.01 s, 3 samples every 0.004 s (the last at 0.008 s)'), line
    assert 'TE at the samples' in line and '(over every step)' in line


@pytest.mark.parametrize(('argv', 'words'), [(['--duration', '1e-9'], 'shorter than one step'),
                                             (['--duration', '0.01', '--interval', '0.1'], 'no sample after')])
def test_a_run_with_nothing_to_sample_is_refused(argv: list[str], words: str,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """1e-9 s printed gaps of inf; an interval beyond the duration one sample and a separation."""
    assert main(['simulate', *argv]) == 2
    assert words in capsys.readouterr().err


def test_min_preload_notes_that_the_closed_form_assumes_the_papers_load(capsys: pytest.CaptureFixture[str]) -> None:
    """Under load.mode external the static closed form (1.116 um at 24 N m) was printed beside the
    bisection's 1.330 um without a word; it holds the rack force at -T/R."""
    assert main(['min-preload', '--methods', 'static']) == 0
    assert 'note:' not in capsys.readouterr().out
    assert main(['min-preload', '--methods', 'static', '--set', 'load.mode=external']) == 0
    notes = [x for x in capsys.readouterr().out.splitlines() if x.startswith('note:')]
    assert notes == ["note: static assumes load.mode constant_speed (rack force -T/R, no acceleration); under "
                     "load.mode external only nonlinear is the mechanism's"]


def test_an_os_error_names_its_path_and_a_closed_pipe_is_quiet(monkeypatch: pytest.MonkeyPatch,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    """An OSError printed its errno text alone ('[Errno 2] No such file or directory'); a reader
    that went away (| head) printed 'error: [Errno 32] Broken pipe'."""
    from antibacklash_ros.cli import simulate

    def missing(args):  # noqa: ANN001, ANN202
        raise FileNotFoundError(2, 'No such file or directory', '/nowhere/table.csv')

    monkeypatch.setattr(simulate, 'run', missing)
    assert main(['simulate']) == 2
    assert capsys.readouterr().err.strip() == \
        'antibacklash simulate: error: /nowhere/table.csv: No such file or directory'

    def closed(args):  # noqa: ANN001, ANN202
        raise BrokenPipeError(32, 'Broken pipe')

    monkeypatch.setattr(simulate, 'run', closed)
    monkeypatch.setattr('os.dup2', lambda *a: None)  # keep this process's stdout
    assert main(['simulate']) == 141
    assert capsys.readouterr().err == ''
