"""
Reading a bag back: every message with its topic, type, times and bytes.

``BagReader(path)`` takes a bag folder or one .mcap file. A folder's files are the ones its
metadata.yaml lists (every .mcap file in it when it has none, in the order of their split
index); a .mcap file that a metadata.yaml beside it lists stands for its folder, and any other
is a loose file read alone. Every file is read whole with every CRC checked (omp_bag.scan), so
that only messages that can be trusted come out, and ``problems()`` says in words what could
not be read, what was lost (topics, message counts, time span) and how what was read falls
short of what metadata.yaml, or else the file's own summary, says the bag holds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
import re
from typing import Iterator

from omp_bag.errors import BagError
from omp_bag.scan import Damage, FileScan, is_mcap, PREFIX, scan_file
import yaml

METADATA = 'metadata.yaml'


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type_name: str  # pkg/msg/Type
    data: bytes  # CDR
    log_time: int  # [ns]
    publish_time: int  # [ns]


@dataclass(frozen=True)
class Shortfall:
    """How the messages read differ from what the bag says it holds."""

    source: str  # where the expected counts come from: metadata.yaml, or the summary
    counts: dict[str, tuple[int, int]]  # topic -> (read, expected), for those that differ
    total: tuple[int, int]  # messages (read, expected) on every topic
    span: tuple[int, int]  # [ns] the log times expected: first, last
    read_span: tuple[int, int]  # [ns] the log times read

    def __str__(self) -> str:
        read, expected = self.total
        each = ', '.join(f'{t} {e - r} of {e}' if r <= e else f'{t} {r - e} more than {e}'
                         for t, (r, e) in sorted(self.counts.items()))
        return (f'missing {expected - read} of the {expected} messages {self.source} counts '
                f'({each}); read {_span(self.read_span)} of {_span(self.span)}')


def _span(span: tuple[int, int]) -> str:
    return f'{span[0] * 1e-9:.3f} s to {span[1] * 1e-9:.3f} s'


def _split_index(path: Path) -> tuple[int, str]:
    match = re.search(r'_(\d+)\.mcap$', path.name)
    return (int(match.group(1)) if match else -1, path.name)


class BagReader:
    """A bag's trusted messages and channels, and what it lost, from its folder or a file."""

    def __init__(self, path: str | Path):
        path = Path(path)
        if not path.exists():
            raise BagError(f'{path}: no such bag')
        if path.is_file() and (path.parent / METADATA).is_file() and path.name in _listed(
                _load_metadata(path.parent / METADATA)[0]):
            path = path.parent  # a file of a bag folder stands for the folder
        self.folder = path if path.is_dir() else None  # None: a loose .mcap file
        self.metadata, self.notes = None, []
        if self.folder is None:
            self.files = [path]
        else:
            self.metadata, problem = _load_metadata(path / METADATA)
            self.notes += [problem] if problem else []
            if not (path / METADATA).exists():
                self.notes.append(f'the folder has no {METADATA} (its recorder did not close '
                                  'the bag?): omp-bag-repair writes one')
            self.files = self._files_of_folder()
        for f in self.files:
            with open(f, 'rb') as fh:
                if not is_mcap(fh.read(PREFIX)):
                    raise BagError(f'{f}: not an MCAP file')
        self._scans: list[FileScan] | None = None

    def _files_of_folder(self) -> list[Path]:
        found = sorted(self.folder.glob('*.mcap'), key=_split_index)
        if self.metadata is None:
            if not found:
                raise BagError(f'{self.folder}: no .mcap file in the folder')
            return found
        listed = _listed(self.metadata)
        files = [self.folder / name for name in listed if (self.folder / name).is_file()]
        self.notes += [f'{name} is listed in {METADATA} but is not in the folder: its '
                       'messages are lost'
                       for name in listed if not (self.folder / name).is_file()]
        self.notes += [f'{f.name} is not listed in {METADATA}: not read as part of the bag'
                       for f in found if f.name not in listed]
        if not files:
            raise BagError(f'{self.folder}: none of the files {METADATA} lists is there')
        return files

    @property
    def path(self) -> Path:
        """Return the bag: its folder, or the loose file."""
        return self.folder or self.files[0]

    @property
    def scans(self) -> list[FileScan]:
        """Return each file read whole (once)."""
        if self._scans is None:
            self._scans = [scan_file(f) for f in self.files]
        return self._scans

    @property
    def damage(self) -> list[Damage]:
        return [d for s in self.scans for d in s.damage]

    @property
    def damaged(self) -> bool:
        """Whether anything is wrong: damage in a file, a note, or a shortfall."""
        return bool(self.damage or self.notes or self.file_disagreements()
                    or self.shortfall() is not None)

    @property
    def unread_bytes(self) -> int:
        return sum(d.size for d in self.damage)

    def messages(self, topics=None) -> Iterator[BagMessage]:
        """Every trusted message (of ``topics`` if given) in log-time order."""
        wanted = None if topics is None else set(topics)
        out = []
        for s in self.scans:
            for m in s.messages:
                ch = s.channels.get(m.channel_id)
                if ch is None or (wanted is not None and ch.topic not in wanted):
                    continue
                schema = s.schemas.get(ch.schema_id)
                out.append(BagMessage(ch.topic, schema.name if schema else '', m.data,
                                      m.log_time, m.publish_time))
        out.sort(key=lambda m: m.log_time)  # stable: file order among equal times
        yield from out

    def counts(self) -> dict[str, int]:
        """Topic -> messages read, for every channel of the bag."""
        out = dict.fromkeys(self.channels(), 0)
        for s in self.scans:
            for m in s.messages:
                ch = s.channels.get(m.channel_id)
                if ch is not None:
                    out[ch.topic] += 1
        return out

    def channels(self) -> dict[str, tuple[str, list[dict]]]:
        """Topic -> (type, offered QoS profiles as recorded) of every channel in the bag."""
        out = {}
        for s in self.scans:
            for ch in s.channels.values():
                schema = s.schemas.get(ch.schema_id)
                qos = ch.metadata.get('offered_qos_profiles', '') or '[]'
                try:
                    profiles = yaml.safe_load(qos) or []
                except yaml.YAMLError:
                    profiles = []
                out.setdefault(ch.topic, (schema.name if schema else '', profiles))
        return out

    def shortfall(self) -> Shortfall | None:
        """How what was read differs from metadata.yaml (else the summary), or None."""
        expected, span, source = self._expected()
        if expected is None:
            return None
        read = self.counts()
        differ = {t: (read.get(t, 0), n) for t, n in expected.items() if read.get(t, 0) != n}
        differ.update({t: (n, 0) for t, n in read.items() if t not in expected and n})
        if not differ:
            return None
        times = [m.log_time for s in self.scans for m in s.messages]
        total = (sum(read.values()), sum(expected.values()))
        return Shortfall(
            source, differ, total, span, (min(times), max(times)) if times else (0, 0))

    def _expected(self):
        if self.metadata is not None:
            info = self.metadata
            counts = {t['topic_metadata']['name']: int(t['message_count'])
                      for t in info.get('topics_with_message_count') or []}
            start = int(info['starting_time']['nanoseconds_since_epoch'])
            return counts, (start, start + int(info['duration']['nanoseconds'])), METADATA
        stats = [s for s in self.scans if s.statistics is not None]
        if len(stats) != len(self.scans) or not stats:
            return None, None, None
        counts = {}
        for s in stats:
            for channel, n in s.statistics.channel_message_counts.items():
                topic = s.topic_of.get(channel, f'channel {channel}')
                counts[topic] = counts.get(topic, 0) + n
        span = (min(s.statistics.message_start_time for s in stats),
                max(s.statistics.message_end_time for s in stats))
        return counts, span, 'its summary'

    def file_disagreements(self) -> list[str]:
        """Return, a line each, each file whose messages differ from its metadata.yaml entry."""
        listed = {}
        for entry in (self.metadata or {}).get('files') or []:
            try:
                listed[str(entry['path'])] = int(entry['message_count'])
            except (KeyError, TypeError, ValueError):
                continue  # an entry without counts says nothing to hold a file to
        lines = []
        for scan in self.scans:
            expected = listed.get(scan.path.name)
            if expected is not None and expected != len(scan.messages):
                lines.append(f'{scan.path.name} holds {len(scan.messages)} messages where '
                             f'{METADATA} says {expected}')
        return lines

    def problems(self) -> list[str]:
        """Return every damage, note, file disagreement and shortfall in words, a line each."""
        lines = [str(d) for d in self.damage] + list(self.notes) + self.file_disagreements()
        shortfall = self.shortfall()
        if shortfall is not None:
            lines.append(str(shortfall))
        elif self.damage and self._expected()[0] is None:
            lines.append('what was lost cannot be counted: no metadata.yaml and no summary say '
                         'what the bag held')
        return lines


def _listed(info: dict | None) -> list[str]:
    if info is None:
        return []
    return [str(p) for p in info.get('relative_file_paths') or []]


def _load_metadata(path: Path) -> tuple[dict | None, str | None]:
    """Return (the rosbag2_bagfile_information of metadata.yaml or None, why it is unusable)."""
    if not path.is_file():
        return None, None
    try:
        info = yaml.safe_load(path.read_text(encoding='utf-8'))['rosbag2_bagfile_information']
        for t in info.get('topics_with_message_count') or []:  # every field read later
            str(t['topic_metadata']['name']), int(t['message_count'])
        int(info['starting_time']['nanoseconds_since_epoch']), int(info['duration']['nanoseconds'])
        return info, None
    except (yaml.YAMLError, UnicodeDecodeError, KeyError, TypeError, ValueError,
            AttributeError) as err:
        return None, f'{path.name} cannot be read ({type(err).__name__}: {err}): ignored'
