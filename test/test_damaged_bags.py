"""
Damaged bags: every damage found, what was lost counted, the rest read, repair keeping the old.

The bags are small and written here with small chunks, so that a test can damage one chunk,
one record, the summary or any byte (hypothesis) and know what should come back. Where a
chunk is comes from the mcap library's own index, not from the reader under test.
"""

from io import BytesIO
from pathlib import Path
import shutil
import struct
import tempfile

from helpers import BAG_PERIOD, BAG_START, BAG_TOPICS, run, write_bag
from hypothesis import given, HealthCheck, settings, strategies as st
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import MessageIndex
from mcap.stream_reader import StreamReader
from omp_bag.errors import BagError
from omp_bag.reader import BagReader
from omp_bag.scan import _message_index, UNREADABLE
from omp_cli import bag_info, bag_repair
import pytest
import yaml

N = 600  # messages, in turn on each topic


@pytest.fixture(scope='module')
def original(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp('original') / 'bag'
    write_bag(folder, N)
    return folder


@pytest.fixture
def bag(original, tmp_path) -> Path:
    """Return a copy of the original bag folder for one test to damage."""
    return Path(shutil.copytree(original, tmp_path / 'bag'))


def chunks(mcap: Path) -> list:
    """Return the file's chunk indexes (offset, length, times), by the mcap library."""
    with open(mcap, 'rb') as fh:
        return sorted(make_reader(fh).get_summary().chunk_indexes,
                      key=lambda c: c.chunk_start_offset)


def keyed(messages) -> list[tuple]:
    return [(m.topic, m.log_time, m.data) for m in messages]


def in_chunk(messages, chunk) -> list:
    return [m for m in messages
            if chunk.message_start_time <= m.log_time <= chunk.message_end_time]


def overwrite(path: Path, offset: int, data: bytes) -> None:
    raw = bytearray(path.read_bytes())
    raw[offset:offset + len(data)] = data
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize('which', [0, 'middle', -1])
def test_a_chunk_failing_its_crc_is_left_out_and_what_it_held_counted(bag, original, which):
    mcap = next(bag.glob('*.mcap'))
    index = chunks(mcap)
    chunk = index[len(index) // 2 if which == 'middle' else which]
    overwrite(mcap, chunk.chunk_start_offset + chunk.chunk_length // 2, b'\xa5' * 64)
    with pytest.raises(Exception, match='crc'):  # the library's own check sees the damage
        for _ in StreamReader(open(mcap, 'rb'), validate_crcs=True).records:
            pass
    whole = list(BagReader(original).messages())
    reader = BagReader(bag)
    lost = in_chunk(whole, chunk)
    assert lost and keyed(reader.messages()) == keyed(m for m in whole if m not in lost)
    [damage] = reader.damage
    assert 'CRC' in damage.what and damage.offset == chunk.chunk_start_offset
    assert damage.lost == {t: sum(m.topic == t for m in lost) for t in BAG_TOPICS if any(
        m.topic == t for m in lost)}
    assert (damage.start, damage.end) == (lost[0].log_time, lost[-1].log_time)
    short = reader.shortfall()
    assert short.source == 'metadata.yaml' and short.total == (N - len(lost), N)
    assert f'missing {len(lost)} of the {N} messages' in str(short)


def test_a_record_length_overwritten_inside_a_chunk_drops_that_chunk(bag, original):
    mcap = next(bag.glob('*.mcap'))
    chunk = chunks(mcap)[3]
    # the chunk's records start after its header: 9 + times, size, CRC, compression, length
    first_record = chunk.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + 0 + 8
    overwrite(mcap, first_record + 1, (2**63 + 12345).to_bytes(8, 'little'))
    reader = BagReader(bag)
    whole = list(BagReader(original).messages())
    assert keyed(reader.messages()) == keyed(m for m in whole if m not in in_chunk(whole, chunk))
    assert len(reader.damage) == 1 and 'CRC' in reader.damage[0].what


def test_a_chunk_whose_own_length_is_overwritten_is_skipped_to_the_next(bag, original):
    mcap = next(bag.glob('*.mcap'))
    index = chunks(mcap)
    chunk = index[2]
    overwrite(mcap, chunk.chunk_start_offset + 1, (10**15).to_bytes(8, 'little'))
    reader = BagReader(bag)
    whole = list(BagReader(original).messages())
    assert keyed(reader.messages()) == keyed(m for m in whole if m not in in_chunk(whole, chunk))
    [damage] = reader.damage
    assert damage.offset == chunk.chunk_start_offset
    assert damage.offset + damage.size == index[3].chunk_start_offset  # read on from there


@pytest.mark.parametrize('fraction', [0.25, 0.5, 0.9])
def test_a_bag_cut_short_says_what_it_lost_against_its_metadata(bag, original, fraction):
    mcap = next(bag.glob('*.mcap'))
    size = mcap.stat().st_size
    cut = int(size * fraction)
    mcap.write_bytes(mcap.read_bytes()[:cut])
    whole = list(BagReader(original).messages())
    kept = [c for c in chunks(original / mcap.name) if c.chunk_start_offset + c.chunk_length
            <= cut]
    expected = [m for m in whole if m.log_time <= kept[-1].message_end_time]
    reader = BagReader(bag)
    assert keyed(reader.messages()) == keyed(expected)
    assert 0 < reader.unread_bytes < size - cut + 4096 + 200  # the chunk cut through, at most
    problems = reader.problems()
    assert any('cut short' in p for p in problems)
    [short] = [p for p in problems if p.startswith('missing')]
    assert f'missing {N - len(expected)} of the {N} messages metadata.yaml counts' in short
    last = (BAG_START + (N - 1) * BAG_PERIOD) * 1e-9
    assert f'read 1.000 s to {expected[-1].log_time * 1e-9:.3f} s of 1.000 s to {last:.3f} s' in (
        short)
    code, out, _ = run(bag_info.main, [str(bag)])
    assert code == 0 and f'Messages:          {len(expected)}' in out
    assert f'{reader.unread_bytes} bytes could not be read' in out and short in out


def test_repair_keeps_the_old_metadata_and_the_damaged_file_beside_the_new(bag):
    mcap = next(bag.glob('*.mcap'))
    old_meta = (bag / 'metadata.yaml').read_bytes()
    old = mcap.read_bytes()
    mcap.write_bytes(old[:len(old) // 2])
    kept = keyed(BagReader(bag).messages())
    code, out, _ = run(bag_repair.main, [str(bag)])
    assert code == 0 and 'found: ' in out and f'repaired: {len(kept)} messages kept' in out
    assert (bag / 'metadata.yaml.damaged').read_bytes() == old_meta
    assert (bag / (mcap.name + '.damaged')).read_bytes() == old[:len(old) // 2]
    repaired = BagReader(bag)
    assert keyed(repaired.messages()) == kept and repaired.problems() == []
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == len(kept)
    code, out, _ = run(bag_repair.main, [str(bag)])
    assert code == 0 and 'nothing to do' in out


def test_repair_writes_a_missing_metadata_yaml_like_the_recorder_did(bag):
    written = yaml.safe_load((bag / 'metadata.yaml').read_text())
    (bag / 'metadata.yaml').unlink()
    assert any('no metadata.yaml' in p for p in BagReader(bag).problems())
    code, out, _ = run(bag_repair.main, [str(bag)])
    assert code == 0 and 'wrote metadata.yaml' in out and '.damaged' not in out
    assert yaml.safe_load((bag / 'metadata.yaml').read_text()) == written
    assert not list(bag.glob('*.damaged'))  # the file was whole: left as it was


def test_repair_of_a_loose_file_writes_nothing_beside_it(bag, tmp_path):
    loose = tmp_path / 'downloads'
    loose.mkdir()
    mcap = loose / 'run.mcap'
    data = next(bag.glob('*.mcap')).read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    (loose / 'notes.txt').write_text('mine')
    kept = keyed(BagReader(mcap).messages())
    code, out, _ = run(bag_repair.main, [str(mcap)])
    assert code == 0 and out.splitlines()[-1] == (
        f'repaired: {len(kept)} messages kept; wrote run.mcap; the old kept as run.mcap.damaged')
    assert sorted(p.name for p in loose.iterdir()) == ['notes.txt', 'run.mcap', 'run.mcap.damaged']
    assert keyed(BagReader(mcap).messages()) == kept and BagReader(mcap).problems() == []


def test_repair_refuses_to_overwrite_what_an_earlier_repair_kept(bag):
    mcap = next(bag.glob('*.mcap'))
    mcap.write_bytes(mcap.read_bytes()[:-100])
    (bag / (mcap.name + '.damaged')).write_text('kept by an earlier repair')
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    code, _, err = run(bag_repair.main, [str(bag)])
    assert code == 2 and err.count('\n') == 1 and '.damaged exists' in err
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before  # nothing written


def test_a_folder_of_two_files_reads_both_or_says_which_it_leaves_out(tmp_path):
    write_bag(tmp_path / 'a', 300)
    write_bag(tmp_path / 'b', 300, start=BAG_START + 300 * BAG_PERIOD)
    (first,), (second,) = (tuple((tmp_path / f).glob('*.mcap')) for f in 'ab')
    both = tmp_path / 'split'
    both.mkdir()
    shutil.copy(first, both / 'split_0.mcap')
    shutil.copy(second, both / 'split_1.mcap')
    reader = BagReader(both)  # no metadata.yaml: every file, by its split index
    assert [f.name for f in reader.files] == ['split_0.mcap', 'split_1.mcap']
    assert len(list(reader.messages())) == 600
    meta = yaml.safe_load((tmp_path / 'a' / 'metadata.yaml').read_text())
    meta['rosbag2_bagfile_information']['relative_file_paths'] = ['split_0.mcap']
    (both / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    reader = BagReader(both)
    assert len(list(reader.messages())) == 300
    assert reader.problems() == [
        'split_1.mcap is not listed in metadata.yaml: not read as part of the bag']
    code, out, _ = run(bag_info.main, [str(both)])
    assert code == 0 and 'split_1.mcap is not listed' in out


def test_a_file_metadata_lists_but_the_folder_lacks(bag):
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
    meta['rosbag2_bagfile_information']['relative_file_paths'].append('bag_1.mcap')
    (bag / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    assert 'bag_1.mcap is listed in metadata.yaml but is not in the folder' in ' '.join(
        BagReader(bag).problems())
    (bag / 'bag_0.mcap').unlink()
    with pytest.raises(BagError, match='none of the files'):
        BagReader(bag)


@pytest.mark.parametrize('where', ['summary', 'footer', 'closing magic', 'message index'])
def test_damage_outside_the_chunks_is_found_and_loses_no_message(bag, original, where):
    mcap = next(bag.glob('*.mcap'))
    with open(mcap, 'rb') as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        fh.seek(-8 - 29, 2)
        footer_at = fh.tell()
    first = chunks(mcap)[0]
    assert summary.chunk_indexes
    offset = {'summary': footer_at - 40,
              'footer': footer_at + 12, 'closing magic': mcap.stat().st_size - 3,
              'message index': first.chunk_start_offset + first.chunk_length + 12}[where]
    overwrite(mcap, offset, b'\x5a')
    reader = BagReader(bag)
    assert reader.problems() and reader.damage
    assert keyed(reader.messages()) == keyed(BagReader(original).messages())


@pytest.mark.slow
@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_bytes_overwritten_anywhere_are_found_and_repaired(data, original):
    """Any change is found; what is read is what was written; every tool ends 0 or 2."""
    size = next(original.glob('*.mcap')).stat().st_size
    offset = data.draw(st.integers(0, size - 1), label='offset')
    length = data.draw(st.integers(1, 64), label='length')
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(shutil.copytree(original, Path(tmp) / 'bag'))
        mcap = next(bag.glob('*.mcap'))
        raw = bytearray(mcap.read_bytes())
        old = bytes(raw[offset:offset + length])
        new = data.draw(st.binary(min_size=len(old), max_size=len(old)).filter(
            lambda b: b != old), label='bytes')
        raw[offset:offset + length] = new
        mcap.write_bytes(bytes(raw))
        whole = set(keyed(BagReader(original).messages()))
        for main in (bag_info.main, bag_repair.main):
            code, out, err = run(main, [str(bag)])
            if code == 2:  # the opening magic and header gone: no longer MCAP
                assert offset < 9 and 'not an MCAP file' in err and err.count('\n') == 1
                return
            assert code == 0, err
        assert 'found: ' in out  # the change was found
        repaired = BagReader(bag)
        assert repaired.problems() == []
        assert set(keyed(repaired.messages())) <= whole  # nothing damaged came through


@settings(max_examples=30, deadline=None, derandomize=True, database=None)
@given(data=st.data())
def test_a_bag_cut_anywhere_reads_a_prefix_and_is_repaired(data, original):
    mcap = next(original.glob('*.mcap'))
    cut = data.draw(st.integers(9, mcap.stat().st_size - 1), label='cut')
    whole = keyed(BagReader(original).messages())
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(shutil.copytree(original, Path(tmp) / 'bag'))
        (bag / mcap.name).write_bytes(mcap.read_bytes()[:cut])
        reader = BagReader(bag)
        read = keyed(reader.messages())
        assert read == whole[:len(read)] and reader.problems()
        code, out, _ = run(bag_repair.main, [str(bag)])
        assert code == 0 and 'found: ' in out
        assert keyed(BagReader(bag).messages()) == read and BagReader(bag).problems() == []


def index_bodies(mcap: Path) -> list[bytes]:
    """Return the content of every message index record of a file, walking its records."""
    data, pos, bodies = mcap.read_bytes(), 8, []
    while pos + 9 <= len(data) - 8:
        op, length = data[pos], int.from_bytes(data[pos + 1:pos + 9], 'little')
        if op == Opcode.MESSAGE_INDEX:
            bodies.append(data[pos + 9:pos + 9 + length])
        pos += 9 + length
    return bodies


def index_body(channel: int, length: int, numbers: int, tail: bytes = b'') -> bytes:
    """Return a message index's content: its head claiming ``length`` bytes, then numbers."""
    return struct.pack(f'<HI{numbers}Q', channel, length, *range(numbers)) + tail


CRAFTED_INDEXES = [
    b'', b'\x01', b'\x01\x00\x10\x00\x00', index_body(3, 0, 0), index_body(3, 0, 2),
    index_body(3, 16, 2), index_body(3, 8, 2), index_body(3, 24, 4), index_body(3, 16, 1),
    index_body(3, 32, 3), index_body(3, 32, 3, b'\x07' * 7), index_body(9, 16, 2, b'\x07'),
    index_body(65535, 48, 6)]


def mcaps_reading(body: bytes):
    """Return what mcap's own MessageIndex.read makes of ``body``, or the error's kind."""
    try:
        return MessageIndex.read(ReadDataStream(BytesIO(body)))
    except UNREADABLE:
        return 'unreadable'


def test_a_message_index_reads_as_mcaps_own_reader_reads_it(original):
    """The scan's reader of message indexes: the same records, unreadable where mcap's is."""
    bodies = index_bodies(next(original.glob('*.mcap')))
    assert len(bodies) > 10 and any(len(b) > 6 + 16 for b in bodies)
    for body in bodies + CRAFTED_INDEXES:
        try:
            ours = _message_index(body)
        except UNREADABLE:
            ours = 'unreadable'
        assert ours == mcaps_reading(body), body
