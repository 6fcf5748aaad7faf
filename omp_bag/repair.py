"""``omp-bag-repair BAG``: make a bag whose recorder was killed whole again.

Reads the MCAP file up to the damage, writes every schema, channel (with its recorded QoS
and type hash) and message into a new, complete file (summary, footer) with the ``rosbag2``
metadata record, writes metadata.yaml, and keeps the damaged file beside it as
``<name>.damaged``. A bag that is not damaged is left as it is.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

from omp_bag.errors import BagError
from omp_bag.reader import BagReader
from omp_bag.writer import BagWriter

EXIT_USAGE = 2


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
        os.replace(reader.path, reader.path.with_name(reader.path.name + ".damaged"))
        shutil.move(str(rebuilt / writer.file_name), str(reader.path))
        shutil.move(str(rebuilt / "metadata.yaml"), str(folder / "metadata.yaml"))
    return True, len(messages)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="omp-bag-repair", description=__doc__.split("\n\n")[0])
    parser.add_argument("bag", metavar="BAG", help="bag folder or its .mcap file")
    args = parser.parse_args(argv)
    try:
        damaged, kept = repair(args.bag)
    except BagError as err:
        print(f"omp-bag-repair: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    print(f"repaired: {kept} messages kept" if damaged else f"not damaged ({kept} messages): nothing to do")
    return 0


if __name__ == "__main__":
    sys.exit(main())
