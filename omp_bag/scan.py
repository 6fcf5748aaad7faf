"""
One MCAP file read record by record, every CRC checked, every damage found and described.

``scan_file(path)`` returns the file's schemas, channels and messages that can be trusted and a
``Damage`` for each stretch that cannot:

- a chunk whose records fail its CRC is dropped whole (its messages are not trusted; its
  message index, which follows it, says how many were lost on which channel and when);
- a record that cannot be parsed is skipped by its length;
- a record whose opcode is unknown or whose length runs past the end of the file is not
  trusted either: reading resumes at the next record that certainly is one (a chunk that
  passes its CRC, the data end, or the footer);
- a file cut short (no footer) is read up to the cut;
- the data section's and the summary's CRCs, where the writer computed them, catch damage
  anywhere else (message indexes, chunk headers, the summary).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
import struct
import zlib

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Channel, Chunk, DataEnd, Footer, Header, Message, MessageIndex, Schema, Statistics)
from mcap.stream_reader import get_chunk_data_stream
from omp_bag.errors import BagError
from zstandard import ZstdError

MAGIC = b'\x89MCAP0\r\n'
PREFIX = 9  # [byte] a record's opcode (1) and content length (8)
FOOTER_SIZE = PREFIX + 20  # [byte] the footer record: summary start, offset start, CRC
PRIVATE = 0x80  # opcodes from here up are private records, skipped by the MCAP spec
# a message record's fields before its data: channel id, sequence, log and publish time [ns]
_MESSAGE_HEAD = struct.Struct('<HIQQ')
_INDEX_HEAD = struct.Struct('<HI')  # a message index's channel id, its pairs' length [byte]
_DATA_END = bytes([Opcode.DATA_END]) + (4).to_bytes(8, 'little')  # opcode, length
# what a parser raises on bytes that are not the record they claim to be
# (a compressed chunk's damage: zstandard's ZstdError, lz4's RuntimeError)
UNREADABLE = (McapError, ValueError, struct.error, OverflowError, UnicodeDecodeError,
              KeyError, IndexError, MemoryError, RuntimeError, ZstdError)
_READERS = {
    Opcode.HEADER: Header.read, Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read,
    Opcode.CHUNK: Chunk.read, Opcode.DATA_END: DataEnd.read, Opcode.STATISTICS: Statistics.read,
    Opcode.FOOTER: Footer.read}


@dataclass
class Damage:
    """One stretch of a bag file that could not be trusted, and what was lost with it."""

    file: str  # the .mcap file's name
    offset: int  # [byte] where it starts
    size: int  # [byte] skipped
    what: str  # what is wrong there
    lost: dict[str, int] = field(default_factory=dict)  # topic -> messages lost, where known
    start: int | None = None  # [ns] log time of the first message lost, where known
    end: int | None = None  # [ns] of the last

    def __str__(self) -> str:
        text = f'{self.file} byte {self.offset}: {self.what}'
        if self.size:
            text += f'; {self.size} bytes skipped'
        if self.lost:
            counts = ', '.join(f'{t} {n}' for t, n in sorted(self.lost.items()))
            text += f', with {sum(self.lost.values())} messages ({counts})'
        if self.start is not None:
            text += f' logged {self.start * 1e-9:.3f} s to {self.end * 1e-9:.3f} s'
        return text


@dataclass
class FileScan:
    """What one MCAP file holds that can be trusted, and its damage."""

    path: Path
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)  # in file order
    statistics: Statistics | None = None  # the summary's counts, if it was read
    damage: list[Damage] = field(default_factory=list)

    @property
    def topic_of(self) -> dict[int, str]:
        return {i: ch.topic for i, ch in self.channels.items()}


def is_mcap(head: bytes) -> bool:
    """Whether a file's first bytes are MCAP's: the magic, or a damaged magic and a header."""
    return head[:8] == MAGIC or (len(head) > 8 and head[8] == Opcode.HEADER)


def scan_file(path: Path) -> FileScan:
    """Read one MCAP file whole: its trusted records and a Damage for each stretch that is not."""
    data = path.read_bytes()
    if not is_mcap(data[:PREFIX]):
        raise BagError(f'{path}: not an MCAP file')
    return _Scanner(path, data).run()


class _Scanner:
    """The state of one file's reading: where it is, what it found, the chunk just dropped."""

    def __init__(self, path: Path, data: bytes):
        self.data = data
        self.scan = FileScan(path)
        self.dropped: tuple[Damage, dict[int, int]] | None = None  # chunk, lost per channel
        self.in_summary = False  # past the data end

    def damage(self, offset: int, size: int, what: str, **lost) -> Damage:
        d = Damage(self.scan.path.name, offset, size, what, **lost)
        self.scan.damage.append(d)
        return d

    def run(self) -> FileScan:
        data, size = self.data, len(self.data)
        if data[:8] != MAGIC:
            self.damage(0, 0, 'the opening magic is damaged')
        pos, footer, cut = 8, False, False
        pending: list[tuple[Damage, dict[int, int]]] = []
        while pos < size and not footer:
            if size - pos < PREFIX:
                self.damage(pos, size - pos, 'the file ends inside a record: it was cut short')
                cut = True
                break
            op, length = data[pos], int.from_bytes(data[pos + 1:pos + PREFIX], 'little')
            end = pos + PREFIX + length
            if end > size or (op not in _OPCODES and op < PRIVATE):
                nxt = self.resync(pos + 1)
                what = (f'a record claims {length} bytes where {size - pos - PREFIX} remain'
                        if end > size else f'no record has opcode {op:#04x}')
                if nxt == size and end > size and op in _OPCODES:
                    what += ': the file was cut short'
                    cut = True
                self.damage(pos, nxt - pos, what)
                self.dropped = None
                pos = nxt
                continue
            if self.dropped is not None and op != Opcode.MESSAGE_INDEX:
                pending.append(self.dropped)
                self.dropped = None
            footer = self.record(op, pos, end)
            pos = end
        if self.dropped is not None:
            pending.append(self.dropped)
        if not footer and not cut:
            self.damage(size, 0, 'the file ends with no summary or footer (its recorder was '
                                 'killed, or it was cut)')
        topic_of = self.scan.topic_of
        for d, per_channel in pending:  # the channels may be known only from the summary
            d.lost = {topic_of.get(c, f'channel {c}'): n for c, n in per_channel.items()}
        self.scan.damage.sort(key=lambda d: d.offset)
        return self.scan

    def record(self, op: int, pos: int, end: int) -> bool:
        """Take the record at pos; return whether it was the footer."""
        try:
            record = _parse(op, self.data[pos + PREFIX:end])
        except UNREADABLE:
            name = Opcode(op).name.lower().replace('_', ' ') if op in _OPCODES else 'private'
            self.damage(pos, end - pos, f'a {name} record cannot be read')
            return False
        if isinstance(record, Chunk):
            self.chunk(record, pos, end)
        elif isinstance(record, MessageIndex):
            if self.dropped is not None:
                self.index_of_dropped(record)
        elif isinstance(record, (Schema, Channel, Message)):
            self.take(record)
        elif isinstance(record, Statistics):
            self.scan.statistics = record
        elif isinstance(record, DataEnd):
            self.in_summary = True
            if record.data_section_crc and not self.scan.damage and (
                    zlib.crc32(self.data[:pos]) != record.data_section_crc):
                self.damage(0, 0, 'the data section fails its CRC check: damage outside the '
                                  "chunks' messages (every chunk passed its own check)")
        elif isinstance(record, Footer):
            self.footer(record, pos, end)
            return True
        return False

    def take(self, record) -> None:
        if isinstance(record, Schema):
            self.scan.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.scan.channels.setdefault(record.id, record)
        elif not self.in_summary:
            self.scan.messages.append(record)

    def chunk(self, chunk: Chunk, pos: int, end: int) -> None:
        try:
            records = _chunk_records(chunk)
        except UNREADABLE as err:
            if 'crc' in str(err).lower():
                what = 'a chunk fails its CRC check'
            elif chunk.compression:  # damaged compressed data seldom decompresses at all
                what = f'a {chunk.compression} chunk cannot be decompressed ({err})'
            else:
                what = f'a chunk cannot be read ({err})'
            # its time span from its header until its message index says more exactly
            d = self.damage(pos, end - pos, what, start=chunk.message_start_time,
                            end=chunk.message_end_time)
            self.dropped = (d, {})
            return
        for record in records:
            self.take(record)

    def index_of_dropped(self, index: MessageIndex) -> None:
        """Count a dropped chunk's messages of one channel from its message index."""
        d, per_channel = self.dropped
        times = [t for t, _ in index.records]
        if not times:
            return
        if not per_channel:
            d.start, d.end = min(times), max(times)
        per_channel[index.channel_id] = per_channel.get(index.channel_id, 0) + len(times)
        d.start, d.end = min(d.start, *times), max(d.end, *times)

    def footer(self, footer: Footer, pos: int, end: int) -> None:
        size = len(self.data)
        if footer.summary_crc:
            begin = footer.summary_start or pos
            if zlib.crc32(self.data[begin:pos + PREFIX + 16]) != footer.summary_crc:
                self.damage(begin, 0, 'the summary fails its CRC check (the messages are '
                                      'read from the data section)')
        if self.data[end:] != MAGIC:
            self.damage(end, size - end, 'the closing magic is damaged or the file has bytes '
                                         'after it')

    def resync(self, start: int) -> int:
        """Return the offset of the next record that certainly is one, else the file's end."""
        data, size = self.data, len(self.data)
        found = [size]
        tail = size - len(MAGIC) - FOOTER_SIZE
        if tail >= start and data[tail] == Opcode.FOOTER and data[size - len(MAGIC):] == MAGIC:
            found.append(tail)
        if not self.in_summary:
            at = data.find(_DATA_END, start)
            if at >= 0:
                found.append(at)
            at = data.find(bytes([Opcode.CHUNK]), start, min(found))
            while at >= 0 and not self.is_chunk(at):
                at = data.find(bytes([Opcode.CHUNK]), at + 1, min(found))
            if at >= 0:
                found.append(at)
        return min(found)

    def is_chunk(self, at: int) -> bool:
        end = at + PREFIX + int.from_bytes(self.data[at + 1:at + PREFIX], 'little')
        if end > len(self.data):
            return False
        try:
            chunk = Chunk.read(ReadDataStream(BytesIO(self.data[at + PREFIX:end])))
            if chunk.uncompressed_crc == 0:
                return False  # nothing to be sure by
            _, size = get_chunk_data_stream(chunk, validate_crc=True)  # lz4, zstd or none
        except UNREADABLE:
            return False
        return size == chunk.uncompressed_size


def _chunk_records(chunk: Chunk) -> list:
    """
    Return a chunk's schemas, channels and messages, its CRC checked.

    As mcap's breakup_chunk, but each record is taken by its length (a record that runs past
    the chunk's end raises) and a message's fields are unpacked at once: a bag's messages
    are most of its reading.
    """
    stream, size = get_chunk_data_stream(chunk, validate_crc=True)  # lz4, zstd or none
    data = stream.read(size)
    records, pos, head = [], 0, _MESSAGE_HEAD.size
    while pos < size:
        body = pos + PREFIX
        end = body + int.from_bytes(data[pos + 1:body], 'little')
        if end > size:
            raise McapError(f'a record at byte {pos} of the chunk runs past its end')
        op = data[pos]
        if op == Opcode.MESSAGE:
            if end - body < head:
                raise McapError(f'a message record at byte {pos} of the chunk is too short')
            channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(data, body)
            records.append(Message(channel_id=channel_id, sequence=sequence, log_time=log_time,
                                   publish_time=publish_time, data=data[body + head:end]))
        elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
            records.append(_parse(op, data[body:end]))
        pos = end
    return records


def _message_index(body: bytes) -> MessageIndex:
    """
    Return the message index record of content ``body``, as mcap's MessageIndex.read does.

    Its (log time, offset) pairs unpacked at once: a chunk has one a channel, a pair a
    message, a third of a bag's reading if taken a number at a time. The same pairs, and
    struct.error where mcap's reader runs out of bytes (the records' length rounded up to
    whole pairs, past the body's end).
    """
    channel_id, length = _INDEX_HEAD.unpack_from(body)
    numbers = struct.unpack_from(f'<{-(-length // 16) * 2}Q', body, _INDEX_HEAD.size)
    return MessageIndex(channel_id, list(zip(numbers[::2], numbers[1::2])))


def _parse(op: int, body: bytes):
    """Return the record of opcode op with content body (None for one not needed here)."""
    if op == Opcode.MESSAGE:
        return Message.read(ReadDataStream(BytesIO(body)), len(body))
    if op == Opcode.MESSAGE_INDEX:
        return _message_index(body)
    read = _READERS.get(op)
    return read(ReadDataStream(BytesIO(body))) if read else None


_OPCODES = frozenset(int(op) for op in Opcode)
