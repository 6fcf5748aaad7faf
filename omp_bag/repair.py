"""
Making a damaged bag whole again, keeping what it was beside it.

Each damaged .mcap file is rewritten with every message that can be trusted, its schemas and
its channels (with their recorded QoS and type hash) into a complete file (CRCs, summary,
footer, the ``rosbag2`` metadata record); the damaged file is kept beside it as
``<name>.damaged``. A bag folder then gets a metadata.yaml counting what its files now hold,
the old one (which may be the only record of what was lost) kept as ``metadata.yaml.damaged``.
A folder whose files are whole but whose metadata.yaml is missing or wrong gets only the new
metadata.yaml. A loose .mcap file, in no bag folder, is rewritten alone: no metadata.yaml is
written next to it. A bag with nothing wrong is left as it is.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from pathlib import Path
import shutil
import tempfile

from omp_bag.errors import BagError
from omp_bag.reader import BagReader, METADATA
from omp_bag.scan import FileScan
from omp_bag.writer import BagWriter, FileStats, metadata, Topic
import yaml

SUFFIX = '.damaged'  # of what a repair keeps


@dataclass(frozen=True)
class Repair:
    """What a repair found and did."""

    problems: list[str]  # what was wrong, a line each (empty: nothing to do)
    kept: int  # messages in the repaired bag
    written: list[str]  # the files written
    saved: list[str]  # the old files kept beside them, with SUFFIX


def repair(bag) -> Repair:
    reader = BagReader(bag)
    problems = reader.problems()
    kept = sum(reader.counts().values())
    if not problems:
        return Repair([], kept, [], [])
    damaged = [s for s in reader.scans if s.damage]
    keep = [s.path for s in damaged]
    if reader.folder is not None and (reader.folder / METADATA).exists():
        keep.append(reader.folder / METADATA)
    taken = [p for p in keep if p.with_name(p.name + SUFFIX).exists()]
    if taken:
        raise BagError(f'{taken[0]}{SUFFIX} exists (from an earlier repair?): move it away, '
                       'then repair again')
    for scan in damaged:
        _rewrite(scan)
    written = [p.name for p in keep]
    if reader.folder is not None:
        if (reader.folder / METADATA).exists():
            os.replace(reader.folder / METADATA, reader.folder / (METADATA + SUFFIX))
        _write_metadata(reader.folder, [s.path.name for s in reader.scans])
        written = [s.path.name for s in damaged] + [METADATA]
    return Repair(problems, kept, written, [p.name + SUFFIX for p in keep])


def _rewrite(scan: FileScan) -> None:
    """Write scan's trusted records into a complete file in its place, the old one kept."""
    path = scan.path
    with tempfile.TemporaryDirectory(dir=path.parent, prefix='.repair_') as tmp:
        with BagWriter(Path(tmp) / 'bag', file_name=path.name) as writer:
            for ch in scan.channels.values():
                schema = scan.schemas.get(ch.schema_id)
                if schema is None:
                    continue  # a type with no definition: its messages cannot be decoded
                qos = yaml.safe_load(ch.metadata.get('offered_qos_profiles', '') or '[]') or []
                writer.add_topic(ch.topic, schema.name, qos, definition=schema.data,
                                 type_hash=ch.metadata.get('topic_type_hash') or None)
            for m in sorted(scan.messages, key=lambda m: m.log_time):
                ch = scan.channels.get(m.channel_id)
                if ch is not None and ch.topic in writer.topics:
                    writer.write(ch.topic, m.data, m.log_time, m.publish_time)
        os.replace(path, path.with_name(path.name + SUFFIX))
        shutil.move(str(Path(tmp) / 'bag' / path.name), str(path))


def _write_metadata(folder: Path, names: list[str]) -> None:
    """Write folder's metadata.yaml from what its files (names, in order) hold now."""
    topics: dict[str, Topic] = {}
    files = []
    for name in names:
        reader = BagReader(folder / name)
        channels = {ch.topic: ch for s in reader.scans for ch in s.channels.values()}
        times = [m.log_time for m in reader.messages()]
        for topic, n in reader.counts().items():
            type_name, qos = reader.channels()[topic]
            t = topics.setdefault(topic, Topic(
                topic, type_name, qos, 0, type_hash=channels[topic].metadata.get(
                    'topic_type_hash', '')))
            t.count += n
        files.append(FileStats(name, min(times, default=None), max(times, default=None),
                               len(times)))
    text = yaml.safe_dump(metadata(list(topics.values()), files), sort_keys=False)
    (folder / METADATA).write_text(text, encoding='utf-8')
