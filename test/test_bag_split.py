"""
Compressed and split bags, the way rosbag2 writes them, and everyone reading them back.

Small bags written here: lz4 and zstd chunks, files split by size and by duration, with
metadata.yaml listing every file. Our reader, rosbags and mcap-ros2-support read them in
order; a file missing from the middle is reported and the rest read; a folder whose files
disagree with metadata.yaml is reported.
"""

from pathlib import Path

from helpers import BAG_TOPICS, write_bag
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from omp_bag.errors import BagError
from omp_bag.reader import BagReader
from omp_bag.writer import BagWriter, COMPRESSION
from omp_cli import bag_info
import pytest
import yaml

N = 900  # messages, in turn on each topic


def metadata(folder: Path) -> dict:
    return yaml.safe_load((folder / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def read_three_ways(folder: Path) -> dict:
    """
    Return what our reader, rosbags and mcap-ros2-support read of a bag.

    (topic, log time, bytes) from the first two; (topic, log time, effort) decoded by the
    third, file by file in metadata.yaml's order.
    """
    from rosbags.rosbag2 import Reader

    ours = [(m.topic, m.log_time, m.data) for m in BagReader(folder).messages()]
    with Reader(folder) as reader:
        theirs = [(conn.topic, t, bytes(raw)) for conn, t, raw in reader.messages()]
    decoded = []
    for name in metadata(folder)['relative_file_paths']:
        with open(folder / name, 'rb') as fh:
            for _, channel, message, msg in make_reader(
                    fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    log_time_order=False):
                decoded.append((channel.topic, message.log_time, msg.effort[0]))
    return {'ours': ours, 'rosbags': theirs, 'mcap_ros2': decoded}


@pytest.mark.parametrize('compression', COMPRESSION)
def test_a_compressed_bag_is_read_back_whole_by_every_reader(tmp_path, compression):
    written = write_bag(tmp_path / 'bag', N, compression=compression)
    got = read_three_ways(tmp_path / 'bag')
    assert got['ours'] == written and got['rosbags'] == written
    assert [(t, s) for t, s, _ in got['mcap_ros2']] == [(t, s) for t, s, _ in written]
    with open(next((tmp_path / 'bag').glob('*.mcap')), 'rb') as fh:
        kinds = {c.compression for c in make_reader(fh).get_summary().chunk_indexes}
    assert kinds == {'' if compression == 'none' else compression}
    assert not BagReader(tmp_path / 'bag').problems()


def test_compression_makes_a_bag_smaller(tmp_path):
    sizes = {}
    for c in COMPRESSION:
        write_bag(tmp_path / c, N, compression=c)
        sizes[c] = sum(f.stat().st_size for f in (tmp_path / c).glob('*.mcap'))
    assert sizes['zstd'] < sizes['none'] and sizes['lz4'] < sizes['none']


@pytest.mark.parametrize('options, files', [
    ({'max_bytes': 16 * 1024}, 4),           # every 16 KiB (a file passes it by a chunk)
    ({'max_duration': 15 * 10**9}, 5),       # every 15 s of the 67.5 s
    ({'max_duration': 15 * 10**9, 'compression': 'zstd'}, 5),
])
def test_a_split_bag_lists_every_file_and_reads_in_order(tmp_path, options, files):
    folder = tmp_path / 'bag'
    written = write_bag(folder, N, **options)
    info = metadata(folder)
    names = info['relative_file_paths']
    assert len(names) >= files and names == [f'bag_{i}.mcap' for i in range(len(names))]
    assert sorted(p.name for p in folder.glob('*.mcap')) == sorted(names)
    assert [f['path'] for f in info['files']] == names
    assert sum(f['message_count'] for f in info['files']) == info['message_count'] == 900
    spans = [(f['starting_time']['nanoseconds_since_epoch'], f['duration']['nanoseconds'])
             for f in info['files']]
    for (a, da), (b, _) in zip(spans, spans[1:]):
        assert a + da < b  # each file after the one before
    if 'max_duration' in options:
        assert all(d < options['max_duration'] for _, d in spans)
    if 'max_bytes' in options:
        for name in names[:-1]:
            assert (folder / name).stat().st_size < options['max_bytes'] + 2 * 4096
    got = read_three_ways(folder)
    assert got['ours'] == written and got['rosbags'] == written
    assert sorted(got['mcap_ros2']) == sorted((t, s, float(k)) for k, (t, s, _) in
                                              enumerate(written))
    for name in names:  # each file is whole on its own: every topic, schemas, summary
        with open(folder / name, 'rb') as fh:
            summary = make_reader(fh).get_summary()
        assert {c.topic for c in summary.channels.values()} == set(BAG_TOPICS)


def test_a_file_missing_from_the_middle_is_reported_and_the_rest_read(tmp_path, capsys):
    folder = tmp_path / 'bag'
    written = write_bag(folder, N, max_duration=15 * 10**9)
    info = metadata(folder)
    lost = info['files'][1]
    (folder / lost['path']).unlink()
    reader = BagReader(folder)
    problems = reader.problems()
    assert any(f"{lost['path']} is listed in metadata.yaml but is not in the folder" in p
               for p in problems)
    assert any(f"missing {lost['message_count']} of the 900 messages" in p for p in problems)
    start = lost['starting_time']['nanoseconds_since_epoch']
    end = start + lost['duration']['nanoseconds']
    assert [(m.topic, m.log_time, m.data) for m in reader.messages()] == [
        w for w in written if not start <= w[1] <= end]
    assert bag_info.main([str(folder)]) == 0
    assert lost['path'] in capsys.readouterr().out


def test_files_that_disagree_with_their_metadata_are_reported(tmp_path):
    folder = tmp_path / 'bag'
    write_bag(folder, N, max_duration=15 * 10**9)
    text = (folder / 'metadata.yaml').read_text()
    doc = yaml.safe_load(text)
    entry = doc['rosbag2_bagfile_information']['files'][2]
    real = entry['message_count']
    entry['message_count'] = real + 7
    (folder / 'metadata.yaml').write_text(yaml.safe_dump(doc, sort_keys=False))
    problems = BagReader(folder).problems()
    assert f"{entry['path']} holds {real} messages where metadata.yaml says {real + 7}" in (
        problems)


@pytest.mark.parametrize('options, says', [
    ({'compression': 'brotli'}, "compression 'brotli'"),
    ({'max_bytes': -1}, 'must be >= 0'),
    ({'file_name': 'x.mcap', 'max_bytes': 100}, 'does not split'),
])
def test_a_writer_refuses_what_it_cannot_write(tmp_path, options, says):
    with pytest.raises(BagError, match=says):
        BagWriter(tmp_path / 'bag', **options)
    assert not (tmp_path / 'bag').exists() or not any((tmp_path / 'bag').iterdir())


def test_a_damaged_compressed_chunk_is_dropped_and_reading_resumes_at_the_next(tmp_path):
    """A chunk whose length is garbage: the scan finds the next (compressed) chunk again."""
    folder = tmp_path / 'bag'
    written = write_bag(folder, N, compression='zstd')
    path = next(folder.glob('*.mcap'))
    with open(path, 'rb') as fh:
        chunks = sorted(make_reader(fh).get_summary().chunk_indexes,
                        key=lambda c: c.chunk_start_offset)
    victim = chunks[2]
    raw = bytearray(path.read_bytes())
    raw[victim.chunk_start_offset + 1:victim.chunk_start_offset + 9] = (10**12).to_bytes(
        8, 'little')
    path.write_bytes(bytes(raw))
    got = [m.log_time for m in BagReader(folder).messages()]
    after = [s for _, s, _ in written if s > victim.message_end_time]
    assert after and set(after) <= set(got)  # everything after the damage is read
    assert not set(got) & {s for _, s, _ in written
                           if victim.message_start_time <= s <= victim.message_end_time}


@pytest.fixture(scope='module')
def split_run(tmp_path_factory):
    """Record a lockstep run zstd-compressed (the default) in files of 1.5 s each, composed."""
    from helpers import EXPERIMENT, PAPER
    from omp_cli.launch import main as launch_main

    out = tmp_path_factory.mktemp('split') / 'run'
    assert launch_main(['--config', str(PAPER), '--config', str(EXPERIMENT), '--duration', '5',
                        '--split-duration', '1.5', '--composed', '--record', str(out)]) == 0
    return out


@pytest.mark.slow
@pytest.mark.nodes
def test_every_bag_tool_reads_a_compressed_split_bag_in_order(split_run, tmp_path, domain,
                                                              capsys):
    from omp_cli import bag_repair, plot, report
    from omp_control.config import load_config
    from omp_ros.processes import executable, node_env
    from omp_ros.recorded import trajectory_from_bag
    from omp_sim.components import simulate_components
    import subprocess

    bag = split_run / 'bag'
    info = metadata(bag)
    assert len(info['relative_file_paths']) >= 4
    with open(bag / info['relative_file_paths'][1], 'rb') as fh:
        assert {c.compression for c in make_reader(fh).get_summary().chunk_indexes} == {'zstd'}
    cfg = load_config([split_run / 'params.yaml'])
    graph, offline = trajectory_from_bag(bag, cfg), simulate_components(cfg)
    n = len(offline.t)
    assert abs(graph.columns['x'][:n] - offline.columns['x']).max() < 1e-9  # in order, whole
    assert bag_info.main([str(bag)]) == 0
    out = capsys.readouterr().out
    assert str(info['message_count']) in out and 'Damaged' not in out
    assert plot.main([str(split_run), '--out', str(tmp_path / 'plots')]) == 0
    assert report.main([str(split_run)]) == 0
    assert bag_repair.main([str(bag)]) == 0 and not list(bag.glob('*.damaged'))
    replay = subprocess.run([executable('omp-replay'), str(bag), '--rate', '0', '--delay', '0'],
                            env=node_env(domain), capture_output=True, text=True, timeout=120)
    assert replay.returncode == 0 and f"{info['message_count']} messages" in replay.stderr, (
        replay.stderr)
    through = subprocess.run(
        [executable('omp-replay'), str(bag), '--through', 'backstepping_master'],
        env=node_env(domain), capture_output=True, text=True, timeout=120)
    assert through.returncode == 0 and 'identical to the recording' in through.stdout, (
        through.stdout + through.stderr)


@pytest.mark.parametrize('options, says', [
    (['--compression', 'brotli'], 'argument --compression: invalid choice'),
    (['--split-size', '-5'], 'argument --split-size: must be >= 0'),
    (['--split-duration', 'nan'], 'argument --split-duration'),
])
def test_bad_compression_or_split_options_are_one_line_exit_2(options, says, capsys):
    from helpers import PAPER
    from omp_cli.launch import main as launch_main

    with pytest.raises(SystemExit) as usage:
        launch_main(['--config', str(PAPER), '--no-record', *options])
    lines = capsys.readouterr().err.splitlines()
    assert usage.value.code == 2 and len(lines) == 1 and says in lines[0]


def test_an_unknown_compression_in_a_parameters_file_is_refused_by_name(tmp_path, capsys):
    from helpers import PAPER
    from omp_cli.launch import main as launch_main

    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    bag:\n      compression: brotli\n')
    assert launch_main(['--config', str(PAPER), '--config', str(bad), '--no-record']) == 2
    assert capsys.readouterr().err.startswith('omp-launch: error: bag.compression: ')
