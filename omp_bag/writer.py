"""
BagWriter: a rosbag2 (storage: mcap) bag folder, written message by message.

The folder holds ``<name>_0.mcap`` (then ``<name>_1.mcap`` ... when it splits) and, once
closed, ``metadata.yaml`` (version 9) listing every file with its messages and time span.
Each MCAP file has the ``ros2`` profile, one ``ros2msg`` schema per type with its complete
definition, one ``cdr`` channel per topic with the ``offered_qos_profiles`` (YAML) and
``topic_type_hash`` metadata rosbag2 writes; the last file also a ``rosbag2`` metadata record
holding the same YAML as metadata.yaml. Chunks close at ``chunk_size`` bytes or on
``flush()``, so a writer that is killed loses at most the chunk in progress; every chunk, the
data section and the summary carry their CRCs.

``compression`` (COMPRESSION: none, lz4, zstd) compresses each chunk, as rosbag2's MCAP
storage presets do: the compression is the storage's own, so metadata.yaml's
``compression_format`` stays empty (rosbag2's is for compressing whole files or messages)
and every MCAP reader reads the files as they are. Splitting is rosbag2's: a new file once
the current one holds ``max_bytes`` [B] (max_bagfile_size; it is checked as chunks are
written, so a file passes it by at most a chunk) or spans ``max_duration`` [ns] of log time
(max_bagfile_duration); 0 never splits. A file holds at least one chunk: a split size below
``chunk_size`` is refused (it would open a file for every message, and a recorder doing so
falls behind the graph). Each file is whole on its own: it declares every topic declared
before it.

    with BagWriter("runs/x/bag", compression="zstd", max_bytes=100 * 2**20) as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock", [qos_dict])
        bag.write("/clock", cdr_bytes, log_time_ns, publish_time_ns)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import chain
from pathlib import Path
import struct
import zlib

import lz4.frame
from mcap.opcode import Opcode
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.writer import CompressionType, IndexType, Writer
from omp_bag import typesupport
from omp_bag.errors import BagError
import yaml
import zstandard

INFINITE = {'sec': 9223372036, 'nsec': 854775807}  # RMW_DURATION_INFINITE
COMPRESSION = {'none': CompressionType.NONE, 'lz4': CompressionType.LZ4,
               'zstd': CompressionType.ZSTD}
ROS_DISTRO = 'jazzy'
#: an MCAP Message record's opcode, length, channel id, sequence, log and publish time
MESSAGE_RECORD = struct.Struct('<BQHIQQ')
MESSAGE_FIELDS = MESSAGE_RECORD.size - 9  # [B] of its content before the data
#: zstd's compression level of the chunks: on a camera lap's chunks (some 220 KB each, images
#: mostly) level 1 took a fifth of the CPU of zstd's default 3 and came out 2 % smaller
ZSTD_LEVEL = 1


def qos_profile(
    history='keep_last', depth=10, reliability='reliable', durability='volatile'
) -> dict:
    """One offered QoS profile as rosbag2 writes it (version 9: string enums)."""
    return {
        'history': history, 'depth': depth, 'reliability': reliability, 'durability': durability,
        'deadline': dict(INFINITE), 'lifespan': dict(INFINITE), 'liveliness': 'automatic',
        'liveliness_lease_duration': dict(INFINITE), 'avoid_ros_namespace_conventions': False}


@dataclass
class Topic:
    name: str
    type_name: str  # pkg/msg/Type
    qos: list
    channel_id: int  # in the current file
    count: int = 0
    type_hash: str = field(default='')
    definition: bytes = field(default=b'', repr=False)  # its ros2msg schema


@dataclass(frozen=True)
class FileStats:
    path: str  # the file's name in the bag folder
    first: int | None  # [ns] log time of its first message (None: it has none)
    last: int | None  # [ns] of its last
    count: int  # messages


def metadata(topics: list[Topic], files: list[FileStats]) -> dict:
    """Return the metadata.yaml content (rosbag2 version 9) of a bag of these topics and files."""
    def span(first, last):
        return ({'nanoseconds_since_epoch': first or 0},
                {'nanoseconds': 0 if first is None else last - first})

    firsts = [f.first for f in files if f.first is not None]
    start, duration = span(min(firsts, default=None),
                           max((f.last for f in files if f.last is not None), default=None))
    return {
        'rosbag2_bagfile_information': {
            'version': 9,
            'storage_identifier': 'mcap',
            'duration': duration,
            'starting_time': start,
            'message_count': sum(f.count for f in files),
            'topics_with_message_count': [
                {
                    'topic_metadata': {
                        'name': t.name, 'type': t.type_name, 'serialization_format': 'cdr',
                        'offered_qos_profiles': t.qos, 'type_description_hash': t.type_hash},
                    'message_count': t.count,
                }
                for t in topics
            ],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [f.path for f in files],
            'files': [
                {'path': f.path, 'starting_time': span(f.first, f.last)[0],
                 'duration': span(f.first, f.last)[1], 'message_count': f.count}
                for f in files
            ],
            'custom_data': {},
            'ros_distro': ROS_DISTRO,
        }
    }


def split_size_problem(max_bytes: int, chunk_size: int) -> str | None:
    """Return why files split at ``max_bytes`` [B] cannot hold a chunk each, or None."""
    if 0 < max_bytes < chunk_size:
        return (f'must be 0 (one file) or at least the chunk size, {chunk_size} B: a file '
                'holds at least one chunk')
    return None


class _MessageIndex(MessageIndex):
    """mcap's MessageIndex record, written in one piece (mcap's: two calls a message)."""

    def write(self, stream) -> None:
        size = 16 * len(self.records)  # [B] a log time and an offset each
        stream.write(struct.pack(f'<BQHI{size // 8}Q', Opcode.MESSAGE_INDEX, 6 + size,
                                 self.channel_id, size, *chain.from_iterable(self.records)))


class _Writer(Writer):
    """
    mcap's writer, each message added in one piece: its record, its index entry, the counts.

    mcap's builds a Message record object, then writes it field by field (seven calls, the
    length written last, seeking back to it) and its index in two calls: most of a recorded
    message's cost. The bytes are the same; the writer's chunk is its chunk builder's.
    """

    def __init__(self, *args, **options):
        super().__init__(*args, **options)
        self._zstd = zstandard.ZstdCompressor(level=ZSTD_LEVEL)  # every chunk's

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        stats = self._Writer__statistics
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        chunk = self._Writer__chunk_builder
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        stream = chunk.record_writer._buffer
        index = chunk.message_indices.get(channel_id)
        if index is None:
            index = chunk.message_indices[channel_id] = _MessageIndex(channel_id, [])
        offset = stream.tell()  # [B] the record's, in the chunk
        index.records.append((log_time, offset))
        chunk.num_messages += 1
        stream.write(MESSAGE_RECORD.pack(
            Opcode.MESSAGE, MESSAGE_FIELDS + len(data), channel_id, sequence, log_time,
            publish_time))
        stream.write(data)
        if offset + MESSAGE_RECORD.size + len(data) > self._Writer__chunk_size:
            self._Writer__finalize_chunk()

    def _Writer__finalize_chunk(self) -> None:
        """
        Write the chunk in progress and its message indexes, as mcap's writer does.

        zstd at ZSTD_LEVEL with one compressor for every chunk (mcap's: zstd's default level
        3 and a new compressor each chunk).
        """
        builder = self._Writer__chunk_builder
        if builder.num_messages == 0:
            return
        self._Writer__statistics.chunk_count += 1
        chunk_data = builder.end()
        kind = self._Writer__compression
        if kind == CompressionType.ZSTD:
            compression, data = 'zstd', self._zstd.compress(chunk_data)
        elif kind == CompressionType.LZ4:
            compression, data = 'lz4', lz4.frame.compress(chunk_data)
        else:
            compression, data = '', chunk_data
        chunk = Chunk(compression=compression, data=data,
                      message_start_time=builder.message_start_time,
                      message_end_time=builder.message_end_time,
                      uncompressed_crc=zlib.crc32(chunk_data) if self._Writer__enable_crcs else 0,
                      uncompressed_size=len(chunk_data))
        records = self._Writer__record_builder
        self._Writer__flush()
        start = self._Writer__stream.tell()  # [B] the chunk's offset in the file
        chunk.write(records)
        index = ChunkIndex(
            message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
            chunk_start_offset=start, chunk_length=records.count, message_index_offsets={},
            message_index_length=0, compression=compression, compressed_size=len(data),
            uncompressed_size=chunk.uncompressed_size)
        self._Writer__flush()
        indexes_start = self._Writer__stream.tell()  # [B] its message indexes' offset
        if self._Writer__index_types & IndexType.MESSAGE:
            for channel_id, message_index in builder.message_indices.items():
                index.message_index_offsets[channel_id] = indexes_start + records.count
                message_index.write(records)
        index.message_index_length = records.count
        self._Writer__flush()
        self._Writer__chunk_indices.append(index)
        builder.reset()


class BagWriter:
    """A rosbag2 bag folder being written: topics declared, messages added, closed once."""

    def __init__(self, folder: str | Path, chunk_size: int = 256 * 1024,
                 file_name: str | None = None, compression: str = 'none', max_bytes: int = 0,
                 max_duration: int = 0):
        if compression not in COMPRESSION:
            raise BagError(f'compression {compression!r}: none, lz4 or zstd')
        if max_bytes < 0 or max_duration < 0:
            raise BagError(f'a split at {max_bytes} B or {max_duration} ns: must be >= 0')
        if file_name is not None and (max_bytes or max_duration):
            raise BagError(f'{file_name}: a bag of one named file does not split')
        problem = split_size_problem(max_bytes, chunk_size)
        if problem:
            raise BagError(f'a split at {max_bytes} B: {problem}')
        self.folder = Path(folder)
        if self.folder.exists() and any(self.folder.iterdir()):
            raise BagError(f'{self.folder} exists and is not empty')
        self.folder.mkdir(parents=True, exist_ok=True)
        self.chunk_size, self.compression = chunk_size, compression
        self.max_bytes, self.max_duration = max_bytes, max_duration
        self._named = file_name
        self.topics: dict[str, Topic] = {}
        self.files: list[FileStats] = []  # the files finished
        self._closed = False
        self._open()

    def _file_name(self) -> str:
        return self._named or f'{self.folder.name}_{len(self.files)}.mcap'

    def _open(self) -> None:
        """Start the next file, declaring every topic declared so far."""
        self.file_name = self._file_name()
        self._fh = open(self.folder / self.file_name, 'wb')
        self._mcap = _Writer(self._fh, chunk_size=self.chunk_size,
                             compression=COMPRESSION[self.compression], enable_data_crcs=True)
        self._mcap.start(profile='ros2', library='omp_backstepping')
        self._schemas: dict[str, int] = {}
        self._first = self._last = None
        self._count = 0
        for t in self.topics.values():
            self._register(t)

    def _finish(self) -> None:
        """Finish the current file (summary, footer) and count it among the files."""
        self._mcap.finish()
        self._fh.close()
        self.files.append(FileStats(self.file_name, self._first, self._last, self._count))

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _register(self, t: Topic) -> None:
        if t.type_name not in self._schemas:
            self._schemas[t.type_name] = self._mcap.register_schema(
                name=t.type_name, encoding='ros2msg', data=t.definition)
        t.channel_id = self._mcap.register_channel(
            topic=t.name, message_encoding='cdr', schema_id=self._schemas[t.type_name],
            metadata={'offered_qos_profiles': yaml.safe_dump(t.qos, sort_keys=False),
                      'topic_type_hash': t.type_hash})

    def add_topic(self, name: str, type_name: str, offered_qos: list[dict],
                  definition: bytes | None = None, type_hash: str | None = None) -> None:
        """
        Declare a topic: its type 'pkg/msg/Type' and the QoS profiles its publishers offer.

        The type's definition and hash come from its installed .msg unless given (as a bag
        being copied has them).
        """
        if name in self.topics:
            return
        t = Topic(name, type_name, offered_qos, -1,
                  type_hash=type_hash or typesupport.type_hash(type_name),
                  definition=definition or typesupport.definition(type_name).encode())
        self._register(t)
        self.topics[name] = t

    def _due(self, log_time: int) -> bool:
        """Whether the current file is full (by size or by span) before this message."""
        if not self._count:
            return False
        return bool((self.max_bytes and self._fh.tell() >= self.max_bytes) or (
            self.max_duration and log_time - self._first >= self.max_duration))

    def write(
        self, topic: str, data: bytes, log_time: int, publish_time: int | None = None
    ) -> None:
        """One serialized (CDR) message; times in ns since the epoch (or sim time)."""
        if (self.max_bytes or self.max_duration) and self._due(log_time):
            self._finish()
            self._open()
        t = self.topics[topic]
        self._mcap.add_message(
            t.channel_id, log_time, data, log_time if publish_time is None else publish_time,
            t.count)
        t.count += 1
        self._count += 1
        if self._first is None or log_time < self._first:
            self._first = log_time
        if self._last is None or log_time > self._last:
            self._last = log_time

    def flush(self) -> None:
        """Close the chunk in progress and push it to the file."""
        if not self._closed:
            self._mcap.flush()

    def metadata(self) -> dict:
        """Return the bag's metadata.yaml content (rosbag2 version 9), every file listed."""
        files = list(self.files)
        if not self._closed:
            files.append(FileStats(self.file_name, self._first, self._last, self._count))
        return metadata(list(self.topics.values()), files)

    def close(self) -> None:
        """Finish the last MCAP file and write metadata.yaml; idempotent."""
        if self._closed:
            return
        text = yaml.safe_dump(self.metadata(), sort_keys=False)
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': text})
        self._finish()
        self._closed = True
        (self.folder / 'metadata.yaml').write_text(text, encoding='utf-8')
