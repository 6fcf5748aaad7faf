"""
Making a bag whose recorder was killed whole again.

Reads the MCAP file up to the damage, writes every schema, channel (with its recorded QoS
and type hash) and message into a new, complete file (summary, footer) with the ``rosbag2``
metadata record, writes metadata.yaml, and keeps the damaged file beside it as
``<name>.damaged``. A bag that is not damaged is left as it is.
"""

from __future__ import annotations

import os
from pathlib import Path
import shutil
import tempfile

from omp_bag.reader import BagReader
from omp_bag.writer import BagWriter


def repair(bag) -> tuple[bool, int]:
    """(whether it needed repair, messages kept)."""
    reader = BagReader(bag)
    messages = list(reader.messages())
    if not reader.damaged:
        return False, len(messages)
    folder = reader.path.parent
    channels = reader.channels()
    with tempfile.TemporaryDirectory(dir=folder.parent) as tmp:
        rebuilt = Path(tmp) / folder.name
        with BagWriter(rebuilt) as writer:
            for topic, (type_name, qos) in channels.items():
                writer.add_topic(topic, type_name, qos)
            for m in messages:
                writer.write(m.topic, m.data, m.log_time, m.publish_time)
        os.replace(reader.path, reader.path.with_name(reader.path.name + '.damaged'))
        shutil.move(str(rebuilt / writer.file_name), str(reader.path))
        shutil.move(str(rebuilt / 'metadata.yaml'), str(folder / 'metadata.yaml'))
    return True, len(messages)
