"""
BagWriter's message records: the bytes mcap's own writer writes, file by file.

BagWriter adds each message in one piece (its writer: record, index entry, counts); the same
calls through mcap's own writer must give the same files, byte for byte: chunks, message indexes,
statistics and summary, with every compression (zstd at BagWriter's level), split by size and
by duration, with flushes, topics declared on the way and log times that go back.
"""

from functools import partial
from pathlib import Path

from mcap.writer import Writer
from omp_bag import writer
from omp_bag.reader import BagReader
from omp_bag.writer import BagWriter, COMPRESSION, qos_profile
import pytest
import zstandard

TOPICS = [('/clock', 'rosgraph_msgs/msg/Clock'), ('/wheel_commands', 'sensor_msgs/msg/JointState'),
          ('/camera/image_raw', 'sensor_msgs/msg/Image')]


def messages(n: int) -> list[tuple[str, bytes, int]]:
    """Return n (topic, data, log time): of every size up to several KiB, times going back."""
    out = []
    for k in range(n):
        log_time = 1_000_000_000 + 75_000_000 * k - (400_000_000 if k % 97 == 50 else 0)
        data = bytes((k * 7 + i) % 256 for i in range((k * 131) % 5000 if k % 11 else 0))
        out.append((TOPICS[k % 3][0], data, log_time))
    return out


def write(folder: Path, msgs, **options) -> None:
    """Write ``msgs`` into a bag: a topic declared late, a flush now and then, publish times."""
    with BagWriter(folder, chunk_size=8192, **options) as bag:
        for name, type_name in TOPICS[:2]:
            bag.add_topic(name, type_name, [qos_profile()])
        for k, (topic, data, log_time) in enumerate(msgs):
            if k == 40:
                bag.add_topic(*TOPICS[2], [qos_profile(reliability='best_effort')])
            if k < 40 and topic == TOPICS[2][0]:
                continue
            bag.write(topic, data, log_time, None if k % 5 else log_time - 1000)
            if k % 61 == 60:
                bag.flush()


@pytest.mark.parametrize('compression', COMPRESSION)
@pytest.mark.parametrize('split', [{}, {'max_bytes': 30_000}, {'max_duration': 4_000_000_000}])
def test_the_files_are_those_of_mcaps_own_writer(
        tmp_path, monkeypatch, compression, split):
    msgs = messages(400)
    write(tmp_path / 'ours' / 'bag', msgs, compression=compression, **split)
    monkeypatch.setattr(writer, '_Writer', Writer)
    level = partial(zstandard.compress, level=writer.ZSTD_LEVEL)  # mcap's: its default level
    monkeypatch.setattr(zstandard, 'compress', level)
    write(tmp_path / 'mcap' / 'bag', msgs, compression=compression, **split)
    names = sorted(p.name for p in (tmp_path / 'mcap' / 'bag').iterdir())
    assert sorted(p.name for p in (tmp_path / 'ours' / 'bag').iterdir()) == names
    assert len(names) > (2 if split else 1)  # the split split, metadata.yaml beside
    for name in names:
        assert ((tmp_path / 'ours' / 'bag' / name).read_bytes()
                == (tmp_path / 'mcap' / 'bag' / name).read_bytes()), name
    got = [(m.topic, m.data, m.log_time) for m in BagReader(tmp_path / 'ours' / 'bag').messages()]
    assert sorted(got, key=lambda m: m[2]) == sorted(
        [m for k, m in enumerate(msgs) if k >= 40 or m[0] != TOPICS[2][0]], key=lambda m: m[2])
