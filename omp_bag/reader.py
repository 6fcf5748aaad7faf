"""
Reading a bag back: every message with its topic, type, times and bytes (or object).

``BagReader(path)`` takes the bag folder or its .mcap file. A file with its summary is read
through the index; a file cut short (a killed recorder: no summary, no footer) is read
record by record up to the damage, and ``damaged`` / ``unread_bytes`` say what was lost.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from omp_bag.errors import BagError
import yaml


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type_name: str  # pkg/msg/Type
    data: bytes  # CDR
    log_time: int  # [ns]
    publish_time: int  # [ns]


def mcap_file(path: str | Path) -> Path:
    """Return the .mcap file of a bag folder (or the file itself)."""
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob('*.mcap'))
        if not files:
            raise BagError(f'{path}: no .mcap file in the folder')
        return files[0]
    if not path.is_file():
        raise BagError(f'{path}: no such bag')
    return path


class BagReader:
    """A bag's messages and channels, read from its folder or its .mcap file."""

    def __init__(self, path: str | Path):
        self.path = mcap_file(path)
        self.damaged = False
        self.unread_bytes = 0
        with open(self.path, 'rb') as fh:
            if fh.read(8) != b'\x89MCAP0\r\n':
                raise BagError(f'{self.path}: not an MCAP file')

    def messages(self, topics=None) -> Iterator[BagMessage]:
        """Every message (of ``topics`` if given) in log-time order."""
        wanted = None if topics is None else set(topics)
        size = self.path.stat().st_size
        with open(self.path, 'rb') as fh:
            try:
                reader = make_reader(fh)
                summary = reader.get_summary()
            except (McapError, ValueError, EOFError, OSError):
                summary = None  # no footer or summary: the slow path
            if summary is not None:
                for schema, channel, msg in reader.iter_messages(
                        topics=wanted, log_time_order=True):
                    yield BagMessage(
                        channel.topic, schema.name, msg.data, msg.log_time, msg.publish_time)
                return
        yield from self._read_damaged(wanted, size)

    def _read_damaged(self, wanted, size: int) -> Iterator[BagMessage]:
        self.damaged = True
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        collected: list[BagMessage] = []
        with open(self.path, 'rb') as fh:
            try:
                for record in StreamReader(fh, validate_crcs=True).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        ch = channels.get(record.channel_id)
                        if ch is not None and (wanted is None or ch.topic in wanted):
                            collected.append(
                                BagMessage(
                                    ch.topic, schemas[ch.schema_id].name, record.data,
                                    record.log_time, record.publish_time)
                            )
            except Exception:  # noqa: BLE001 - the damage: stop here
                pass
            self.unread_bytes = max(0, size - fh.tell())
        collected.sort(key=lambda m: m.log_time)
        yield from collected

    def channels(self) -> dict[str, tuple[str, list[dict]]]:
        """Topic -> (type, offered QoS profiles as recorded) of every channel in the file."""
        out = {}
        with open(self.path, 'rb') as fh:
            try:
                summary = make_reader(fh).get_summary()
            except (McapError, ValueError, EOFError, OSError):
                summary = None
            if summary is not None:
                chans, schemas = summary.channels.values(), summary.schemas
            else:  # a damaged file: the records up to the damage
                chans, schemas = [], {}
                fh.seek(0)
                try:
                    for record in StreamReader(fh, validate_crcs=True).records:
                        if isinstance(record, Schema):
                            schemas[record.id] = record
                        elif isinstance(record, Channel):
                            chans.append(record)
                except Exception:  # noqa: BLE001 - the damage: stop here
                    pass
        for ch in chans:
            qos = yaml.safe_load(ch.metadata.get('offered_qos_profiles', '') or '[]') or []
            out[ch.topic] = (schemas[ch.schema_id].name, qos)
        return out
