"""
BagWriter: a rosbag2 (storage: mcap) bag folder, written message by message.

The folder holds ``<name>_0.mcap`` and, once closed, ``metadata.yaml`` (version 9). The MCAP
file has the ``ros2`` profile, one ``ros2msg`` schema per type with its complete definition,
one ``cdr`` channel per topic with the ``offered_qos_profiles`` (YAML) and
``topic_type_hash`` metadata rosbag2 writes, and a ``rosbag2`` metadata record holding the
same YAML as metadata.yaml. Chunks close at ``chunk_size`` bytes or on ``flush()``, so a
writer that is killed loses at most the chunk in progress; every chunk, the data section and
the summary carry their CRCs.

    with BagWriter("runs/x/bag") as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock", [qos_dict])
        bag.write("/clock", cdr_bytes, log_time_ns, publish_time_ns)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mcap.writer import CompressionType, Writer
from omp_bag import typesupport
from omp_bag.errors import BagError
import yaml

INFINITE = {'sec': 9223372036, 'nsec': 854775807}  # RMW_DURATION_INFINITE
ROS_DISTRO = 'jazzy'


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
    channel_id: int
    count: int = 0
    type_hash: str = field(default='')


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


class BagWriter:
    """A rosbag2 bag folder being written: topics declared, messages added, closed once."""

    def __init__(self, folder: str | Path, chunk_size: int = 256 * 1024,
                 file_name: str | None = None):
        self.folder = Path(folder)
        if self.folder.exists() and any(self.folder.iterdir()):
            raise BagError(f'{self.folder} exists and is not empty')
        self.folder.mkdir(parents=True, exist_ok=True)
        self.file_name = file_name or f'{self.folder.name}_0.mcap'
        self._fh = open(self.folder / self.file_name, 'wb')
        self._mcap = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.NONE,
                            enable_data_crcs=True)
        self._mcap.start(profile='ros2', library='omp_backstepping')
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, Topic] = {}
        self._first = self._last = None
        self._closed = False

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def add_topic(self, name: str, type_name: str, offered_qos: list[dict],
                  definition: bytes | None = None, type_hash: str | None = None) -> None:
        """
        Declare a topic: its type 'pkg/msg/Type' and the QoS profiles its publishers offer.

        The type's definition and hash come from its installed .msg unless given (as a bag
        being copied has them).
        """
        if name in self.topics:
            return
        if type_name not in self._schemas:
            self._schemas[type_name] = self._mcap.register_schema(
                name=type_name, encoding='ros2msg',
                data=definition or typesupport.definition(type_name).encode())
        type_hash = type_hash or typesupport.type_hash(type_name)
        channel = self._mcap.register_channel(
            topic=name, message_encoding='cdr', schema_id=self._schemas[type_name],
            metadata={'offered_qos_profiles': yaml.safe_dump(offered_qos, sort_keys=False),
                      'topic_type_hash': type_hash})
        self.topics[name] = Topic(name, type_name, offered_qos, channel, type_hash=type_hash)

    def write(
        self, topic: str, data: bytes, log_time: int, publish_time: int | None = None
    ) -> None:
        """One serialized (CDR) message; times in ns since the epoch (or sim time)."""
        t = self.topics[topic]
        self._mcap.add_message(
            channel_id=t.channel_id, log_time=log_time, data=data,
            publish_time=log_time if publish_time is None else publish_time, sequence=t.count)
        t.count += 1
        self._first = log_time if self._first is None else min(self._first, log_time)
        self._last = log_time if self._last is None else max(self._last, log_time)

    def flush(self) -> None:
        """Close the chunk in progress and push it to the file."""
        if not self._closed:
            self._mcap.flush()

    def metadata(self) -> dict:
        """Return the bag's metadata.yaml content (rosbag2 version 9)."""
        count = sum(t.count for t in self.topics.values())
        return metadata(list(self.topics.values()),
                        [FileStats(self.file_name, self._first, self._last, count)])

    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write metadata.yaml; idempotent."""
        if self._closed:
            return
        self._closed = True
        text = yaml.safe_dump(self.metadata(), sort_keys=False)
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': text})
        self._mcap.finish()
        self._fh.close()
        (self.folder / 'metadata.yaml').write_text(text, encoding='utf-8')
