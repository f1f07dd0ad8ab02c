"""Resumable maps: the journal survives a kill, a rerun finishes with the same table, torn lines are dropped."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from antibacklash_ros.config import load_config
from antibacklash_ros.mapping.axes import grid_points, parse_vary, point_config
from antibacklash_ros.mapping.engine import Point, model_fingerprint, point_key, run_map
from antibacklash_ros.mapping.evaluate import MapSettings
from antibacklash_ros.mapping.executors import SerialExecutor
from antibacklash_ros.mapping.journal import Journal, journal_path
from antibacklash_ros.mapping.table import read_table

ROOT = Path(__file__).resolve().parents[1]
# RK4 throughout: no exponential tables, so that a point takes a fraction of a second.
MAP = ['map', '--set', 'integrator.method=rk4', '--vary', 'input.torque=0:10:6', '--vary', 'initial.speed=90,110']


def _cli(args: list[str], cwd: Path, **kwargs) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, '-m', 'antibacklash_ros.cli.main', *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


def _lines(path: Path) -> int:
    return path.read_bytes().count(b'\n') if path.exists() else 0


def test_kill_part_way_then_rerun_gives_the_same_table(tmp_path: Path) -> None:
    whole = tmp_path / 'whole'
    cut = tmp_path / 'cut'
    whole.mkdir()
    cut.mkdir()
    done = _cli([*MAP, '--workers', '1', '--out', 'map.csv'], whole)
    out, err = done.communicate(timeout=300)
    assert done.returncode == 0, err
    assert not journal_path(whole / 'map.csv').exists()  # removed once the table is written
    # The same map, killed (the whole process group, workers too) once some points are in the journal.
    proc = _cli([*MAP, '--workers', '1', '--out', 'map.csv'], cut, start_new_session=True)
    journal = journal_path(cut / 'map.csv')
    deadline = time.monotonic() + 120
    while _lines(journal) < 3 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert proc.poll() is None, 'the map finished before it could be killed'
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    assert not (cut / 'map.csv').exists()
    finished = _lines(journal) - 1
    assert 1 <= finished < 12
    rerun = _cli([*MAP, '--workers', '1', '--out', 'map.csv'], cut)
    out, err = rerun.communicate(timeout=300)
    assert rerun.returncode == 0, err
    assert f'({finished} from the journal)' in out
    assert (cut / 'map.csv').read_bytes() == (whole / 'map.csv').read_bytes()


def _points(torques: str = 'input.torque=0,5') -> tuple[list[Point], MapSettings]:
    config = load_config(overrides=['integrator.method=rk4'])
    axes = [parse_vary(torques)]
    refs = {a.ref.name: a.ref for a in axes}
    return [Point(v, point_config(config, v, refs)) for v in grid_points(axes)], MapSettings()


def test_journal_points_are_taken_not_recomputed(tmp_path: Path) -> None:
    points, settings = _points()
    journal = Journal(tmp_path / 'm.journal')
    fake = {'min_preload': 1.25e-6, 'min_preload_static': 1.0e-6, 'min_preload_runs': 3.0}
    journal.add(point_key(points[1].config, settings, model_fingerprint()), {'input.torque': 5.0}, fake)
    journal.close()
    again = Journal(tmp_path / 'm.journal')
    result = run_map(points, settings, SerialExecutor(), again)
    assert result.resumed == 1 and result.runs == 1
    assert result.results[1] == fake  # from the journal, not computed
    assert result.results[0]['min_preload'] == 0.0
    again.close()
    assert len(Journal(tmp_path / 'm.journal').done) == 2


def test_a_torn_last_line_is_dropped_and_cut_off(tmp_path: Path) -> None:
    path = tmp_path / 'm.journal'
    journal = Journal(path)
    journal.add('a' * 64, {'x': 1.0}, {'min_preload': 0.1 + 0.2})
    journal.close()
    whole = path.read_bytes()
    with path.open('ab') as fh:
        fh.write(b'{"key": "bbbb", "point": {"x": 2.0}, "resu')  # killed in the middle of a write
    again = Journal(path)
    assert again.done == {'a' * 64: {'min_preload': 0.1 + 0.2}}  # bit for bit (repr)
    assert again.dropped == 1
    assert path.read_bytes() == whole
    again.add('c' * 64, {'x': 3.0}, {'min_preload': 1.0})
    again.close()
    assert set(Journal(path).done) == {'a' * 64, 'c' * 64}


def test_a_garbled_line_in_the_middle_is_skipped(tmp_path: Path) -> None:
    path = tmp_path / 'm.journal'
    journal = Journal(path)
    journal.add('a' * 64, {}, {'v': 1.0})
    journal.close()
    with path.open('ab') as fh:
        entry = json.dumps({'key': 'b' * 64, 'point': {}, 'result': {'v': 2.0}})
        fh.write(b'\x00\x00garbage\n' + entry.encode() + b'\n')
    again = Journal(path)
    assert set(again.done) == {'a' * 64, 'b' * 64} and again.dropped == 1


@pytest.mark.parametrize('content', [b'', b'not json\n', b'{"journal": "something else"}\n'])
def test_a_file_that_is_not_a_journal_is_refused(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / 'm.journal'
    path.write_bytes(content)
    with pytest.raises(ValueError, match='not a map journal'):
        Journal(path)
    assert Journal(path, fresh=True).done == {}


def test_keys_follow_every_input(tmp_path: Path) -> None:
    points, settings = _points()
    fp = model_fingerprint()
    key = point_key(points[0].config, settings, fp)
    assert key == point_key(points[0].config, MapSettings(), fp)
    assert key != point_key(points[1].config, settings, fp)
    assert key != point_key(points[0].config, MapSettings(tolerance=1e-9), fp)
    assert key != point_key(points[0].config, settings, fp + 'x')
    other = load_config(overrides=['integrator.method=rk4', 'input.torque=0.0', 'damping.pinion_pinion_ratio=0.06'])
    assert key != point_key(other, settings, fp)


def test_keys_are_the_digest_of_the_whole_configuration_as_json(tmp_path: Path) -> None:
    """The journal's key is sha256 of json.dumps({'config': to_mapping(config), 'files': ..., settings,
    model}, sort_keys=True): made section by section now (with sections cached across points), it
    must stay that text, or a journal would no longer match its own points (or two points match)."""
    import hashlib

    from antibacklash_ros.config import replace_fields, to_mapping

    table = tmp_path / 'k.csv'
    table.write_text('roll,stiffness\n0,5e8\n0.5,6e8\n')
    base = load_config()
    configs = [base, replace_fields(base, {'input.torque': 12.5, 'stiffness.phases': [0.0, 0.5, 0.25, 0.75]}),
               replace_fields(base, {'stiffness.rack_pinion.model': 'table', 'stiffness.rack_pinion.table_file':
                                     str(table)}),
               replace_fields(base, {'errors.centre_distance': [1e-6, 0.0, -2e-6, 0.0], 'initial.speed': 1.5})]
    settings, fp = MapSettings(), model_fingerprint()
    for config in configs:
        files = {}
        if config.stiffness.rack_pinion.table_file:
            name = config.stiffness.rack_pinion.table_file
            files[name] = hashlib.sha256(Path(name).read_bytes()).hexdigest()
        text = json.dumps({'config': to_mapping(config), 'files': files, 'settings': settings.to_mapping(),
                           'model': fp}, sort_keys=True, allow_nan=True)
        assert point_key(config, settings, fp) == hashlib.sha256(text.encode()).hexdigest()
    assert len({point_key(c, settings, fp) for c in configs}) == len(configs)
    # a table file that changes changes the key (its digest is cached per version of the file)
    before = point_key(configs[2], settings, fp)
    time.sleep(0.01)
    table.write_text('roll,stiffness\n0,5e8\n0.5,6.5e8\n')
    assert point_key(configs[2], settings, fp) != before


def test_parquet_table_units_and_metadata(tmp_path: Path) -> None:
    proc = _cli(['map', '--set', 'integrator.method=rk4', '--vary', 'input.torque=0,2', '--scheduler', 'serial',
                 '--out', 'm.parquet', '--compute', 'min-preload'], tmp_path)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    cols, meta = read_table(tmp_path / 'm.parquet')
    assert list(cols)[:2] == ['point', 'input.torque']
    assert cols['input.torque'].unit == 'N*m' and cols['min_preload'].unit == 'm'
    np.testing.assert_array_equal(cols['input.torque'].values, [0.0, 2.0])
    assert meta['criterion'] == 'steady' and meta['config']['integrator']['method'] == 'rk4'
    # Static closed form |T| / (2 R k_p) beside the bisection.
    r, k = 0.024, 4.48e8
    assert cols['min_preload_static'].values[1] == pytest.approx(2.0 / (2 * r * k), rel=1e-3)
    assert cols['min_preload'].values[1] >= cols['min_preload_static'].values[1]
