"""The bag format without ROS processes: what the writer writes, the independent readers read;
splits; cut-short files and reindex; every command's answer to bad input."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from bag_oracles import mcap_ros2_messages, rosbags_messages, same
from mcap.writer import Writer
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from bldc_commutator_pkg.interface.msgdef import SEPARATOR, message_definition
from bldc_sim_pkg.bag import BagError, BagWriter, check_bag, open_bag, reindex_bag

BAG_CMD = str(Path(sys.executable).parent / 'bldc_bag')


def telemetry(i: int) -> Float64MultiArray:
    msg = Float64MultiArray(data=[i + 0.5 * k for k in range(8)])
    msg.layout.dim = [MultiArrayDimension(label='samples', size=2, stride=8),
                      MultiArrayDimension(label='t,ia,ib,ic', size=4, stride=4)]
    return msg


def sample_messages(n: int):
    for i in range(n):
        js = JointState(name=['a', 'b'], position=[float(i), -1.0], velocity=[0.5, 2.0],
                        effort=[])
        js.header.stamp.sec, js.header.frame_id = i, 'rotor'
        imu = Imu()
        imu.orientation.w, imu.linear_acceleration.z = 1.0, 9.81 + i
        yield '/js', 'sensor_msgs/msg/JointState', js
        yield '/tm', 'std_msgs/msg/Float64MultiArray', telemetry(i)
        yield '/imu', 'sensor_msgs/msg/Imu', imu
        yield '/s', 'std_msgs/msg/String', String(data=f'message {i}')


def write_bag(path: Path, n: int = 50, **options) -> list:
    published = []
    with BagWriter(path, **options) as writer:
        for k, (topic, msgtype, msg) in enumerate(sample_messages(n)):
            writer.add_topic(topic, msgtype)
            writer.write(topic, serialize_message(msg), 1_000_000_000 + k * 1_000_000)
            published.append((topic, msg))
    return published


def test_schema_has_complete_nested_definitions():
    text = message_definition('sensor_msgs/msg/Imu')
    assert text.count(SEPARATOR) == 4
    for nested in ('std_msgs/Header', 'builtin_interfaces/Time', 'geometry_msgs/Quaternion',
                   'geometry_msgs/Vector3'):
        assert f'{SEPARATOR}\nMSG: {nested}\n' in text


@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_independent_readers_read_what_was_written(tmp_path, compression):
    bag = tmp_path / 'bag'
    published = write_bag(bag, compression=compression, chunk_size=4096)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['message_count'] == len(published) == 200
    for reader in (rosbags_messages, mcap_ros2_messages):
        got = reader(bag)
        assert [t for t, _, _ in got] == [t for t, _ in published]
        assert all(same(d, m) for (_, _, d), (_, m) in zip(got, published, strict=True))
    assert check_bag(bag) == []
    assert open_bag(bag).info().compression == compression


def test_split_by_size_and_duration(tmp_path):
    write_bag(tmp_path / 'by_size', n=200, max_bytes=20_000, chunk_size=2000)
    write_bag(tmp_path / 'by_time', n=200, max_duration_ns=300_000_000)
    for name in ('by_size', 'by_time'):
        bag = tmp_path / name
        files = sorted(bag.glob('*.mcap'))
        assert len(files) >= 2, files
        assert len(rosbags_messages(bag)) == len(mcap_ros2_messages(bag)) == 800
        assert check_bag(bag) == []


def cut_short(tmp_path: Path) -> tuple[Path, int]:
    """A bag as a killed recorder leaves it: no metadata.yaml, the last chunk cut mid-way."""
    bag = tmp_path / 'cut'
    write_bag(bag, n=100, chunk_size=2000)
    mcap = bag / 'cut_0.mcap'
    data = mcap.read_bytes()
    summary_start = data.index(b'\x0f', len(data) // 2)  # anywhere past the middle will do
    mcap.write_bytes(data[:summary_start])
    (bag / 'metadata.yaml').unlink()
    return bag, summary_start


def test_cut_short_bag_is_readable_and_reindex_repairs_it(tmp_path):
    bag, _ = cut_short(tmp_path)
    info = open_bag(bag).info()
    assert not info.complete and info.problems
    kept = list(open_bag(bag).messages())
    assert 0 < len(kept) < 400
    done = reindex_bag(bag)
    assert any('rewritten' in line for line in done)
    assert check_bag(bag) == []
    got = rosbags_messages(bag)
    assert len(got) == len(kept) == len(mcap_ros2_messages(bag))
    assert (bag / 'cut_0.mcap.unfinished').is_file()


def run_bag(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([BAG_CMD, *args], capture_output=True, text=True, timeout=30)


def bad_inputs(tmp_path: Path) -> dict[str, Path]:
    good = tmp_path / 'good'
    write_bag(good, n=5)
    cases = {}
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    cases['empty file'] = empty
    garbage = tmp_path / 'garbage.mcap'
    garbage.write_bytes(b'not an mcap file at all' * 10)
    cases['garbage'] = garbage
    truncated = tmp_path / 'truncated.mcap'
    truncated.write_bytes((good / 'good_0.mcap').read_bytes()[:40])
    cases['truncated'] = truncated
    wrong = tmp_path / 'wrong_profile.mcap'
    with open(wrong, 'wb') as stream:
        writer = Writer(stream)
        writer.start(profile='ros1')
        writer.finish()
    cases['wrong profile'] = wrong
    notbag = tmp_path / 'notbag'
    notbag.mkdir()
    (notbag / 'readme.txt').write_text('hello')
    cases['not a bag'] = notbag
    badmeta = tmp_path / 'badmeta'
    shutil.copytree(good, badmeta)
    (badmeta / 'metadata.yaml').write_text('::: not yaml [')
    cases['bad metadata'] = badmeta
    cases['missing'] = tmp_path / 'missing'
    cut, _ = cut_short(tmp_path)
    cases['cut short'] = cut
    return cases


@pytest.mark.ros
def test_every_command_rejects_bad_input_with_one_line(tmp_path):
    for case, path in bad_inputs(tmp_path).items():
        for command in (['info'], ['check'], ['export', '/js'], ['play'], ['reindex']):
            if case in ('cut short', 'bad metadata') and command == ['reindex']:
                continue                               # repairing it is reindex's job
            args = [command[0], str(path), *command[1:]]
            result = run_bag(*args)
            lines = result.stderr.strip().splitlines()
            assert result.returncode == 2, (case, args, result.stderr)
            assert len(lines) == 1 and 'error' in lines[0], (case, args, result.stderr)
            assert 'Traceback' not in result.stderr


@pytest.mark.ros
def test_bad_flags_and_existing_output_are_refused(tmp_path):
    good = tmp_path / 'good'
    write_bag(good, n=5)
    before = {p.name: p.stat().st_mtime_ns for p in good.iterdir()}
    for args in (['play', str(good), '--rate', 'nan'], ['play', str(good), '--rate', '-1'],
                 ['play', str(good), '--start-offset', '-2'],
                 ['play', str(good), '--remap', 'nope'], ['play', str(good), '-m', 'a:=b', 'c'],
                 ['play', str(good), '-d', '-1'], ['play', str(good), '-d', 'nan'],
                 ['record', '-a', '-b', '-5'], ['record', '-a', '-d', 'inf'],
                 ['record', '-a', '-d', '-0.5'], ['record', '-a', '--chunk-size', '0'],
                 ['record', '-a', '-o', str(good)], ['record', '-o', str(tmp_path / 'x')],
                 ['record', '--topics', '-o', str(tmp_path / 'x')],
                 ['record', '--topics', '/a', '/b', '-o', str(tmp_path / 'x'), '-x', '/b'],
                 ['record', '/a', '--topics', '/b', '-o', str(tmp_path / 'x')],
                 ['record', '-a', '--storage-preset-profile', 'zstd', '-o', str(tmp_path / 'x')],
                 ['record', '-e', '(', '-o', str(tmp_path / 'y')],
                 ['record', '-a', '-x', '[', '-o', str(tmp_path / 'y')], ['frobnicate'], [],
                 # extremes: past the end, overflowing, or a /clock that would starve play
                 ['play', str(good), '--start-offset', '1e300'],
                 ['play', str(good), '--start-offset', '5'],
                 ['play', str(good), '--clock', '1e300'],
                 ['play', str(good), '--qos-depth', '99999999999999999999'],
                 ['record', '-a', '-d', '1e300', '-o', str(tmp_path / 'z')],
                 ['record', '-a', '--qos-depth', '99999999999999999999', '-o',
                  str(tmp_path / 'z')]):
        result = run_bag(*args)
        assert result.returncode == 2, (args, result.stderr)
        assert len(result.stderr.strip().splitlines()) == 1, (args, result.stderr)
    assert {p.name: p.stat().st_mtime_ns for p in good.iterdir()} == before
    assert not (tmp_path / 'x').exists() and not (tmp_path / 'y').exists()
    assert not (tmp_path / 'z').exists()


@pytest.mark.ros
@pytest.mark.parametrize('args', [
    ['--compression-mode', 'file'],
    ['--compression-mode', 'message', '--compression-format', 'zstd'],
    ['--compression-format', 'zstd'],
])
def test_rosbag2_compression_is_refused_naming_the_mcap_preset(tmp_path, args):
    # rosbag2's file/message compression wraps files or messages that only rosbag2 unwraps:
    # the recorder compresses MCAP chunks instead, which every MCAP reader reads.
    bag = tmp_path / 'never'
    result = run_bag('record', '-a', '-o', str(bag), *args)
    assert result.returncode == 2
    assert result.stderr.count('\n') == 1 and 'Traceback' not in result.stderr
    assert result.stderr.startswith('bldc_bag record: error: ')
    assert 'needs rosbag2 to read' in result.stderr
    assert '--storage-preset-profile zstd_fast' in result.stderr
    assert not bag.exists()


def test_record_flags_as_ros2_bag_spells_them():
    from bldc_sim_pkg.cli import record
    opts = record.parse_args(['--topics', '/a', '/b', '-b', '0', '-d', '0', '-o', 'x',
                              '--compression-mode', 'none'])
    assert opts.topics == ['/a', '/b'] and opts.output == Path('x')
    assert (opts.max_bag_size, opts.max_bag_duration) == (0, 0.0)      # 0: never split
    assert opts.storage_preset_profile == 'none'
    opts = record.parse_args(['-e', '^/a', '-x', 'b$', '-b', '1' + '0' * 30, '-d', '1e9',
                              '--storage-preset-profile', 'zstd_small'])
    assert opts.exclude_regex == 'b$' and opts.max_bag_size == 10**30
    assert record.STORAGE_PRESETS[opts.storage_preset_profile] == ('zstd', 4 << 20)


@pytest.mark.ros
@pytest.mark.parametrize('command', ['record', 'play', 'info', 'export', 'check', 'reindex'])
def test_every_command_has_help(command):
    result = run_bag(command, '--help')
    assert result.returncode == 0 and result.stdout.startswith(f'usage: bldc_bag {command}')
    assert result.stderr == ''
    top = run_bag('--help')
    assert top.returncode == 0 and f'bldc_bag {command}' in top.stdout


@pytest.mark.ros
def test_reindex_leaves_a_sound_bag_alone(tmp_path):
    good = tmp_path / 'good'
    write_bag(good, n=5)
    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in good.iterdir()}
    result = run_bag('reindex', str(good))
    assert result.returncode == 0 and 'nothing to repair' in result.stdout, result
    assert {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in good.iterdir()} == before


@pytest.mark.ros
def test_export_telemetry_one_row_per_sample(tmp_path):
    bag = tmp_path / 'bag'
    write_bag(bag, n=10)
    out = tmp_path / 'tm.csv'
    result = run_bag('export', str(bag), '/tm', '-o', str(out))
    assert result.returncode == 0, result.stderr
    rows = out.read_text().splitlines()
    assert rows[0] == 'log_time,publish_time,t,ia,ib,ic'
    assert len(rows) == 1 + 10 * 2
    assert [float(v) for v in rows[3].split(',')[2:]] == [1.0, 1.5, 2.0, 2.5]
    assert run_bag('export', str(bag), '/tm', '-o', str(out)).returncode == 2  # no overwrite
    js = run_bag('export', str(bag), '/js')
    assert js.returncode == 0 and 'position' in js.stdout.splitlines()[0]


def test_writer_refuses_existing_directory(tmp_path):
    with pytest.raises(BagError, match='already exists'):
        BagWriter(tmp_path)
