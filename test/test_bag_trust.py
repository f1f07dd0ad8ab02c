"""Bags written by another program (``rosbags`` directly, both storages, bag versions 8 and 9):
the replay applies the node's rule, ``bag compare`` never passes a comparison of nothing or
of a part, unstamped joint states do not lose commands."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from bag_support import DATA, GOLDEN_CONFIG
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from antibacklash_ros.bag.compare import compare
from antibacklash_ros.bag.messages import deserialize, float64, joint_state, serialize, typestore
from antibacklash_ros.bag.reader import read_bag
from antibacklash_ros.bag.replay import SampleTimes, resolve_origin
from antibacklash_ros.bag.run import replay_bag
from antibacklash_ros.bag.topics import BagTopics, MsgType
from antibacklash_ros.cli.main import main
from antibacklash_ros.config import load_config

TOPICS = BagTopics()
T0 = 1_700_000_000_000_000_000
"""A bag time of the real machine [ns]."""
MS = 1_000_000

FORMATS = [pytest.param(StoragePlugin.SQLITE3, 9, id='sqlite3-v9'),
           pytest.param(StoragePlugin.MCAP, 9, id='mcap-v9'),
           pytest.param(StoragePlugin.SQLITE3, 8, id='sqlite3-v8'),
           pytest.param(StoragePlugin.MCAP, 8, id='mcap-v8')]


def rosbags_bag(path, entries, plugin=StoragePlugin.SQLITE3, version=9):
    """Write (topic, msgtype, bag time, CDR bytes) with rosbags' own writer (not ours)."""
    writer = Writer(path, version=version, storage_plugin=plugin)
    writer.open()
    conns = {}
    for topic, msgtype, t, data in entries:
        if topic not in conns:
            conns[topic] = writer.add_connection(topic, msgtype.value, typestore=typestore())
        writer.write(conns[topic], t, data)
    writer.close()
    return path


def joint_command(t, names, efforts, stamp=0):
    msg = joint_state(stamp, tuple(names), np.zeros(0), np.zeros(0), np.array(efforts, dtype=float))
    return ('/joint_commands', MsgType.JOINT_STATE, t, serialize(msg, MsgType.JOINT_STATE))


def torque(t, value):
    return ('/torque', MsgType.FLOAT64, t, serialize(float64(value), MsgType.FLOAT64))


def replayed_efforts(path):
    """Torque on pinion 1 in the replayed joint states (the input the model held) [N m]."""
    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic == '/joint_states']
        return np.array([(t, deserialize(d, MsgType.JOINT_STATE).effort[0])
                         for _, t, d in reader.messages(connections=conns)])


@pytest.mark.parametrize(('plugin', 'version'), FORMATS)
def test_joint_commands_follow_the_node_rule(tmp_path, plugin, version):
    """What the node keeps: 10 N m; each later message is refused whole by the node (names and
    efforts of different lengths, a name twice, one effort out of bounds, a NaN)."""
    entries = [
        joint_command(T0 + 1 * MS, ['pinion1_joint'], [10.0]),
        joint_command(T0 + 2 * MS, ['pinion1_joint', 'rack_joint'], [30.0]),
        joint_command(T0 + 3 * MS, ['pinion1_joint', 'pinion1_joint'], [40.0, 40.0]),
        joint_command(T0 + 4 * MS, ['pinion1_joint', 'rack_joint'], [60.0, 1e9]),  # |F| > max_rack_force
        joint_command(T0 + 5 * MS, ['pinion1_joint', 'rack_joint'], [70.0, float('nan')]),
        joint_command(T0 + 6 * MS, ['pinion2_joint'], [80.0]),  # an idler only: nothing drivable
        torque(T0 + 7 * MS, 2000.0),  # |T| > max_torque = 1000
        torque(T0 + 8 * MS, float('nan')),
    ]
    bag = rosbags_bag(tmp_path / 'bag', entries, plugin, version)
    result = replay_bag(bag, tmp_path / 'out', load_config(None), TOPICS, samples=SampleTimes.GRID, rate=1000.0,
                        tail=0.005)
    assert (result.summary.commands, result.summary.rejected) == (1, 7)
    efforts = replayed_efforts(result.path)
    after = efforts[efforts[:, 0] >= T0 + 1 * MS]
    assert after.shape[0] >= 12
    np.testing.assert_array_equal(after[:, 1], 10.0)


def test_cli_reports_rejections(tmp_path, capsys):
    bag = rosbags_bag(tmp_path / 'bag', [joint_command(T0 + MS, ['pinion1_joint'], [10.0]),
                                         joint_command(T0 + 2 * MS, ['pinion1_joint', 'rack_joint'], [30.0])])
    assert main(['bag', 'replay', str(bag), '--out', str(tmp_path / 'out')]) == 0
    out = capsys.readouterr().out
    assert '1 commands applied, 1 rejected' in out


@pytest.mark.parametrize(('plugin', 'version'), FORMATS[:2])
def test_unstamped_joint_states_take_their_receive_times(tmp_path, plugin, version):
    """A driver that does not stamp: 201 joint states at 1 kHz with stamp 0, a torque command
    between each two. The replay samples at the receive times and applies every command
    before the last sample; the one after it is reported, not counted as applied."""
    entries = []
    for k in range(201):
        msg = joint_state(0, ('pinion1_joint', 'pinion2_joint', 'pinion3_joint', 'rack_joint'),
                          np.zeros(4), np.zeros(4), np.zeros(4))
        entries.append(('/joint_states', MsgType.JOINT_STATE, T0 + k * MS, serialize(msg, MsgType.JOINT_STATE)))
        entries.append(torque(T0 + k * MS + MS // 2, float(1 + k % 2)))
    bag = rosbags_bag(tmp_path / 'bag', entries, plugin, version)
    contents = read_bag(bag, TOPICS)
    assert contents.joint_stamps == 'receive'
    result = replay_bag(bag, tmp_path / 'out', load_config(None), TOPICS)
    s = result.summary
    assert s.samples == 201
    assert (s.commands, s.not_reached, s.rejected) == (200, 1, 0)
    efforts = replayed_efforts(result.path)
    # Sample k (k >= 1) follows the command sent half a millisecond before it: 1 + (k - 1) % 2.
    np.testing.assert_array_equal(efforts[1:, 1], 1 + np.arange(200) % 2)


def rewrite(source, target, change, plugin=StoragePlugin.SQLITE3, version=9):
    """Copy a bag message by message through ``change(topic, msgtype, t, data) -> entry or None``."""
    entries = []
    with Reader(source) as reader:
        for conn, t, data in reader.messages():
            entry = change(conn.topic, MsgType(conn.msgtype), t, bytes(data))
            if entry is not None:
                entries.append(entry)
    return rosbags_bag(target, entries, plugin, version)


def renamed(topic, msgtype, t, data):
    if topic == '/joint_states':
        msg = deserialize(data, msgtype)
        msg.name = [f'other_{n}' for n in msg.name]
        data = serialize(msg, msgtype)
    return topic, msgtype, t, data


def all_nan(topic, msgtype, t, data):
    if topic == '/joint_states':
        msg = deserialize(data, msgtype)
        msg.position = np.full(len(msg.position), np.nan)
        data = serialize(msg, msgtype)
    return topic, msgtype, t, data


def without_dte(topic, msgtype, t, data):
    return None if topic == '/dte' else (topic, msgtype, t, data)


VACUOUS = {'joint names not the twin\'s': (renamed, 'pinion1_joint'),
           'all-NaN positions': (all_nan, 'pinion1_joint'),
           'no dte': (without_dte, 'dte')}


@pytest.mark.parametrize('case', VACUOUS)
@pytest.mark.parametrize(('plugin', 'version'), [FORMATS[0], FORMATS[3]])
def test_compare_of_nothing_fails(tmp_path, capsys, case, plugin, version):
    change, missing = VACUOUS[case]
    bag = rewrite(DATA / 'offline_mcap', tmp_path / 'bag', change, plugin, version)
    status = main(['bag', 'compare', str(bag), '--config', str(GOLDEN_CONFIG)])
    out = capsys.readouterr().out
    assert status == 1, out
    line = next(line for line in out.splitlines() if line.startswith(missing + ' '))
    assert 'FAIL: not in the recorded bag' in line
    assert out.strip().endswith('FAIL')


def test_compare_of_a_part_fails_below_min_coverage(tmp_path, capsys):
    """The replayed bag holds only the first 10 of the 81 recorded samples."""
    config = load_config(GOLDEN_CONFIG)
    replayed = replay_bag(DATA / 'offline_mcap', tmp_path / 'full', config, TOPICS).path
    with Reader(replayed) as reader:
        first = sorted({t for _, t, _ in reader.messages()})[9]
    part = rewrite(replayed, tmp_path / 'part', lambda topic, msgtype, t, data: (
        (topic, msgtype, t, data) if t <= first else None))
    status = main(['bag', 'compare', str(DATA / 'offline_mcap'), str(part), '--config', str(GOLDEN_CONFIG)])
    out = capsys.readouterr().out
    assert status == 1, out
    assert 'only 10 of 81 recorded samples compared' in out and 'coverage required: 0.99' in out
    status = main(['bag', 'compare', str(DATA / 'offline_mcap'), str(part), '--config', str(GOLDEN_CONFIG),
                   '--min-coverage', '0.1'])
    assert status == 0, capsys.readouterr().out


def test_comparison_passes_only_with_signals():
    recorded = read_bag(DATA / 'offline_mcap', TOPICS)
    result = compare(recorded, recorded, resolve_origin(recorded, 'start'), joints=())
    assert result.passed  # dte alone, identical
    empty = type(result)(result.recorded, result.replayed, (), ())
    assert not empty.passed and 'nothing to compare' in empty.report()


def test_copied_golden_bag_by_rosbags_replays_the_same(tmp_path):
    """A bag rewritten by rosbags (bag version 8, MCAP) replays to the same outputs as ours."""
    copy = rewrite(DATA / 'offline_sqlite3', tmp_path / 'copy', lambda *entry: entry, StoragePlugin.MCAP, 8)
    status = main(['bag', 'compare', str(copy), '--config', str(GOLDEN_CONFIG)])
    assert status == 0
    shutil.rmtree(copy)


@pytest.mark.parametrize('preload', [None, 0.0])
def test_batched_replay_writes_the_bytes_of_the_per_sample_replay(preload):
    """A chunk of grid samples per compiled call (the torque per step) against a call and a
    snapshot per sample: the same bytes on every output topic (joint efforts and contact too),
    with the golden preload and without."""
    from antibacklash_ros.bag.encode import OutputBatch, SnapshotBuffer
    from antibacklash_ros.bag.replay import replay
    from antibacklash_ros.config import replace_fields

    config = load_config(GOLDEN_CONFIG)
    if preload is not None:
        config = replace_fields(config, {'preload.delta1': preload})
    contents = read_bag(DATA / 'offline_mcap', TOPICS)
    times = contents.joint_states.stamps
    batch = OutputBatch(('pinion1_joint', 'pinion2_joint', 'pinion3_joint', 'rack_joint'),
                        ('mesh_12', 'mesh_13', 'mesh_24', 'mesh_34'))
    out = {}
    for path in ('batched', 'per sample'):
        got = []
        buffer = SnapshotBuffer(batch, lambda t, messages: got.append(
            (t.copy(), {r: m.copy() for r, m in messages.items()})), config.integrator.time_step_ns)
        sink = buffer if path == 'batched' else (lambda t, snap, step, b=buffer: b.add(t, snap, step))
        replay(contents.commands, config, origin=0, times=times, sink=sink)
        buffer.flush()
        out[path] = ({r: np.concatenate([m[r] for _, m in got]) for r in got[0][1]},
                     np.concatenate([t for t, _ in got]))
    (a, ta), (b, tb) = out['batched'], out['per sample']
    np.testing.assert_array_equal(ta, tb)
    for role in a:
        np.testing.assert_array_equal(a[role], b[role], err_msg=str(role))


def _time_reference(t_ns, stamp, ref, source='antibacklash_twin'):
    types = typestore().types
    from antibacklash_ros.bag.messages import stamp_of

    msg = types['sensor_msgs/msg/TimeReference'](
        header=types['std_msgs/msg/Header'](stamp=stamp_of(stamp), frame_id=''), time_ref=stamp_of(ref),
        source=source)
    return ('/sim_time', MsgType.TIME_REFERENCE, t_ns, serialize(msg, MsgType.TIME_REFERENCE))


def _outputs_by_another_program(change):
    """300 ticks of joint states, dte and sim_time written by rosbags, with ``change(i, fields)``
    altering tick i's fields: names, frame, stamp, arrays, source."""
    from antibacklash_ros.model.mechanism import JOINT_NAMES

    entries = []
    rng = np.random.default_rng(5)
    for i in range(300):
        f = {'names': JOINT_NAMES, 'frame': '', 'stamp': T0 + i * MS, 'position': rng.normal(size=4),
             'velocity': rng.normal(size=4), 'effort': rng.normal(size=4), 'source': 'antibacklash_twin',
             'dte': float(rng.normal())}
        change(i, f)
        t = T0 + i * MS + 1000
        msg = joint_state(f['stamp'], f['names'], f['position'], f['velocity'], f['effort'], f['frame'])
        entries.append(('/joint_states', MsgType.JOINT_STATE, t, serialize(msg, MsgType.JOINT_STATE)))
        entries.append(('/dte', MsgType.FLOAT64, t + 1, serialize(float64(f['dte']), MsgType.FLOAT64)))
        entries.append(_time_reference(t + 2, f['stamp'], i * 10 * MS, f['source']))
    return entries


def _nan_stamp(i, f):
    if i == 200:
        f['position'][1] = np.nan
        f['dte'] = np.inf


CHANGES = {
    'alike': lambda i, f: None,
    'NaN and inf': _nan_stamp,
    # the same lengths, other bytes: a frame, names in another order, another source
    'a frame of one tick': lambda i, f: f.update(frame='odom') if i == 150 else None,
    'names swapped at one tick': lambda i, f: f.update(names=(f['names'][1], f['names'][0], *f['names'][2:]))
    if i == 77 else None,
    'another source': lambda i, f: f.update(source='antibacklash_twim') if i == 260 else None,
    # other lengths: an array missing, a longer frame
    'no velocity at one tick': lambda i, f: f.update(velocity=np.zeros(0)) if i == 10 else None,
    'stamp back inside a batch': lambda i, f: f.update(stamp=f['stamp'] - 5 * MS) if i == 123 else None,
}


@pytest.mark.parametrize('plugin,version', [FORMATS[0], FORMATS[1]])
@pytest.mark.parametrize('case', list(CHANGES))
def test_outputs_read_in_batches_are_those_read_one_at_a_time(tmp_path, case, plugin, version, monkeypatch):
    """The output series of a bag written by rosbags are read in batches of one layout (the
    messages alike but for their numbers); where a message differs (a frame, names in another
    order, another source, other lengths, a stamp going back) the reader must give what it gives
    reading every message by itself: the same series bit for bit (NaN too), the same joint names,
    the same error naming the same message."""
    import antibacklash_ros.bag.reader as reader
    from antibacklash_ros.bag.errors import BagError

    path = rosbags_bag(tmp_path / 'bag', _outputs_by_another_program(CHANGES[case]), plugin, version)

    def read():
        try:
            c = read_bag(path, TOPICS)
        except BagError as err:
            return str(err)
        return (c.joint_states.times, c.joint_states.stamps, c.joint_states.values, c.dte.times, c.dte.stamps,
                c.dte.values, c.sim_time.times, c.sim_time.stamps, c.sim_time.values, c.recorded_joints)

    batched = read()
    monkeypatch.setattr(reader, '_LAYOUTS', {})
    alone = read()
    if case == 'stamp back inside a batch':
        assert isinstance(batched, str) and 'message 124' in batched and batched == alone
        return
    assert not isinstance(batched, str), batched
    for a, b in zip(batched, alone, strict=True):
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
        else:
            assert a == b
    assert len(batched[0]) == 300
    if case == 'names swapped at one tick':  # read by name: the swapped columns back in place
        assert np.isfinite(batched[2]).all()


def _as_ros2_bag_writes(source, target, plugin, compression=None, files=1):
    """Copy a bag as ``ros2 bag record`` may write it: zstd-compressed per message or per file
    (``--compression-mode``), or split into ``files`` files of consecutive times
    (``--max-bag-duration``), one metadata.yaml listing them in order. Written by rosbags, not
    by the bag tools."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode
    from ruamel.yaml import YAML

    with Reader(source) as reader:
        connections = list(reader.connections)
        messages = [(conn.topic, t, bytes(data)) for conn, t, data in reader.messages()]
    times = np.array([t for _, t, _ in messages])
    edges = [int(times[len(times) * i // files]) for i in range(1, files)]
    parts = []
    for i in range(files):
        part = target.parent / f'{target.name}.part{i}'
        writer = Writer(part, version=9, storage_plugin=plugin)
        if compression is not None:
            writer.set_compression(CompressionMode[compression], CompressionFormat.ZSTD)
        writer.open()
        conns = {c.topic: writer.add_connection(c.topic, c.msgtype, typestore=typestore(),
                                                offered_qos_profiles=c.ext.offered_qos_profiles)
                 for c in connections}
        low, high = ([times[0]] + edges)[i], (edges + [times[-1] + 1])[i]
        for topic, t, data in messages:
            if low <= t < high:
                writer.write(conns[topic], t, data)
        writer.close()
        parts.append(part)
    if files == 1:
        parts[0].rename(target)
        return target
    yaml = YAML()
    infos = [yaml.load((p / 'metadata.yaml').read_text())['rosbag2_bagfile_information'] for p in parts]
    target.mkdir()
    whole, names = infos[0], []
    for i, (part, info) in enumerate(zip(parts, infos)):
        (data,) = [p for p in part.iterdir() if p.name != 'metadata.yaml']
        names.append(f'{target.name}_{i}{data.name[len(part.name):]}')
        data.rename(target / names[-1])
        info['files'][0]['path'] = names[-1]
        shutil.rmtree(part)
    whole['relative_file_paths'] = names
    whole['files'] = [info['files'][0] for info in infos]
    whole['message_count'] = sum(info['message_count'] for info in infos)
    for i, entry in enumerate(whole['topics_with_message_count']):
        entry['message_count'] = sum(info['topics_with_message_count'][i]['message_count'] for info in infos)
    last = infos[-1]
    end = last['starting_time']['nanoseconds_since_epoch'] + last['duration']['nanoseconds']
    whole['duration']['nanoseconds'] = end - whole['starting_time']['nanoseconds_since_epoch']
    with open(target / 'metadata.yaml', 'w') as f:
        yaml.dump({'rosbag2_bagfile_information': whole}, f)
    return target


AS_RECORDED = [pytest.param(plugin, compression, files, id=f'{name}-{label}')
               for plugin, name in ((StoragePlugin.SQLITE3, 'sqlite3'), (StoragePlugin.MCAP, 'mcap'))
               for compression, files, label in (('MESSAGE', 1, 'zstd-per-message'), ('FILE', 1, 'zstd-per-file'),
                                                 (None, 3, 'three-files'), ('MESSAGE', 2, 'zstd-two-files'))]


@pytest.mark.parametrize(('plugin', 'compression', 'files'), AS_RECORDED)
def test_compressed_and_split_bags_read_and_replay_as_the_plain_one(tmp_path, capsys, plugin, compression, files):
    """The live golden bag as ``ros2 bag record`` writes it with compression or split into files:
    read message for message as the plain bag (every file, in order; decompressed), and its
    replay matches its recording at the default tolerances."""
    copy = _as_ros2_bag_writes(DATA / 'live_sqlite3', tmp_path / 'copy', plugin, compression, files)
    from ruamel.yaml import YAML

    info = YAML().load((copy / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['compression_mode'] == (compression or '').lower()
    assert len([p for p in copy.iterdir() if p.name != 'metadata.yaml']) == files
    plain, got = read_bag(DATA / 'live_sqlite3', TOPICS), read_bag(copy, TOPICS)
    assert got.counts == plain.counts and sum(got.counts.values()) > 2000
    assert got.commands == plain.commands
    np.testing.assert_array_equal(got.joint_states.stamps, plain.joint_states.stamps)
    np.testing.assert_array_equal(got.joint_states.values, plain.joint_states.values)
    np.testing.assert_array_equal(got.dte.values, plain.dte.values)
    assert main(['bag', 'compare', str(copy), '--config', str(GOLDEN_CONFIG)]) == 0
    assert capsys.readouterr().out.rstrip().endswith('PASS')


def stamped_behind(seconds):
    """A machine bag whose joint states are stamped on a wall clock ``seconds`` behind the bag's."""
    def change(topic, msgtype, t, data):
        if topic == '/joint_states':
            msg = deserialize(data, msgtype)
            stamp = T0 + (t - first[0]) - round(seconds * 1e9)
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            data = serialize(msg, msgtype)
        return topic, msgtype, T0 + (t - first[0]), data
    first = [None]
    with Reader(DATA / 'offline_mcap') as reader:
        first[0] = reader.start_time
    return change


def test_a_wall_clock_stamped_bag_replays_from_its_start(tmp_path, capsys):
    """Joint states stamped on another machine's wall clock, 10 s behind the bag times: the
    automatic origin took them for the twin's simulated time and put zero 10 s after 1970, and
    the replay ran for ever inside one compiled call (deaf to SIGTERM); --samples grid asked for
    2.47 TiB. It replays from the bag's start; an explicit --origin stamps is refused in one line."""
    bag = rewrite(DATA / 'offline_mcap', tmp_path / 'bag', stamped_behind(10.0))
    config = load_config(GOLDEN_CONFIG)
    contents = read_bag(bag, TOPICS)
    assert resolve_origin(contents, 'auto') == contents.start
    result = replay_bag(bag, tmp_path / 'out', config, TOPICS, samples=SampleTimes.GRID, rate=200.0)
    assert result.summary.simulated == pytest.approx((contents.end - contents.start) / 1e9, abs=0.01)
    status = main(['bag', 'replay', str(bag), '--origin', 'stamps', '--out', str(tmp_path / 'o2'),
                   '--config', str(GOLDEN_CONFIG)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and 'would simulate 1.7e+09 s' in err[0], err
    assert not (tmp_path / 'o2').exists()


def test_a_message_far_in_the_future_is_refused_before_any_work(tmp_path, capsys):
    """A torque at 2^63 - 10 ns beside one at T0: a replay of 7.5e9 s began ('93 203 490 s left')."""
    bag = rosbags_bag(tmp_path / 'bag', [torque(T0, 1.0), torque(2**63 - 10, 2.0)])
    for argv in (['bag', 'replay', str(bag), '--out', str(tmp_path / 'o')],
                 ['bag', 'replay', str(bag), '--origin', 'start', '--out', str(tmp_path / 'o')],
                 ['bag', 'replay', str(bag), '--samples', 'grid', '--out', str(tmp_path / 'o')]):
        status = main([*argv, '--config', str(GOLDEN_CONFIG)])
        err = capsys.readouterr().err.strip().splitlines()
        assert status == 2 and len(err) == 1 and 'would simulate 7.523e+09 s' in err[0], (argv, err)
    assert not (tmp_path / 'o').exists()


def test_long_advances_are_cut_into_calls_of_the_same_steps():
    """A replay advances in calls of at most MAX_STEPS_PER_CALL steps (a signal is taken between
    them); the steps are those of one call, bit for bit."""
    from antibacklash_ros.bag.replay import MAX_STEPS_PER_CALL, advance_in_calls
    from antibacklash_ros.model.simulator import Simulator

    config = load_config(GOLDEN_CONFIG)
    steps = 2 * MAX_STEPS_PER_CALL + 12345
    def torque_of(a, b):
        return 10.0 + 5.0 * np.sin(np.arange(a, b) * 1e-4)

    one, cut = Simulator.from_config(config), Simulator.from_config(config)
    one.advance_steps(steps, 0, torque_of(0, steps))
    calls = []
    advance_in_calls(cut, steps, lambda a, b: calls.append((a, b)) or torque_of(a, b))
    assert [b - a for a, b in calls] == [MAX_STEPS_PER_CALL, MAX_STEPS_PER_CALL, 12345]
    np.testing.assert_array_equal(one.y, cut.y)


def every_second_nan(topic, msgtype, t, data):
    if topic == '/joint_states':
        msg = deserialize(data, msgtype)
        if every_second_nan.count % 2:
            msg.position = np.full(len(msg.position), np.nan)
        every_second_nan.count += 1
        data = serialize(msg, msgtype)
    return topic, msgtype, t, data


@pytest.mark.parametrize('streamed', [True, False])
def test_a_recording_half_of_nan_is_half_covered(tmp_path, capsys, streamed):
    """Every second recorded joint state of NaN: those samples were left out of the coverage as
    well as of the comparison, which passed with coverage 1.0000. They count as recorded and not
    compared: coverage about 0.5, FAIL (the streamed compare and the whole one alike)."""
    every_second_nan.count = 0
    bag = rewrite(DATA / 'offline_mcap', tmp_path / 'bag', every_second_nan)
    argv = ['bag', 'compare', str(bag), '--config', str(GOLDEN_CONFIG), '--json']
    if not streamed:
        argv += ['--plot', str(tmp_path / 'c.png')]  # the whole-bag compare
    assert main(argv) == 1
    import json

    report = json.loads(capsys.readouterr().out)
    joints = [s for s in report['signals'] if s['name'].endswith('_joint')]
    assert joints and all(0.45 < s['coverage'] < 0.55 and not s['passed'] for s in joints), joints


def test_given_tolerances_win_over_the_sensor_ones(tmp_path, capsys):
    """--sensor took the sensor's tolerances over --max-angle 1e-9 without a word: a replay 5e-8 rad
    off passed at the sensor's 3.7e-7. The options given win, and the report says so."""
    import json

    def shifted(topic, msgtype, t, data):
        if topic == '/joint_states':
            msg = deserialize(data, msgtype)
            msg.position = np.asarray(msg.position) + np.array([5e-8, 0.0, 0.0, 0.0])
            data = serialize(msg, msgtype)
        return topic, msgtype, t, data

    bag = rewrite(DATA / 'offline_mcap', tmp_path / 'bag', shifted)
    base = ['bag', 'compare', str(bag), '--config', str(GOLDEN_CONFIG), '--json', '--sensor',
            '--set', 'sensor.enabled=true', '--set', 'sensor.angle_noise=1e-7']
    assert main(base) == 0  # the sensor's tolerance takes the shift
    capsys.readouterr()
    assert main([*base, '--max-angle', '1e-9', '--rms-angle', '1e-9']) == 1
    report = json.loads(capsys.readouterr().out)
    pinion1 = next(s for s in report['signals'] if s['name'] == 'pinion1_joint')
    assert pinion1['tolerance']['max'] == 1e-9 and not pinion1['passed']
    assert 'given: --max-angle 1e-09, --rms-angle 1e-09' in report['tolerances']


@pytest.mark.parametrize('value', ['-1', 'nan', 'inf', '0'])
def test_a_tolerance_that_is_not_a_positive_number_is_refused(value, capsys):
    """-1 and nan made every comparison fail (FAIL, exit 1), inf none."""
    status = main(['bag', 'compare', str(DATA / 'offline_mcap'), '--config', str(GOLDEN_CONFIG),
                   f'--max-angle={value}'])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and 'a tolerance must be a positive number' in err[0], err


def test_the_json_report_is_strict_json(tmp_path, capsys):
    """NaN replayed positions make errors of inf: json wrote 'Infinity', which strict readers refuse."""
    import json

    every_second_nan.count = 0
    bag = rewrite(DATA / 'offline_mcap', tmp_path / 'bag', every_second_nan)
    assert main(['bag', 'compare', str(DATA / 'offline_mcap'), str(bag), '--config', str(GOLDEN_CONFIG),
                 '--json']) == 1
    text = capsys.readouterr().out

    def refuse(name):
        raise ValueError(name)

    report = json.loads(text, parse_constant=refuse)
    assert any(s['max_error'] is None for s in report['signals'])  # inf: no number in JSON


@pytest.mark.parametrize('extra', [['--rate', '5'], ['--tail', '0.1'], ['--samples', 'grid'],
                                   ['--command-timing', 'ticks']])
def test_replay_options_with_a_replayed_bag_are_refused(extra, capsys):
    """With REPLAYED nothing is replayed: these were taken, ignored, and the compare passed."""
    bag = str(DATA / 'offline_mcap')
    assert main(['bag', 'compare', bag, bag, '--config', str(GOLDEN_CONFIG), *extra]) == 2
    err = capsys.readouterr().err
    assert 'options of the replay made on the fly' in err and extra[0] in err, err


def test_a_rate_the_recorded_samples_would_ignore_is_refused(tmp_path, capsys):
    """--samples auto on a bag with joint states takes their stamps: --rate 1000 gave 81 samples."""
    bag = str(DATA / 'offline_mcap')
    assert main(['bag', 'replay', bag, '--config', str(GOLDEN_CONFIG), '--out', str(tmp_path / 'o'),
                 '--rate', '1000']) == 2
    assert '--rate 1000 sets a grid, but the samples are the recorded joint states' in capsys.readouterr().err
    assert main(['bag', 'replay', bag, '--config', str(GOLDEN_CONFIG), '--out', str(tmp_path / 'g'),
                 '--rate', '1000', '--samples', 'grid']) == 0
    assert '401 samples' in capsys.readouterr().out  # 0.4 s at 1 kHz
